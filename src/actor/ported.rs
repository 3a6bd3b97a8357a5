//! An sm function wired to the bus: its manifest, its ports, its schedule
//! and its statistics. Both executors (lock-step and real-time) run actors
//! through [`Actor::run_step`].

use std::any::Any;

use super::function::InputSource;
use super::{ActorStats, Manifest, Mode, OutputSink, SmFunction, StepIo, Sync};
use crate::bus::{input_port, output_port, Bus, InputPort, OutputPort};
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
}

impl Actor {
    /// Wires `function` to the services of its manifest's `needs` and `produces`.
    pub fn new(bus: &Bus, manifest: Manifest, parameters: toml::Table, function: Box<dyn SmFunction>) -> Result<Actor> {
        let inputs = manifest.needs.iter().map(|d| input_port(bus, d)).collect::<Result<Vec<_>>>()?;
        let outputs = manifest.produces.iter().map(|d| output_port(bus, d)).collect::<Result<Vec<_>>>()?;
        let fresh = vec![false; inputs.len()];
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
        })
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

    pub fn start(&mut self, now_ns: u64) -> Result<()> {
        if !self.running {
            self.function.start(now_ns).map_err(|e| Error::actor(self.name(), e.to_string()))?;
            self.running = true;
            self.next_due_ns = now_ns;
            self.requested = false;
        }
        Ok(())
    }

    pub fn stop(&mut self, now_ns: u64) {
        if self.running {
            self.function.stop(now_ns);
            self.running = false;
        }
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
        if !self.running {
            return Ok(false);
        }
        match (self.manifest.mode, self.manifest.sync) {
            (Mode::Cyclic, Sync::Asynchronous) => Ok(now_ns >= self.next_due_ns),
            (Mode::Cyclic, Sync::Synchronous) => Ok(now_ns >= self.next_due_ns && self.refresh_inputs()?),
            (Mode::OnRequest, _) => Ok(self.requested && now_ns >= self.next_due_ns),
        }
    }

    /// The next time a cyclic actor is due (for the real-time executor).
    pub fn next_due_ns(&self) -> u64 {
        self.next_due_ns
    }

    fn refresh_inputs(&mut self) -> Result<bool> {
        let mut any = false;
        for (port, fresh) in self.inputs.iter_mut().zip(self.fresh.iter_mut()) {
            if port.refresh()? {
                *fresh = true;
                any = true;
            }
        }
        Ok(any)
    }

    /// Runs one step at `now_ns` (the actor was due at `deadline_ns`):
    /// refreshes the inputs, steps the function, publishes its outputs,
    /// records statistics. On-request runs it asked for are appended to
    /// `requests`. An error from the function is returned naming the actor.
    pub fn run_step(&mut self, deadline_ns: u64, now_ns: u64, requests: &mut Vec<String>) -> Result<()> {
        let started = std::time::Instant::now();
        self.refresh_inputs()?;
        let inputs = PortInputs { ports: &self.inputs, fresh: &self.fresh };
        let mut sink = PortSink { actor: &self.manifest.name, ports: &self.outputs, requests, error: None };
        let result = self.function.step(&mut StepIo::new(now_ns, &inputs, &mut sink));
        let publish_error = sink.error.take();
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
            self.stats.errors += 1;
            return Err(e);
        }
        result.map_err(|e| {
            self.stats.errors += 1;
            match e {
                Error::Actor { .. } => e,
                other => Error::actor(self.name(), other.to_string()),
            }
        })
    }
}

struct PortInputs<'a> {
    ports: &'a [Box<dyn InputPort>],
    fresh: &'a [bool],
}

impl InputSource for PortInputs<'_> {
    fn latest(&self, datum: &str) -> Option<&dyn Any> {
        self.ports.iter().find(|p| p.datum() == datum).and_then(|p| p.latest_any())
    }
    fn is_fresh(&self, datum: &str) -> bool {
        self.ports.iter().zip(self.fresh).any(|(p, f)| *f && p.datum() == datum)
    }
}

struct PortSink<'a> {
    actor: &'a str,
    ports: &'a [Box<dyn OutputPort>],
    requests: &'a mut Vec<String>,
    error: Option<Error>,
}

impl OutputSink for PortSink<'_> {
    fn publish(&mut self, datum: &'static str, value: &dyn Any) {
        let result = match self.ports.iter().find(|p| p.datum() == datum) {
            Some(port) => port.publish_any(value),
            None => {
                Err(Error::actor(self.actor, format!("published \"{datum}\", which its manifest does not produce")))
            }
        };
        if let Err(e) = result {
            self.error.get_or_insert(e);
        }
    }
    fn request(&mut self, function: &str) {
        self.requests.push(function.to_string());
    }
}
