//! `robel experiment`: the paper's learning experiment and the portability
//! of a learned automaton, on the virtual clock.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};

use crate::actor::Catalogue;
use crate::control::{AutomatonFile, ControlConfig};
use crate::error::{Error, Result};
use crate::experiment::compare::{self, CompareReport, CompareSetup, Variant, VariantRun};
use crate::experiment::paper::{self, paper_phases, ExperimentSetup, NavPlots, Phase};
use crate::experiment::{compare_figures, figures, fleet, summary};
use crate::shipped::locate;
use crate::sim::World;
use crate::supervisor::{load_modalities, world_path};

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub which: Which,
}

#[derive(Debug, Args)]
pub struct Common {
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Runs this many seeds (seed, seed+1, ...), two at a time, and prints a table.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Output folder (navigations.jsonl, the automaton, figures).
    #[arg(long, default_value = "experiment")]
    pub out: PathBuf,
    /// Controller settings (TOML, the keys of docs/control.md); defaults otherwise.
    #[arg(long)]
    pub control: Option<PathBuf>,
    #[arg(long, default_value = "config")]
    pub config_dir: PathBuf,
    #[arg(long, default_value = "sm_functions")]
    pub sm_dir: PathBuf,
    #[arg(long, default_value = "modalities/handwritten")]
    pub modalities_dir: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Draws these navigations (numbers as `n` in navigations.jsonl) to
    /// navigations/nNNN.svg beside it: world, trajectories, switches, failures.
    #[arg(long, value_delimiter = ',')]
    pub plot_navs: Vec<usize>,
    /// Draws every navigation that had a failure, as --plot-navs.
    #[arg(long)]
    pub plot_failures: bool,
}

impl Common {
    fn plots(&self) -> NavPlots {
        NavPlots { numbers: self.plot_navs.clone(), with_failures: self.plot_failures }
    }
}

#[derive(Debug, Subcommand)]
pub enum Which {
    /// Section 4.2: open hall, then narrow unmapped obstacles, then the open hall again.
    Paper {
        #[command(flatten)]
        common: Common,
        /// Navigations per phase (the paper: 83, until n = 114, 58 more).
        #[arg(long, value_delimiter = ',', default_value = "83,31,58")]
        counts: Vec<usize>,
    },
    /// An automaton learned in the open hall, used in the building, against an empty one;
    /// each run's `navigations.jsonl` (and Σ at the end, `automaton.json`) in
    /// OUT/seedN/{learn,frozen,adapting,empty}/.
    Portability {
        #[command(flatten)]
        common: Common,
        /// Navigations of learning in the open hall.
        #[arg(long, default_value_t = 83)]
        learn: usize,
        /// Navigations in the building for each variant.
        #[arg(long, default_value_t = 30)]
        test: usize,
        /// Recoveries allowed per navigation, for every variant.
        #[arg(long, default_value_t = 5)]
        recoveries: usize,
    },
    /// Fleet learning: R robots learn the paper's phase 1 in the open hall
    /// together over zenoh (peers on 127.0.0.1), beside one robot alone on
    /// the same total number of navigations; OUT/seedN/{fleet/rK,single}/.
    Fleet {
        #[command(flatten)]
        common: Common,
        /// Robots in the fleet.
        #[arg(long, default_value_t = 3)]
        robots: usize,
        /// Navigations of each fleet robot (the single robot makes ROBOTS times as many).
        #[arg(long, default_value_t = 30)]
        navigations: usize,
    },
    /// Paired comparison: per seed, one planned list of navigations driven by
    /// each modality alone, random switching, the learned controller (frozen
    /// and adapting from --automaton, empty, learned in the world with
    /// --learn), under the same time limit, stall watch and recovery budget.
    Compare(CompareArgs),
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Worlds (names in config/worlds or paths); repeat or separate by commas.
    #[arg(long = "world", value_delimiter = ',', required = true)]
    pub worlds: Vec<String>,
    /// Test navigations per seed and world.
    #[arg(long, default_value_t = 30)]
    pub navigations: usize,
    /// Adds the variant `learned`: an empty automaton learns on K held-out
    /// navigations of the world, then drives the test navigations.
    #[arg(long)]
    pub learn: Option<usize>,
    /// An automaton (exchange format) for the variants `frozen` and `adapting`.
    #[arg(long)]
    pub automaton: Option<PathBuf>,
    /// Recoveries allowed per navigation, for every variant.
    #[arg(long, default_value_t = 5)]
    pub recoveries: usize,
    /// Modalities compared alone and switched between.
    #[arg(long, value_delimiter = ',', default_value = "M1,M2")]
    pub modalities: Vec<String>,
    /// Runs this many variants at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    #[command(flatten)]
    pub common: Common,
}

