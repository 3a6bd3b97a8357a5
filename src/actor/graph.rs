//! The actor graph of a robot: every sm function the robot has created, in
//! a fixed data-flow order, with the subset a modality needs running.
//! Switching modality stops and starts only the actors that differ.
//!
//! The graph also applies the fault configuration: an actor whose step
//! fails is stopped and, by its restart policy, re-created and started
//! after its backoff ([`ActorGraph::restart_due`]) or failed for good; the
//! staleness timeouts of the running actors' inputs follow the running
//! modality's producers. What happened is queued as [`ActorFault`]s for
//! the executor to hand to the supervisor ([`ActorGraph::take_faults`]).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

use super::{Actor, ActorFault, ActorReport, Catalogue, FaultConfig, FaultInjector, Manifest, Mode, SmFunction};
use crate::bus::Bus;
use crate::clock::{Clock, RealClock};
use crate::error::{Error, Result};
use crate::modality::{diff, Modality, ModalityDiff};

/// The order in which due actors step within one pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOrder {
    /// Producers before consumers: data crosses the whole graph in one pass
    /// (the lock-step executor).
    DataFlow,
    /// Shortest period first (rate-monotonic priority): fast actors are not
    /// delayed by slow ones that fall due at the same instant (real time).
    RateMonotonic,
}

/// Creates sm functions for the graph (the robot decides what devices and
/// map a function gets).
pub trait ActorFactory {
    fn create(&mut self, manifest: &Manifest, parameters: &toml::Table) -> Result<Box<dyn SmFunction>>;
}

/// The robot's actors and which modality runs.
pub struct ActorGraph {
    catalogue: Catalogue,
    /// Function name -> rank in data-flow order (producers before consumers).
    rank: BTreeMap<String, usize>,
    /// Always-running actors (the simulated world, device stand-ins), stepped first.
    fixed: Vec<Actor>,
    /// Sm functions, sorted by rank.
    actors: Vec<Actor>,
    current: Option<Modality>,
    pending_requests: Vec<String>,
    faults: FaultConfig,
    fault_events: Vec<ActorFault>,
    /// Steps of each function with injected faults, over its instances.
    injected_steps: BTreeMap<String, Arc<AtomicU64>>,
    /// On the real clock: on-request actors step on worker threads of
    /// their own, and actors start at the clock's time after their creation.
    real_clock: Option<RealClock>,
}

impl ActorGraph {
    pub fn new(catalogue: Catalogue) -> ActorGraph {
        let rank = data_flow_order(&catalogue).into_iter().enumerate().map(|(i, n)| (n, i)).collect();
        ActorGraph {
            catalogue,
            rank,
            fixed: Vec::new(),
            actors: Vec::new(),
            current: None,
            pending_requests: Vec::new(),
            faults: FaultConfig::default(),
            fault_events: Vec::new(),
            injected_steps: BTreeMap::new(),
            real_clock: None,
        }
    }

    /// Runs the graph on the real `clock`: on-request actors created from
    /// now on step on worker threads of their own, their results taken back
    /// at the next pass (a long plan then delays no cyclic actor), and a
    /// switch starts its actors at the clock's time once they are created
    /// (not at the time the switch began). Not on the virtual clock, where
    /// every step must happen in its place for determinism.
    pub fn set_real_time(&mut self, clock: RealClock) {
        self.real_clock = Some(clock);
    }

    /// Creates, stopped, the actors of every modality in `modalities` that
    /// do not exist yet, so that switching to them later only starts them:
    /// on the real clock, creating functions (building grids from the map,
    /// spawning processes) would otherwise delay the running actors. Each
    /// function is created with its parameters in the first modality that
    /// uses it; a modality with other parameters re-creates it when it runs.
    pub fn prepare(&mut self, bus: &Bus, modalities: &[Modality], factory: &mut dyn ActorFactory) -> Result<()> {
        for modality in modalities {
            for name in modality.functions() {
                if self.actors.iter().any(|a| a.name() == name) {
                    continue;
                }
                let params = modality.parameters_of(name);
                let actor = self.new_actor(bus, name, params, factory)?;
                self.insert_ranked(actor);
            }
        }
        Ok(())
    }

    fn new_actor(
        &mut self,
        bus: &Bus,
        name: &str,
        params: toml::Table,
        factory: &mut dyn ActorFactory,
    ) -> Result<Actor> {
        let manifest = self
            .catalogue
            .get(name)
            .ok_or_else(|| Error::invalid(format!("no manifest for sm function \"{name}\"")))?
            .clone();
        let function = self.create_function(factory, &manifest, &params)?;
        let mut actor = Actor::new(bus, manifest, params, function)?;
        actor.set_policy(self.faults.policy_for(name));
        if self.real_clock.is_some() {
            actor.offload()?;
        }
        Ok(actor)
    }

