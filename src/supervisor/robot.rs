//! A robot: a world, the simulator, the bus, the actor graph and the
//! supervisor's ports, ready to run navigations one after another on the
//! virtual clock (deterministic) or on the real clock. When every device is
//! external ([`DeviceChoice::all_external`]) no simulator runs: a base's
//! drivers (a real robot, or `robel sim serve`) serve the devices, the
//! world file gives only the map and the robot's geometry, and scoring uses
//! the robot's own pose estimate, since there is no ground truth.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::actor::{run_lockstep, run_realtime, Actor, ActorGraph, Catalogue, FaultConfig, Manifest};
use crate::bus::Bus;
use crate::clock::{Clock, RealClock, VirtualClock};
use crate::data::{Goal, Pose};
use crate::device::{DeviceBinding, DeviceChoice, Devices};
use crate::error::{Error, Result};
use crate::external::seam::DeviceSeams;
use crate::external::{wait_for_laser_driver, ExternalBumper, ExternalEncoders, ExternalLaser, ExternalMotors};
use crate::modality::ModalitySet;
use crate::record::{map_scene, recorder_manifest, Outline, Recorder, RecorderActor, SharedRecorder};
use crate::sim::{Simulation, World, WorldActor};

use crate::actor::process::Pacing;

use crate::sm::m2d::grid::OccupancyGrid;

use super::{
    DeviceSource, GoalDistanceField, ModalityPolicy, NavLog, NavigationHook, Outcome, OutcomeConfig, ProcessContext,
    RobotFactory, SupervisorPorts,
};

/// Everything needed to build a simulated robot.
#[derive(Debug, Clone)]
pub struct RobotSetup {
    pub world: World,
    pub catalogue: Catalogue,
    pub modalities: ModalitySet,
    /// Data the task provides (e.g. `goal`).
    pub available: Vec<String>,
    pub start: Pose,
    pub seed: u64,
    /// Bus instance name and iceoryx2 prefix (unique per test or instance).
    pub instance: String,
    pub prefix: String,
    pub supervisor: SupervisorConfig,
    /// Restart policies, input staleness timeouts, injected faults.
    pub faults: FaultConfig,
    /// Which devices are simulated and which are external processes.
    pub devices: DeviceChoice,
}

impl RobotSetup {
    /// A navigation robot in `world`: the task makes the goal available and
    /// the supervisor has its default settings.
    pub fn navigation(
        world: &World,
        catalogue: &Catalogue,
        modalities: &ModalitySet,
        start: Pose,
        seed: u64,
        instance: &str,
        prefix: &str,
    ) -> RobotSetup {
        RobotSetup {
            world: world.clone(),
            catalogue: catalogue.clone(),
            modalities: modalities.clone(),
            available: vec!["goal".into()],
            start,
            seed,
            instance: instance.to_string(),
            prefix: prefix.to_string(),
            supervisor: SupervisorConfig::default(),
            faults: FaultConfig::default(),
            devices: DeviceChoice::default(),
        }
    }
}

/// The supervisor's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Control steps per second.
    pub control_hz: f64,
    /// Lock-step tick of the virtual clock, seconds.
    pub tick_s: f64,
    pub outcome: OutcomeConfig,
    /// On the real clock, run the executor thread with SCHED_FIFO at this
    /// priority (1–99); None keeps the normal scheduling class.
    pub realtime_priority: Option<i32>,
    /// On the real clock, step on-request functions on worker threads and
    /// create every modality's functions before the first navigation
    /// (docs/runtime.md, "Meeting deadlines"); false runs everything on the
    /// executor thread and creates functions at their first switch.
    pub step_workers: bool,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            control_hz: 10.0,
            tick_s: 0.01,
            outcome: OutcomeConfig::default(),
            realtime_priority: None,
            step_workers: true,
        }
    }
}

/// Which clock runs the robot.
pub enum ClockMode {
    Virtual(VirtualClock),
    Real(RealClock),
}

impl ClockMode {
    pub fn now_ns(&self) -> u64 {
        match self {
            ClockMode::Virtual(c) => c.now_ns(),
            ClockMode::Real(c) => c.now_ns(),
        }
    }
}

/// The result of one navigation.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct NavResult {
    pub reached: bool,
    /// None, or why the navigation failed for good.
    pub failure: Option<String>,
    /// Failures the supervisor recovered from along the way.
    pub failures: Vec<String>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Distance actually travelled (ground truth), metres.
    pub distance_m: f64,
    /// The first modality run (the only one when none was switched).
    pub modality: String,
    pub modalities_used: Vec<String>,
    pub switches: u32,
    pub start: [f64; 2],
    pub goal: [f64; 2],
    /// True distance to the goal at the end, metres (scoring only).
    pub final_error_m: f64,
    pub trajectory_hash: String,
}

