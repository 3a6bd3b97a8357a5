//! Cost of the simulator: one 361-beam laser scan in each shipped world, one
//! physics sub-step, and a simulated minute of driving with the devices read
//! at the drivers' rates (laser 10 Hz, encoders and motors 50 Hz), as a
//! ratio to real time. Run with `cargo bench --bench sim`.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use robel::data::Pose;
use robel::rng::Rng;
use robel::sim::{Simulation, World, SUBSTEP_NS};

/// CPU time this thread has run, seconds (from /proc; wall time where it is unavailable).
fn cpu_s(wall: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|t| t.parse::<u64>().ok()))
        .map_or_else(|| wall.elapsed().as_secs_f64(), |ns| ns as f64 * 1e-9)
}

fn world(name: &str) -> World {
    World::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/worlds/{name}.toml")))
        .expect("shipped world")
}

fn main() {
    for name in ["open_hall", "open_hall_cluttered", "building"] {
        let w = world(name);
        let segments = w.scene().segment_count();
        let mut rng = Rng::new(5, 0);
        let starts: Vec<[f64; 2]> = (0..50).map(|_| w.random_free_point(&mut rng, 0.5)).collect();
        let sims: Vec<Simulation> = starts
            .iter()
            .enumerate()
            .map(|(k, p)| Simulation::new(w.clone(), Pose::new(p[0], p[1], k as f64), 1))
            .collect();
        let mut lasers: Vec<_> = sims.iter().map(|s| s.devices().laser.expect("a laser")).collect();
        let rounds = 40u64;
        let t0 = Instant::now();
        let c0 = cpu_s(t0);
        let mut valid = 0u64;
        for r in 0..rounds {
            for laser in lasers.iter_mut() {
                let scan = laser.read_scan(r * 100_000_000).expect("10 Hz reads get a scan");
                valid += u64::from(black_box(scan).valid_beams);
            }
        }
        let scans = rounds as f64 * lasers.len() as f64;
        let per_scan = (cpu_s(t0) - c0) / scans;
        println!(
            "{name:20} {segments:4} segments  scan {:7.1} us cpu ({:.1} us wall, {:.2} us/beam cpu, {:.0} returns/scan)",
            per_scan * 1e6,
            t0.elapsed().as_secs_f64() / scans * 1e6,
            per_scan * 1e6 / 361.0,
            valid as f64 / (rounds as f64 * lasers.len() as f64)
        );

        // physics alone: sub-steps with a turning command
        let sim = &sims[0];
        let mut motors = sim.devices().motors.expect("motors");
        motors.command(0, 0.5, 0.3);
        let n = 20_000u64;
        let t0 = Instant::now();
        let c0 = cpu_s(t0);
        sim.step(n * SUBSTEP_NS);
        let per_step = (cpu_s(t0) - c0) / n as f64;

        // a simulated minute at the drivers' rates, driving in circles
        let sim = Simulation::new(w.clone(), Pose::new(starts[1][0], starts[1][1], 0.0), 2);
        let mut dev = sim.devices();
        let t0 = Instant::now();
        let c0 = cpu_s(t0);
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
        let cpu = cpu_s(t0) - c0;
        println!(
            "{:20} {:4}           sub-step {:5.2} us cpu;  60 s simulated in {:.1} ms cpu = {:.0}x real time",
            "",
            "",
            per_step * 1e6,
            cpu * 1e3,
            60.0 / cpu
        );
    }
}
