//! `robel experiment`: the paper's learning experiment and the portability
//! of a learned automaton, on the virtual clock.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};

use crate::actor::Catalogue;
use crate::control::{AutomatonFile, ControlConfig};
use crate::error::{Error, Result};
use crate::experiment::paper::{self, paper_phases, ExperimentSetup, NavPlots, Phase};
use crate::experiment::{figures, summary};
use crate::sim::World;
use crate::supervisor::{load_modalities, world_path, SigmaStore};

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
    },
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
        Which::Portability { common, learn, test } => run_portability(common, learn, test),
    }
}

fn run_paper(c: Common, counts: Vec<usize>) -> Result<i32> {
    let [a, b, d] = counts[..] else {
        return Err(Error::invalid(format!("--counts: expected three numbers, found {}", counts.len())));
    };
    let phases = paper_phases(&c.config_dir, [a, b, d])?;
    let catalogue = Catalogue::load_dir(&c.sm_dir)?;
    let modalities = load_modalities(&c.modalities_dir, &["M1".to_string(), "M2".to_string()])?;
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
struct Variant {
    variant: String,
    seed: u64,
    reached: usize,
    navigations: usize,
    failures: usize,
    mean_time_s: f64,
    states_at_end: usize,
}

fn run_portability(c: Common, learn: usize, test: usize) -> Result<i32> {
    let hall = World::load(&world_path(&c.config_dir, "open_hall"))?;
    let building = World::load(&world_path(&c.config_dir, "building"))?;
    let catalogue = Catalogue::load_dir(&c.sm_dir)?;
    let modalities = load_modalities(&c.modalities_dir, &["M1".to_string(), "M2".to_string()])?;
    let control = control_config(&c)?;
    let seeds: Vec<u64> = (c.seed..c.seed + c.seeds.max(1)).collect();
    let setup = |phases: Vec<Phase>, seed: u64, initial: Option<SigmaStore>, out: PathBuf| ExperimentSetup {
        phases,
        catalogue: catalogue.clone(),
        modalities: modalities.clone(),
        control: control.clone(),
        expansion_navigations: 0,
        seed,
        out: Some(out),
        initial_automaton: initial,
        progress: false,
        plots: c.plots(),
    };
    let one = |seed: u64| -> Result<Vec<Variant>> {
        let dir = c.out.join(format!("seed{seed}"));
        let learning_phase = vec![Phase { world: hall.clone(), navigations: learn }];
        let (_, learned) = paper::run(setup(learning_phase, seed, None, dir.join("learn")))?;
        let learned = learned.sigma.automaton().clone();
        let mut out = Vec::new();
        for (name, folder, initial, learning) in [
            ("learned in open_hall, frozen", "frozen", Some(learned.clone()), false),
            ("learned in open_hall, adapting", "adapting", Some(learned.clone()), true),
            ("empty, adapting", "empty", None, true),
        ] {
            let store = match initial {
                Some(a) => SigmaStore::Memory(a),
                None => SigmaStore::memory(&modalities.names())?,
            };
            let test_seed = seed + 1000;
            let testing_phase = vec![Phase { world: building.clone(), navigations: test }];
            let mut s = setup(testing_phase, test_seed, Some(store), dir.join(folder));
            s.progress = false;
            let (records, controller) = if learning { paper::run(s)? } else { paper::run_frozen(s)? };
            let sigma = controller.sigma.automaton();
            AutomatonFile::from_automaton(sigma, &[], control.failure_cost)
                .write(&dir.join(folder).join("automaton.json"))?;
            let ok: Vec<_> = records.iter().filter(|r| r.reached).collect();
            out.push(Variant {
                variant: name.to_string(),
                seed,
                reached: ok.len(),
                navigations: records.len(),
                failures: records.iter().map(|r| r.failures).sum(),
                mean_time_s: ok.iter().map(|r| r.sim_time_s).sum::<f64>() / ok.len().max(1) as f64,
                states_at_end: controller.sigma.automaton().states().len(),
            });
        }
        Ok(out)
    };
    let variants: Vec<Variant> = run_seeds(&seeds, &one)?.into_iter().flatten().collect();
    if c.json {
        println!("{}", to_json(&variants)?);
        return Ok(0);
    }
    println!("portability: learn {learn} navigations in open_hall, then {test} in building");
    println!("| seed | automaton | reached | failures | mean time of successes (s) | states at end |");
    println!("|---|---|---|---|---|---|");
    for v in &variants {
        println!(
            "| {} | {} | {}/{} | {} | {:.1} | {} |",
            v.seed, v.variant, v.reached, v.navigations, v.failures, v.mean_time_s, v.states_at_end
        );
    }
    Ok(0)
}
