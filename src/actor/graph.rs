//! The actor graph of a robot: every sm function the robot has created, in
//! a fixed data-flow order, with the subset a modality needs running.
//! Switching modality stops and starts only the actors that differ.

use std::collections::{BTreeMap, BTreeSet};

use super::{Actor, ActorReport, Catalogue, Manifest, Mode, SmFunction};
use crate::bus::Bus;
use crate::error::Result;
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
        }
    }

    pub fn catalogue(&self) -> &Catalogue {
        &self.catalogue
    }

    /// Adds an always-running actor, started at once.
    pub fn add_fixed(&mut self, mut actor: Actor, now_ns: u64) -> Result<()> {
        actor.start(now_ns)?;
        self.fixed.push(actor);
        Ok(())
    }

    pub fn current(&self) -> Option<&Modality> {
        self.current.as_ref()
    }

    /// Switches to `modality`: validates it against the manifests (a device
    /// claimed twice is refused), stops the actors it does not use, creates
    /// and starts the ones it adds; actors common to both keep running.
    pub fn switch_to(
        &mut self,
        bus: &Bus,
        modality: &Modality,
        available: &[String],
        factory: &mut dyn ActorFactory,
        now_ns: u64,
    ) -> Result<ModalityDiff> {
        modality.validate(&self.catalogue, available)?;
        let d = diff(self.current.as_ref(), modality);
        for a in self.actors.iter_mut().filter(|a| d.stop.contains(a.name())) {
            a.stop(now_ns);
        }
        for name in &d.start {
            let params = modality.parameters_of(name);
            let idx = match self.actors.iter().position(|a| a.name() == name) {
                Some(i) if self.actors[i].parameters == params => i,
                existing => {
                    let manifest = self.catalogue.get(name).expect("validated").clone();
                    let function = factory.create(&manifest, &params)?;
                    let actor = Actor::new(bus, manifest, params, function)?;
                    match existing {
                        Some(i) => {
                            self.actors[i] = actor;
                            i
                        }
                        None => self.insert_ranked(actor),
                    }
                }
            };
            self.actors[idx].start(now_ns)?;
        }
        self.current = Some(modality.clone());
        Ok(d)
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
    /// the next. Returns the first actor error (the other actors still ran).
    pub fn step_due(&mut self, now_ns: u64, order: StepOrder) -> Result<()> {
        let mut first_error = None;
        let mut requests = std::mem::take(&mut self.pending_requests);
        for a in &mut self.fixed {
            if a.is_due(now_ns)? {
                let deadline = a.next_due_ns();
                if let Err(e) = a.run_step(deadline, now_ns, &mut requests) {
                    first_error.get_or_insert(e);
                }
            }
        }
        let mut sequence: Vec<usize> = (0..self.actors.len()).collect();
        if order == StepOrder::RateMonotonic {
            sequence.sort_by_key(|&i| (self.actors[i].period_ns().unwrap_or(u64::MAX), i));
        }
        for i in sequence {
            dispatch_requests(&mut self.actors, &mut requests);
            let a = &mut self.actors[i];
            if a.is_due(now_ns)? {
                let deadline = if a.manifest.mode == Mode::Cyclic { a.next_due_ns() } else { now_ns };
                if let Err(e) = a.run_step(deadline, now_ns, &mut requests) {
                    first_error.get_or_insert(e);
                }
            }
        }
        dispatch_requests(&mut self.actors, &mut requests);
        self.pending_requests = requests;
        match first_error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The earliest deadline of a running actor (now, if an on-request run is pending).
    pub fn next_deadline_ns(&self) -> Option<u64> {
        self.fixed
            .iter()
            .chain(&self.actors)
            .filter(|a| a.is_running() && (a.manifest.mode == Mode::Cyclic || a.is_requested()))
            .map(|a| a.next_due_ns())
            .chain((!self.pending_requests.is_empty()).then_some(0))
            .min()
    }

    /// The wake-up descriptors of the inputs of running synchronous actors.
    pub fn synchronous_input_fds(&self) -> Vec<std::os::fd::RawFd> {
        self.fixed
            .iter()
            .chain(&self.actors)
            .filter(|a| a.is_running() && a.manifest.sync == super::Sync::Synchronous)
            .flat_map(|a| a.input_fds())
            .collect()
    }

    /// Consumes the wake-up notifications of the running synchronous actors' inputs.
    pub fn drain_wakeups(&self) {
        self.fixed
            .iter()
            .chain(&self.actors)
            .filter(|a| a.is_running() && a.manifest.sync == super::Sync::Synchronous)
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
