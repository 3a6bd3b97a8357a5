//! The robot behind the daemon (`robot.kind = "simulation"` or
//! `"hardware"`): a [`SimRobot`] on the real clock, on a thread of its own,
//! navigating with the learning controller (Σ persisted in the state
//! directory). The daemon's executive thread talks to it through a command
//! channel and a shared snapshot, so no request ever waits for a
//! navigation. With external devices, the robot thread also watches their
//! services ([`DeviceMonitor`]), idle or not: `status.devices` says which
//! are present, and `device_missing` / `device_back` events say when that
//! changes.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{json, Value};

use super::config::{Config, RobotConfig};
use super::executive::{AutomatonView, Event, ExecResult, Executive, NavTarget, Outcome};
use super::protocol::{CommandError, ErrorCode};
use crate::actor::{ActorFault, ActorGraph, ActorReport, Catalogue};
use crate::clock::RealClock;
use crate::control::{AutomatonFile, ControlConfig, PersistentAutomaton};
use crate::data::Pose;
use crate::external::DeviceMonitor;
use crate::fleet::{FleetEvent, FleetLogs, FleetNode, FleetSigma, FLEET_DIR};
use crate::modality::ModalitySet;
use crate::record::{all_topics, LiveServer, Recorder};
use crate::sim::World;
use crate::supervisor::{
    Choice, ClockMode, FailureReason, LearningController, ModalityPolicy, NavLog, NavResult, Observation, RobotSetup,
    SigmaStore, SimRobot, SupervisorConfig,
};

/// What the robot thread shares with the executive thread.
#[derive(Default)]
struct Shared {
    pose: Option<[f64; 3]>,
    confidence: f64,
    modality: Option<String>,
    state: Option<String>,
    task: Option<(u64, NavTarget)>,
    forced: Option<String>,
    learning: bool,
    robot_time_s: f64,
    actors: Vec<ActorReport>,
    events: Vec<Event>,
    navigations: u64,
    /// How the last navigation ended: `{id, outcome, message}`.
    last_task: Option<Value>,
    error: Option<String>,
    /// Why learned data is not being saved; `None` while it is.
    learning_error: Option<String>,
    /// The journal's last durable sequence number when saving last failed.
    failed_at_seq: u64,
    /// The external devices' presence and seam counts (None: all simulated).
    devices: Option<Value>,
}

impl Shared {
    /// Notes that saving failed (an event when it was working until now).
    fn saving_failed(&mut self, message: String, seq: u64) {
        tracing::error!("learned data not saved: {message}");
        if self.learning_error.is_none() {
            self.events.push(Event::LearningError { message: message.clone() });
        }
        self.learning_error = Some(message);
        self.failed_at_seq = seq;
    }

    /// Notes that saving works (an event when it had failed).
    fn saving_works(&mut self) {
        if self.learning_error.take().is_some() {
            tracing::info!("learned data is saved again");
            self.events.push(Event::LearningRecovered);
        }
    }
}

/// After the controller ran: a record that failed is a learning error; a
/// transition made durable since the last failure means saving works again.
fn note_saving(c: &mut LearningController, shared: &Mutex<Shared>) {
    let seq = c.sigma.durable_seq();
    let failed = c.last_error.take();
    let mut s = shared.lock().expect("not poisoned");
    match failed {
        Some(message) => s.saving_failed(message, seq),
        None if s.learning_error.is_some() && seq > s.failed_at_seq => s.saving_works(),
        None => {}
    }
}

enum Command {
    Navigate { task: u64, goal: [f64; 2] },
    Shutdown,
}

/// The daemon's executive for the simulated robot.
pub struct SimExecutive {
    config: RobotConfig,
    /// the controller's and the supervisor's settings, as started (status shows them)
    control: ControlConfig,
    supervisor: SupervisorConfig,
    world: World,
    modalities: ModalitySet,
    shared: Arc<Mutex<Shared>>,
    controller: Arc<Mutex<LearningController>>,
    commands: Sender<Command>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    next_task: u64,
    /// The fleet node, when `[fleet]` is enabled.
    fleet: Option<FleetNode>,
}