fn control_config(c: &Common) -> Result<ControlConfig> {
    match &c.control {
        Some(p) => ControlConfig::from_toml(p, &crate::error::read_file(p)?),
        None => Ok(ControlConfig::default()),
    }
}

fn to_json(v: &impl serde::Serialize) -> Result<String> {
    serde_json::to_string_pretty(v).map_err(|e| Error::invalid(e.to_string()))
}

pub fn run(args: ExperimentArgs) -> Result<i32> {
    match args.which {
        Which::Paper { common, counts } => run_paper(common, counts),
        Which::Portability { common, learn, test, recoveries } => run_portability(common, learn, test, recoveries),
        Which::Compare(args) => run_compare(args),
        Which::Fleet { common, robots, navigations } => run_fleet(common, robots, navigations),
    }
}

fn run_paper(c: Common, counts: Vec<usize>) -> Result<i32> {
    let [a, b, d] = counts[..] else {
        return Err(Error::invalid(format!("--counts: expected three numbers, found {}", counts.len())));
    };
    let phases = paper_phases(&locate(&c.config_dir), [a, b, d])?;
    let catalogue = Catalogue::load_dir(&locate(&c.sm_dir))?;
    let modalities = load_modalities(&locate(&c.modalities_dir), &["M1".to_string(), "M2".to_string()])?;
    let control = control_config(&c)?;
    let seeds: Vec<u64> = (c.seed..c.seed + c.seeds.max(1)).collect();
    let started = Instant::now();
    let one = |seed: u64| -> Result<summary::PaperSummary> {
        let out = if seeds.len() > 1 { c.out.join(format!("seed{seed}")) } else { c.out.clone() };
        let (records, _) = paper::run(ExperimentSetup {
            phases: phases.clone(),
            catalogue: catalogue.clone(),
            modalities: modalities.clone(),
            control: control.clone(),
            expansion_navigations: 0,
            seed,
            out: Some(out.clone()),
            initial_automaton: None,
            progress: seeds.len() == 1,
            plots: c.plots(),
        })?;
        figures::write_all(&out, &records, &format!("seed {seed}"))?;
        Ok(summary::summarize(seed, &records))
    };
    let mut summaries = run_seeds(&seeds, &one)?;
    summaries.sort_by_key(|s| s.seed);
    let wall = started.elapsed().as_secs_f64();
    if c.json {
        println!("{}", to_json(&summaries)?);
        return Ok(0);
    }
    println!("paper's experiment, {} seed(s), {wall:.1} s wall; output in {}", seeds.len(), c.out.display());
    println!("| seed | phase 1 states / transitions | phase 1 last 30: M1 share of π | phase 2 M1 failures (first 9 / last 14) | phase 2 M2 failures | phase 2 last 14: M2 share of π in high clutter | phase 3 new states / transitions | phase 3 navs with 100 % M1 | reached |");
    println!("|---|---|---|---|---|---|---|---|---|");
    println!(
        "| paper | 86 / 159 | 100 % but 2 navs | 6 (6 / 0) | – | 100 % | 10 / 23 | 30 of 38, then 21 in a row | – |"
    );
    for s in &summaries {
        println!(
            "| {} | {} / {} | {:.0} % | {} ({} / {}) | {} | {} | {} / {} | {} of {} | {}/{} |",
            s.seed,
            s.phase1_states,
            s.phase1_transitions,
            100.0 * s.phase1_last30_m1_share,
            s.phase2_m1_failures,
            s.phase2_first9_m1_failures,
            s.phase2_last14_m1_failures,
            s.phase2_m2_failures,
            s.phase2_last14_high_clutter_m2_share.map_or("–".to_string(), |x| format!("{:.0} %", 100.0 * x)),
            s.phase3_new_states,
            s.phase3_new_transitions,
            s.phase3_all_m1_navigations,
            s.phase3_navigations,
            s.reached,
            s.navigations
        );
    }
    Ok(0)
}