    /// Sets the restart policies, staleness timeouts and injected faults
    /// (for actors created or started from now on).
    pub fn set_faults(&mut self, faults: FaultConfig) {
        self.faults = faults;
    }

    pub fn faults(&self) -> &FaultConfig {
        &self.faults
    }

    /// The faults since the last call, in the order they happened.
    pub fn take_faults(&mut self) -> Vec<ActorFault> {
        std::mem::take(&mut self.fault_events)
    }

    /// Creates a function with the factory, wrapped with its injected faults if any.
    fn create_function(
        &mut self,
        factory: &mut dyn ActorFactory,
        manifest: &Manifest,
        params: &toml::Table,
    ) -> Result<Box<dyn SmFunction>> {
        let function = factory.create(manifest, params)?;
        Ok(match self.faults.inject.get(&manifest.name) {
            Some(injection) => {
                let steps = self.injected_steps.entry(manifest.name.clone()).or_default().clone();
                Box::new(FaultInjector::new(&manifest.name, function, *injection, steps))
            }
            None => function,
        })
    }

    pub fn catalogue(&self) -> &Catalogue {
        &self.catalogue
    }

    /// Adds an always-running actor, started at once (restarted, when it
    /// fails, with the same instance).
    pub fn add_fixed(&mut self, mut actor: Actor, now_ns: u64) -> Result<()> {
        actor.set_policy(self.faults.policy_for(actor.name()));
        actor.start(now_ns)?;
        self.fixed.push(actor);
        Ok(())
    }

    /// Puts the always-running actors' deadlines at `now_ns` when the
    /// executor resumes after a pause (between navigations nothing runs,
    /// and those periods were not missed by anyone).
    pub fn resume_fixed(&mut self, now_ns: u64) {
        for a in &mut self.fixed {
            a.resume(now_ns);
        }
    }

    pub fn current(&self) -> Option<&Modality> {
        self.current.as_ref()
    }

    /// Switches to `modality`: validates it against the manifests (a device
    /// claimed twice is refused), stops the actors it does not use, creates
    /// and starts the ones it adds; actors common to both keep running. An
    /// actor whose instance failed is re-created. The input watches of every
    /// running actor restart with the new producers' timeouts.
    pub fn switch_to(
        &mut self,
        bus: &Bus,
        modality: &Modality,
        available: &[String],
        factory: &mut dyn ActorFactory,
        now_ns: u64,
    ) -> Result<ModalityDiff> {
        self.catalogue.check_modality(modality, available)?;
        let d = diff(self.current.as_ref(), modality);
        for a in self.actors.iter_mut().filter(|a| d.stop.contains(a.name())) {
            a.stop(now_ns);
        }
        // Every new actor is created before any is started, so process
        // actors boot side by side rather than one after the other.
        for name in &d.start {
            let params = modality.parameters_of(name);
            match self.actors.iter().position(|a| a.name() == name) {
                Some(i) if self.actors[i].parameters == params => {
                    if self.actors[i].is_faulted() {
                        let manifest = self.actors[i].manifest.clone();
                        let function = self.create_function(factory, &manifest, &params)?;
                        self.actors[i].replace_function(function);
                    }
                }
                existing => {
                    let actor = self.new_actor(bus, name, params, factory)?;
                    match existing {
                        Some(i) => self.actors[i] = actor,
                        None => {
                            self.insert_ranked(actor);
                        }
                    }
                }
            };
        }
        // Creating took real time: the actors start now, not when the switch began.
        let now_ns = self.real_clock.as_ref().map_or(now_ns, |c| c.now_ns().max(now_ns));
        for name in &d.start {
            let idx = self.actors.iter().position(|a| a.name() == name).expect("created above");
            self.actors[idx].start(now_ns)?;
        }
        self.current = Some(modality.clone());
        self.watch_inputs(now_ns);
        Ok(d)
    }

    /// Sets every running actor's input timeouts from the running
    /// modality's producers and restarts the watches at `now_ns`.
    fn watch_inputs(&mut self, now_ns: u64) {
        let Some(modality) = &self.current else { return };
        let grace = self.faults.grace_ns();
        for a in self.actors.iter_mut().filter(|a| a.is_running()) {
            let timeouts: Vec<Option<u64>> = a
                .manifest
                .needs
                .iter()
                .map(|d| {
                    let producer = modality.producers.get(d).and_then(|p| self.catalogue.get(p));
                    self.faults.input_timeout_ns(&a.manifest, d, producer)
                })
                .collect();
            a.watch_inputs(&timeouts, grace, now_ns);
        }
    }