fn failed(e: impl std::fmt::Display) -> CommandError {
    CommandError::new(ErrorCode::ExecutiveFailed, e.to_string())
}

impl SimExecutive {
    /// Loads the world, manifests and modalities, opens Σ in the state
    /// directory and starts the robot thread; errors name the file.
    pub fn new(daemon: &Config) -> crate::Result<SimExecutive> {
        let config = &daemon.robot;
        let world = World::load(&config.world)?;
        let catalogue = Catalogue::load_dir(&config.functions_dir)?;
        let modalities = ModalitySet::load(&config.modalities_dir, &config.modalities)?;
        let control = daemon.control.clone();
        let state_dir = config.resolved_state_dir();
        let automaton_dir = state_dir.join(super::config::AUTOMATON_DIR);
        let (sigma, fleet_start) = if daemon.fleet.enabled {
            let own = PersistentAutomaton::open(
                &automaton_dir,
                &modalities.names(),
                control.failure_cost,
                control.snapshot_every,
            )?;
            let robot = daemon.fleet.robot(&config.instance);
            let logs = Arc::new(Mutex::new(FleetLogs::open(&state_dir.join(FLEET_DIR), robot)?));
            let (outbox, published) = channel();
            let sigma = FleetSigma::open(own, logs.clone(), daemon.fleet.own_weight.into(), outbox)?;
            let sink = sigma.sink();
            (SigmaStore::Fleet(sigma), Some((logs, published, sink)))
        } else {
            (SigmaStore::open(&automaton_dir, &modalities.names(), &control)?, None)
        };
        let controller = Arc::new(Mutex::new(LearningController::new(sigma, control, config.seed)));
        let fleet = match fleet_start {
            Some((logs, published, sink)) => {
                Some(FleetNode::start(&daemon.fleet, logs, modalities.names(), published, sink)?)
            }
            None => None,
        };
        let shared = Arc::new(Mutex::new(Shared { learning: true, ..Default::default() }));
        let start = match config.start_pose {
            Some([x, y, theta]) => Pose::new(x, y, theta),
            None => world.seeded_start(config.seed),
        };
        let setup = RobotSetup {
            supervisor: daemon.supervisor.clone(),
            faults: daemon.faults.clone(),
            devices: config.devices.choice(config.kind),
            ..RobotSetup::navigation(
                &world,
                &catalogue,
                &modalities,
                start,
                config.seed,
                &config.instance,
                &config.bus_prefix(),
            )
        };
        let foxglove = daemon.foxglove.listen_addr()?;
        let (commands, receiver) = channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = channel();
        let thread = {
            let (shared, controller, cancel) = (shared.clone(), controller.clone(), cancel.clone());
            std::thread::Builder::new()
                .name("robot".into())
                .spawn(move || robot_thread(setup, foxglove, receiver, shared, controller, cancel, ready_tx))?
        };
        ready_rx.recv().map_err(|_| crate::Error::invalid("the robot thread ended before it was ready"))??;
        Ok(SimExecutive {
            config: config.clone(),
            control: daemon.control.clone(),
            supervisor: daemon.supervisor.clone(),
            world,
            modalities,
            shared,
            controller,
            commands,
            cancel,
            thread: Some(thread),
            next_task: 1,
            fleet,
        })
    }

