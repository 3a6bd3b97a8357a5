//! The paper's learning experiment (section 4.2) on the virtual clock: from
//! an empty automaton with M1 and M2, phase 1 navigates between random
//! goals in the open hall, phase 2 adds narrow obstacles absent from the
//! map, phase 3 removes them again. What the controller learns comes only
//! from what the simulated robot experienced.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::navigations::MIN_GOAL_DISTANCE_M;
use crate::actor::Catalogue;
use crate::bus::{unique_prefix, PrefixGuard};
use crate::clock::VirtualClock;
use crate::control::{ControlConfig, StrategyKind};
use crate::data::Pose;
use crate::error::{Error, Result};
use crate::modality::ModalitySet;
use crate::rng::Rng;
use crate::sim::{draw, World};
use crate::supervisor::{ClockMode, FailureEvent, LearningController, NavLog, RobotSetup, SigmaStore, SimRobot};

/// One phase: a world and how many navigations.
#[derive(Debug, Clone)]
pub struct Phase {
    pub world: World,
    pub navigations: usize,
}

/// Everything an experiment needs.
pub struct ExperimentSetup {
    pub phases: Vec<Phase>,
    pub catalogue: Catalogue,
    pub modalities: ModalitySet,
    pub control: ControlConfig,
    /// Navigations run with the initial-expansion strategy before normal control.
    pub expansion_navigations: usize,
    pub seed: u64,
    /// Where Σ's journal and `navigations.jsonl` go (None: Σ in memory, nothing written).
    pub out: Option<PathBuf>,
    /// Starts from this automaton instead of an empty one (a copy is made in `out`).
    pub initial_automaton: Option<SigmaStore>,
    pub progress: bool,
    /// Which navigations get a plot (world, trajectories, switches, failures)
    /// in `out/navigations/`.
    pub plots: NavPlots,
}

/// Which navigations of an experiment are drawn.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NavPlots {
    /// These navigation numbers (1-based, as `n` in `navigations.jsonl`).
    pub numbers: Vec<usize>,
    /// Every navigation with at least one failure.
    pub with_failures: bool,
}

impl NavPlots {
    fn wants(&self, n: usize, failures: usize) -> bool {
        self.numbers.contains(&n) || (self.with_failures && failures > 0)
    }
}

/// One line of `navigations.jsonl`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct NavRecord {
    pub n: usize,
    pub phase: usize,
    pub world: String,
    pub reached: bool,
    pub failures: usize,
    /// |S| and the number of distinct transitions (s, a, s') of Σ after the navigation.
    pub states: usize,
    pub transitions: usize,
    pub choices: BTreeMap<String, u32>,
    pub policy_choices: BTreeMap<String, u32>,
    pub policy_choices_high_clutter: BTreeMap<String, u32>,
    pub failures_by_modality: BTreeMap<String, u32>,
    pub failures_high_clutter: BTreeMap<String, u32>,
    pub failure_events: Vec<FailureEvent>,
    pub sim_time_s: f64,
    pub distance_m: f64,
    /// Where the robot truly was (x, y m; heading rad) and the goal (x, y m):
    /// `robel sim --start x,y --goal x,y` replays the navigation with one modality.
    pub start: [f64; 3],
    pub goal: [f64; 2],
}

/// Runs every phase in order with one learning controller and returns one
/// record per navigation (also appended to `out/navigations.jsonl`).
pub fn run(setup: ExperimentSetup) -> Result<(Vec<NavRecord>, LearningController)> {
    run_with(setup, true)
}

/// As [`run`], with the automaton used but never updated.
pub fn run_frozen(setup: ExperimentSetup) -> Result<(Vec<NavRecord>, LearningController)> {
    run_with(setup, false)
}

