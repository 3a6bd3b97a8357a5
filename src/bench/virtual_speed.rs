//! Virtual-clock speed: simulated seconds per wall second of whole M1
//! navigations in the open hall, beside the simulator alone (physics at
//! 100 Hz and the laser at 10 Hz, no actors, no bus) for the same simulated
//! time: the ceiling the actor framework is measured against. With
//! `processes`, the same navigations again with every sm function a
//! process actor, beside the in-process run.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use crate::bus::unique_prefix;
use crate::clock::VirtualClock;
use crate::error::Result;
use crate::sim::draw::start_and_goal;
use crate::supervisor::{ClockMode, FixedModality, NavLog, RobotSetup, SimRobot};

#[derive(Debug, Clone, Serialize)]
pub struct SpeedReport {
    pub modality: String,
    pub navigations: usize,
    pub reached: usize,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated seconds per wall second, whole M1 graph.
    pub speed_x: f64,
    /// The simulator alone over the same simulated time.
    pub simulator_only_speed_x: f64,
    /// The same navigations with every sm function a process actor, when asked for.
    pub processes: Option<ProcessSpeed>,
}

/// The navigations run again with every sm function in a process of its own.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessSpeed {
    pub wall_time_s: f64,
    pub speed_x: f64,
    /// Whether every navigation took the same trajectory as in process.
    pub same_trajectories: bool,
}

pub struct SpeedSetup {
    pub world: crate::sim::World,
    pub catalogue: crate::actor::Catalogue,
    pub modalities: crate::modality::ModalitySet,
    pub modality: String,
    pub seeds: Vec<u64>,
    /// Also run every sm function as a process (`robel sm run NAME` of this executable).
    pub processes: bool,
}

pub fn run(setup: SpeedSetup) -> Result<SpeedReport> {
    let inside = navigations(&setup, &setup.catalogue)?;
    let processes = if setup.processes {
        let exe = std::env::current_exe()?.display().to_string();
        let catalogue = setup.catalogue.as_processes(&[exe, "sm".into(), "run".into()]);
        let outside = navigations(&setup, &catalogue)?;
        Some(ProcessSpeed {
            wall_time_s: outside.wall_s,
            speed_x: outside.sim_s / outside.wall_s.max(1e-9),
            same_trajectories: outside.hashes == inside.hashes,
        })
    } else {
        None
    };
    let simulator_only_speed_x = simulator_only(&setup.world, inside.sim_s);
    Ok(SpeedReport {
        modality: setup.modality,
        navigations: setup.seeds.len(),
        reached: inside.reached,
        sim_time_s: inside.sim_s,
        wall_time_s: inside.wall_s,
        speed_x: inside.sim_s / inside.wall_s.max(1e-9),
        simulator_only_speed_x,
        processes,
    })
}

struct Totals {
    sim_s: f64,
    wall_s: f64,
    reached: usize,
    hashes: Vec<String>,
}

fn navigations(setup: &SpeedSetup, catalogue: &crate::actor::Catalogue) -> Result<Totals> {
    let (mut sim_s, mut wall_s, mut reached, mut hashes) = (0.0, 0.0, 0, Vec::new());
    for &seed in &setup.seeds {
        let (start, goal) = start_and_goal(&setup.world, seed, None, None);
        let prefix = unique_prefix("speed");
        let _cleanup = crate::bus::PrefixGuard(prefix.clone());
        {
            let mut robot = SimRobot::new(
                RobotSetup::navigation(&setup.world, catalogue, &setup.modalities, start, seed, "speed", &prefix),
                ClockMode::Virtual(VirtualClock::new()),
            )?;
            let mut policy = FixedModality::new(&setup.modality);
            let r = robot.navigate(goal, &mut policy, &mut NavLog::new(), &AtomicBool::new(false))?;
            sim_s += r.sim_time_s;
            wall_s += r.wall_time_s;
            reached += r.reached as usize;
            hashes.push(r.trajectory_hash);
        }
    }
    Ok(Totals { sim_s, wall_s, reached, hashes })
}

fn simulator_only(world: &crate::sim::World, sim_s: f64) -> f64 {
    let (start, _) = start_and_goal(world, 1, None, None);
    let sim = crate::sim::Simulation::new(world.clone(), start, 1);
    let mut devices = sim.devices();
    let mut laser = devices.laser.take().expect("the simulator has a laser");
    let mut motors = devices.motors.take().expect("the simulator has motors");
    let steps = (sim_s * 100.0) as u64;
    let t0 = Instant::now();
    for k in 0..steps {
        let now = k * 10_000_000;
        motors.command(now, 0.3, 0.1);
        sim.step(now);
        if k % 10 == 0 {
            std::hint::black_box(laser.read_scan(now));
        }
    }
    sim_s / t0.elapsed().as_secs_f64().max(1e-9)
}