fn run_fleet(c: Common, robots: usize, navigations: usize) -> Result<i32> {
    if !(1..=16).contains(&robots) || navigations == 0 {
        return Err(Error::invalid(format!(
            "--robots: expected 1 to 16, found {robots}; --navigations: at least 1, found {navigations}"
        )));
    }
    let setup = fleet::FleetSetup {
        world: World::load(&locate(&c.config_dir).join("worlds/open_hall.toml"))?,
        catalogue: Catalogue::load_dir(&locate(&c.sm_dir))?,
        modalities: load_modalities(&locate(&c.modalities_dir), &["M1".to_string(), "M2".to_string()])?,
        control: control_config(&c)?,
        robots,
        navigations,
        out: c.out.clone(),
    };
    let started = Instant::now();
    let mut reports = Vec::new();
    // one seed at a time: a fleet already runs a thread per robot
    for seed in c.seed..c.seed + c.seeds.max(1) {
        let report = fleet::run_seed(&setup, seed)?;
        fleet::write_figure(&c.out.join(format!("seed{seed}")), &report)?;
        if !c.json {
            eprintln!("seed {seed}: {:.1} s", report.wall_s);
        }
        reports.push(report);
    }
    let path = c.out.join("fleet.json");
    std::fs::write(&path, to_json(&reports)?).map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
    if c.json {
        println!("{}", to_json(&reports)?);
        return Ok(0);
    }
    let settled = |r: &fleet::RobotRun| r.settled_at.map_or("never".to_string(), |n| n.to_string());
    println!(
        "fleet experiment: {robots} robots x {navigations} navigations in the open hall vs one robot x {}, {} seed(s), \
         {:.1} s wall; output in {}",
        robots * navigations,
        reports.len(),
        started.elapsed().as_secs_f64(),
        c.out.display()
    );
    println!(
        "π's M1 share in open states stays >= {:.0} % from navigation ... (of that robot)",
        100.0 * fleet::SETTLED_SHARE
    );
    println!("| seed | fleet robots: settled at | fleet: M1 share, last 10 | fleet: failures (before settled) | fleet: reached | single: settled at | single: M1 share, last 10 | single: failures (before settled) | single: reached | merged Σ equal |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let share = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{:.0} %", 100.0 * v));
    for r in &reports {
        let sum = |f: fn(&fleet::RobotRun) -> usize| r.fleet.iter().map(f).sum::<usize>();
        println!(
            "| {} | {} | {} | {} ({}) | {}/{} | {} | {} | {} ({}) | {}/{} | {} |",
            r.seed,
            r.fleet.iter().map(settled).collect::<Vec<_>>().join(", "),
            r.fleet.iter().map(|x| share(x.last10_m1_open_share)).collect::<Vec<_>>().join(", "),
            sum(|x| x.failures),
            sum(|x| x.failures_before_settled),
            sum(|x| x.reached),
            sum(|x| x.navigations),
            settled(&r.single),
            share(r.single.last10_m1_open_share),
            r.single.failures,
            r.single.failures_before_settled,
            r.single.reached,
            r.single.navigations,
            if r.merged_equal { "yes" } else { "NO" },
        );
    }
    Ok(0)
}

/// Runs `one` for every seed, two at a time.
fn run_seeds<T: Send>(seeds: &[u64], one: &(dyn Fn(u64) -> Result<T> + Sync)) -> Result<Vec<T>> {
    let results = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..2.min(seeds.len()) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&seed) = seeds.get(i) else { break };
                let r = one(seed);
                results.lock().expect("not poisoned").push(r);
            });
        }
    });
    results.into_inner().expect("not poisoned").into_iter().collect()
}

