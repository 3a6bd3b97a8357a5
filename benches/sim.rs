//! Cost of the simulator on divan (`cargo bench --bench sim`), in each
//! shipped world: one 361-beam laser scan (cycling over 50 robots at random
//! free points, the physics advanced untimed before each scan), one physics
//! sub-step with a turning command, and a simulated minute of driving with
//! the devices read at the drivers' rates (laser 10 Hz, encoders and motors
//! 50 Hz): 60 s divided by its time is the simulator's speed over real time.

use std::cell::{Cell, RefCell};
use std::hint::black_box;
use std::path::Path;

use divan::Bencher;
use robel::data::Pose;
use robel::rng::Rng;
use robel::sim::{Simulation, World, SUBSTEP_NS};

const WORLDS: [&str; 3] = ["open_hall", "open_hall_cluttered", "building"];
const SCAN_PERIOD_NS: u64 = 100_000_000;
const ROBOTS: usize = 50;

fn main() {
    divan::main();
}

fn world(name: &str) -> World {
    World::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/worlds/{name}.toml")))
        .expect("shipped world")
}

fn starts(w: &World) -> Vec<[f64; 2]> {
    let mut rng = Rng::new(5, 0);
    (0..ROBOTS).map(|_| w.random_free_point(&mut rng, 0.5)).collect()
}

#[divan::bench(args = WORLDS)]
fn laser_scan(bencher: Bencher, name: &str) {
    let w = world(name);
    let sims: Vec<Simulation> = starts(&w)
        .iter()
        .enumerate()
        .map(|(k, p)| Simulation::new(w.clone(), Pose::new(p[0], p[1], k as f64), 1))
        .collect();
    let lasers = RefCell::new(sims.iter().map(|s| s.devices().laser.expect("a laser")).collect::<Vec<_>>());
    let reads = Cell::new(0u64);
    bencher
        .with_inputs(|| {
            let k = reads.replace(reads.get() + 1);
            let (robot, t) = (k as usize % ROBOTS, (k / ROBOTS as u64 + 1) * SCAN_PERIOD_NS);
            sims[robot].step(t);
            (robot, t)
        })
        .bench_local_values(|(robot, t)| {
            lasers.borrow_mut()[robot].read_scan(t).expect("10 Hz reads get a scan").valid_beams
        });
}

#[divan::bench(args = WORLDS)]
fn physics_substep(bencher: Bencher, name: &str) {
    let w = world(name);
    let p = starts(&w)[0];
    let sim = Simulation::new(w, Pose::new(p[0], p[1], 0.0), 1);
    let mut motors = sim.devices().motors.expect("motors");
    motors.command(0, 0.5, 0.3);
    let mut t = 0;
    bencher.bench_local(|| {
        t += SUBSTEP_NS;
        sim.step(t);
    });
}

/// Driving in circles for 60 simulated seconds; a fresh simulation (untimed) for each.
#[divan::bench(args = WORLDS, sample_count = 10, sample_size = 1)]
fn simulated_minute(bencher: Bencher, name: &str) {
    let w = world(name);
    let p = starts(&w)[1];
    bencher.with_inputs(|| Simulation::new(w.clone(), Pose::new(p[0], p[1], 0.0), 2)).bench_local_values(|sim| {
        let mut dev = sim.devices();
        let tick_ns = 20_000_000;
        for k in 0..(60 * 50u64) {
            let t = k * tick_ns;
            dev.motors.as_mut().expect("motors").command(t, 0.6, 0.25 * ((k / 100) as f64).cos());
            black_box(dev.encoders.as_mut().expect("encoders").read(t));
            if k % 5 == 0 {
                black_box(dev.laser.as_mut().expect("laser").read_scan(t));
            }
            sim.step(t);
        }
        sim
    });
}
