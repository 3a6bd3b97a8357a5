//! [`ProcessFunction`]: the executive's side of a process actor. To the
//! actor graph it is an [`SmFunction`] like any other: `start` spawns the
//! program and waits until it is ready, `step` commands one step, `stop`
//! commands its stop and ends the process. Its faults — the process died,
//! never became ready, did not answer in time, or its step failed — are the
//! step's errors, so the restart policy, staleness and recovery apply to it
//! exactly as to an in-process actor. A stopped function's process stays,
//! idle, and the next `start` resumes it, as an in-process actor's object
//! stays between a stop and a start; it ends (SIGTERM, then SIGKILL) with
//! the actor, or at once when the manifest says `on_stop = "exit"`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use robel_sm::process::protocol::{command, command_service, reply_service, status, StepCommand, StepReply};
use robel_sm::process::ProcessEnv;

use super::spawn::Spawned;
use super::{DeviceBridge, ProcessSpec};
use crate::actor::{SmFunction, StepIo};
use crate::bus::{Bus, Publisher, Subscriber};
use crate::error::{Error, Result};

/// How the executive paces a process actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Each step waits for the process's reply (the virtual clock): the
    /// process steps exactly when an in-process actor would, so runs are
    /// deterministic.
    Lockstep,
    /// A step is sent at each deadline and its reply collected at the next
    /// one (the real clock): a slow step delays no other actor; a step still
    /// running at the next deadline is an overrun and that period is skipped.
    Overlapped,
}

/// Every spawn gets a generation of its own, process-wide.
static GENERATIONS: AtomicU64 = AtomicU64::new(1);

/// How long a reply is first waited for by spinning, before sleeping on its event.
const SPIN: Duration = Duration::from_micros(200);
/// The longest sleep between two looks at the process while waiting for a reply.
const WAIT_SLICE: Duration = Duration::from_millis(20);

/// A running sm function's process, as an [`SmFunction`].
pub struct ProcessFunction {
    spec: ProcessSpec,
    devices: DeviceBridge,
    commands: Publisher<StepCommand>,
    replies: Subscriber<StepReply>,
    process: Option<Spawned>,
    generation: u64,
    sequence: u64,
    /// Overlapped pacing: the step sent and not yet answered, and when.
    outstanding: Option<(u64, Instant)>,
    /// Overlapped pacing: periods skipped because the last step was still running.
    skipped: u64,
    /// The process said READY.
    ready: bool,
    launched: Instant,
}

impl ProcessFunction {
    /// Opens the step protocol's ports and starts the program (so that the
    /// actors of a modality boot side by side); `start` waits until it is ready.
    pub fn new(bus: &Bus, spec: ProcessSpec, devices: DeviceBridge) -> Result<ProcessFunction> {
        let name = &spec.env.function;
        let mut f = ProcessFunction {
            commands: bus.publisher_on(&command_service(name))?,
            replies: bus.subscriber_on(&reply_service(name))?,
            spec,
            devices,
            process: None,
            generation: 0,
            sequence: 0,
            outstanding: None,
            skipped: 0,
            ready: false,
            launched: Instant::now(),
        };
        f.launch()?;
        Ok(f)
    }

    fn name(&self) -> &str {
        &self.spec.env.function
    }

    fn error(&self, message: impl Into<String>) -> Error {
        Error::actor(self.name(), message)
    }

    /// The process's pid while it runs.
    pub fn pid(&self) -> Option<u32> {
        self.process.as_ref().map(Spawned::pid)
    }

    fn send(&mut self, kind: u32, now_ns: u64) -> Result<u64> {
        self.sequence += 1;
        let c = StepCommand { stamp_ns: now_ns, sequence: self.sequence, generation: self.generation, kind, _pad: 0 };
        self.commands.publish(&c)?;
        Ok(self.sequence)
    }

    /// Takes the replies of this generation that arrived; the one to `sequence`, if among them.
    fn collect(&mut self, sequence: u64) -> Result<Option<StepReply>> {
        let generation = self.generation;
        let mut found = None;
        self.replies.drain(|r| {
            if r.generation == generation && r.sequence == sequence {
                found = Some(*r);
            }
        })?;
        Ok(found)
    }

    /// The process is gone: the error saying how, with its stderr.
    fn died(&mut self) -> Option<Error> {
        let p = self.process.as_mut()?;
        p.exit_status()?;
        let report = p.death_report();
        Some(self.error(report))
    }

    /// Waits for the reply to `sequence` for at most `timeout`, watching the process.
    fn wait_reply(&mut self, sequence: u64, timeout: Duration, what: &str) -> Result<StepReply> {
        self.wait_reply_since(Instant::now(), sequence, timeout, what)
    }

    /// Waits for the reply to `sequence` until `timeout` after `started`, watching the process.
    fn wait_reply_since(
        &mut self,
        started: Instant,
        sequence: u64,
        timeout: Duration,
        what: &str,
    ) -> Result<StepReply> {
        loop {
            if let Some(r) = self.collect(sequence)? {
                return Ok(r);
            }
            if let Some(e) = self.died() {
                return Err(e);
            }
            let waited = started.elapsed();
            if waited >= timeout {
                let stderr = self.process.as_ref().map(|p| p.stderr_tail()).unwrap_or_default();
                return Err(self.error(format!(
                    "process {} did not {what} within {} ms; stderr: {stderr}",
                    self.pid().unwrap_or(0),
                    timeout.as_millis()
                )));
            }
            if waited < SPIN {
                std::hint::spin_loop();
            } else {
                self.replies.wait((timeout - waited).min(WAIT_SLICE));
            }
        }
    }