    fn target_point(&self, target: &NavTarget) -> ExecResult<[f64; 2]> {
        let invalid = |m: String| CommandError::new(ErrorCode::InvalidTarget, m);
        target.check().map_err(invalid)?;
        let p = match target {
            NavTarget::Cell(name) => {
                let cells = &self.world.map.topology;
                let i = cells.cell_index(name).ok_or_else(|| {
                    let names: Vec<&str> = cells.cells.iter().map(|c| c.name.as_str()).collect();
                    invalid(format!("no cell \"{name}\" in {}; cells: {}", self.world.name, names.join(", ")))
                })?;
                cells.cells[i].centre()
            }
            NavTarget::Point { x_m, y_m } => [*x_m, *y_m],
        };
        if !self.world.is_free(p, self.world.robot.radius_m) {
            return Err(invalid(format!("({:.2}, {:.2}) is not free space for the robot", p[0], p[1])));
        }
        Ok(p)
    }
}

/// Serves the robot's bus traffic live to Foxglove on `addr` (`[foxglove] listen`).
fn serve_foxglove(robot: &mut SimRobot, addr: std::net::SocketAddr) -> crate::Result<()> {
    let server = Arc::new(LiveServer::start(addr)?);
    let outputs: Vec<Box<dyn crate::record::Output>> = vec![Box::new(server.output())];
    let recorder = Recorder::new(robot.bus(), &all_topics(), outputs)?;
    robot.add_recorder(recorder)?;
    // logged once every channel is declared (see `Recorder::new`)
    tracing::info!(url = server.url(), "Foxglove live view");
    Ok(())
}

