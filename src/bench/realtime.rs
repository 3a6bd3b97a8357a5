//! Real-time mode with every actor of a modality running: start jitter and
//! overruns per actor over a wall-clock duration, navigating to random goals
//! in the open hall, beside a baseline in the same run — a bare thread that
//! sleeps to a 50 Hz deadline grid with `nanosleep` (the floor the OS gives).
//! The robot runs twice in a row, with the executive's deadline measures
//! (on-request steps on worker threads, functions created up front) and
//! without them (everything on the executor thread, as a plain cyclic
//! executive), each beside the baseline measured during its own half.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::actor::ActorReport;
use crate::bus::unique_prefix;
use crate::clock::RealClock;
use crate::error::Result;
use crate::rng::Rng;
use crate::sim::draw::start_and_goal;
use crate::stats::p50_p99_us;
use crate::supervisor::{ClockMode, FixedModality, NavLog, RobotSetup, SimRobot, SupervisorConfig};

/// One half of the run.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimePhase {
    /// Whether on-request steps ran on worker threads (functions created up front).
    pub step_workers: bool,
    pub seconds: f64,
    pub navigations: usize,
    pub actors: Vec<ActorReport>,
    pub baseline_50hz_jitter_p50_us: f64,
    pub baseline_50hz_jitter_p99_us: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RealtimeReport {
    pub realtime_priority: Option<i32>,
    /// With the deadline measures, then without.
    pub phases: Vec<RealtimePhase>,
}

/// `priority`: SCHED_FIFO priority of the executor thread (and of the
/// baseline sleeper, so both are measured alike), or None. Each half lasts `seconds`.
pub fn run(setup: super::virtual_speed::SpeedSetup, seconds: f64, priority: Option<i32>) -> Result<RealtimeReport> {
    let phases = [true, false]
        .into_iter()
        .map(|workers| run_phase(&setup, seconds, priority, workers))
        .collect::<Result<Vec<_>>>()?;
    Ok(RealtimeReport { realtime_priority: priority, phases })
}

/// The bare sleeper: how late it wakes on a 50 Hz grid, until `stop`.
fn sleeper(priority: Option<i32>, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<u64>> {
    std::thread::spawn(move || {
        if let Some(p) = priority {
            let _ = crate::actor::set_realtime_priority(p);
        }
        let period = Duration::from_millis(20);
        let origin = Instant::now();
        let mut k = 1u32;
        let mut late = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            let deadline = origin + period * k;
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            late.push(Instant::now().duration_since(deadline).as_nanos() as u64);
            k += 1;
        }
        late
    })
}

fn run_phase(
    setup: &super::virtual_speed::SpeedSetup,
    seconds: f64,
    priority: Option<i32>,
    step_workers: bool,
) -> Result<RealtimePhase> {
    let stop = Arc::new(AtomicBool::new(false));
    let baseline = sleeper(priority, stop.clone());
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
        let supervisor = SupervisorConfig { realtime_priority: priority, step_workers, ..SupervisorConfig::default() };
        let mut robot = SimRobot::new(
            RobotSetup {
                supervisor,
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
    let (p50, p99) = p50_p99_us(&mut late);
    Ok(RealtimePhase {
        step_workers,
        seconds,
        navigations,
        actors,
        baseline_50hz_jitter_p50_us: p50,
        baseline_50hz_jitter_p99_us: p99,
    })
}