    /// Pauses (`pause`) or restarts the watches on the outputs of `producer`.
    fn rewatch_consumers_of(&mut self, producer: usize, pause: bool, now_ns: u64) {
        let produces = self.actors[producer].manifest.produces.clone();
        for a in self.actors.iter_mut() {
            for d in &produces {
                a.rewatch(d, pause, now_ns);
            }
        }
    }

    /// Applies the restart policy to a failure of sm function `i` (and
    /// pauses the watches on its outputs: its consumers do not also fail
    /// for the silence it causes).
    fn fail_actor(&mut self, i: usize, now_ns: u64, error: crate::Error) {
        let fault = self.actors[i].fail(now_ns, error);
        tracing::warn!(%fault, "actor fault");
        self.fault_events.push(fault);
        self.rewatch_consumers_of(i, true, now_ns);
    }

    /// Restarts the failed actors whose backoff has passed: sm functions get
    /// a fresh instance from `factory` (without one, and for fixed actors,
    /// the old instance is started again). A restart that fails counts as a
    /// failure.
    pub fn restart_due(&mut self, now_ns: u64, mut factory: Option<&mut dyn ActorFactory>) {
        for a in self.fixed.iter_mut().filter(|a| a.restart_at_ns().is_some_and(|t| t <= now_ns)) {
            let fault = match a.restart(now_ns, None) {
                Ok(f) => f,
                Err(e) => a.fail(now_ns, e),
            };
            self.fault_events.push(fault);
        }
        for i in 0..self.actors.len() {
            if self.actors[i].restart_at_ns().is_none_or(|t| t > now_ns) {
                continue;
            }
            let function = match factory.as_mut() {
                Some(f) => {
                    let (manifest, params) = (self.actors[i].manifest.clone(), self.actors[i].parameters.clone());
                    match self.create_function(&mut **f, &manifest, &params) {
                        Ok(function) => Some(function),
                        Err(e) => {
                            self.fail_actor(i, now_ns, e);
                            continue;
                        }
                    }
                }
                None => None,
            };
            match self.actors[i].restart(now_ns, function) {
                Ok(fault) => {
                    tracing::info!(%fault, "actor fault");
                    self.fault_events.push(fault);
                    self.rewatch_consumers_of(i, false, now_ns);
                }
                Err(e) => self.fail_actor(i, now_ns, e),
            }
        }
    }

    fn insert_ranked(&mut self, actor: Actor) -> usize {
        let r = self.rank.get(actor.name()).copied().unwrap_or(usize::MAX);
        let idx = self.actors.iter().position(|a| self.rank.get(a.name()).copied().unwrap_or(usize::MAX) > r);
        let idx = idx.unwrap_or(self.actors.len());
        self.actors.insert(idx, actor);
        idx
    }

    /// Stops every sm function (fixed actors keep running).
    pub fn stop_all(&mut self, now_ns: u64) {
        for a in &mut self.actors {
            a.stop(now_ns);
        }
        self.current = None;
    }

    /// Asks the on-request function `name` to run (ignored if it is not running).
    pub fn request(&mut self, name: &str) {
        self.pending_requests.push(name.to_string());
    }

    /// Runs every actor due at `now_ns`, fixed actors first, then the sm
    /// functions in `order`. An on-request run asked for during the pass
    /// happens in the same pass if the requested actor comes later, else in
    /// the next. A failing actor (an error or a panic in its step, or in
    /// reading its inputs) is handed to its restart policy and the pass goes
    /// on; see [`ActorGraph::take_faults`].
    pub fn step_due(&mut self, now_ns: u64, order: StepOrder) -> Result<()> {
        let mut requests = std::mem::take(&mut self.pending_requests);
        for a in &mut self.fixed {
            let stepped = match a.is_due(now_ns) {
                Ok(true) => a.run_step(a.next_due_ns(), now_ns, &mut requests),
                Ok(false) => Ok(()),
                Err(e) => Err(e),
            };
            self.fault_events.extend(a.take_stale());
            if let Err(e) = stepped {
                let fault = a.fail(now_ns, e);
                tracing::warn!(%fault, "actor fault");
                self.fault_events.push(fault);
            }
        }
        for i in 0..self.actors.len() {
            if let Some(Err(e)) = self.actors[i].collect(std::time::Duration::ZERO, &mut requests) {
                self.fail_actor(i, now_ns, e);
            }
        }
        let mut sequence: Vec<usize> = (0..self.actors.len()).collect();
        if order == StepOrder::RateMonotonic {
            sequence.sort_by_key(|&i| (self.actors[i].period_ns().unwrap_or(u64::MAX), i));
        }
        for i in sequence {
            dispatch_requests(&mut self.actors, &mut requests);
            let a = &mut self.actors[i];
            let stepped = match a.is_due(now_ns) {
                Ok(true) => {
                    let deadline = if a.manifest.mode == Mode::Cyclic { a.next_due_ns() } else { now_ns };
                    a.run_step(deadline, now_ns, &mut requests)
                }
                Ok(false) => Ok(()),
                Err(e) => Err(e),
            };
            let stale = a.take_stale();
            for f in &stale {
                tracing::warn!(fault = %f, "actor fault");
            }
            self.fault_events.extend(stale);
            if let Err(e) = stepped {
                self.fail_actor(i, now_ns, e);
            }
        }
        dispatch_requests(&mut self.actors, &mut requests);
        self.pending_requests = requests;
        Ok(())
    }