#[derive(Debug, serde::Serialize)]
struct PortabilityRow {
    variant: String,
    seed: u64,
    reached: usize,
    navigations: usize,
    failures: usize,
    mean_time_s: f64,
    policy_share: Option<f64>,
}

/// Learns in the open hall (the paper's phase 1), then drives one planned
/// list of building navigations per seed with the learned automaton frozen,
/// adapting, and an empty one: every variant drives the same navigations.
fn run_portability(c: Common, learn: usize, test: usize, recoveries: usize) -> Result<i32> {
    let hall = World::load(&world_path(&locate(&c.config_dir), "open_hall"))?;
    let building = World::load(&world_path(&locate(&c.config_dir), "building"))?;
    let catalogue = Catalogue::load_dir(&locate(&c.sm_dir))?;
    let modalities = load_modalities(&locate(&c.modalities_dir), &["M1".to_string(), "M2".to_string()])?;
    let control = control_config(&c)?;
    let seeds: Vec<u64> = (c.seed..c.seed + c.seeds.max(1)).collect();
    let one = |seed: u64| -> Result<Vec<PortabilityRow>> {
        let dir = c.out.join(format!("seed{seed}"));
        let (_, learned) = paper::run(ExperimentSetup {
            phases: vec![Phase { world: hall.clone(), navigations: learn }],
            catalogue: catalogue.clone(),
            modalities: modalities.clone(),
            control: control.clone(),
            expansion_navigations: 0,
            seed,
            out: Some(dir.join("learn")),
            initial_automaton: None,
            progress: false,
            plots: c.plots(),
        })?;
        let setup = CompareSetup {
            catalogue: catalogue.clone(),
            modalities: modalities.clone(),
            control: control.clone(),
            navigations: test,
            recoveries,
            automaton: Some(learned.sigma.automaton().clone()),
            out: Some(dir.clone()),
        };
        let mut rows = Vec::new();
        for variant in [Variant::Frozen, Variant::Adapting, Variant::Empty] {
            let run = compare::run_variant(&setup, &building, seed + 1000, &variant)?;
            let r = compare::report(std::slice::from_ref(&run), std::slice::from_ref(&variant), &[seed + 1000], test);
            let v = &r.variants[0];
            let times: Vec<f64> = run.tests().filter(|o| o.reached).map(|o| o.time_s).collect();
            rows.push(PortabilityRow {
                variant: v.name.clone(),
                seed,
                reached: v.reached,
                navigations: v.navigations,
                failures: v.failures,
                mean_time_s: times.iter().sum::<f64>() / times.len().max(1) as f64,
                policy_share: v.policy_share,
            });
        }
        Ok(rows)
    };
    let rows: Vec<PortabilityRow> = run_seeds(&seeds, &one)?.into_iter().flatten().collect();
    if c.json {
        println!("{}", to_json(&rows)?);
        return Ok(0);
    }
    println!("portability: learn {learn} navigations in open_hall, then the same {test} in building for each variant");
    println!("| seed | automaton | reached | failures | mean time of successes (s) | choices by π |");
    println!("|---|---|---|---|---|---|");
    for v in &rows {
        println!(
            "| {} | {} | {}/{} | {} | {:.1} | {} |",
            v.seed,
            v.variant,
            v.reached,
            v.navigations,
            v.failures,
            v.mean_time_s,
            percent(v.policy_share)
        );
    }
    Ok(0)
}

fn percent(x: Option<f64>) -> String {
    x.map_or("–".to_string(), |x| format!("{:.0} %", 100.0 * x))
}

