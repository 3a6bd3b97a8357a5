//! Device-to-actor latency with the robot outside the executive: a
//! `robel sim serve` process as the base, the executive's robot (every
//! device external) navigating on the real clock, and a listener thread
//! that sees both ends. For each `laser_scan` `sick` published, the scan it
//! came from is found on `device/laser` by its ranges; the latency is from
//! the base's stamp (`CLOCK_MONOTONIC`) to the listener's receipt of the
//! `laser_scan`. Beside it, the same run measures the bare hop: the base's
//! stamp to the listener's receipt of the raw scan (the stamp is the scan's
//! time in the simulation, so the hop includes the base's ray casting, as a
//! real driver's includes reading the sensor out). The difference is the
//! wait for `sick`'s next step (it takes the newest scan at its rate) and
//! the step itself.

use std::collections::VecDeque;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bus::{devices, Bus, PrefixGuard, Subscriber};
use crate::clock::RealClock;
use crate::data::{LaserScan, LASER_BEAMS};
use crate::device::DeviceChoice;
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::stats::p50_p99_us;
use crate::supervisor::{ClockMode, FixedModality, NavLog, RobotSetup, SimRobot};

#[derive(Debug, Clone, Serialize)]
pub struct DeviceLatencyReport {
    pub seconds: f64,
    pub navigations: usize,
    /// Raw scans the listener received.
    pub base_scans: usize,
    /// `laser_scan`s matched to the raw scan they came from.
    pub matched: usize,
    /// `laser_scan`s whose raw scan was not among the listener's recent ones.
    pub unmatched: usize,
    /// The base's stamp to the listener's receipt of the raw scan (the bare hop).
    pub hop_p50_us: f64,
    pub hop_p99_us: f64,
    /// The base's stamp to the listener's receipt of `sick`'s `laser_scan`.
    pub device_to_actor_p50_us: f64,
    pub device_to_actor_p99_us: f64,
}

/// A raw scan seen by the listener: its stamp and ranges, to recognize it by.
struct Seen {
    stamp_ns: u64,
    ranges: [f32; LASER_BEAMS],
}

/// Whether `published` (validated by `sick`: beams without a return are
/// rewritten) came from `seen`: every beam with a return is the same, and
/// there is at least one.
fn same_scan(seen: &Seen, published: &LaserScan) -> bool {
    let has_return = |r: f32| r.is_finite() && r >= 0.1 && r <= published.range_max_m;
    seen.ranges.iter().zip(&published.ranges_m).all(|(a, b)| !has_return(*a) || a == b)
        && seen.ranges.iter().any(|a| has_return(*a))
}

/// The listener: both ends, until `stop`.
fn listen(bus: &Bus, stop: &AtomicBool) -> Result<(Vec<u64>, Vec<u64>, usize, usize)> {
    let mut raw: Subscriber<LaserScan> = bus.subscriber_on(devices::LASER)?;
    let mut published: Subscriber<LaserScan> = bus.subscriber()?;
    let (mut hops, mut latencies, mut unmatched, mut base_scans) = (Vec::new(), Vec::new(), 0, 0);
    let mut recent: VecDeque<Seen> = VecDeque::new();
    while !stop.load(Ordering::Relaxed) {
        raw.wait(Duration::from_micros(500));
        let now = devices::monotonic_ns();
        raw.drain(|s| {
            hops.push(now.saturating_sub(s.stamp_ns));
            recent.push_back(Seen { stamp_ns: s.stamp_ns, ranges: s.ranges_m });
        })?;
        base_scans = hops.len();
        while recent.len() > 16 {
            recent.pop_front();
        }
        let now = devices::monotonic_ns();
        published.drain(|s| match recent.iter().rev().find(|seen| same_scan(seen, s)) {
            Some(seen) => latencies.push(now.saturating_sub(seen.stamp_ns)),
            None => unmatched += 1,
        })?;
    }
    Ok((hops, latencies, unmatched, base_scans))
}

/// Runs the base (`robel sim serve`, this executable) and the robot for `seconds`.
pub fn run(setup: super::virtual_speed::SpeedSetup, seconds: f64) -> Result<DeviceLatencyReport> {
    let instance = format!("devlat{}", std::process::id());
    let prefix = crate::bus::instance_prefix(&instance);
    let _cleanup = PrefixGuard(prefix.clone());
    let exe = std::env::current_exe().map_err(|e| Error::invalid(format!("cannot find this executable: {e}")))?;
    let world_file = setup.world.source.to_string_lossy().to_string();
    let mut base = Command::new(exe)
        .args(["sim", "serve", "--world", &world_file, "--instance", &instance, "--seed", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| Error::invalid(format!("cannot start robel sim serve: {e}")))?;
    let result = (|| {
        let start = setup.world.seeded_start(1);
        let robot_setup = RobotSetup {
            devices: DeviceChoice::hardware(5.0),
            ..RobotSetup::navigation(&setup.world, &setup.catalogue, &setup.modalities, start, 1, &instance, &prefix)
        };
        let mut robot = SimRobot::new(robot_setup, ClockMode::Real(RealClock::new()))?;
        let stop = Arc::new(AtomicBool::new(false));
        let listener = {
            let (stop, bus) = (stop.clone(), Bus::open(&instance, &prefix)?);
            std::thread::spawn(move || listen(&bus, &stop))
        };
        let timer = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_secs_f64(seconds));
                stop.store(true, Ordering::Relaxed);
            })
        };
        let begun = Instant::now();
        let mut rng = Rng::new(1, 99);
        let mut policy = FixedModality::new(&setup.modality);
        let mut navigations = 0;
        while !stop.load(Ordering::Relaxed) {
            let goal = setup.world.random_free_point(&mut rng, setup.world.robot.radius_m + 0.5);
            robot.navigate(goal, &mut policy, &mut NavLog::new(), &stop)?;
            navigations += 1;
        }
        timer.join().ok();
        let (mut hops, mut latencies, unmatched, base_scans) =
            listener.join().map_err(|_| Error::invalid("the listener thread panicked"))??;
        let (hop_p50_us, hop_p99_us) = p50_p99_us(&mut hops);
        let (device_to_actor_p50_us, device_to_actor_p99_us) = p50_p99_us(&mut latencies);
        Ok(DeviceLatencyReport {
            seconds: begun.elapsed().as_secs_f64(),
            navigations,
            base_scans,
            matched: latencies.len(),
            unmatched,
            hop_p50_us,
            hop_p99_us,
            device_to_actor_p50_us,
            device_to_actor_p99_us,
        })
    })();
    // SAFETY: plain syscall on our child's pid, not reaped yet.
    unsafe { libc::kill(base.id() as i32, libc::SIGTERM) };
    let _ = base.wait();
    result
}