    /// The earliest deadline of a running actor or a pending restart (now,
    /// if an on-request run is pending).
    pub fn next_deadline_ns(&self) -> Option<u64> {
        let actors = || self.fixed.iter().chain(&self.actors);
        actors()
            .filter(|a| a.is_running() && (a.manifest.mode == Mode::Cyclic || a.is_requested()))
            .map(|a| a.next_due_ns())
            .chain(actors().filter_map(|a| a.restart_at_ns()))
            .chain((!self.pending_requests.is_empty()).then_some(0))
            .min()
    }

    /// The wake-up descriptors of the inputs of running synchronous actors.
    pub fn synchronous_input_fds(&self) -> Vec<std::os::fd::RawFd> {
        self.fixed
            .iter()
            .chain(&self.actors)
            .filter(|a| a.is_running() && a.manifest.sync == super::InputSync::Synchronous)
            .flat_map(|a| a.input_fds())
            .collect()
    }

    /// Consumes the wake-up notifications of the running synchronous actors' inputs.
    pub fn drain_wakeups(&self) {
        self.fixed
            .iter()
            .chain(&self.actors)
            .filter(|a| a.is_running() && a.manifest.sync == super::InputSync::Synchronous)
            .for_each(|a| a.drain_wakeups());
    }

    /// Per-actor statistics, fixed actors first.
    pub fn reports(&self) -> Vec<ActorReport> {
        self.fixed
            .iter()
            .chain(&self.actors)
            .map(|a| a.stats.report(a.name(), a.is_running(), a.manifest.frequency_hz))
            .collect()
    }

    /// The names of the running sm functions.
    pub fn running(&self) -> BTreeSet<String> {
        self.actors.iter().filter(|a| a.is_running()).map(|a| a.name().to_string()).collect()
    }

    /// Mutable access to the actors, for the real-time executor.
    pub fn actors_mut(&mut self) -> impl Iterator<Item = &mut Actor> {
        self.fixed.iter_mut().chain(self.actors.iter_mut())
    }
}

fn dispatch_requests(actors: &mut [Actor], requests: &mut Vec<String>) {
    for r in requests.drain(..) {
        match actors.iter_mut().find(|a| a.name() == r) {
            Some(a) if a.manifest.mode == Mode::OnRequest => a.request(),
            Some(_) => tracing::debug!(function = %r, "request ignored: not an on-request function"),
            None => tracing::debug!(function = %r, "request ignored: function not in the graph"),
        }
    }
}

/// Function names in data-flow order: producers before consumers (Kahn's
/// algorithm, ties by name), so one lock-step tick carries data from the
/// sensors to the effector. Functions on a cycle come last, by name.
pub fn data_flow_order(catalogue: &Catalogue) -> Vec<String> {
    let names: Vec<&String> = catalogue.functions.keys().collect();
    let mut indegree: BTreeMap<&str, usize> = names.iter().map(|n| (n.as_str(), 0)).collect();
    let mut edges: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for m in catalogue.functions.values() {
        for d in &m.needs {
            for p in catalogue.producers_of(d) {
                if edges.entry(p.name.as_str()).or_default().insert(m.name.as_str()) {
                    *indegree.get_mut(m.name.as_str()).expect("known") += 1;
                }
            }
        }
    }
    let mut ready: BTreeSet<&str> = indegree.iter().filter(|(_, &d)| d == 0).map(|(n, _)| *n).collect();
    let mut order = Vec::new();
    while let Some(n) = ready.pop_first() {
        order.push(n.to_string());
        for &c in edges.get(n).into_iter().flatten() {
            let d = indegree.get_mut(c).expect("known");
            *d -= 1;
            if *d == 0 {
                ready.insert(c);
            }
        }
    }
    for n in names {
        if !order.contains(n) {
            order.push(n.clone());
        }
    }
    order
}
