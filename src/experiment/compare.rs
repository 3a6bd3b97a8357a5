//! Paired comparisons of the ways to choose modalities: for each world and
//! seed one planned list of navigations ([`super::navigations`]) is driven
//! by every variant under the same rules — the same time limit and stall
//! watch (the supervisor's), the same recovery budget
//! ([`super::RecoveryBudget`]) — so differences come from the choices only.
//!
//! Variants: each modality alone; random switching; a learned automaton
//! given by file, frozen or adapting; an empty automaton that learns on the
//! test navigations; and one that first learns on `learn` held-out
//! navigations of the same world. Learning variants carry Σ from one
//! navigation to the next, in memory.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::navigations::{plan, PlanStream, PlannedNavigation};
use super::{RandomSwitching, RecoveryBudget};
use crate::actor::Catalogue;
use crate::bus::{unique_prefix, PrefixGuard};
use crate::clock::VirtualClock;
use crate::control::{Automaton, AutomatonFile, ControlConfig};
use crate::error::{Error, Result};
use crate::modality::ModalitySet;
use crate::sim::World;
use crate::supervisor::{
    ClockMode, FailureEvent, FixedModality, LearningController, ModalityPolicy, NavLog, NavResult, RobotSetup,
    SigmaStore, SimRobot,
};

/// A way of choosing modalities.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Variant {
    /// One modality for the whole navigation, restarted after a failure.
    Single(String),
    /// A random modality at each control-state change and after a failure.
    Random,
    /// The given automaton, used and never updated.
    Frozen,
    /// The given automaton, learning on.
    Adapting,
    /// An empty automaton, learning on the test navigations.
    Empty,
    /// An empty automaton that first learns on this many held-out navigations of the world.
    Learned(usize),
}

impl Variant {
    pub fn name(&self) -> String {
        match self {
            Variant::Single(m) => m.clone(),
            Variant::Random => "random".into(),
            Variant::Frozen => "frozen".into(),
            Variant::Adapting => "adapting".into(),
            Variant::Empty => "empty".into(),
            Variant::Learned(_) => "learned".into(),
        }
    }

    fn uses_sigma(&self) -> bool {
        matches!(self, Variant::Frozen | Variant::Adapting | Variant::Empty | Variant::Learned(_))
    }
}

/// Everything a comparison needs.
pub struct CompareSetup {
    pub catalogue: Catalogue,
    pub modalities: ModalitySet,
    pub control: ControlConfig,
    /// Test navigations per seed and world.
    pub navigations: usize,
    /// Recoveries allowed per navigation, for every variant.
    pub recoveries: usize,
    /// The automaton of the frozen and adapting variants.
    pub automaton: Option<Automaton>,
    /// Each run's `navigations.jsonl` (and Σ at the end) in `out/<world>/seed<N>/<variant>/`.
    pub out: Option<PathBuf>,
}

impl CompareSetup {
    /// The variants this setup compares, in report order.
    pub fn variants(&self, learn: Option<usize>) -> Vec<Variant> {
        let mut v: Vec<Variant> = self.modalities.names().into_iter().map(Variant::Single).collect();
        v.push(Variant::Random);
        if self.automaton.is_some() {
            v.push(Variant::Frozen);
            v.push(Variant::Adapting);
        }
        v.push(Variant::Empty);
        if let Some(k) = learn {
            v.push(Variant::Learned(k));
        }
        v
    }
}

/// One navigation as a variant drove it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct NavOutcome {
    /// Index in the test list (or in the learning list when `learning`).
    pub index: usize,
    pub learning: bool,
    pub reached: bool,
    pub time_s: f64,
    /// Failures recovered from or not.
    pub failures: usize,
    /// Modality choices at control-state changes and recoveries.
    pub choices: u32,
    /// Of those, made by π.
    pub policy_choices: u32,
    /// The planned start (x, y, heading) and goal.
    pub start: [f64; 3],
    pub goal: [f64; 2],
    /// Where the robot truly was when the navigation began (x, y).
    pub true_start: [f64; 2],
    /// The trajectory's hash (`robel sim` prints the same).
    pub trajectory: String,
    /// Why the navigation failed for good.
    pub failure: Option<String>,
    pub failure_reasons: Vec<String>,
    /// The learning variants' failures: modality, state, who chose it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failure_events: Vec<FailureEvent>,
}

