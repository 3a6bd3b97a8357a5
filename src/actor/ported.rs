//! An sm function wired to the bus: its manifest, its ports, its schedule,
//! its statistics and its fault state (restart policy, restarts used,
//! staleness watches of its inputs). Both executors (lock-step and
//! real-time) run actors through [`Actor::run_step`]; a panic in a step,
//! start or stop is caught and becomes an error naming the actor. An
//! offloaded actor ([`Actor::offload`]) runs its steps on a worker thread
//! and hands back their results through [`Actor::collect`].

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

use super::worker::{Lent, StepJob, Worker};
use super::{ActorFault, ActorStats, InputSync, InputWatch, Manifest, Mode, RestartPolicy, SmFunction, StepIo};
use crate::bus::{input_port, output_port, Bus, InputPort, OutputPort, PortInputs, PortSink};
use crate::error::{Error, Result};

/// One running (or stopped) sm function.
pub struct Actor {
    pub manifest: Manifest,
    /// The parameters it was created with (a switch to a modality with other
    /// parameters re-creates it).
    pub parameters: toml::Table,
    function: Box<dyn SmFunction>,
    inputs: Vec<Box<dyn InputPort>>,
    fresh: Vec<bool>,
    outputs: Vec<Box<dyn OutputPort>>,
    pub stats: ActorStats,
    running: bool,
    /// Next deadline of a cyclic actor; earliest next run of an on-request one.
    next_due_ns: u64,
    requested: bool,
    policy: RestartPolicy,
    /// Restarts since the supervisor last started the actor.
    restarts: u32,
    /// When a failed actor is due to restart.
    restart_at_ns: Option<u64>,
    /// The instance failed (a panic may have left it inconsistent): the
    /// next start by the supervisor re-creates it.
    faulted: bool,
    /// One per input, in `needs` order.
    watches: Vec<InputWatch>,
    /// Stale inputs found since the last [`Actor::take_stale`]: (input, age ns).
    stale: Vec<(usize, u64)>,
    /// The worker thread of an offloaded actor.
    worker: Option<Worker>,
    /// A step handed to the worker and not taken back yet: its deadline.
    in_flight: Option<u64>,
}

/// How long stopping, starting or replacing an offloaded actor waits for
/// the step still running on its worker.
const SETTLE_TIMEOUT: Duration = Duration::from_secs(10);

/// `e` as an error naming `actor`, unless it names an actor already.
fn named(actor: &str, e: Error) -> Error {
    match e {
        Error::Actor { .. } => e,
        other => Error::actor(actor, other.to_string()),
    }
}

/// Runs `f`, turning a panic into an error naming the actor.
pub(super) fn guarded<R>(actor: &str, what: &str, f: impl FnOnce() -> Result<R>) -> Result<R> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a non-string payload".into());
            Err(Error::actor(actor, format!("panicked in {what}: {message}")))
        }
    }
}

impl Actor {
    /// Wires `function` to the services of its manifest's `needs` and `produces`.
    pub fn new(bus: &Bus, manifest: Manifest, parameters: toml::Table, function: Box<dyn SmFunction>) -> Result<Actor> {
        let inputs = manifest.needs.iter().map(|d| input_port(bus, d)).collect::<Result<Vec<_>>>()?;
        let outputs = manifest.produces.iter().map(|d| output_port(bus, d)).collect::<Result<Vec<_>>>()?;
        let fresh = vec![false; inputs.len()];
        let watches = vec![InputWatch::new(None, 0, 0); inputs.len()];
        Ok(Actor {
            manifest,
            parameters,
            function,
            inputs,
            fresh,
            outputs,
            stats: ActorStats::default(),
            running: false,
            next_due_ns: 0,
            requested: false,
            policy: RestartPolicy::default(),
            restarts: 0,
            restart_at_ns: None,
            faulted: false,
            watches,
            stale: Vec::new(),
            worker: None,
            in_flight: None,
        })
    }

    pub fn policy(&self) -> RestartPolicy {
        self.policy
    }

    pub fn set_policy(&mut self, policy: RestartPolicy) {
        self.policy = policy;
    }

    /// Restarts used since the supervisor last started the actor.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// When a restart is pending, the time it is due.
    pub fn restart_at_ns(&self) -> Option<u64> {
        self.restart_at_ns
    }

    /// Whether the function instance failed and must be re-created before it runs again.
    pub fn is_faulted(&self) -> bool {
        self.faulted
    }

