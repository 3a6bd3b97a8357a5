//! `robel synth`: every consistent modality of a task from the sm-function
//! manifests, by the HTN planner running `modalities/synthesis.shop`.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use serde_json::json;

use crate::actor::Catalogue;
use crate::error::{Error, Result};
use crate::htn::Domain;
use crate::shipped::locate;
use crate::synth::{builtin_domain, dot, rate, Synthesizer, Task};

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Folder of sm-function manifests (*.toml).
    #[arg(long, default_value = "sm_functions")]
    pub sm_dir: PathBuf,
    /// The task file.
    #[arg(long, default_value = "modalities/tasks/navigate.toml")]
    pub task: PathBuf,
    /// The synthesis domain (default: modalities/synthesis.shop if present, else the built-in copy).
    #[arg(long)]
    pub domain: Option<PathBuf>,
    /// Print {"task", "count", "modalities": [...]}.
    #[arg(long)]
    pub json: bool,
    /// Only count the modalities (memoized planner count: memory does not grow with the count).
    #[arg(long)]
    pub count: bool,
    /// Save each modality as DIR/<name>.toml, in the handwritten format.
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// Write DIR/<name>.htn.dot (decomposition) and DIR/<name>.dataflow.dot.
    #[arg(long)]
    pub dot: Option<PathBuf>,
    /// Report the plans rejected by the task's rate requirements, and why.
    #[arg(long)]
    pub explain: bool,
    /// Propose K modalities that together use the most distinct functions.
    #[arg(long)]
    pub select: Option<usize>,
}

/// The synthesis domain; every task it uses must be defined.
fn load_domain(path: Option<&Path>) -> Result<Domain> {
    let default = locate(Path::new("modalities/synthesis.shop"));
    let file = path.or(default.is_file().then_some(default.as_path()));
    let domain = match file {
        Some(p) => Domain::load(p)?,
        None => builtin_domain()?,
    };
    match (domain.warnings.first(), file) {
        (Some(w), Some(p)) => Err(Error::file(p, w.clone())),
        (Some(w), None) => Err(Error::invalid(format!("built-in synthesis domain: {w}"))),
        (None, _) => Ok(domain),
    }
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create directory: {e}")))
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

pub fn run(a: SynthArgs) -> Result<i32> {
    let catalogue = Catalogue::load_dir(&locate(&a.sm_dir))?;
    let task = Task::load(&locate(&a.task))?;
    let domain = load_domain(a.domain.as_deref())?;
    let synth = Synthesizer::new(&domain, &catalogue, &task)?;
    if a.count {
        let start = std::time::Instant::now();
        let c = synth.count()?;
        let secs = start.elapsed().as_secs_f64();
        if a.json {
            println!("{}", json!({"task": task.name, "count": c.modalities, "plans": c.plans, "seconds": secs}));
        } else {
            println!("{}", c.modalities);
            if c.plans != c.modalities {
                eprintln!("{} plan(s), {} rejected by the rate requirements", c.plans, c.plans - c.modalities);
            }
            eprintln!("{:.0} modalities/s ({secs:.3} s)", c.plans as f64 / secs.max(1e-9));
        }
        return Ok(0);
    }
    let s = synth.synthesize(a.dot.is_some())?;
    let ranking = s.rank(&task.targets);
    if let Some(dir) = &a.write {
        create_dir(dir)?;
        for m in s.iter() {
            m.to_modality(&task.name).save(&dir.join(format!("{}.toml", m.name)))?;
        }
    }
    if let Some(dir) = &a.dot {
        create_dir(dir)?;
        for m in s.iter() {
            if let Some(plan) = &m.plan {
                write(&dir.join(format!("{}.htn.dot", m.name)), &dot::htn_dot(&m.name, plan))?;
            }
            write(&dir.join(format!("{}.dataflow.dot", m.name)), &dot::dataflow_dot(&m, &catalogue, &task.available))?;
        }
    }
    let selected = a.select.map(|k| s.select(&ranking, k));
    if a.json {
        let mut extra = std::collections::BTreeMap::new();
        if let Some(sel) = &selected {
            extra.insert("selected", json!(sel.iter().map(|&i| s.name(i)).collect::<Vec<_>>()));
        }
        if a.explain {
            extra.insert(
                "rejected",
                json!(s
                    .rejected
                    .iter()
                    .map(|r| json!({"modality": r.modality.to_json(), "reason": r.reason}))
                    .collect::<Vec<_>>()),
            );
        }
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        s.write_json(Some(&ranking), extra, &mut out)
            .and_then(|_| std::io::Write::flush(&mut out))
            .map_err(|e| Error::invalid(format!("cannot write the JSON: {e}")))?;
        return Ok(0);
    }
    println!("task {}: {} modalities ({} plans)", task.name, s.len(), s.stats.plans);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for r in &ranking {
        let i = r.index;
        let dominated = r.dominated_by.map_or(String::new(), |d| format!("  (dominated by {})", s.name(d)));
        let fs: Vec<&str> = s.function_names(i).collect();
        writeln!(out, "  #{:<4} {}  cpu {:.2}  {}{dominated}", r.position, s.name(i), s.cpu(i), fs.join(" "))
            .map_err(|e| Error::invalid(format!("cannot write: {e}")))?;
    }
    drop(out);
    if let Some(sel) = selected {
        let names: Vec<String> = sel.iter().map(|&i| s.name(i)).collect();
        let covered: std::collections::BTreeSet<&str> = sel.iter().flat_map(|&i| s.function_names(i)).collect();
        println!(
            "selected {}: {} ({} of {} functions)",
            names.len(),
            names.join(" "),
            covered.len(),
            catalogue.functions.len()
        );
    }
    if !s.rejected.is_empty() {
        println!(
            "{} plan(s) rejected by the rate requirements{}",
            s.rejected.len(),
            if a.explain { ":" } else { " (--explain)" }
        );
    }
    if a.explain {
        for r in &s.rejected {
            let fs: Vec<&str> = r.modality.functions.iter().map(String::as_str).collect();
            println!("  {} [{}]: {}", r.modality.name, fs.join(" "), r.reason);
        }
        for (d, need) in task.rate_requirements() {
            println!("required: {d} at least {}", rate::hz(need));
        }
    }
    Ok(0)
}