/// Every navigation a variant drove for one world and seed.
#[derive(Debug, Clone)]
pub struct VariantRun {
    pub world: String,
    pub seed: u64,
    pub variant: Variant,
    pub outcomes: Vec<NavOutcome>,
}

impl VariantRun {
    /// The test navigations (not the learning ones).
    pub fn tests(&self) -> impl Iterator<Item = &NavOutcome> {
        self.outcomes.iter().filter(|o| !o.learning)
    }
}

/// Drives one variant over the planned navigations of `world` for `seed`.
pub fn run_variant(setup: &CompareSetup, world: &World, seed: u64, variant: &Variant) -> Result<VariantRun> {
    let tests = plan(world, seed, PlanStream::Test, setup.navigations);
    let names = setup.modalities.names();
    let dir = setup.out.as_ref().map(|o| o.join(&world.name).join(format!("seed{seed}")).join(variant.name()));
    let mut jsonl = match &dir {
        Some(d) => {
            std::fs::create_dir_all(d).map_err(|e| Error::file(d, format!("cannot create: {e}")))?;
            let p = d.join("navigations.jsonl");
            Some((std::fs::File::create(&p).map_err(|e| Error::file(&p, format!("cannot create: {e}")))?, p))
        }
        None => None,
    };
    let mut outcomes = Vec::new();
    let mut keep = |o: NavOutcome| -> Result<()> {
        if let Some((f, p)) = jsonl.as_mut() {
            let line = serde_json::to_string(&o).map_err(|e| Error::invalid(e.to_string()))?;
            writeln!(f, "{line}").map_err(|e| Error::file(&*p, format!("cannot write: {e}")))?;
        }
        outcomes.push(o);
        Ok(())
    };
    if !variant.uses_sigma() {
        let mut random = RandomSwitching::new(names.clone(), setup.control.clone(), seed);
        for (i, nav) in tests.iter().enumerate() {
            let (result, choices) = match variant {
                Variant::Single(m) => {
                    let r = drive(setup, world, nav, &mut FixedModality::new(m.clone()), vec![m.clone()])?;
                    (r, 1)
                }
                _ => (drive(setup, world, nav, &mut random, names.clone())?, random.choices),
            };
            keep(outcome(i, false, nav, &result, choices, 0, Vec::new()))?;
        }
        return Ok(VariantRun { world: world.name.clone(), seed, variant: variant.clone(), outcomes });
    }
    let sigma = match (variant, &setup.automaton) {
        (Variant::Frozen | Variant::Adapting, Some(a)) => SigmaStore::Memory(a.clone()),
        (Variant::Frozen | Variant::Adapting, None) => {
            return Err(Error::invalid("the frozen and adapting variants need an automaton (--automaton FILE)"))
        }
        _ => SigmaStore::memory(&names)?,
    };
    let mut controller = LearningController::new(sigma, setup.control.clone(), seed);
    controller.learning = *variant != Variant::Frozen;
    let learning = match variant {
        Variant::Learned(k) => plan(world, seed, PlanStream::Learning, *k),
        _ => Vec::new(),
    };
    for (list, is_learning) in [(&learning, true), (&tests, false)] {
        for (i, nav) in list.iter().enumerate() {
            let result = drive(setup, world, nav, &mut controller, names.clone())?;
            let c = &controller.counts;
            let (choices, policy) = (c.choices.values().sum(), c.policy_choices.values().sum());
            keep(outcome(i, is_learning, nav, &result, choices, policy, c.failure_events.clone()))?;
        }
    }
    if let Some(d) = &dir {
        AutomatonFile::from_automaton(controller.sigma.automaton(), &[], setup.control.failure_cost)
            .write(&d.join("automaton.json"))?;
    }
    Ok(VariantRun { world: world.name.clone(), seed, variant: variant.clone(), outcomes })
}

fn outcome(
    index: usize,
    learning: bool,
    nav: &PlannedNavigation,
    r: &NavResult,
    choices: u32,
    policy_choices: u32,
    failure_events: Vec<FailureEvent>,
) -> NavOutcome {
    NavOutcome {
        index,
        learning,
        reached: r.reached,
        time_s: r.sim_time_s,
        failures: r.failures.len(),
        choices,
        policy_choices,
        start: nav.start,
        goal: nav.goal,
        true_start: r.start,
        trajectory: r.trajectory_hash.clone(),
        failure: r.failure.clone(),
        failure_reasons: r.failures.clone(),
        failure_events,
    }
}