    /// Replaces the function instance (after a failure); keeps ports and statistics.
    pub fn replace_function(&mut self, function: Box<dyn SmFunction>) {
        self.settle();
        self.function = function;
        self.faulted = false;
    }

    /// Sets the staleness timeout of each input (`needs` order, ns; None:
    /// never stale) and starts the watches at `now_ns` with `grace_ns`.
    pub fn watch_inputs(&mut self, timeouts: &[Option<u64>], grace_ns: u64, now_ns: u64) {
        debug_assert_eq!(timeouts.len(), self.inputs.len());
        self.watches = timeouts.iter().map(|t| InputWatch::new(*t, grace_ns, now_ns)).collect();
        self.watches.resize(self.inputs.len(), InputWatch::new(None, 0, now_ns));
    }

    /// The staleness timeout of each input, ns.
    pub fn input_timeouts_ns(&self) -> Vec<Option<u64>> {
        self.watches.iter().map(InputWatch::timeout).collect()
    }

    /// Restarts (`pause` false) or pauses the watches of the inputs of `datum`
    /// (its producer restarted, or went down on purpose).
    pub fn rewatch(&mut self, datum: &str, pause: bool, now_ns: u64) {
        for (w, _) in self.watches.iter_mut().zip(&self.manifest.needs).filter(|(_, d)| *d == datum) {
            if pause {
                w.pause();
            } else {
                w.restart(now_ns);
            }
        }
    }

    /// The stale-input faults found since the last call.
    pub fn take_stale(&mut self) -> Vec<ActorFault> {
        let stale = std::mem::take(&mut self.stale);
        stale
            .into_iter()
            .map(|(i, age)| ActorFault::StaleInput {
                actor: self.manifest.name.clone(),
                datum: self.manifest.needs[i].clone(),
                age_ms: age / 1_000_000,
            })
            .collect()
    }

    /// A step, start or input refresh failed at `now_ns`: stops the actor and
    /// applies its policy (schedules a restart, or fails it for good).
    pub fn fail(&mut self, now_ns: u64, error: Error) -> ActorFault {
        self.stats.errors += 1;
        self.stop_function(now_ns);
        self.faulted = true;
        let actor = self.manifest.name.clone();
        let error = match error {
            Error::Actor { message, .. } => message,
            other => other.to_string(),
        };
        match self.policy.delay_ns(self.restarts) {
            Some(delay) => {
                self.restarts += 1;
                self.restart_at_ns = Some(now_ns.saturating_add(delay));
                ActorFault::Restarting { actor, error, restart: self.restarts, delay_ms: delay / 1_000_000 }
            }
            None => {
                self.restart_at_ns = None;
                ActorFault::Failed { actor, error, restarts: self.restarts }
            }
        }
    }

    /// Starts a failed actor again at `now_ns`, with a fresh `function`
    /// instance when given (else the old one). On an error the actor stays
    /// stopped; pass the error to [`Actor::fail`].
    pub fn restart(&mut self, now_ns: u64, function: Option<Box<dyn SmFunction>>) -> Result<ActorFault> {
        self.restart_at_ns = None;
        if let Some(f) = function {
            self.replace_function(f);
        }
        self.start_function(now_ns)?;
        self.faulted = false;
        self.stats.restarts += 1;
        self.watches.iter_mut().for_each(|w| w.restart(now_ns));
        Ok(ActorFault::Restarted { actor: self.manifest.name.clone(), restart: self.restarts })
    }

    fn start_function(&mut self, now_ns: u64) -> Result<()> {
        self.settle();
        let name = self.manifest.name.clone();
        let function = &mut self.function;
        guarded(&name, "start", || function.start(now_ns)).map_err(|e| named(&name, e))?;
        self.running = true;
        self.next_due_ns = now_ns;
        self.requested = false;
        Ok(())
    }

    fn stop_function(&mut self, now_ns: u64) {
        self.settle();
        if self.running {
            let function = &mut self.function;
            if let Err(e) = guarded(&self.manifest.name, "stop", || {
                function.stop(now_ns);
                Ok(())
            }) {
                tracing::warn!(error = %e, "stopping an actor");
            }
            self.running = false;
        }
    }

    pub fn name(&self) -> &str {
        &self.manifest.name
    }

    pub fn is_running(&self) -> bool {
        self.running
    }

