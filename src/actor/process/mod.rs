//! Process actors: sm functions that run as programs of their own (any
//! language), declared by a manifest's `exec`. The executive spawns the
//! program when a modality starts the function ([`spawn`]), drives it with
//! the step protocol of `robel_sm::process` ([`ProcessFunction`]), serves
//! it the simulator's devices when it is a driver ([`DeviceBridge`]); a
//! switch away stops the function and leaves the process idle (or ends it,
//! `on_stop = "exit"`), and the process ends with the actor. Its faults go through the same
//! restart policy and staleness watches as an in-process actor's.

mod devices;
mod proxy;
mod spawn;

use std::path::PathBuf;
use std::time::Duration;

use robel_sm::process::ProcessEnv;

pub use devices::DeviceBridge;
pub use proxy::{Pacing, ProcessFunction};
pub use spawn::{describe_exit, resolve_program};

/// How long the executive waits for a process actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessTimeouts {
    /// From the spawn to `READY`.
    pub ready: Duration,
    /// For the reply to a command (a hung process fails after this).
    pub reply: Duration,
    /// For the answer to a stop, then after SIGTERM before SIGKILL.
    pub stop_grace: Duration,
}

impl Default for ProcessTimeouts {
    fn default() -> Self {
        ProcessTimeouts {
            ready: Duration::from_secs(10),
            reply: Duration::from_secs(2),
            stop_grace: Duration::from_millis(500),
        }
    }
}

/// Everything needed to run one process actor.
#[derive(Debug, Clone)]
pub struct ProcessSpec {
    /// The manifest file, named in errors.
    pub manifest: PathBuf,
    /// The program and its arguments.
    pub exec: Vec<String>,
    /// The manifest's folder: the process's working directory, where a
    /// relative program is looked for.
    pub dir: PathBuf,
    pub env: ProcessEnv,
    pub timeouts: ProcessTimeouts,
    pub pacing: Pacing,
    /// End the process when the function is stopped (else it stays, idle).
    pub exit_on_stop: bool,
}