/// One navigation on a fresh simulated robot at the planned start, on the
/// virtual clock, with the setup's recovery budget.
fn drive(
    setup: &CompareSetup,
    world: &World,
    nav: &PlannedNavigation,
    policy: &mut dyn ModalityPolicy,
    fallback: Vec<String>,
) -> Result<NavResult> {
    let prefix = unique_prefix("cmp");
    let _cleanup = PrefixGuard(prefix.clone());
    let mut robot = SimRobot::new(
        RobotSetup::navigation(
            world,
            &setup.catalogue,
            &setup.modalities,
            nav.start_pose(),
            nav.sim_seed,
            "cmp",
            &prefix,
        ),
        ClockMode::Virtual(VirtualClock::new()),
    )?;
    let mut budget = RecoveryBudget::new(policy, setup.recoveries, fallback);
    robot.navigate(nav.goal, &mut budget, &mut NavLog::new(), &AtomicBool::new(false))
}

/// One variant's results in one world, over every seed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VariantReport {
    pub name: String,
    /// Test navigations driven.
    pub navigations: usize,
    pub reached: usize,
    /// Failures on the way, recovered from or not.
    pub failures: usize,
    /// Mean time of the navigations every variant completed (same seed and
    /// index), seconds; None when there is none.
    pub mean_time_common_s: Option<f64>,
    /// Share of the modality choices made by π (learning variants only).
    pub policy_share: Option<f64>,
    /// Goals reached per seed, in seed order.
    pub reached_per_seed: Vec<usize>,
    /// Success rate and mean time of successes per block of 10 navigations,
    /// in the order driven (the learning navigations first, for `learned`).
    pub curve: Vec<CurveBlock>,
}

/// One block of a learning curve.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CurveBlock {
    /// The block's first navigation, 1-based, counting learning navigations.
    pub first: usize,
    pub navigations: usize,
    pub success: f64,
    pub mean_time_s: Option<f64>,
    /// Whether the block is of learning navigations.
    pub learning: bool,
}

/// A world's comparison.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct WorldReport {
    pub seeds: Vec<u64>,
    pub navigations_per_seed: usize,
    /// Navigations every variant completed.
    pub common_navigations: usize,
    pub variants: Vec<VariantReport>,
}

pub const CURVE_BLOCK: usize = 10;

