//! The two executors. Both step the same [`ActorGraph`] over the same bus
//! services and call a [`ControlHook`] (the supervisor) at its period.
//!
//! - [`run_lockstep`]: virtual time advanced in fixed ticks; in each tick
//!   every due actor steps once in data-flow order. Nothing waits on the
//!   kernel, so a run is identical for the same world, modality and seed,
//!   and as fast as the actors compute.
//! - [`run_realtime`]: real time on one dedicated thread, a cyclic
//!   executive: it sleeps until the earliest deadline (coarse tokio sleep,
//!   then a precise `nanosleep` for the last stretch, since tokio timers have
//!   millisecond granularity), or until a synchronous actor's input is
//!   published (iceoryx2 event via `AsyncFd`), then steps the due actors
//!   shortest period first.
//!
//! In both, each pass first restarts the failed actors whose backoff has
//! passed (on the executor's clock), then steps the due actors, then hands
//! the pass's [`ActorFault`]s to the hook.

use std::os::fd::RawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::{ActorFactory, ActorFault, ActorGraph, StepOrder};
use crate::bus::Wakeup;
use crate::clock::{Clock, RealClock, VirtualClock};
use crate::error::{Error, Result};

/// Whether the loop goes on after a control step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    Continue,
    Stop,
}

/// What runs beside the actors at a fixed period: the supervisor.
pub trait ControlHook {
    /// The control period, nanoseconds.
    fn period_ns(&self) -> u64;
    /// One control step; may switch modalities on `graph`.
    fn control(&mut self, now_ns: u64, graph: &mut ActorGraph) -> Result<LoopEnd>;
    /// What re-creates a failed actor; None restarts the old instance.
    fn factory(&mut self) -> Option<&mut dyn ActorFactory> {
        None
    }
    /// An actor fault. The default ends the loop with an error when the
    /// fault fails the modality, and only logs restarts.
    fn actor_fault(&mut self, _now_ns: u64, fault: ActorFault, _graph: &mut ActorGraph) -> Result<()> {
        if fault.fails_modality() {
            return Err(Error::actor(fault.actor(), fault.to_string()));
        }
        tracing::info!(%fault, "actor fault");
        Ok(())
    }
}

/// One pass: restarts due, steps due, faults to the hook.
fn pass(graph: &mut ActorGraph, hook: &mut dyn ControlHook, now: u64, order: StepOrder) -> Result<()> {
    graph.restart_due(now, hook.factory());
    graph.step_due(now, order)?;
    for fault in graph.take_faults() {
        hook.actor_fault(now, fault, graph)?;
    }
    Ok(())
}

/// Runs the graph on virtual time from the clock's current time, in ticks
/// of `tick_ns`, until the hook stops or `until_ns` passes. Returns the end time.
pub fn run_lockstep(
    graph: &mut ActorGraph,
    hook: &mut dyn ControlHook,
    clock: &VirtualClock,
    tick_ns: u64,
    until_ns: u64,
) -> Result<u64> {
    let mut next_control = clock.now_ns();
    loop {
        let now = clock.now_ns();
        pass(graph, hook, now, StepOrder::DataFlow)?;
        if now >= next_control {
            if hook.control(now, graph)? == LoopEnd::Stop {
                return Ok(now);
            }
            next_control += hook.period_ns();
        }
        if now >= until_ns {
            return Ok(now);
        }
        clock.advance_to(now + tick_ns);
    }
}

/// Gives the calling thread the real-time FIFO scheduling class at
/// `priority` (1–99), so the executor is not delayed by ordinary work on a
/// busy machine. Needs root or CAP_SYS_NICE (`AmbientCapabilities=` in the
/// unit); the error says so and the executor then runs at normal priority.
pub fn set_realtime_priority(priority: i32) -> Result<()> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: plain syscall on the calling thread with a valid parameter struct.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "cannot set SCHED_FIFO priority {priority}: {} (needs root or CAP_SYS_NICE)",
            std::io::Error::last_os_error()
        )))
    }
}

/// Runs the graph on real time until the hook stops or `stop` is set.
/// Call it on a thread dedicated to the robot: it blocks that thread for
/// the final stretch of each sleep.
pub fn run_realtime(
    graph: &mut ActorGraph,
    hook: &mut dyn ControlHook,
    clock: &RealClock,
    stop: &AtomicBool,
) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::invalid(format!("cannot start the real-time executor's runtime: {e}")))?;
    runtime.block_on(async {
        let mut next_control = clock.now_ns();
        graph.resume_fixed(next_control);
        let mut wake_fds: Vec<RawFd> = Vec::new();
        let mut wakeup: Option<Wakeup> = None;
        while !stop.load(Ordering::Relaxed) {
            let fds = graph.synchronous_input_fds();
            if fds != wake_fds {
                wakeup = if fds.is_empty() { None } else { Some(Wakeup::new(&fds)?) };
                wake_fds = fds;
            }
            let deadline = graph.next_deadline_ns().unwrap_or(u64::MAX).min(next_control);
            if sleep_until(clock, deadline, wakeup.as_ref()).await {
                graph.drain_wakeups();
            }
            let now = clock.now_ns();
            pass(graph, hook, now, StepOrder::RateMonotonic)?;
            if now >= next_control {
                if hook.control(now, graph)? == LoopEnd::Stop {
                    break;
                }
                next_control = (next_control + hook.period_ns()).max(now);
            }
        }
        Ok(())
    })
}

/// The stretch before a deadline that is slept precisely rather than with
/// tokio's millisecond timer.
const PRECISE_SLEEP_NS: u64 = 2_000_000;

/// Sleeps until the deadline; true if an input's publish woke it earlier.
async fn sleep_until(clock: &RealClock, deadline_ns: u64, wakeup: Option<&Wakeup>) -> bool {
    let now = clock.now_ns();
    if deadline_ns <= now {
        return false;
    }
    let remaining = deadline_ns - now;
    if remaining > PRECISE_SLEEP_NS {
        let coarse = Duration::from_nanos(remaining - PRECISE_SLEEP_NS);
        match wakeup {
            Some(w) => {
                if w.wait(coarse).await {
                    return true;
                }
            }
            None => tokio::time::sleep(coarse).await,
        }
    }
    let now = clock.now_ns();
    if deadline_ns > now {
        std::thread::sleep(Duration::from_nanos(deadline_ns - now));
    }
    false
}
