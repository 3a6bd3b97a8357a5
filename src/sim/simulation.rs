//! One simulated robot in one world: the physics that advances in fixed
//! sub-steps (the last motor command tracked within the speed and
//! acceleration limits, people walking, contacts that stop the robot and
//! raise the bumper), and the state the simulated devices read.
//!
//! Everything is a function of the world, the start pose, the seed and the
//! sequence of calls: no wall-clock time, no unordered iteration. Randomness
//! comes from separate streams (encoders, laser), so reading the laser more
//! or less often does not change the trajectory.

use std::sync::{Arc, Mutex, MutexGuard};

use crate::data::{Bumper, GroundTruth, LaserScan, Pose, WheelEncoders};
use crate::device::Devices;
use crate::rng::Rng;

use super::devices::{SimEncoders, SimLaser, SimMotors};
use super::encoders::Encoders;
use super::kinematics::DiffDrive;
use super::laser::{scan, Disc};
use super::person::Walker;
use super::world::World;

/// Length of one physics sub-step, nanoseconds (10 ms).
pub const SUBSTEP_NS: u64 = 10_000_000;

/// How much farther from the obstacles than where it touched the robot must
/// be for a contact to end, metres.
pub const CONTACT_RELEASE_M: f64 = 0.005;

/// A simulated robot in a world; clones share the same simulation.
#[derive(Clone)]
pub struct Simulation(Arc<Mutex<State>>);

struct State {
    world: Arc<World>,
    time_ns: u64,
    base: DiffDrive,
    command: (f64, f64),
    walkers: Vec<Walker>,
    encoders: Encoders,
    laser_rng: Rng,
    next_scan_ns: u64,
    bumper: Bumper,
    /// The clearance at which the current contact happened.
    contact_clearance_m: f64,
}

impl State {
    /// Distance from a point to the nearest obstacle surface, people included, metres.
    fn clearance_m(&self, p: [f64; 2]) -> f64 {
        let people = self.walkers.iter().zip(&self.world.people).map(|(w, spec)| {
            let c = w.position(spec);
            (p[0] - c[0]).hypot(p[1] - c[1]) - spec.radius_m
        });
        people.fold(self.world.clearance_m(p), f64::min)
    }

    fn advance(&mut self, now_ns: u64) {
        while self.time_ns + SUBSTEP_NS <= now_ns {
            self.substep();
        }
    }

    fn substep(&mut self) {
        let dt = SUBSTEP_NS as f64 * 1e-9;
        let world = Arc::clone(&self.world);
        let robot = world.robot;
        let here = [self.base.pose.x_m, self.base.pose.y_m];
        for (w, spec) in self.walkers.iter_mut().zip(&world.people) {
            w.walk(spec, dt, here, robot.radius_m);
        }
        let (v, omega) = self.base.speeds_towards(&robot, self.command.0, self.command.1, dt);
        let next = self.base.pose_after(v, omega, dt);
        let clear_now = self.clearance_m(here);
        let clear_next = self.clearance_m([next.x_m, next.y_m]);
        self.time_ns += SUBSTEP_NS;
        self.bumper.stamp_ns = self.time_ns;
        if clear_next < robot.radius_m && clear_next < clear_now {
            self.base.v_mps = 0.0;
            self.base.omega_radps = 0.0;
            if self.bumper.contact == 0 {
                self.bumper.contact = 1;
                self.bumper.contacts += 1;
                (self.bumper.x_m, self.bumper.y_m) = (here[0], here[1]);
                self.contact_clearance_m = clear_now;
            }
            return;
        }
        self.base = DiffDrive { pose: next, v_mps: v, omega_radps: omega };
        self.encoders.accumulate(&world.encoders, robot.wheel_base_m, v, omega, dt);
        if clear_next >= self.contact_clearance_m + CONTACT_RELEASE_M {
            self.bumper.contact = 0;
        }
    }

    fn discs(&self) -> Vec<Disc> {
        self.walkers
            .iter()
            .zip(&self.world.people)
            .map(|(w, spec)| Disc { centre: w.position(spec), radius_m: spec.radius_m })
            .collect()
    }
}