fn robot_thread(
    setup: RobotSetup,
    foxglove: Option<std::net::SocketAddr>,
    commands: Receiver<Command>,
    shared: Arc<Mutex<Shared>>,
    controller: Arc<Mutex<LearningController>>,
    cancel: Arc<AtomicBool>,
    ready: Sender<crate::Result<()>>,
) {
    let (start, choice) = (setup.start, setup.devices);
    let started = SimRobot::new(setup, ClockMode::Real(RealClock::new())).and_then(|mut r| {
        let monitor = if choice.any_external() { Some(DeviceMonitor::open(r.bus(), &choice)?) } else { None };
        if let Some(addr) = foxglove {
            serve_foxglove(&mut r, addr)?;
        }
        // The pose is known before the daemon serves its first status.
        let t = r.scoring_pose().unwrap_or(start);
        shared.lock().expect("not poisoned").pose = Some([t.x_m, t.y_m, t.theta_rad]);
        Ok((r, monitor))
    });
    let (mut robot, mut monitor) = match started {
        Ok((robot, mut monitor)) => {
            // The devices' presence is known before the first status too.
            watch_devices(monitor.as_mut(), &robot.device_seams(), &shared);
            let _ = ready.send(Ok(()));
            (robot, monitor)
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    loop {
        let command = match commands.recv_timeout(IDLE_POLL) {
            Ok(c) => c,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                watch_devices(monitor.as_mut(), &robot.device_seams(), &shared);
                continue;
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        let Command::Navigate { task, goal } = command else { break };
        cancel.store(false, Ordering::SeqCst);
        let mut policy = DaemonPolicy {
            controller: &controller,
            shared: &shared,
            task,
            actors_ns: None,
            monitor: monitor.as_mut(),
            seams: robot.device_seams(),
            forced_over: None,
        };
        let result = robot.navigate(goal, &mut policy, &mut NavLog::new(), &cancel);
        let missing = policy.monitor.as_deref().map(missing_devices).unwrap_or_default();
        let mut s = shared.lock().expect("not poisoned");
        s.actors = robot.actor_reports();
        s.navigations += 1;
        let target = s.task.take().map(|t| t.1);
        let event = match result {
            Ok(r) => Event::TaskEnded {
                task,
                outcome: match (&r.failure, cancel.load(Ordering::SeqCst)) {
                    (None, _) => Outcome::Arrived,
                    (Some(_), true) => Outcome::Cancelled,
                    (Some(_), false) => Outcome::Failed,
                },
                message: with_missing_devices(failure_message(&r), &missing),
                duration_s: r.sim_time_s,
                distance_m: r.distance_m,
            },
            Err(e) => {
                s.error = Some(e.to_string());
                Event::TaskEnded {
                    task,
                    outcome: Outcome::Failed,
                    message: e.to_string(),
                    duration_s: 0.0,
                    distance_m: 0.0,
                }
            }
        };
        if let Event::TaskEnded { outcome, message, .. } = &event {
            s.last_task = Some(json!({"id": task, "outcome": outcome, "message": message}));
        }
        tracing::info!(task, ?target, ?event, "task ended");
        s.events.push(event);
        drop(s);
        let mut c = controller.lock().expect("not poisoned");
        note_saving(&mut c, &shared);
        let flushed = c.sigma.flush();
        let seq = c.sigma.durable_seq();
        drop(c);
        let mut s = shared.lock().expect("not poisoned");
        match flushed {
            Ok(()) => s.saving_works(),
            Err(e) => s.saving_failed(format!("cannot write the automaton snapshot: {e}"), seq),
        }
    }
}

/// How often an idle robot thread looks at its devices.
const IDLE_POLL: Duration = Duration::from_millis(200);

/// Polls the external devices: presence changes become events, and the
/// snapshot gets each device's presence and seam counts.
fn watch_devices(
    monitor: Option<&mut DeviceMonitor>,
    seams: &crate::external::seam::DeviceSeams,
    shared: &Mutex<Shared>,
) {
    let Some(monitor) = monitor else { return };
    let changes = monitor.poll();
    let counts = seams.report();
    let report: serde_json::Map<String, Value> = monitor
        .report()
        .into_iter()
        .map(|(name, status)| {
            let mut v = serde_json::to_value(&status).unwrap_or(Value::Null);
            if let (Value::Object(m), Some(c)) = (&mut v, counts.get(name)) {
                m.insert("seam".into(), serde_json::to_value(c).unwrap_or(Value::Null));
            }
            (name.to_string(), v)
        })
        .collect();
    let mut s = shared.lock().expect("not poisoned");
    s.devices = Some(Value::Object(report));
    for c in changes {
        if c.present {
            tracing::info!(device = c.device, "{}", c.message);
            s.events.push(Event::DeviceBack { device: c.device.into(), message: c.message });
        } else {
            tracing::warn!(device = c.device, "device missing: {}", c.message);
            s.events.push(Event::DeviceMissing { device: c.device.into(), message: c.message });
        }
    }
}

/// Why a navigation failed: the final reason and, when the supervisor gave
/// up after failures (a global failure), the last of them, which names the
/// cause (an actor, a stale input, a silent device).
fn failure_message(r: &NavResult) -> String {
    match (&r.failure, r.failures.last()) {
        (None, _) => String::new(),
        (Some(f), Some(last)) if last != f => format!("{f}: {last}"),
        (Some(f), _) => f.clone(),
    }
}

/// The devices silent for longer than their timeout, as `name (service)`.
fn missing_devices(monitor: &DeviceMonitor) -> Vec<String> {
    let report = monitor.report();
    let missing = report.iter().filter(|(_, d)| d.state == crate::external::Presence::Missing);
    missing.map(|(name, d)| format!("{name} ({})", d.service)).collect()
}

/// A failure's message with the devices missing when it ended: a dead
/// device shows first as its consequences (a stale input downstream), so
/// the message names the device as well.
fn with_missing_devices(message: String, missing: &[String]) -> String {
    if message.is_empty() || missing.is_empty() {
        return message;
    }
    format!("{message}; devices missing: {}", missing.join(", "))
}

/// The learning controller, with the daemon's forced modality and learning
/// switch, publishing what it sees to the shared snapshot.
struct DaemonPolicy<'a> {
    controller: &'a Mutex<LearningController>,
    shared: &'a Mutex<Shared>,
    task: u64,
    /// When the actor statistics were last copied to the snapshot.
    actors_ns: Option<u64>,
    monitor: Option<&'a mut DeviceMonitor>,
    seams: crate::external::seam::DeviceSeams,
    /// The modality forced at the last control step, if any (published over the controller's decision).
    forced_over: Option<String>,
}

/// How often the `actors` snapshot is refreshed while a navigation runs.
const ACTORS_REFRESH_NS: u64 = 500_000_000;

impl DaemonPolicy<'_> {
    fn publish(&self, obs: &Observation<'_>, chosen: &str, reason: &str, state: Option<String>) {
        let mut s = self.shared.lock().expect("not poisoned");
        if let Some(p) = obs.pose {
            s.pose = Some([p.pose.x_m, p.pose.y_m, p.pose.theta_rad]);
            s.confidence = p.confidence;
        }
        s.robot_time_s = obs.now_ns as f64 * 1e-9;
        if s.modality.as_deref() != Some(chosen) {
            let from = s.modality.replace(chosen.to_string());
            s.events.push(Event::ModalitySwitched { from, to: chosen.to_string(), reason: reason.to_string() });
        }
        if let Some(k) = state {
            if s.state.as_deref() != Some(k.as_str()) {
                s.events.push(Event::ControlStateChanged { state: Value::String(k.clone()) });
                s.state = Some(k);
            }
        }
    }
}

impl ModalityPolicy for DaemonPolicy<'_> {
    fn begin(&mut self, obs: &Observation<'_>) {
        let mut c = self.controller.lock().expect("not poisoned");
        c.begin(obs);
        note_saving(&mut c, self.shared);
    }

    fn choose(&mut self, obs: &Observation<'_>) -> String {
        let (forced, learning) = {
            let s = self.shared.lock().expect("not poisoned");
            (s.forced.clone(), s.learning)
        };
        let mut c = self.controller.lock().expect("not poisoned");
        c.learning = learning;
        let chosen = c.choose(obs);
        note_saving(&mut c, self.shared);
        let state = c.last_state().map(str::to_string);
        let reason = if c.last_choice_was_policy() { "policy" } else { "exploration" };
        drop(c);
        self.forced_over.clone_from(&forced);
        let (chosen, reason) = match forced {
            Some(f) => (f, "forced"),
            None => (chosen, reason),
        };
        self.publish(obs, &chosen, reason, state);
        chosen
    }

    fn recover(&mut self, obs: &Observation<'_>, reason: &FailureReason) -> Option<String> {
        let next = {
            let mut c = self.controller.lock().expect("not poisoned");
            let next = c.recover(obs, reason);
            note_saving(&mut c, self.shared);
            next
        };
        let mut s = self.shared.lock().expect("not poisoned");
        let modality = s.modality.clone();
        s.events.push(Event::Failure { task: Some(self.task), modality, message: reason.to_string() });
        next
    }

    fn end(&mut self, obs: &Observation<'_>, reached: bool) {
        let mut c = self.controller.lock().expect("not poisoned");
        c.end(obs, reached);
        note_saving(&mut c, self.shared);
    }

    fn observe_actors(&mut self, now_ns: u64, graph: &ActorGraph) {
        watch_devices(self.monitor.as_deref_mut(), &self.seams, self.shared);
        if self.actors_ns.is_some_and(|t| now_ns.saturating_sub(t) < ACTORS_REFRESH_NS) {
            return;
        }
        self.actors_ns = Some(now_ns);
        let reports = graph.reports();
        self.shared.lock().expect("not poisoned").actors = reports;
    }

    fn actor_fault(&mut self, fault: &ActorFault) {
        let event = match fault {
            ActorFault::Restarted { actor, restart } => {
                Event::ActorRestarted { task: Some(self.task), actor: actor.clone(), restart: *restart }
            }
            ActorFault::StaleInput { actor, datum, age_ms } => {
                Event::StaleInput { task: Some(self.task), actor: actor.clone(), datum: datum.clone(), age_ms: *age_ms }
            }
            // A step failure is an actor_fault event; when it fails the
            // modality, `recover` also sends a failure event.
            ActorFault::Restarting { .. } | ActorFault::Failed { .. } => {
                Event::ActorFault { task: Some(self.task), message: fault.to_string() }
            }
        };
        self.shared.lock().expect("not poisoned").events.push(event);
    }

    fn take_choice(&mut self) -> Option<Choice> {
        let choice = self.controller.lock().expect("not poisoned").take_choice()?;
        // `force` overrides decisions, not recoveries (`recover` runs the controller's)
        Some(match (choice, self.forced_over.clone()) {
            (decision @ Choice::Decision(_), Some(modality)) => {
                Choice::Forced { modality, overridden: Box::new(decision) }
            }
            (choice, _) => choice,
        })
    }
}

