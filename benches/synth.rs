//! Modality synthesis throughput and memory: `cargo bench --bench synth`.
//!
//! For the outdoor catalogue and for generated layered catalogues, counts
//! every modality with the HTN planner running modalities/synthesis.shop in
//! `--count` mode (plans streamed, none kept), and beside it a baseline in
//! the same run: the same planner collecting every plan's producer
//! assignment before counting (memory growing with the count). The first
//! line of each catalogue is one whole `Synthesizer::count` call (thread,
//! planner set-up and search); the repeated lines reuse one planner. Prints modalities/s and the peak resident memory
//! of each phase (VmHWM, reset between phases through /proc/self/clear_refs).

use std::path::Path;
use std::time::Instant;

use robel::actor::Catalogue;
use robel::htn::{with_stack, Domain, Flow, Limits, Planner, Sym};
use robel::synth::{builtin_domain, layered, Synthesizer, Task};

fn vm_hwm_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Resets the peak RSS to the current RSS (Linux >= 4.0); false if refused.
fn reset_hwm() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

struct Phase {
    modalities: u64,
    secs: f64,
    peak_kib: Option<u64>,
}

fn phase(f: impl FnOnce() -> u64) -> Phase {
    let reset = reset_hwm();
    let t = Instant::now();
    let modalities = f();
    let secs = t.elapsed().as_secs_f64();
    Phase { modalities, secs, peak_kib: if reset { vm_hwm_kib() } else { None } }
}

fn report(label: &str, p: &Phase) {
    let peak = p.peak_kib.map_or("n/a".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
    println!(
        "  {label:<28} {:>10} modalities  {:>9.3} s  {:>12.0} modalities/s  peak RSS {peak}",
        p.modalities,
        p.secs,
        p.modalities as f64 / p.secs
    );
}

/// Counting with one planner: `--count` mode (`Planner::count`: plans
/// counted, never recorded).
fn count_plans(domain: &Domain, s: &Synthesizer, repeat: u32) -> u64 {
    with_stack(256 << 20, || {
        let mut planner = Planner::new(domain, s.problem());
        (0..repeat).map(|_| planner.count(&Limits::default()).expect("search").plans).sum()
    })
}

/// The baseline: the same planner collecting every plan's producer
/// assignment (compact symbol pairs) before counting them.
fn collect_plans(domain: &Domain, s: &Synthesizer, repeat: u32) -> u64 {
    with_stack(256 << 20, || {
        let mut planner = Planner::new(domain, s.problem());
        let prod = s.problem().symbols.get("!connect_as_prod").expect("operator");
        let mut n = 0;
        for _ in 0..repeat {
            let mut all: Vec<Vec<(Sym, Sym)>> = Vec::new();
            planner
                .run(&Limits::default(), |v| {
                    let a = (0..v.len())
                        .map(|i| v.step(i))
                        .filter(|(name, _)| *name == prod)
                        .filter_map(|(_, args)| Some((v.sym(args[1])?, v.sym(args[0])?)))
                        .collect();
                    all.push(a);
                    Flow::Continue
                })
                .expect("search");
            n += all.len() as u64;
        }
        n
    })
}

fn bench(name: &str, domain: &Domain, cat: &Catalogue, task: &Task, repeat: u32, baseline: bool) {
    let s = Synthesizer::new(domain, cat, task).expect("synthesis problem");
    println!("{name}: {} functions", cat.functions.len());
    let whole = phase(|| s.count().expect("count").plans);
    report("Synthesizer::count (x1)", &whole);
    let count = phase(|| count_plans(domain, &s, repeat));
    report(&format!("count (x{repeat})"), &count);
    if baseline {
        let collect = phase(|| collect_plans(domain, &s, repeat));
        report(&format!("collect-all (x{repeat})"), &collect);
    }
}

fn main() {
    // `cargo bench --bench synth -- WORD` runs only the catalogues whose label contains WORD
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let wanted = |label: &str| filter.as_ref().is_none_or(|f| label.contains(f.as_str()));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let domain = builtin_domain().expect("synthesis domain");
    let outdoor = Catalogue::load_dir(&root.join("sm_functions/outdoor")).expect("outdoor catalogue");
    for task_file in ["navigate.toml", "navigate_outdoor.toml"] {
        let task = Task::load(&root.join("modalities/tasks").join(task_file)).expect("task");
        let label = format!("outdoor catalogue, task {task_file}");
        if wanted(&label) {
            bench(&label, &domain, &outdoor, &task, 20_000, true);
        }
    }
    let shapes = [
        layered::Layered { layers: 2, width: 6, producers: 3, needs: 2 },
        layered::Layered { layers: 3, width: 4, producers: 3, needs: 3 },
        layered::Layered { layers: 4, width: 5, producers: 2, needs: 2 },
    ];
    for (i, shape) in shapes.iter().enumerate() {
        let (cat, task) = layered::layered(*shape);
        let label = format!(
            "layered catalogue ({} layers x {} data, {} producers each, {} needs)",
            shape.layers, shape.width, shape.producers, shape.needs
        );
        if wanted(&label) {
            bench(&label, &domain, &cat, &task, 1, i == 1);
        }
    }
}