impl Simulation {
    /// A simulation of `world` with the robot at rest at `start`, randomness from `seed`.
    pub fn new(world: World, start: Pose, seed: u64) -> Simulation {
        let mut rng = Rng::new(seed, 0x5111);
        let walkers = world.people.iter().map(Walker::new).collect();
        let world = Arc::new(world);
        let mut state = State {
            world,
            time_ns: 0,
            base: DiffDrive::at(start),
            command: (0.0, 0.0),
            walkers,
            encoders: Encoders::new(rng.fork(1)),
            laser_rng: rng.fork(2),
            next_scan_ns: 0,
            bumper: Bumper::default(),
            contact_clearance_m: 0.0,
        };
        let clearance = state.clearance_m([start.x_m, start.y_m]);
        if clearance < state.world.robot.radius_m {
            state.contact_clearance_m = clearance;
            state.bumper = Bumper { stamp_ns: 0, contact: 1, contacts: 1, x_m: start.x_m, y_m: start.y_m };
        }
        Simulation(Arc::new(Mutex::new(state)))
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.0.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Advances the physics in whole sub-steps up to `now_ns` (earlier times do nothing).
    pub fn step(&self, now_ns: u64) {
        self.lock().advance(now_ns);
    }

    /// The simulation's time: the end of the last sub-step, nanoseconds.
    pub fn time_ns(&self) -> u64 {
        self.lock().time_ns
    }

    /// A laser, encoders and motors bound to this simulation.
    pub fn devices(&self) -> Devices {
        Devices {
            laser: Some(Box::new(SimLaser::new(self.clone()))),
            encoders: Some(Box::new(SimEncoders::new(self.clone()))),
            motors: Some(Box::new(SimMotors::new(self.clone()))),
        }
    }

    /// The true pose and speeds.
    pub fn ground_truth(&self) -> GroundTruth {
        let s = self.lock();
        GroundTruth { stamp_ns: s.time_ns, pose: s.base.pose, v_mps: s.base.v_mps, omega_radps: s.base.omega_radps }
    }

    /// The bumper state.
    pub fn bumper(&self) -> Bumper {
        self.lock().bumper
    }

    /// The world simulated.
    pub fn world(&self) -> Arc<World> {
        Arc::clone(&self.lock().world)
    }

    /// Where the people are now.
    pub fn people_positions(&self) -> Vec<[f64; 2]> {
        self.lock().discs().iter().map(|d| d.centre).collect()
    }

    /// Advances to `now_ns` and sets the motor command (non-finite values stop the base).
    pub(super) fn command(&self, now_ns: u64, v_mps: f64, omega_radps: f64) {
        let mut s = self.lock();
        s.advance(now_ns);
        s.command = if v_mps.is_finite() && omega_radps.is_finite() { (v_mps, omega_radps) } else { (0.0, 0.0) };
    }

    /// Advances to `now_ns` and reads the encoders.
    pub(super) fn read_encoders(&self, now_ns: u64) -> WheelEncoders {
        let mut s = self.lock();
        s.advance(now_ns);
        WheelEncoders { stamp_ns: s.time_ns, left_m: s.encoders.left_m, right_m: s.encoders.right_m }
    }

    /// Advances to `now_ns` and takes a scan if the laser has one due.
    pub(super) fn read_scan(&self, now_ns: u64) -> Option<LaserScan> {
        let mut s = self.lock();
        s.advance(now_ns);
        if now_ns < s.next_scan_ns {
            return None;
        }
        let period_ns = ((1e9 / s.world.laser.scan_rate_hz).round() as u64).max(1);
        s.next_scan_ns = (now_ns / period_ns + 1) * period_ns;
        let discs = s.discs();
        let (world, pose, stamp) = (Arc::clone(&s.world), s.base.pose, s.time_ns);
        Some(scan(world.scene(), &discs, &pose, world.robot.laser_range_max_m, &world.laser, &mut s.laser_rng, stamp))
    }
}