impl Executive for SimExecutive {
    fn status(&mut self) -> Value {
        let s = self.shared.lock().expect("not poisoned");
        json!({
            "attached": true,
            "kind": self.config.kind,
            "devices": s.devices,
            "instance": self.config.instance,
            "world": self.world.name,
            "cells": self.world.map.topology.cells.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
            "modalities": self.modalities.names(),
            "modality": s.modality,
            "forced_modality": s.forced,
            "control_state": s.state,
            "pose": s.pose.map(|p| json!({"x_m": p[0], "y_m": p[1], "theta_rad": p[2]})),
            "confidence": s.confidence,
            "task": match &s.task {
                Some((id, target)) => json!({"state": "navigating", "id": id, "target": target}),
                None => json!({"state": "idle"}),
            },
            "navigations": s.navigations,
            "last_task": s.last_task,
            "learning": s.learning,
            "robot_time_s": s.robot_time_s,
            "error": s.error,
            "learning_error": s.learning_error,
            "control": self.control,
            "supervisor": self.supervisor,
        })
    }

    fn navigate(&mut self, target: NavTarget) -> ExecResult<u64> {
        let goal = self.target_point(&target)?;
        let mut s = self.shared.lock().expect("not poisoned");
        if let Some((id, t)) = &s.task {
            return Err(CommandError::new(ErrorCode::Busy, format!("task {id} to {t} is running; cancel it first")));
        }
        let task = self.next_task;
        self.next_task += 1;
        s.task = Some((task, target.clone()));
        s.events.push(Event::TaskStarted { task, target });
        drop(s);
        self.commands.send(Command::Navigate { task, goal }).map_err(|_| failed("the robot thread has stopped"))?;
        Ok(task)
    }