    /// The period of a cyclic actor, or the minimum interval of an on-request one.
    pub fn period_ns(&self) -> Option<u64> {
        self.manifest.period_ns()
    }

    /// Starts the actor (the supervisor's start: the restart budget is
    /// renewed and the input watches begin, with their grace).
    pub fn start(&mut self, now_ns: u64) -> Result<()> {
        if !self.running {
            self.restart_at_ns = None;
            self.start_function(now_ns)?;
            self.restarts = 0;
            self.watches.iter_mut().for_each(|w| w.restart(now_ns));
        }
        Ok(())
    }

    /// Stops the actor; a pending restart is cancelled.
    pub fn stop(&mut self, now_ns: u64) {
        self.restart_at_ns = None;
        self.stop_function(now_ns);
    }

    /// Asks an on-request actor to run once.
    pub fn request(&mut self) {
        self.requested = true;
    }

    /// Consumes the inputs' pending wake-up notifications (after a wake-up),
    /// so their descriptors stay quiet until the next publish.
    pub fn drain_wakeups(&self) {
        self.inputs.iter().for_each(|p| p.drain_wakeups());
    }

    /// The wake-up descriptors of the actor's inputs.
    pub fn input_fds(&self) -> Vec<std::os::fd::RawFd> {
        self.inputs.iter().map(|p| p.wakeup_fd()).collect()
    }

    pub fn is_requested(&self) -> bool {
        self.requested
    }

    /// Whether the actor should step at `now_ns`; refreshes its inputs.
    pub fn is_due(&mut self, now_ns: u64) -> Result<bool> {
        if !self.running || self.in_flight.is_some() {
            return Ok(false);
        }
        match (self.manifest.mode, self.manifest.sync) {
            (Mode::Cyclic, InputSync::Asynchronous) => Ok(now_ns >= self.next_due_ns),
            (Mode::Cyclic, InputSync::Synchronous) => Ok(now_ns >= self.next_due_ns && self.refresh_inputs(now_ns)?),
            (Mode::OnRequest, _) => Ok(self.requested && now_ns >= self.next_due_ns),
        }
    }

    /// The next time a cyclic actor is due (for the real-time executor).
    pub fn next_due_ns(&self) -> u64 {
        self.next_due_ns
    }

    /// Drains the inputs at `now_ns`; true if any sample arrived. Each
    /// input's watch sees whether it was updated; a newly stale one is kept
    /// for [`Actor::take_stale`].
    fn refresh_inputs(&mut self, now_ns: u64) -> Result<bool> {
        let mut any = false;
        for (i, (port, fresh)) in self.inputs.iter_mut().zip(self.fresh.iter_mut()).enumerate() {
            let updated = port.refresh()?;
            if updated {
                *fresh = true;
                any = true;
            }
            if let Some(age) = self.watches.get_mut(i).and_then(|w| w.observe(now_ns, updated)) {
                self.stats.stale_inputs += 1;
                self.stale.push((i, age));
            }
        }
        Ok(any)
    }

    /// Runs one step at `now_ns` (the actor was due at `deadline_ns`):
    /// refreshes the inputs, steps the function, publishes its outputs,
    /// records statistics. On-request runs it asked for are appended to
    /// `requests`. An error from the function, or its panic, is returned
    /// naming the actor.
    pub fn run_step(&mut self, deadline_ns: u64, now_ns: u64, requests: &mut Vec<String>) -> Result<()> {
        if self.worker.is_some() && self.manifest.mode == Mode::OnRequest {
            return self.hand_over(deadline_ns, now_ns, requests);
        }
        let started = std::time::Instant::now();
        self.refresh_inputs(now_ns)?;
        let inputs = PortInputs { ports: &self.inputs, fresh: &self.fresh };
        let mut sink = PortSink::new(&self.manifest.name, &self.outputs, requests);
        let function = &mut self.function;
        let result =
            guarded(&self.manifest.name, "step", || function.step(&mut StepIo::new(now_ns, &inputs, &mut sink)));
        let publish_error = sink.finish().err();
        self.fresh.iter_mut().for_each(|f| *f = false);
        self.requested = false;
        let elapsed = started.elapsed().as_nanos() as u64;
        self.stats.ticks += 1;
        self.stats.step_ns.record(elapsed);
        if self.manifest.mode == Mode::Cyclic {
            self.stats.start_jitter_ns.record(now_ns.saturating_sub(deadline_ns));
        }
        if let Some(period) = self.period_ns() {
            if elapsed > period {
                self.stats.overruns += 1;
            }
            // Cyclic deadlines stay on their grid; a late actor skips the
            // periods it missed instead of bursting to catch up.
            self.next_due_ns = deadline_ns.max(self.next_due_ns) + period;
            while self.manifest.mode == Mode::Cyclic && self.next_due_ns <= now_ns {
                self.next_due_ns += period;
                self.stats.overruns += 1;
            }
        }
        if let Some(e) = publish_error {
            return Err(e);
        }
        result.map_err(|e| named(self.name(), e))
    }