/// Summarizes the runs of one world (every variant, every seed).
pub fn report(runs: &[VariantRun], variants: &[Variant], seeds: &[u64], navigations: usize) -> WorldReport {
    let of = |v: &Variant, seed: u64| runs.iter().find(|r| &r.variant == v && r.seed == seed);
    // (seed, index) reached by every variant
    let mut common: Vec<(u64, usize)> = Vec::new();
    for &seed in seeds {
        for i in 0..navigations {
            let all =
                variants.iter().all(|v| of(v, seed).is_some_and(|r| r.tests().any(|o| o.index == i && o.reached)));
            if all {
                common.push((seed, i));
            }
        }
    }
    let variants = variants
        .iter()
        .map(|v| {
            let mine: Vec<&VariantRun> = seeds.iter().filter_map(|&s| of(v, s)).collect();
            let tests: Vec<&NavOutcome> = mine.iter().flat_map(|r| r.tests()).collect();
            let common_times: Vec<f64> = mine
                .iter()
                .flat_map(|r| r.tests().filter(|o| common.contains(&(r.seed, o.index))).map(|o| o.time_s))
                .collect();
            let (choices, policy): (u32, u32) =
                tests.iter().fold((0, 0), |(c, p), o| (c + o.choices, p + o.policy_choices));
            VariantReport {
                name: v.name(),
                navigations: tests.len(),
                reached: tests.iter().filter(|o| o.reached).count(),
                failures: tests.iter().map(|o| o.failures).sum(),
                mean_time_common_s: mean(&common_times),
                policy_share: (v.uses_sigma() && choices > 0).then(|| policy as f64 / choices as f64),
                reached_per_seed: mine.iter().map(|r| r.tests().filter(|o| o.reached).count()).collect(),
                curve: curve(&mine),
            }
        })
        .collect();
    WorldReport { seeds: seeds.to_vec(), navigations_per_seed: navigations, common_navigations: common.len(), variants }
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Blocks of [`CURVE_BLOCK`] navigations in driving order, pooled over seeds.
fn curve(runs: &[&VariantRun]) -> Vec<CurveBlock> {
    let longest = runs.iter().map(|r| r.outcomes.len()).max().unwrap_or(0);
    (0..longest.div_ceil(CURVE_BLOCK))
        .map(|b| {
            let block: Vec<&NavOutcome> =
                runs.iter().flat_map(|r| r.outcomes.iter().skip(b * CURVE_BLOCK).take(CURVE_BLOCK)).collect();
            let times: Vec<f64> = block.iter().filter(|o| o.reached).map(|o| o.time_s).collect();
            CurveBlock {
                first: b * CURVE_BLOCK + 1,
                navigations: block.len(),
                success: times.len() as f64 / block.len().max(1) as f64,
                mean_time_s: mean(&times),
                learning: block.iter().all(|o| o.learning),
            }
        })
        .collect()
}

/// The whole report: `{"worlds": {"<name>": WorldReport}}`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CompareReport {
    pub worlds: BTreeMap<String, WorldReport>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nav(index: usize, reached: bool, time_s: f64, choices: u32, policy_choices: u32) -> NavOutcome {
        NavOutcome {
            index,
            learning: false,
            reached,
            time_s,
            failures: usize::from(!reached),
            choices,
            policy_choices,
            start: [0.0; 3],
            goal: [0.0; 2],
            true_start: [0.0; 2],
            trajectory: String::new(),
            failure: None,
            failure_reasons: Vec::new(),
            failure_events: Vec::new(),
        }
    }

    fn run(variant: Variant, seed: u64, outcomes: Vec<NavOutcome>) -> VariantRun {
        VariantRun { world: "w".into(), seed, variant, outcomes }
    }

    #[test]
    fn mean_times_are_over_the_navigations_every_variant_completed() {
        let (m1, empty) = (Variant::Single("M1".into()), Variant::Empty);
        let runs = vec![
            run(m1.clone(), 1, vec![nav(0, true, 10.0, 1, 0), nav(1, true, 20.0, 1, 0), nav(2, false, 240.0, 1, 0)]),
            run(empty.clone(), 1, vec![nav(0, true, 14.0, 4, 1), nav(1, false, 90.0, 4, 3), nav(2, true, 50.0, 2, 2)]),
        ];
        let r = report(&runs, &[m1, empty], &[1], 3);
        assert_eq!(r.common_navigations, 1, "only navigation 0 was completed by both");
        let (a, b) = (&r.variants[0], &r.variants[1]);
        assert_eq!((a.reached, b.reached), (2, 2));
        assert_eq!((a.mean_time_common_s, b.mean_time_common_s), (Some(10.0), Some(14.0)));
        assert_eq!(a.policy_share, None, "a single modality makes no policy choice");
        assert_eq!(b.policy_share, Some(0.6), "6 of 10 choices by π");
        assert_eq!(b.reached_per_seed, vec![2]);
        assert_eq!(b.curve.len(), 1);
        assert!((b.curve[0].success - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(b.curve[0].mean_time_s, Some(32.0));
    }

    #[test]
    fn learning_navigations_are_in_the_curve_but_not_in_the_results() {
        let learned = Variant::Learned(12);
        let mut outcomes: Vec<NavOutcome> =
            (0..12).map(|i| NavOutcome { learning: true, ..nav(i, false, 240.0, 1, 0) }).collect();
        outcomes.extend((0..3).map(|i| nav(i, true, 30.0, 2, 2)));
        let r = report(&[run(learned.clone(), 4, outcomes)], &[learned], &[4], 3);
        let v = &r.variants[0];
        assert_eq!((v.navigations, v.reached, v.failures), (3, 3, 0));
        assert_eq!(v.curve.len(), 2);
        assert!(v.curve[0].learning && !v.curve[1].learning, "block 2 mixes learning and tests");
        assert_eq!((v.curve[1].first, v.curve[1].navigations), (11, 5));
    }
}
