//! Sm functions as actors: the trait they implement, their manifests, and
//! the runtime that ticks cyclic actors at their rate, runs synchronous ones
//! on new input and serves on-request ones, with per-actor statistics, and
//! applies the fault configuration: restart policies for failing actors and
//! staleness timeouts for their inputs ([`FaultConfig`], [`ActorFault`]).
//!
//! Two executors run the same [`Actor`]s over the same bus services:
//! [`run_lockstep`] steps them in data-flow order on a virtual clock
//! (deterministic by construction), [`run_realtime`] at their deadlines on
//! the real clock with rate-monotonic priority. A function whose manifest
//! has `exec` runs as a process of its own ([`process`]) behind the same
//! [`SmFunction`] interface. On the real clock, on-request actors step on
//! worker threads of their own ([`ActorGraph::set_offload_on_request`]), so
//! a long computation delays no cyclic actor.

mod executor;
mod fault;
mod fault_config;
mod function;
mod graph;
mod inject;
mod manifest;
mod modality_check;
mod ported;
pub mod process;
mod restart;
mod stale;
mod stats;
mod worker;

pub use executor::{run_lockstep, run_realtime, set_realtime_priority, ControlHook, LoopEnd};
pub use fault::ActorFault;
pub use fault_config::{ActorFaults, FaultConfig, Injection};
pub use function::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
pub use graph::{data_flow_order, ActorFactory, ActorGraph, StepOrder};
pub use inject::FaultInjector;
pub use manifest::{Catalogue, InputSpec, InputSync, Manifest, Mode, OnStop, ProcessSettings, Resources};
pub use ported::Actor;
pub use restart::{Restart, RestartPolicy};
pub use stale::InputWatch;
pub use stats::{ActorReport, ActorStats, Samples};
