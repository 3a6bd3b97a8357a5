//! Steps off the cyclic executive: a thread of its own for one actor, so an
//! on-request function that computes for milliseconds (m2d's plan) delays
//! no cyclic actor. The actor hands its function and ports to the worker
//! for one step ([`StepJob`]) and takes them back when the step is done
//! ([`StepDone`]); its outputs are published from the worker as soon as
//! they are computed. The worker runs in the normal scheduling class even
//! when the executor is SCHED_FIFO: a long plan must not preempt the
//! control loop it is meant to spare.

use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::{Duration, Instant};

use super::SmFunction;
use crate::bus::{InputPort, OutputPort, PortInputs, PortSink};
use crate::error::{Error, Result};

/// An actor's function and ports, lent to its worker for one step.
pub struct StepJob {
    pub name: String,
    pub function: Box<dyn SmFunction>,
    pub inputs: Vec<Box<dyn InputPort>>,
    pub fresh: Vec<bool>,
    pub outputs: Vec<Box<dyn OutputPort>>,
    pub now_ns: u64,
}

/// A step done: the lent parts, and what the step gave.
pub struct StepDone {
    pub job: StepJob,
    pub result: Result<()>,
    /// On-request runs the step asked for.
    pub requests: Vec<String>,
    /// Which inputs had a new sample.
    pub updated: Vec<bool>,
    pub elapsed_ns: u64,
}

/// One actor's worker thread.
pub struct Worker {
    jobs: Option<Sender<StepJob>>,
    done: Receiver<StepDone>,
}

impl Worker {
    /// Starts the worker thread of actor `name`.
    pub fn spawn(name: &str) -> Result<Worker> {
        let (jobs, job_rx) = channel::<StepJob>();
        let (done_tx, done) = channel();
        std::thread::Builder::new()
            .name(format!("step-{name}"))
            .spawn(move || {
                normal_scheduling();
                while let Ok(job) = job_rx.recv() {
                    if done_tx.send(carry_out(job)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| Error::actor(name, format!("cannot start its worker thread: {e}")))?;
        Ok(Worker { jobs: Some(jobs), done })
    }

    /// Hands a step to the worker; the job comes back from [`Worker::collect`].
    pub fn send(&self, job: StepJob) -> std::result::Result<(), StepJob> {
        match &self.jobs {
            Some(tx) => tx.send(job).map_err(|e| e.0),
            None => Err(job),
        }
    }

    /// The step handed over, if it is done (waiting at most `wait`).
    pub fn collect(&self, wait: Duration) -> Option<StepDone> {
        if wait.is_zero() {
            return self.done.try_recv().ok();
        }
        self.done.recv_timeout(wait).ok()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the channel ends the thread once its current step is done.
        self.jobs.take();
    }
}

fn carry_out(mut job: StepJob) -> StepDone {
    let started = Instant::now();
    let mut updated = vec![false; job.inputs.len()];
    let mut requests = Vec::new();
    let result = (|| {
        for ((port, fresh), up) in job.inputs.iter_mut().zip(job.fresh.iter_mut()).zip(updated.iter_mut()) {
            *up = port.refresh()?;
            *fresh |= *up;
        }
        let inputs = PortInputs { ports: &job.inputs, fresh: &job.fresh };
        let mut sink = PortSink::new(&job.name, &job.outputs, &mut requests);
        let function = &mut job.function;
        let now = job.now_ns;
        let stepped = super::ported::guarded(&job.name, "step", || {
            function.step(&mut crate::actor::StepIo::new(now, &inputs, &mut sink))
        });
        let published = sink.finish();
        stepped.and(published)
    })();
    job.fresh.iter_mut().for_each(|f| *f = false);
    StepDone { job, result, requests, updated, elapsed_ns: started.elapsed().as_nanos() as u64 }
}

/// Puts the calling thread in the normal scheduling class (threads inherit
/// their creator's, and the executor may be SCHED_FIFO).
fn normal_scheduling() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: plain syscall on the calling thread (pid 0) with a valid parameter.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
}

/// A stand-in for a function lent to its worker; never stepped.
pub struct Lent;

impl SmFunction for Lent {
    fn step(&mut self, _io: &mut crate::actor::StepIo<'_>) -> Result<()> {
        Err(Error::invalid("an actor was stepped while its step ran on its worker"))
    }
}
