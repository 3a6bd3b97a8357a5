//! Modality synthesis throughput and memory (`robel bench synth`, `cargo
//! bench --bench synth`).
//!
//! For the outdoor catalogue and for generated layered catalogues, counts
//! every modality with the HTN planner running `modalities/synthesis.shop`:
//! `Planner::count` (`--count` mode: memoized count, nothing recorded) beside
//! two baselines in the same run, `Planner::count_exhaustive` (the same
//! search visiting every plan, nothing recorded) and, for one catalogue,
//! collect-all (streaming every plan and keeping its producer assignment,
//! memory growing with the count). The first line of each catalogue is one
//! whole `Synthesizer::count` call (thread, planner set-up and search); the
//! repeated lines reuse one planner (the memo is reset at every count).
//! Each phase reports modalities/s and its peak resident memory (VmHWM,
//! reset between phases through /proc/self/clear_refs).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::actor::Catalogue;
use crate::error::Result;
use crate::htn::{with_stack, Domain, Flow, Limits, Planner, SearchStats, Sym};
use crate::rng::Rng;
use crate::synth::{builtin_domain, layered, Synthesizer, Task};

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Only the catalogues whose label contains this.
    pub filter: Option<String>,
    /// Repetitions for the outdoor catalogue (small: one count is microseconds).
    pub outdoor_repeat: u32,
    /// Run the exhaustive baseline only up to this many modalities.
    pub exhaustive_max: u64,
    /// Also the large layered catalogue ([`LARGE`], about 10^11 modalities).
    pub large: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { filter: None, outdoor_repeat: 20_000, exhaustive_max: 5_000_000, large: false }
    }
}

/// One measured phase.
#[derive(Debug, Clone, Serialize)]
pub struct Phase {
    pub label: String,
    pub modalities: u64,
    pub seconds: f64,
    pub per_second: f64,
    /// peak resident memory of the phase, KiB (None where /proc refuses the reset)
    pub peak_rss_kib: Option<u64>,
    /// reductions of the last repetition
    pub reductions: u64,
    pub memo_hits: u64,
    /// bytes held by the count memo after the last repetition
    pub memo_bytes: usize,
}

/// One catalogue's phases.
#[derive(Debug, Clone, Serialize)]
pub struct CatalogueResult {
    pub label: String,
    pub functions: usize,
    pub phases: Vec<Phase>,
}

fn vm_hwm_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Resets the peak RSS to the current RSS (Linux >= 4.0); false if refused.
fn reset_hwm() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

struct Run {
    modalities: u64,
    last: SearchStats,
    memo_bytes: usize,
}

fn phase(label: String, f: impl FnOnce() -> Result<Run>) -> Result<Phase> {
    let reset = reset_hwm();
    let t = Instant::now();
    let r = f()?;
    let seconds = t.elapsed().as_secs_f64();
    Ok(Phase {
        label,
        modalities: r.modalities,
        seconds,
        per_second: r.modalities as f64 / seconds.max(1e-12),
        peak_rss_kib: if reset { vm_hwm_kib() } else { None },
        reductions: r.last.reductions,
        memo_hits: r.last.memo_hits,
        memo_bytes: r.memo_bytes,
    })
}

const STACK: usize = 256 << 20;

/// `repeat` counts with one planner, memoized or exhaustive.
fn count_plans(domain: &Domain, s: &Synthesizer, repeat: u32, memo: bool) -> Result<Run> {
    with_stack(STACK, || {
        let mut planner = Planner::new(domain, s.problem());
        let mut run = Run { modalities: 0, last: SearchStats::default(), memo_bytes: 0 };
        for _ in 0..repeat {
            let st =
                if memo { planner.count(&Limits::default())? } else { planner.count_exhaustive(&Limits::default())? };
            run.modalities += st.plans;
            run.last = st;
        }
        run.memo_bytes = planner.memo_bytes();
        Ok(run)
    })
}

