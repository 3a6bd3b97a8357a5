//! Robel: a real-time robot executive that synthesizes robust behaviours
//! (modalities) from sensory-motor functions and learns from its own
//! experience which one to use when.
//!
//! Modules, lower never importing higher: [`data`], [`map`], [`device`],
//! [`error`] → [`actor`], [`modality`] → [`sim`], [`sm`] → [`htn`] →
//! [`synth`] → [`control`] → [`cli`]. [`record`] (bus traffic as MCAP
//! files and Foxglove's live view), [`external`] (devices
//! served by other processes) and [`ros2`] (a ROS 2 robot as such a
//! process) sit on [`bus`] and [`data`] ([`record`] also on [`map`], to
//! draw it). [`fleet`] (robots sharing Σ over
//! zenoh) sits on [`control`], below [`supervisor`]. [`shipped`] (the
//! embedded default files and where data paths are found) imports only
//! [`error`].

pub mod actor;
pub mod bench;
pub mod bus;
pub mod cli;
pub mod clock;
pub mod control;
pub mod daemon;
pub mod data;
pub mod device;
pub mod error;
pub mod experiment;
pub mod external;
pub mod fleet;
pub mod htn;
pub mod map;
pub mod modality;
pub mod record;
pub mod rng;
pub mod ros2;
pub mod shipped;
pub mod sim;
pub mod sm;
pub mod supervisor;
pub mod synth;

pub use error::{Error, Result};