    /// Moves a deadline left behind by a pause of the executor to `now_ns`.
    pub fn resume(&mut self, now_ns: u64) {
        self.next_due_ns = self.next_due_ns.max(now_ns);
    }

    /// Runs this actor's on-request steps on a worker thread of its own
    /// from now on (the real-time executor, so that they delay no cyclic actor).
    pub fn offload(&mut self) -> Result<()> {
        if self.worker.is_none() && self.manifest.mode == Mode::OnRequest {
            self.worker = Some(Worker::spawn(&self.manifest.name)?);
        }
        Ok(())
    }

    /// Whether a step runs on the worker now.
    pub fn is_in_flight(&self) -> bool {
        self.in_flight.is_some()
    }

    /// Lends the function and ports to the worker for a step at `now_ns`.
    fn hand_over(&mut self, deadline_ns: u64, now_ns: u64, requests: &mut Vec<String>) -> Result<()> {
        let job = StepJob {
            name: self.manifest.name.clone(),
            function: std::mem::replace(&mut self.function, Box::new(Lent)),
            inputs: std::mem::take(&mut self.inputs),
            fresh: std::mem::take(&mut self.fresh),
            outputs: std::mem::take(&mut self.outputs),
            now_ns,
        };
        let Some(worker) = &self.worker else { unreachable!("hand_over is only called with a worker") };
        if let Err(job) = worker.send(job) {
            // The worker is gone: take the parts back and step here.
            tracing::warn!(actor = %self.manifest.name, "its worker thread has ended: stepping on the executor");
            self.take_back(job);
            self.worker = None;
            return self.run_step(deadline_ns, now_ns, requests);
        }
        self.in_flight = Some(deadline_ns);
        self.requested = false;
        if let Some(period) = self.period_ns() {
            self.next_due_ns = deadline_ns.max(self.next_due_ns) + period;
        }
        Ok(())
    }

    fn take_back(&mut self, job: StepJob) {
        self.function = job.function;
        self.inputs = job.inputs;
        self.fresh = job.fresh;
        self.outputs = job.outputs;
    }

    /// Takes back the step running on the worker if it is done (waiting at
    /// most `wait`): its statistics are recorded, the runs it asked for
    /// appended to `requests`, and its result returned. `None` while it
    /// still runs, or when none does.
    pub fn collect(&mut self, wait: Duration, requests: &mut Vec<String>) -> Option<Result<()>> {
        self.in_flight?;
        let done = self.worker.as_ref()?.collect(wait)?;
        self.in_flight = None;
        let now_ns = done.job.now_ns;
        self.take_back(done.job);
        for (i, updated) in done.updated.iter().enumerate() {
            if let Some(age) = self.watches.get_mut(i).and_then(|w| w.observe(now_ns, *updated)) {
                self.stats.stale_inputs += 1;
                self.stale.push((i, age));
            }
        }
        self.stats.ticks += 1;
        self.stats.step_ns.record(done.elapsed_ns);
        if self.period_ns().is_some_and(|p| done.elapsed_ns > p) {
            self.stats.overruns += 1;
        }
        requests.extend(done.requests);
        Some(done.result.map_err(|e| named(self.name(), e)))
    }

    /// Waits for the step running on the worker before the function is
    /// stopped, started or replaced; its result is only logged (the caller
    /// is ending or renewing the function anyway).
    fn settle(&mut self) {
        if self.in_flight.is_none() {
            return;
        }
        match self.collect(SETTLE_TIMEOUT, &mut Vec::new()) {
            Some(Ok(())) => {}
            Some(Err(e)) => tracing::warn!(error = %e, "the last step of an actor being stopped"),
            None => {
                tracing::error!(actor = %self.manifest.name, "its step did not come back from its worker: re-created");
                self.in_flight = None;
                self.worker = None;
                self.faulted = true;
            }
        }
    }
}