    fn cancel(&mut self) -> ExecResult<()> {
        self.cancel.store(true, Ordering::SeqCst);
        Ok(())
    }

    fn modalities(&mut self) -> Value {
        let s = self.shared.lock().expect("not poisoned");
        let running = s.task.as_ref().and(s.modality.as_deref());
        super::idle::modality_list(&self.modalities, running, s.forced.as_deref())
    }

    fn force_modality(&mut self, name: Option<String>) -> ExecResult<()> {
        if let Some(n) = &name {
            super::idle::known_modality(&self.modalities, n)?;
        }
        self.shared.lock().expect("not poisoned").forced = name;
        Ok(())
    }

    fn set_learning(&mut self, on: bool) -> ExecResult<()> {
        let mut s = self.shared.lock().expect("not poisoned");
        if s.learning != on {
            s.learning = on;
            s.events.push(Event::LearningChanged { on });
        }
        Ok(())
    }

    fn automaton(&mut self, view: AutomatonView) -> ExecResult<Value> {
        let mut c = self.controller.lock().expect("not poisoned");
        c.sigma.sync();
        let sigma = c.sigma.automaton();
        match view {
            AutomatonView::Stats => Ok(json!({
                "modalities": sigma.modalities(),
                "states": sigma.states().len(),
                "transitions": sigma.edge_count(),
                "observations": sigma.transition_count(),
                "own_observations": c.sigma.own_automaton().transition_count(),
                "fleet": matches!(c.sigma, SigmaStore::Fleet(_)),
                "failure_cost": c.config.failure_cost,
            })),
            AutomatonView::Export => {
                let goals = c.last_decision().map(|d| d.goals.clone()).unwrap_or_default();
                serde_json::to_value(AutomatonFile::from_automaton(sigma, &goals, c.config.failure_cost))
                    .map_err(failed)
            }
        }
    }

