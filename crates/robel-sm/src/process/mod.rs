//! Sm functions as processes of their own: what the executive tells a
//! process it spawns ([`ProcessEnv`]), the step protocol between them
//! ([`protocol`]), and the run loop that serves it ([`run`]).
//!
//! The executive drives a process actor with commands carrying its clock's
//! time: on the virtual clock it waits for each reply (so a run is as
//! deterministic across processes as inside one); on the real clock it sends
//! a step at each of the function's deadlines and collects the reply later,
//! so a slow function never delays the others. Either way the process reads
//! its inputs from, and publishes its outputs to, the same iceoryx2 services
//! as an in-process actor.

mod env;
pub mod protocol;
mod run;

pub use env::ProcessEnv;
pub use run::{run, serve};

/// The names of the environment variables, for programs that set them.
pub mod vars {
    pub use super::env::{DEVICES, FUNCTION, GENERATION, INSTANCE, NEEDS, PARAMETERS, PREFIX, PRODUCES, SEED, WORLD};
}