/// The collect-all baseline: every plan's producer assignment (compact
/// symbol pairs) kept before counting them.
fn collect_plans(domain: &Domain, s: &Synthesizer, repeat: u32) -> Result<Run> {
    with_stack(STACK, || {
        let mut planner = Planner::new(domain, s.problem());
        let prod = s.problem().symbols.get("!connect_as_prod");
        let mut run = Run { modalities: 0, last: SearchStats::default(), memo_bytes: 0 };
        for _ in 0..repeat {
            let mut all: Vec<Vec<(Sym, Sym)>> = Vec::new();
            run.last = planner.run(&Limits::default(), |v| {
                let a = (0..v.len())
                    .map(|i| v.step(i))
                    .filter(|(name, _)| Some(*name) == prod)
                    .filter_map(|(_, args)| Some((v.sym(args[1])?, v.sym(args[0])?)))
                    .collect();
                all.push(a);
                Flow::Continue
            })?;
            run.modalities += all.len() as u64;
        }
        Ok(run)
    })
}

/// What `robel synth --json` does after loading: every modality
/// synthesized, ranked, and the document written (to nowhere).
fn synthesize_rank_json(s: &Synthesizer, task: &Task) -> Result<Run> {
    let syn = s.synthesize(false)?;
    let ranking = syn.rank(&task.targets);
    syn.write_json(Some(&ranking), Default::default(), &mut std::io::sink())?;
    Ok(Run { modalities: syn.len() as u64, last: syn.stats, memo_bytes: 0 })
}

/// The phases of one catalogue and task.
pub fn bench_catalogue(
    label: &str,
    domain: &Domain,
    cat: &Catalogue,
    task: &Task,
    repeat: u32,
    opts: &Options,
    collect: bool,
) -> Result<CatalogueResult> {
    let s = Synthesizer::new(domain, cat, task)?;
    let mut phases = Vec::new();
    phases.push(phase("Synthesizer::count (x1)".into(), || {
        let c = s.count()?;
        Ok(Run { modalities: c.plans, last: SearchStats::default(), memo_bytes: 0 })
    })?);
    let counted = phase(format!("count (x{repeat})"), || count_plans(domain, &s, repeat, true))?;
    let modalities = counted.modalities / repeat.max(1) as u64;
    phases.push(counted);
    if modalities <= opts.exhaustive_max {
        phases.push(phase(format!("count_exhaustive (x{repeat})"), || count_plans(domain, &s, repeat, false))?);
    }
    if collect && modalities <= opts.exhaustive_max {
        phases.push(phase(format!("collect-all (x{repeat})"), || collect_plans(domain, &s, repeat))?);
    }
    if task.cpu_budget.is_some() && modalities <= opts.exhaustive_max {
        phases.push(phase("synthesize + rank + json (x1)".into(), || synthesize_rank_json(&s, task))?);
    }
    Ok(CatalogueResult { label: label.to_string(), functions: cat.functions.len(), phases })
}

/// The layered catalogues measured (the second has 3^12 = 531441 modalities).
pub const SHAPES: [layered::Layered; 3] = [
    layered::Layered { layers: 2, width: 6, producers: 3, needs: 2 },
    layered::Layered { layers: 3, width: 4, producers: 3, needs: 3 },
    layered::Layered { layers: 4, width: 5, producers: 2, needs: 2 },
];

/// The CPU budget of the resource-constrained catalogue (`SHAPES[1]` with
/// producer k of a datum using k + 1 hundredths of a core): 302,615 of its
/// 531,441 modalities fit.
pub const CPU_BUDGET: f64 = 0.25;

/// The random CPU shares of the second resource-constrained catalogue
/// (each function 0.005 to 0.05 core, drawn from this seed) and its budget.
pub const RANDOM_CPU_SEED: u64 = 7;
pub const RANDOM_CPU_BUDGET: f64 = 0.35;

/// A layered catalogue of 140,593,324,941 modalities (a minute or more).
pub const LARGE: layered::Layered = layered::Layered { layers: 4, width: 6, producers: 3, needs: 2 };