/// A robot, simulated or with its devices served from outside.
pub struct SimRobot {
    pub world: World,
    /// The simulator, unless every device is external.
    sim: Option<Simulation>,
    seams: DeviceSeams,
    bus: Bus,
    graph: ActorGraph,
    factory: RobotFactory,
    ports: SupervisorPorts,
    modalities: ModalitySet,
    available: Vec<String>,
    config: SupervisorConfig,
    clock: ClockMode,
    next_goal_id: u32,
    prefix: String,
    /// The map's grid for the goals' wavefronts (progress along the route).
    progress_grid: Arc<OccupancyGrid>,
    /// The recorders added, which also get the navigations' events.
    recorders: Vec<SharedRecorder>,
}

/// The world actor's manifest: the simulator publishes what a bumper driver
/// and a motion-capture system would.
fn world_manifest() -> Manifest {
    let text = "name = \"sim_world\"\nneeds = []\nproduces = [\"bumper\", \"ground_truth\"]\nmode = \"cyclic\"\nfrequency_hz = 100.0\n";
    Manifest::parse(Path::new("sim_world.toml"), text).expect("the built-in manifest is valid")
}

impl SimRobot {
    pub fn new(setup: RobotSetup, clock: ClockMode) -> Result<SimRobot> {
        let RobotSetup {
            world,
            catalogue,
            modalities,
            available,
            start,
            seed,
            instance,
            prefix,
            supervisor,
            faults,
            devices,
        } = setup;
        for m in &modalities.modalities {
            catalogue.check_modality(m, &available)?;
        }
        faults.check(Some(&catalogue)).map_err(Error::invalid)?;
        let bus = Bus::open(&instance, &prefix)?;
        devices.check().map_err(Error::invalid)?;
        let timeout = std::time::Duration::from_secs_f64(devices.external_timeout_s);
        if devices.any_external() {
            if matches!(clock, ClockMode::Virtual(_)) {
                return Err(Error::invalid(
                    "an external device publishes on the real clock: run the robot on the real clock (robeld, --realtime)",
                ));
            }
            if devices.laser == DeviceBinding::External {
                wait_for_laser_driver(&bus, timeout)?;
            }
        }
        let seams = DeviceSeams::default();
        let sim = (!devices.all_external()).then(|| Simulation::new(world.clone(), start, seed));
        let mut graph = ActorGraph::new(catalogue);
        graph.set_faults(faults);
        let step_workers = matches!(clock, ClockMode::Real(_)) && supervisor.step_workers;
        if let (ClockMode::Real(c), true) = (&clock, step_workers) {
            graph.set_real_time(c.clone());
        }
        let now = clock.now_ns();
        let fixed: Box<dyn crate::actor::SmFunction> = match &sim {
            Some(sim) => Box::new(WorldActor::new(sim.clone())),
            None => Box::new(ExternalBumper::open(&bus, timeout, seams.bumper.clone())?),
        };
        let manifest = if sim.is_some() { world_manifest() } else { ExternalBumper::manifest() };
        graph.add_fixed(Actor::new(&bus, manifest, Default::default(), fixed)?, now)?;
        let mut factory = RobotFactory {
            map: Arc::new(world.map.clone()),
            robot: world.robot,
            devices: Box::new(RobotDevices {
                sim: sim.clone(),
                external: if devices.any_external() { Some(Bus::open(&instance, &prefix)?) } else { None },
                choice: devices,
                timeout,
                max_speed_mps: world.robot.max_wheel_speed_mps(),
                seams: seams.clone(),
            }),
            seed,
            start,
            processes: ProcessContext {
                bus: Bus::open(&instance, &prefix)?,
                prefix: prefix.clone(),
                world: world.source.canonicalize().unwrap_or_else(|_| world.source.clone()),
                pacing: match clock {
                    ClockMode::Virtual(_) => Pacing::Lockstep,
                    ClockMode::Real(_) => Pacing::Overlapped,
                },
            },
        };
        if step_workers {
            // Every function is created now, so no switch creates one while actors run.
            graph.prepare(&bus, &modalities.modalities, &mut factory)?;
        }
        let ports = SupervisorPorts::open(&bus)?;
        let progress_grid = Arc::new(GoalDistanceField::grid(&world.map, world.robot.radius_m));
        Ok(SimRobot {
            world,
            sim,
            seams,
            bus,
            graph,
            factory,
            ports,
            modalities,
            available,
            config: supervisor,
            clock,
            next_goal_id: 1,
            prefix,
            progress_grid,
            recorders: Vec::new(),
        })
    }

    pub fn modalities(&self) -> &ModalitySet {
        &self.modalities
    }

    /// The simulator, unless every device is external.
    pub fn simulation(&self) -> Option<&Simulation> {
        self.sim.as_ref()
    }