fn run_with(setup: ExperimentSetup, learning: bool) -> Result<(Vec<NavRecord>, LearningController)> {
    let names = setup.modalities.names();
    let sigma = match (setup.initial_automaton, &setup.out) {
        (Some(s), _) => s,
        (None, Some(out)) => {
            let dir = out.join("automaton");
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| Error::file(&dir, format!("cannot clear: {e}")))?;
            }
            SigmaStore::open(&dir, &names, &setup.control)?
        }
        (None, None) => SigmaStore::memory(&names)?,
    };
    let mut controller = LearningController::new(sigma, setup.control.clone(), setup.seed);
    controller.learning = learning;
    let mut jsonl = match &setup.out {
        Some(out) => {
            std::fs::create_dir_all(out).map_err(|e| Error::file(out, format!("cannot create: {e}")))?;
            let p = out.join("navigations.jsonl");
            Some((std::fs::File::create(&p).map_err(|e| Error::file(&p, format!("cannot create: {e}")))?, p))
        }
        None => None,
    };
    let total: usize = setup.phases.iter().map(|p| p.navigations).sum();
    let progress = setup.progress.then(|| super::progress::Progress::new("navigations", total as u64));
    let mut rng = Rng::new(setup.seed, 0xE4_9E);
    let mut records = Vec::with_capacity(total);
    let mut pose: Option<Pose> = None;
    for (k, phase) in setup.phases.iter().enumerate() {
        let world = &phase.world;
        let clearance = draw::clearance_m(world);
        let start = match pose {
            Some(p) if world.is_free([p.x_m, p.y_m], clearance) => p,
            _ => {
                let s = world.random_free_point(&mut rng, clearance);
                Pose::new(s[0], s[1], draw::heading(&mut rng))
            }
        };
        let prefix = unique_prefix("exp");
        let _cleanup = PrefixGuard(prefix.clone());
        let mut robot = SimRobot::new(
            RobotSetup::navigation(
                world,
                &setup.catalogue,
                &setup.modalities,
                start,
                setup.seed.wrapping_mul(31).wrapping_add(k as u64),
                "exp",
                &prefix,
            ),
            ClockMode::Virtual(VirtualClock::new()),
        )?;
        for _ in 0..phase.navigations {
            let n = records.len() + 1;
            controller.strategy =
                if n <= setup.expansion_navigations { StrategyKind::InitialExpansion } else { setup.control.strategy };
            let here = robot.scoring_pose().expect("a simulated robot has a ground truth");
            let goal = draw::goal_from(world, &mut rng, [here.x_m, here.y_m], MIN_GOAL_DISTANCE_M);
            let start = robot.scoring_pose().expect("a simulated robot has a ground truth");
            let mut log = NavLog::new();
            let result = robot.navigate(goal, &mut controller, &mut log, &AtomicBool::new(false))?;
            let sigma = controller.sigma.automaton();
            let c = &controller.counts;
            let record = NavRecord {
                n,
                phase: k + 1,
                world: world.name.clone(),
                reached: result.reached,
                failures: result.failures.len(),
                states: sigma.states().len(),
                transitions: sigma.edge_count(),
                choices: c.choices.clone(),
                policy_choices: c.policy_choices.clone(),
                policy_choices_high_clutter: c.policy_choices_high_clutter.clone(),
                failures_by_modality: c.failures(),
                failures_high_clutter: c.failures_high_clutter(),
                failure_events: c.failure_events.clone(),
                sim_time_s: result.sim_time_s,
                distance_m: result.distance_m,
                start: [start.x_m, start.y_m, start.theta_rad],
                goal,
            };
            if let (Some(out), true) = (&setup.out, setup.plots.wants(n, record.failures)) {
                plot_navigation(out, &record, &log, world, start, goal)?;
            }
            if let Some((f, p)) = jsonl.as_mut() {
                let line = serde_json::to_string(&record).map_err(|e| Error::invalid(e.to_string()))?;
                writeln!(f, "{line}").map_err(|e| Error::file(&*p, format!("cannot write: {e}")))?;
            }
            if let Some(p) = &progress {
                p.step(&progress_message(&record));
            }
            records.push(record);
        }
        pose = Some(robot.scoring_pose().expect("a simulated robot has a ground truth"));
    }
    if let Some(p) = &progress {
        p.finish();
    }
    controller.sigma.flush()?;
    Ok((records, controller))
}

/// Draws one navigation to `out/navigations/nNNN.svg`.
fn plot_navigation(out: &Path, r: &NavRecord, log: &NavLog, world: &World, start: Pose, goal: [f64; 2]) -> Result<()> {
    let dir = out.join("navigations");
    std::fs::create_dir_all(&dir).map_err(|e| Error::file(&dir, format!("cannot create: {e}")))?;
    let outcome = if r.reached { "reached" } else { "not reached" };
    let title = format!("navigation {} (phase {}, {}): {outcome}, {} failure(s)", r.n, r.phase, world.name, r.failures);
    crate::sim::plot::write_svg(world, &log.plot_data(title, start, goal), &dir.join(format!("n{:03}.svg", r.n)))
}

/// What the progress shows of a navigation.
fn progress_message(r: &NavRecord) -> String {
    format!(
        "phase {} |S|={} transitions={} {}",
        r.phase,
        r.states,
        r.transitions,
        if r.reached { "reached" } else { "FAILED" }
    )
}

/// The share of M1 among π's choices in a navigation (None when π chose nothing).
pub fn policy_share(r: &NavRecord, modality: &str) -> Option<f64> {
    let total: u32 = r.policy_choices.values().sum();
    (total > 0).then(|| *r.policy_choices.get(modality).unwrap_or(&0) as f64 / total as f64)
}

/// Loads the worlds of the paper's three phases from `config/worlds`.
pub fn paper_phases(config_dir: &Path, counts: [usize; 3]) -> Result<Vec<Phase>> {
    let hall = World::load(&config_dir.join("worlds/open_hall.toml"))?;
    let cluttered = World::load(&config_dir.join("worlds/open_hall_cluttered.toml"))?;
    Ok(vec![
        Phase { world: hall.clone(), navigations: counts[0] },
        Phase { world: cluttered, navigations: counts[1] },
        Phase { world: hall, navigations: counts[2] },
    ])
}