    /// Turns a reply into the step's result, forwarding its on-request runs.
    fn apply(&self, reply: &StepReply, io: Option<&mut StepIo<'_>>) -> Result<()> {
        if let Some(io) = io {
            reply.requests().for_each(|r| io.request(&r));
        }
        match reply.status {
            status::OK => Ok(()),
            status::ERROR => Err(self.error(reply.message())),
            other => Err(self.error(format!("answered with unknown status {other}"))),
        }
    }

    /// Starts the program; [`ProcessFunction::await_ready`] waits for it.
    fn launch(&mut self) -> Result<()> {
        self.generation = GENERATIONS.fetch_add(1, Ordering::Relaxed);
        self.sequence = 0;
        self.outstanding = None;
        self.ready = false;
        self.replies.refresh()?;
        let env = ProcessEnv { generation: self.generation, ..self.spec.env.clone() };
        self.launched = Instant::now();
        self.process = Some(Spawned::start(&self.spec.manifest, &self.spec.exec, &self.spec.dir, &env)?);
        Ok(())
    }

    fn await_ready(&mut self) -> Result<()> {
        if self.ready {
            return Ok(());
        }
        let timeout = self.spec.timeouts.ready;
        let ready =
            self.wait_reply_since(self.launched, 0, timeout, "become ready (publish READY on its reply service)")?;
        if ready.status != status::READY {
            return Err(self.error(format!("said {} instead of READY", ready.status)));
        }
        self.ready = true;
        let ms = self.launched.elapsed().as_millis() as u64;
        tracing::debug!(actor = %self.spec.env.function, pid = self.pid(), ms, "process actor ready");
        Ok(())
    }

    fn start_process(&mut self, now_ns: u64) -> Result<()> {
        if self.process.as_mut().is_none_or(|p| p.exit_status().is_some()) {
            self.launch()?;
        }
        self.await_ready()?;
        let sequence = self.send(command::START, now_ns)?;
        let reply = self.wait_reply(sequence, self.spec.timeouts.reply, "answer its start")?;
        self.apply(&reply, None)
    }

    /// Overlapped pacing: collects the outstanding step's reply; true if the
    /// process is free for the next step.
    fn settle_outstanding(&mut self, io: &mut StepIo<'_>) -> Result<bool> {
        let Some((sequence, sent)) = self.outstanding else { return Ok(true) };
        if let Some(reply) = self.collect(sequence)? {
            self.outstanding = None;
            self.apply(&reply, Some(io))?;
            return Ok(true);
        }
        if let Some(e) = self.died() {
            return Err(e);
        }
        if sent.elapsed() > self.spec.timeouts.reply {
            return Err(self.error(format!(
                "process {} has not answered step {sequence} for {} ms: is it hung?",
                self.pid().unwrap_or(0),
                sent.elapsed().as_millis()
            )));
        }
        Ok(false)
    }
}

impl Drop for ProcessFunction {
    fn drop(&mut self) {
        if let Some(mut p) = self.process.take() {
            p.end(self.spec.timeouts.stop_grace);
        }
    }
}

impl SmFunction for ProcessFunction {
    fn start(&mut self, now_ns: u64) -> Result<()> {
        let started = self.start_process(now_ns);
        if started.is_err() {
            // A process that failed to start is not left behind (it may still be booting, or hung).
            if let Some(mut p) = self.process.take() {
                p.kill();
            }
        }
        started
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        if self.process.is_none() {
            return Err(self.error("stepped before it was started"));
        }
        let now = io.now_ns();
        match self.spec.pacing {
            Pacing::Lockstep => {
                self.devices.before_step(now)?;
                let sequence = self.send(command::STEP, now)?;
                let reply = self.wait_reply(sequence, self.spec.timeouts.reply, "answer a step")?;
                self.devices.after_step(now)?;
                self.apply(&reply, Some(io))
            }
            Pacing::Overlapped => {
                self.devices.after_step(now)?;
                if !self.settle_outstanding(io)? {
                    // Still computing the last step: this period is skipped.
                    self.skipped += 1;
                    tracing::debug!(actor = %self.spec.env.function, skipped = self.skipped, "process actor busy");
                    return Ok(());
                }
                self.devices.before_step(now)?;
                let sequence = self.send(command::STEP, now)?;
                self.outstanding = Some((sequence, Instant::now()));
                Ok(())
            }
        }
    }

    fn stop(&mut self, now_ns: u64) {
        self.outstanding = None;
        if self.died().is_some() {
            self.process = None;
            return;
        }
        if self.process.is_none() {
            return;
        }
        let grace = self.spec.timeouts.stop_grace;
        let stopped = self.send(command::STOP, now_ns).and_then(|s| self.wait_reply(s, grace, "answer its stop"));
        if let Err(e) = self.devices.after_step(now_ns) {
            tracing::warn!(error = %e, "the last device commands of a process actor");
        }
        if let Err(e) = &stopped {
            tracing::warn!(error = %e, "stopping a process actor: ending its process");
        }
        if stopped.is_err() || self.spec.exit_on_stop {
            if let Some(mut p) = self.process.take() {
                p.end(grace);
            }
        }
    }
}
