//! Virtual-clock speed: simulated seconds per wall second of whole M1
//! navigations in the open hall, beside the simulator alone (physics at
//! 100 Hz and the laser at 10 Hz, no actors, no bus) for the same simulated
//! time: the ceiling the actor framework is measured against.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use crate::cli::sim::{start_and_goal, unique_prefix};
use crate::clock::VirtualClock;
use crate::error::Result;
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
}

pub struct SpeedSetup {
    pub world: crate::sim::World,
    pub catalogue: crate::actor::Catalogue,
    pub modalities: crate::modality::ModalitySet,
    pub modality: String,
    pub seeds: Vec<u64>,
}

pub fn run(setup: SpeedSetup) -> Result<SpeedReport> {
    let (mut sim_s, mut wall_s, mut reached) = (0.0, 0.0, 0);
    for &seed in &setup.seeds {
        let (start, goal) = start_and_goal(&setup.world, seed, None, None);
        let prefix = unique_prefix("speed");
        let _cleanup = crate::bus::PrefixGuard(prefix.clone());
        {
            let mut robot = SimRobot::new(
                RobotSetup::navigation(
                    &setup.world,
                    &setup.catalogue,
                    &setup.modalities,
                    start,
                    seed,
                    "speed",
                    &prefix,
                ),
                ClockMode::Virtual(VirtualClock::new()),
            )?;
            let mut policy = FixedModality::new(&setup.modality);
            let r = robot.navigate(goal, &mut policy, &mut NavLog::new(), &AtomicBool::new(false))?;
            sim_s += r.sim_time_s;
            wall_s += r.wall_time_s;
            reached += r.reached as usize;
        }
    }
    let simulator_only_speed_x = simulator_only(&setup.world, sim_s);
    Ok(SpeedReport {
        modality: setup.modality,
        navigations: setup.seeds.len(),
        reached,
        sim_time_s: sim_s,
        wall_time_s: wall_s,
        speed_x: sim_s / wall_s.max(1e-9),
        simulator_only_speed_x,
    })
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