    /// The pose navigations are scored with: the simulator's ground truth,
    /// or without a simulator the robot's newest pose estimate (None before
    /// its localization published one).
    pub fn scoring_pose(&mut self) -> Option<Pose> {
        match &self.sim {
            Some(sim) => Some(sim.ground_truth().pose),
            None => {
                let _ = self.ports.pose.refresh();
                self.ports.pose.latest().map(|p| p.pose)
            }
        }
    }

    /// The counts of the external devices' seams (what each took and refused).
    pub fn device_seams(&self) -> DeviceSeams {
        self.seams.clone()
    }

    pub fn graph(&self) -> &ActorGraph {
        &self.graph
    }

    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// Navigates to `goal` (map frame), choosing modalities with `policy`,
    /// until the navigation succeeds or fails for good. On the real clock,
    /// `stop` ends it early (reported as cancelled).
    pub fn navigate(
        &mut self,
        goal_xy: [f64; 2],
        policy: &mut dyn ModalityPolicy,
        log: &mut NavLog,
        stop: &AtomicBool,
    ) -> Result<NavResult> {
        let goal_id = self.next_goal_id;
        self.next_goal_id += 1;
        let goal = Goal {
            stamp_ns: self.clock.now_ns(),
            goal_id,
            _pad: 0,
            x_m: goal_xy[0],
            y_m: goal_xy[1],
            tolerance_m: self.config.outcome.goal_tolerance_m,
        };
        let start_truth = self.scoring_pose().unwrap_or(Pose::new(f64::NAN, f64::NAN, f64::NAN));
        let period_ns = (1e9 / self.config.control_hz).round() as u64;
        let started_sim = self.clock.now_ns();
        let started_wall = Instant::now();
        let map = self.world.map.clone();
        let field = Arc::new(GoalDistanceField::on_grid(self.progress_grid.clone(), goal_xy));
        let mut hook = NavigationHook::new(
            &self.bus,
            &mut self.ports,
            &mut self.factory,
            &self.modalities,
            &self.available,
            &map,
            policy,
            log,
            goal,
            period_ns,
            self.config.outcome.clone(),
            field,
        );
        hook.score_with_estimate = self.sim.is_none();
        hook.event_recorders = self.recorders.clone();
        match &self.clock {
            ClockMode::Virtual(clock) => {
                let tick_ns = (self.config.tick_s * 1e9).round().max(1.0) as u64;
                // The detector's timeout ends the run; the bound here only guards a hook that never stops.
                let until = started_sim + ((self.config.outcome.timeout_s + 60.0) * 1e9) as u64;
                run_lockstep(&mut self.graph, &mut hook, clock, tick_ns, until)?;
            }
            ClockMode::Real(clock) => {
                if let Some(p) = self.config.realtime_priority {
                    if let Err(e) = crate::actor::set_realtime_priority(p) {
                        tracing::warn!(error = %e, "running the executor at normal priority");
                    }
                }
                run_realtime(&mut self.graph, &mut hook, clock, stop)?
            }
        }
        let outcome = hook.outcome.clone().unwrap_or(Outcome::Failed(super::FailureReason::Cancelled));
        let (failures, modalities_used, switches) =
            (hook.failures.clone(), hook.modalities_used.clone(), hook.switches);
        drop(hook);
        self.graph.stop_all(self.clock.now_ns());
        let truth = self.scoring_pose().unwrap_or(Pose::new(f64::NAN, f64::NAN, f64::NAN));
        Ok(NavResult {
            reached: outcome == Outcome::Reached,
            failure: match &outcome {
                Outcome::Reached => None,
                Outcome::Failed(r) => Some(r.to_string()),
            },
            failures: failures.iter().map(|f| f.to_string()).collect(),
            sim_time_s: (self.clock.now_ns() - started_sim) as f64 * 1e-9,
            wall_time_s: started_wall.elapsed().as_secs_f64(),
            distance_m: log.distance_m,
            modality: modalities_used.first().cloned().unwrap_or_default(),
            modalities_used,
            switches,
            start: [start_truth.x_m, start_truth.y_m],
            goal: goal_xy,
            final_error_m: (truth.x_m - goal_xy[0]).hypot(truth.y_m - goal_xy[1]),
            trajectory_hash: log.trajectory_hash(),
        })
    }

    /// Records `topics` of this robot's bus to the MCAP file `path` from
    /// now on, by an always-running actor that drains the bus every tick;
    /// call [`SharedRecorder::finish`] at the end. On the virtual clock the
    /// file is a deterministic function of the run.
    pub fn record(
        &mut self,
        path: &Path,
        topics: &[String],
        metadata: &std::collections::BTreeMap<String, String>,
    ) -> Result<SharedRecorder> {
        let recorder = Recorder::create(path, &self.bus, topics, metadata)?;
        self.add_recorder(recorder)
    }

