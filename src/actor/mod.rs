//! Sm functions as actors: the trait they implement, their manifests, and
//! the runtime that ticks cyclic actors at their rate, runs synchronous ones
//! on new input and serves on-request ones, with per-actor statistics.
//!
//! Two executors run the same [`Actor`]s over the same bus services:
//! [`ActorGraph::step_due`] steps them in lock-step on a virtual clock
//! (deterministic by construction), and [`realtime`] runs each on its own
//! thread against the real clock.

mod function;
mod graph;
mod manifest;
mod ported;
pub mod realtime;
mod stats;

pub use function::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
pub use graph::{data_flow_order, ActorFactory, ActorGraph};
pub use manifest::{Catalogue, Manifest, Mode, Resources, Sync};
pub use ported::Actor;
pub use stats::{ActorReport, ActorStats, Samples};
