//! Real-time mode with every actor of a modality running: start jitter and
//! overruns per actor over a wall-clock duration, navigating to random goals
//! in the open hall, beside a baseline in the same run — a bare thread that
//! sleeps to a 50 Hz deadline grid with `nanosleep` (the floor the OS gives).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::percentiles_us;
use crate::actor::ActorReport;
use crate::cli::sim::{start_and_goal, unique_prefix};
use crate::clock::RealClock;
use crate::error::Result;
use crate::rng::Rng;
use crate::supervisor::{ClockMode, FixedModality, NavLog, RobotSetup, SimRobot, SupervisorConfig};

#[derive(Debug, Clone, Serialize)]
pub struct RealtimeReport {
    pub seconds: f64,
    pub realtime_priority: Option<i32>,
    pub navigations: usize,
    pub actors: Vec<ActorReport>,
    pub baseline_50hz_jitter_p50_us: f64,
    pub baseline_50hz_jitter_p99_us: f64,
}

/// `priority`: SCHED_FIFO priority of the executor thread (and of the
/// baseline sleeper, so both are measured alike), or None.
pub fn run(setup: super::virtual_speed::SpeedSetup, seconds: f64, priority: Option<i32>) -> Result<RealtimeReport> {
    let stop = Arc::new(AtomicBool::new(false));
    let baseline_stop = stop.clone();
    let baseline = std::thread::spawn(move || {
        if let Some(p) = priority {
            let _ = crate::actor::set_realtime_priority(p);
        }
        let period = Duration::from_millis(20);
        let origin = Instant::now();
        let mut k = 1u32;
        let mut late = Vec::new();
        while !baseline_stop.load(Ordering::Relaxed) {
            let deadline = origin + period * k;
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            late.push(Instant::now().duration_since(deadline).as_nanos() as u64);
            k += 1;
        }
        late
    });
    let timer_stop = stop.clone();
    let timer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs_f64(seconds));
        timer_stop.store(true, Ordering::Relaxed);
    });
    let seed = setup.seeds.first().copied().unwrap_or(1);
    let (start, _) = start_and_goal(&setup.world, seed, None, None);
    let prefix = unique_prefix("rt");
    let _cleanup = crate::bus::PrefixGuard(prefix.clone());
    let mut navigations = 0;
    let actors = {
        let mut robot = SimRobot::new(
            RobotSetup {
                supervisor: SupervisorConfig { realtime_priority: priority, ..SupervisorConfig::default() },
                ..RobotSetup::navigation(&setup.world, &setup.catalogue, &setup.modalities, start, seed, "rt", &prefix)
            },
            ClockMode::Real(RealClock::new()),
        )?;
        let mut rng = Rng::new(seed, 99);
        let mut policy = FixedModality::new(&setup.modality);
        while !stop.load(Ordering::Relaxed) {
            let goal = setup.world.random_free_point(&mut rng, setup.world.robot.radius_m + 0.5);
            robot.navigate(goal, &mut policy, &mut NavLog::new(), &stop)?;
            navigations += 1;
        }
        robot.actor_reports()
    };
    timer.join().ok();
    let mut late = baseline.join().unwrap_or_default();
    let (p50, p99) = percentiles_us(&mut late);
    Ok(RealtimeReport {
        seconds,
        realtime_priority: priority,
        navigations,
        actors,
        baseline_50hz_jitter_p50_us: p50,
        baseline_50hz_jitter_p99_us: p99,
    })
}