    /// Runs `recorder` (built on [`SimRobot::bus`]) as an always-running
    /// actor that drains the bus every tick, after writing the world's map
    /// and obstacles to it once; each navigation's events are written to it
    /// as they happen ([`EVENTS_TOPIC`](super::EVENTS_TOPIC)), and the
    /// controller's choices ([`DECISION_TOPIC`](super::DECISION_TOPIC)).
    pub fn add_recorder(&mut self, mut recorder: Recorder) -> Result<SharedRecorder> {
        recorder.declare(&super::event_channel())?;
        recorder.declare(&super::decision_channel())?;
        let obstacles: Vec<Outline> = self.world.obstacles.iter().map(|o| outline(&o.shape)).collect();
        recorder.write_static(&map_scene(self.clock.now_ns(), &self.world.map, &obstacles), self.clock.now_ns())?;
        let recorder = SharedRecorder::new(recorder);
        let hz = 1.0 / self.config.tick_s.max(1e-4);
        let actor = Actor::new(
            &self.bus,
            recorder_manifest(hz),
            Default::default(),
            Box::new(RecorderActor(recorder.clone())),
        )?;
        self.graph.add_fixed(actor, self.clock.now_ns())?;
        self.recorders.push(recorder.clone());
        Ok(recorder)
    }

    /// Per-actor statistics.
    pub fn actor_reports(&self) -> Vec<crate::actor::ActorReport> {
        self.graph.reports()
    }
}

/// A shape's outline for drawing (a circle as a 32-gon).
fn outline(shape: &crate::sim::Shape) -> Outline {
    use crate::sim::Shape;
    match shape {
        Shape::Polyline(p) => Outline { points: p.clone(), closed: p.len() > 2 && p.first() == p.last() },
        Shape::Polygon(p) => Outline { points: p.clone(), closed: true },
        Shape::Circle { centre, radius_m } => Outline {
            points: (0..32)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / 32.0;
                    [centre[0] + radius_m * a.cos(), centre[1] + radius_m * a.sin()]
                })
                .collect(),
            closed: true,
        },
    }
}

impl Drop for SimRobot {
    fn drop(&mut self) {
        self.graph.stop_all(self.clock.now_ns());
    }
}

/// The robot's devices: the simulator's, with the external ones read from
/// their services instead (all of them when there is no simulator).
struct RobotDevices {
    sim: Option<Simulation>,
    /// A bus node of the robot's instance for the external devices' ports.
    external: Option<Bus>,
    choice: DeviceChoice,
    timeout: std::time::Duration,
    /// The base's top wheel speed, m/s (the encoder seam's plausibility bound).
    max_speed_mps: f64,
    seams: DeviceSeams,
}

impl RobotDevices {
    fn open_external(&self, bus: &Bus, d: &mut Devices) -> Result<()> {
        let c = &self.choice;
        if c.laser == DeviceBinding::External {
            d.laser = Some(Box::new(ExternalLaser::open(bus, self.timeout, self.seams.laser.clone())?));
        }
        if c.encoders == DeviceBinding::External {
            let stats = self.seams.encoders.clone();
            d.encoders = Some(Box::new(ExternalEncoders::open(bus, self.timeout, self.max_speed_mps, stats)?));
        }
        if c.motors == DeviceBinding::External {
            d.motors = Some(Box::new(ExternalMotors::open(bus)?));
        }
        Ok(())
    }
}

impl DeviceSource for RobotDevices {
    fn served_externally(&self, device: &str) -> bool {
        let binding = match device {
            "laser" => self.choice.laser,
            "wheel_encoders" => self.choice.encoders,
            "motors" => self.choice.motors,
            _ => DeviceBinding::Sim,
        };
        binding == DeviceBinding::External
    }

    fn devices(&self) -> Devices {
        let mut d = self.sim.as_ref().map(Simulation::devices).unwrap_or_default();
        if let Some(bus) = &self.external {
            if let Err(e) = self.open_external(bus, &mut d) {
                tracing::error!(error = %e, "cannot open the external devices");
            }
        }
        d
    }
}

/// Resolves a world given by name (`open_hall`) or path.
pub fn world_path(config_dir: &Path, world: &str) -> PathBuf {
    let p = PathBuf::from(world);
    if p.extension().is_some() || p.components().count() > 1 {
        crate::shipped::locate(&p)
    } else {
        config_dir.join("worlds").join(format!("{world}.toml"))
    }
}

/// Loads the modalities named, from `modalities/handwritten` or a path.
pub fn load_modalities(dir: &Path, names: &[String]) -> Result<ModalitySet> {
    if names.is_empty() {
        return Err(Error::invalid("no modality named"));
    }
    ModalitySet::load(dir, names)
}

impl SimRobot {
    /// The iceoryx2 prefix this robot uses.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }
}