/// How a layered catalogue is named in the report.
fn shape_label(shape: &layered::Layered) -> String {
    format!(
        "layered catalogue ({} layers x {} data, {} producers each, {} needs)",
        shape.layers, shape.width, shape.producers, shape.needs
    )
}

/// One line of text per catalogue and phase.
pub fn format_phase(p: &Phase) -> String {
    let peak = p.peak_rss_kib.map_or("n/a".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
    format!(
        "  {:<28} {:>14} modalities {:>9.4} s {:>15.0} modalities/s  peak RSS {peak:>9}  reductions {} memo hits {} memo {:.1} KiB",
        p.label,
        p.modalities,
        p.seconds,
        p.per_second,
        p.reductions,
        p.memo_hits,
        p.memo_bytes as f64 / 1024.0
    )
}

/// Runs the benchmark from the repository root `root`, handing each line
/// of text to `line` as it is measured.
pub fn run(root: &Path, opts: &Options, line: &mut dyn FnMut(String)) -> Result<Vec<CatalogueResult>> {
    let wanted = |label: &str| opts.filter.as_ref().is_none_or(|f| label.contains(f.as_str()));
    let domain = builtin_domain()?;
    let mut out = Vec::new();
    let mut report = |r: CatalogueResult, line: &mut dyn FnMut(String)| {
        line(format!("{}: {} functions", r.label, r.functions));
        for p in &r.phases {
            line(format_phase(p));
        }
        out.push(r);
    };
    let outdoor = Catalogue::load_dir(&root.join("sm_functions/outdoor"))?;
    for task_file in ["navigate.toml", "navigate_outdoor.toml"] {
        let task = Task::load(&root.join("modalities/tasks").join(task_file))?;
        let label = format!("outdoor catalogue, task {task_file}");
        if wanted(&label) {
            report(bench_catalogue(&label, &domain, &outdoor, &task, opts.outdoor_repeat, opts, true)?, line);
        }
    }
    let large = opts.large.then_some(LARGE);
    for (i, shape) in SHAPES.iter().chain(large.iter()).enumerate() {
        let (cat, task) = layered::layered(*shape);
        let label = shape_label(shape);
        if wanted(&label) {
            report(bench_catalogue(&label, &domain, &cat, &task, 1, opts, i == 1)?, line);
        }
    }
    // resource-constrained: the second shape under a CPU budget, so that
    // the CPU used so far is part of every search node's state
    let shape = SHAPES[1];
    let (mut cat, mut task) = layered::layered(shape);
    for f in cat.functions.values_mut() {
        // f{layer}_{j}_{k}: producer k uses k + 1 hundredths of a core
        if let Some(k) = f.name.rsplit('_').next().and_then(|k| k.parse::<f64>().ok()) {
            f.resources.cpu = 0.01 * (k + 1.0);
        }
    }
    task.cpu_budget = Some(CPU_BUDGET);
    let label = format!("{}, cpu budget {CPU_BUDGET}", shape_label(&shape));
    if wanted(&label) {
        report(bench_catalogue(&label, &domain, &cat, &task, 1, opts, false)?, line);
    }
    // the same shape with CPU shares drawn at random: the sums of CPU used
    // so far hardly repeat, which is what defeats the memo
    let (mut cat, mut task) = layered::layered(shape);
    let mut rng = Rng::new(RANDOM_CPU_SEED, 0);
    for f in cat.functions.values_mut() {
        f.resources.cpu = (rng.range(0.005, 0.05) * 1000.0).round() / 1000.0;
    }
    task.cpu_budget = Some(RANDOM_CPU_BUDGET);
    let label = format!("{}, random cpu, cpu budget {RANDOM_CPU_BUDGET}", shape_label(&shape));
    if wanted(&label) {
        report(bench_catalogue(&label, &domain, &cat, &task, 1, opts, false)?, line);
    }
    Ok(out)
}
