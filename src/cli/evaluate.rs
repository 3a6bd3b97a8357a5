//! `robel evaluate`: success rate and mean time of modalities in worlds,
//! over many seeds (random start/goal pairs in free space), as a table.
//! Each navigation is the same as `robel sim --world W --modality M --seed S`.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use clap::Args;
use serde::Serialize;

use crate::actor::Catalogue;
use crate::bus::unique_prefix;
use crate::bus::PrefixGuard;
use crate::clock::VirtualClock;
use crate::error::{Error, Result};
use crate::shipped::locate;
use crate::sim::draw::start_and_goal;
use crate::sim::World;
use crate::supervisor::{
    load_modalities, world_path, ClockMode, FixedModality, NavLog, NavResult, RobotSetup, SimRobot,
};

#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Worlds (names in config/worlds or paths), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "open_hall,open_hall_cluttered")]
    pub worlds: Vec<String>,
    /// Modalities, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "M1,M2")]
    pub modalities: Vec<String>,
    /// Seeds 1..=N.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// Navigations run at once (each has its own bus prefix).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value = "modalities/handwritten")]
    pub modalities_dir: PathBuf,
    #[arg(long, default_value = "sm_functions")]
    pub sm_dir: PathBuf,
    #[arg(long, default_value = "config")]
    pub config_dir: PathBuf,
}

#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub world: String,
    pub modality: String,
    pub runs: usize,
    pub reached: usize,
    pub success_rate: f64,
    /// Mean robot time of the successful navigations, seconds.
    pub mean_time_s: f64,
    pub mean_speed_mps: f64,
    /// Failure reasons of the unsuccessful runs, with counts.
    pub failures: Vec<(String, usize)>,
}

pub fn run(args: EvaluateArgs) -> Result<i32> {
    let catalogue = Catalogue::load_dir(&locate(&args.sm_dir))?;
    let modalities = load_modalities(&locate(&args.modalities_dir), &args.modalities)?;
    let mut jobs = Vec::new();
    for w in &args.worlds {
        let world = World::load(&world_path(&locate(&args.config_dir), w))?;
        for m in &args.modalities {
            for seed in 1..=args.seeds {
                jobs.push((world.clone(), m.clone(), seed));
            }
        }
    }
    let results: Mutex<Vec<(String, String, NavResult)>> = Mutex::new(Vec::new());
    let next = Mutex::new(0usize);
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    let progress = crate::experiment::progress::Progress::new("navigations", jobs.len() as u64);
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.max(1) {
            scope.spawn(|| loop {
                let i = {
                    let mut n = next.lock().expect("not poisoned");
                    *n += 1;
                    *n - 1
                };
                let Some((world, modality, seed)) = jobs.get(i) else { break };
                match one(world, &catalogue, &modalities, modality, *seed) {
                    Ok(r) => {
                        let outcome = if r.reached { "reached" } else { "not reached" };
                        progress.step(&format!("{} {modality} seed {seed}: {outcome}", world.name));
                        results.lock().expect("not poisoned").push((world.name.clone(), modality.clone(), r))
                    }
                    Err(e) => {
                        first_error.lock().expect("not poisoned").get_or_insert(e);
                        break;
                    }
                }
            });
        }
    });
    progress.finish();
    if let Some(e) = first_error.into_inner().expect("not poisoned") {
        return Err(e);
    }
    let results = results.into_inner().expect("not poisoned");
    let mut cells = Vec::new();
    for w in &args.worlds {
        let wname = World::load(&world_path(&locate(&args.config_dir), w))?.name;
        for m in &args.modalities {
            let runs: Vec<&NavResult> =
                results.iter().filter(|(a, b, _)| *a == wname && b == m).map(|r| &r.2).collect();
            let ok: Vec<&&NavResult> = runs.iter().filter(|r| r.reached).collect();
            let mut failures: Vec<(String, usize)> = Vec::new();
            for r in runs.iter().filter(|r| !r.reached) {
                let why = r.failures.last().cloned().or(r.failure.clone()).unwrap_or_default();
                match failures.iter_mut().find(|(k, _)| *k == why) {
                    Some(e) => e.1 += 1,
                    None => failures.push((why, 1)),
                }
            }
            let n_ok = ok.len().max(1) as f64;
            cells.push(Cell {
                world: wname.clone(),
                modality: m.clone(),
                runs: runs.len(),
                reached: ok.len(),
                success_rate: ok.len() as f64 / runs.len().max(1) as f64,
                mean_time_s: ok.iter().map(|r| r.sim_time_s).sum::<f64>() / n_ok,
                mean_speed_mps: ok.iter().map(|r| r.distance_m / r.sim_time_s.max(1e-9)).sum::<f64>() / n_ok,
                failures,
            });
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&cells).map_err(|e| Error::invalid(e.to_string()))?);
    } else {
        println!("| world | modality | reached | success | mean time (s) | mean speed (m/s) | failures |");
        println!("|---|---|---|---|---|---|---|");
        for c in &cells {
            let f: Vec<String> = c.failures.iter().map(|(k, n)| format!("{k} x{n}")).collect();
            let (time, speed) = if c.reached > 0 {
                (format!("{:.1}", c.mean_time_s), format!("{:.2}", c.mean_speed_mps))
            } else {
                ("–".to_string(), "–".to_string())
            };
            println!(
                "| {} | {} | {}/{} | {:.0} % | {time} | {speed} | {} |",
                c.world,
                c.modality,
                c.reached,
                c.runs,
                100.0 * c.success_rate,
                f.join(", ")
            );
        }
    }
    Ok(0)
}

fn one(
    world: &World,
    catalogue: &Catalogue,
    modalities: &crate::modality::ModalitySet,
    modality: &str,
    seed: u64,
) -> Result<NavResult> {
    let (start, goal) = start_and_goal(world, seed, None, None);
    let prefix = unique_prefix("eval");
    let _cleanup = PrefixGuard(prefix.clone());
    let mut robot = SimRobot::new(
        RobotSetup::navigation(world, catalogue, modalities, start, seed, "eval", &prefix),
        ClockMode::Virtual(VirtualClock::new()),
    )?;
    robot.navigate(goal, &mut FixedModality::new(modality), &mut NavLog::new(), &AtomicBool::new(false))
}