    fn explain(&mut self) -> ExecResult<Value> {
        let c = self.controller.lock().expect("not poisoned");
        let forced = self.shared.lock().expect("not poisoned").forced.clone();
        Ok(json!({
            "state": c.last_state(),
            "decision": c.last_decision(),
            "route": c.route().map(|r| json!({"colours": r.colours, "length_m": r.length_m})),
            "forced_modality": forced,
            "learning": c.learning,
        }))
    }

    fn actors(&mut self) -> Value {
        serde_json::to_value(&self.shared.lock().expect("not poisoned").actors).unwrap_or(Value::Null)
    }

    fn poll_events(&mut self) -> Vec<Event> {
        let mut events = std::mem::take(&mut self.shared.lock().expect("not poisoned").events);
        if let Some(node) = &self.fleet {
            events.extend(node.take_events().into_iter().map(|e| match e {
                FleetEvent::PeerJoined { robot } => Event::FleetPeerJoined { robot },
                FleetEvent::PeerLost { robot } => Event::FleetPeerLost { robot },
            }));
        }
        events
    }

    fn fleet(&mut self) -> Value {
        match &self.fleet {
            Some(node) => node.status(),
            None => json!({"enabled": false}),
        }
    }

    /// The robot runs on its own thread; ticks only refresh the status
    /// snapshot and forward events.
    fn tick_period(&self) -> Option<Duration> {
        Some(Duration::from_millis(200))
    }

    /// Merges what the fleet sent while the robot is idle (a navigating
    /// controller merges it before each decision itself).
    fn tick(&mut self) -> ExecResult<()> {
        if self.fleet.is_some() {
            self.controller.lock().expect("not poisoned").sigma.sync();
        }
        Ok(())
    }

    fn reconfigure(&mut self, robot: &RobotConfig) -> ExecResult<()> {
        let rejected = |m: String| CommandError::new(ErrorCode::ConfigRejected, m);
        if robot.kind != self.config.kind
            || robot.start_pose != self.config.start_pose
            || robot.world != self.config.world
            || robot.instance != self.config.instance
            || robot.devices != self.config.devices
        {
            return Err(rejected(
                "keys 'robot.kind', 'robot.world', 'robot.instance', 'robot.start_pose', 'robot.devices': changing the robot needs a restart"
                    .into(),
            ));
        }
        if robot.modalities != self.config.modalities {
            return Err(rejected("key 'robot.modalities': changing the automaton's modalities needs a restart".into()));
        }
        ModalitySet::load(&robot.modalities_dir, &robot.modalities).map_err(|e| rejected(e.to_string()))?;
        self.config = robot.clone();
        Ok(())
    }

    fn flush(&mut self) -> ExecResult<()> {
        let mut c = self.controller.lock().expect("not poisoned");
        let flushed = c.sigma.flush();
        let seq = c.sigma.durable_seq();
        drop(c);
        let mut s = self.shared.lock().expect("not poisoned");
        match flushed {
            Ok(()) => {
                s.saving_works();
                Ok(())
            }
            Err(e) => {
                let message = format!("cannot write the automaton snapshot: {e}");
                s.saving_failed(message.clone(), seq);
                Err(failed(message))
            }
        }
    }

    fn stop_robot(&mut self) {
        self.cancel.store(true, Ordering::SeqCst);
    }
}

impl Drop for SimExecutive {
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::SeqCst);
        let _ = self.commands.send(Command::Shutdown);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = crate::bus::remove_unused_prefix(&self.config.bus_prefix());
    }
}
