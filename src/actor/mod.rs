//! Sm functions as actors: the trait they implement, their manifests, and
//! the runtime that ticks cyclic actors at their rate, runs synchronous ones
//! on new input and serves on-request ones, with per-actor statistics.
//!
//! Two executors run the same [`Actor`]s over the same bus services:
//! [`run_lockstep`] steps them in data-flow order on a virtual clock
//! (deterministic by construction), [`run_realtime`] at their deadlines on
//! the real clock with rate-monotonic priority.

mod executor;
mod function;
mod graph;
mod manifest;
mod ported;
mod stats;

pub use executor::{run_lockstep, run_realtime, set_realtime_priority, ControlHook, LoopEnd};
pub use function::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
pub use graph::{data_flow_order, ActorFactory, ActorGraph, StepOrder};
pub use manifest::{Catalogue, Manifest, Mode, Resources, Sync};
pub use ported::Actor;
pub use stats::{ActorReport, ActorStats, Samples};