fn run_compare(a: CompareArgs) -> Result<i32> {
    let c = &a.common;
    let catalogue = Catalogue::load_dir(&locate(&c.sm_dir))?;
    let modalities = load_modalities(&locate(&c.modalities_dir), &a.modalities)?;
    let control = control_config(c)?;
    let automaton = match &a.automaton {
        Some(p) => {
            let (sigma, _, _) = AutomatonFile::read_automaton(p)?;
            if sigma.modalities() != modalities.names().as_slice() {
                return Err(Error::file(
                    p,
                    format!(
                        "the automaton's modalities are {:?}, the comparison's {:?} (--modalities)",
                        sigma.modalities(),
                        modalities.names()
                    ),
                ));
            }
            Some(sigma)
        }
        None => None,
    };
    let worlds: Vec<World> =
        a.worlds.iter().map(|w| World::load(&world_path(&locate(&c.config_dir), w))).collect::<Result<_>>()?;
    let seeds: Vec<u64> = (c.seed..c.seed + c.seeds.max(1)).collect();
    let setup = CompareSetup {
        catalogue,
        modalities,
        control,
        navigations: a.navigations,
        recoveries: a.recoveries,
        automaton,
        out: Some(c.out.clone()),
    };
    let variants = setup.variants(a.learn);
    let mut jobs: Vec<(usize, u64, Variant)> = Vec::new();
    for w in 0..worlds.len() {
        for &seed in &seeds {
            jobs.extend(variants.iter().map(|v| (w, seed, v.clone())));
        }
    }
    let started = Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let runs = run_jobs(a.jobs, &jobs, &|(w, seed, variant)| {
        let run = compare::run_variant(&setup, &worlds[*w], *seed, variant)?;
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let reached = run.tests().filter(|o| o.reached).count();
        eprintln!(
            "[{n}/{}] {} seed {seed} {}: {reached}/{} ({:.0} s)",
            jobs.len(),
            worlds[*w].name,
            variant.name(),
            a.navigations,
            started.elapsed().as_secs_f64()
        );
        Ok(run)
    })?;
    let mut report = CompareReport { worlds: Default::default() };
    for world in &worlds {
        let mine: Vec<VariantRun> = runs.iter().filter(|r| r.world == world.name).cloned().collect();
        let r = compare::report(&mine, &variants, &seeds, a.navigations);
        std::fs::create_dir_all(&c.out).map_err(|e| Error::file(&c.out, format!("cannot create: {e}")))?;
        compare_figures::write_world(&c.out, &world.name, &r)?;
        report.worlds.insert(world.name.clone(), r);
    }
    let json = to_json(&report)?;
    let path = c.out.join("compare.json");
    std::fs::write(&path, &json).map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
    if c.json {
        println!("{json}");
        return Ok(0);
    }
    let wall = started.elapsed().as_secs_f64();
    println!(
        "compare: {} seed(s) × {} navigations per world, {} recoveries each, {wall:.0} s wall; output in {}",
        seeds.len(),
        a.navigations,
        a.recoveries,
        c.out.display()
    );
    for (name, r) in &report.worlds {
        println!();
        println!("{name} ({} navigations completed by every variant)", r.common_navigations);
        println!("| variant | reached | failures | mean time, common (s) | choices by π | reached per seed |");
        println!("|---|---|---|---|---|---|");
        for v in &r.variants {
            let per_seed: Vec<String> = v.reached_per_seed.iter().map(|n| n.to_string()).collect();
            println!(
                "| {} | {}/{} | {} | {} | {} | {} |",
                v.name,
                v.reached,
                v.navigations,
                v.failures,
                v.mean_time_common_s.map_or("–".to_string(), |t| format!("{t:.1}")),
                percent(v.policy_share),
                per_seed.join(" ")
            );
        }
    }
    Ok(0)
}

/// Runs `one` for every job, `jobs` at a time, keeping the jobs' order.
fn run_jobs<J: Sync, T: Send>(jobs: usize, list: &[J], one: &(dyn Fn(&J) -> Result<T> + Sync)) -> Result<Vec<T>> {
    let results = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1).min(list.len()) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(job) = list.get(i) else { break };
                let r = one(job);
                let failed = r.is_err();
                results.lock().expect("not poisoned").push((i, r));
                if failed {
                    break;
                }
            });
        }
    });
    let mut results = results.into_inner().expect("not poisoned");
    results.sort_by_key(|r| r.0);
    results.into_iter().map(|r| r.1).collect()
}
