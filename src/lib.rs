//! Robel: a real-time robot executive that synthesizes robust behaviours
//! (modalities) from sensory-motor functions and learns from its own
//! experience which one to use when.
//!
//! # Module map
//!
//! Layers, lowest first. A module imports only modules of lower layers
//! (tests/module_map.rs checks every `crate::` path of the library's
//! non-test code against this list):
//!
//! 0. [`error`], [`rng`], [`clock`], [`data`], [`map`], [`stats`] — the error type, the deterministic RNG, clocks, the typed bus data, the topological map, percentiles of samples.
//! 1. [`bus`], [`device`], [`shipped`], [`interrupt`], [`modality`], [`htn`], [`control`] — iceoryx2 services, device interfaces, the embedded default files, Ctrl-C as a flag, modality files, the HTN planner, the control automaton Σ and its MDP.
//! 2. [`actor`], [`fleet`], [`ros2`] — sm functions as actors and their graph, Σ shared over zenoh, a ROS 2 robot as a base process.
//! 3. [`sim`], [`sm`], [`external`], [`synth`] — the simulated robot, the sm functions, devices served by other processes, modality synthesis.
//! 4. [`record`] — bus traffic recorded as MCAP and shown live in Foxglove (a recorder is an actor; the map is drawn).
//! 5. [`supervisor`] — a robot running modalities, switching with a policy.
//! 6. [`bench`], [`daemon`], [`experiment`] — benchmarks, robeld, the experiments.
//! 7. [`cli`] — the `robel` command line.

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
pub mod interrupt;
pub mod map;
pub mod modality;
pub mod record;
pub mod rng;
pub mod ros2;
pub mod shipped;
pub mod sim;
pub mod sm;
pub mod stats;
pub mod supervisor;
pub mod synth;

pub use error::{Error, Result};
