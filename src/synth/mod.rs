//! Modality synthesis: sm-function manifests + a task -> the planning
//! problem of `modalities/synthesis.shop` -> every plan the HTN planner
//! finds -> one modality each.
//!
//! The synthesis logic is the domain file: this module only writes the
//! initial state ([`problem`]), reads each plan's `!connect_as_prod` steps
//! back as the modality's producer assignment, and applies what the domain
//! does not model: the rate requirements of the task ([`rate`]). It then
//! ranks the modalities and proposes a covering subset ([`rank`]) and exports
//! Graphviz ([`dot`]).
//!
//! ```
//! use robel::synth::{builtin_domain, Synthesizer, Task};
//! use robel::actor::Catalogue;
//! use std::path::Path;
//! let root = Path::new(env!("CARGO_MANIFEST_DIR"));
//! let cat = Catalogue::load_dir(&root.join("sm_functions")).unwrap();
//! let task = Task::load(&root.join("modalities/tasks/navigate.toml")).unwrap();
//! let domain = builtin_domain().unwrap();
//! let s = Synthesizer::new(&domain, &cat, &task).unwrap().synthesize(false).unwrap();
//! assert!(s.modalities.iter().any(|m| m.functions.contains("nd")));
//! ```

pub mod dot;
pub mod layered;
pub mod problem;
pub mod rank;
pub mod rate;
mod task;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde_json::{json, Value};

pub use task::{RateRequirement, Task};

use crate::actor::Catalogue;
use crate::error::{Error, Result};
use crate::htn::{with_stack, Domain, Flow, Limits, Plan, PlanView, Planner, Problem, SearchStats, Sym};
use crate::modality::Modality;

/// The synthesis domain shipped with robel (the text of `modalities/synthesis.shop`).
pub const BUILTIN_DOMAIN: &str = include_str!("../../modalities/synthesis.shop");

/// The shipped synthesis domain, compiled.
pub fn builtin_domain() -> Result<Domain> {
    Domain::parse(Path::new("modalities/synthesis.shop"), BUILTIN_DOMAIN)
}

/// Stack for the planner thread: the search recurses once per reduction.
const PLANNER_STACK: usize = 256 << 20;

/// One synthesized modality.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthModality {
    pub name: String,
    /// datum -> the function producing it
    pub producers: BTreeMap<String, String>,
    pub functions: BTreeSet<String>,
    /// cores
    pub cpu: f64,
    pub devices: BTreeSet<String>,
    /// effective rate of each function (Hz; infinite: on demand)
    pub rates: BTreeMap<String, f64>,
    /// the plan (with its decomposition tree) when kept
    pub plan: Option<Plan>,
}

impl SynthModality {
    fn new(name: String, producers: BTreeMap<String, String>, catalogue: &Catalogue, plan: Option<Plan>) -> Self {
        let functions: BTreeSet<String> = producers.values().cloned().collect();
        let manifests = || functions.iter().filter_map(|f| catalogue.get(f));
        let cpu = manifests().map(|m| m.resources.cpu).sum();
        let devices = manifests().flat_map(|m| m.resources.devices.iter().cloned()).collect();
        let rates = rate::effective_rates(catalogue, &producers);
        SynthModality { name, producers, functions, cpu, devices, rates, plan }
    }

    /// The modality in the handwritten format (no parameters: each
    /// function's defaults).
    pub fn to_modality(&self, task: &str) -> Modality {
        let list: Vec<&str> = self.functions.iter().map(String::as_str).collect();
        Modality {
            name: self.name.clone(),
            task: task.to_string(),
            description: format!("Synthesized: {}.", list.join(", ")),
            producers: self.producers.clone(),
            parameters: BTreeMap::new(),
        }
    }

    /// The rate of the producer of `datum`.
    pub fn datum_rate(&self, datum: &str) -> Option<f64> {
        self.producers.get(datum).and_then(|f| self.rates.get(f)).copied()
    }

    pub fn to_json(&self) -> Value {
        let rates: BTreeMap<&String, Value> =
            self.rates.iter().map(|(f, r)| (f, if r.is_finite() { json!(r) } else { json!("on_demand") })).collect();
        json!({
            "name": self.name,
            "functions": self.functions,
            "producers": self.producers,
            "cpu": (self.cpu * 1e6).round() / 1e6,
            "devices": self.devices,
            "rates_hz": rates,
        })
    }
}

/// A plan whose modality the task rejects, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    pub modality: SynthModality,
    pub reason: String,
}

/// Every modality of a task.
#[derive(Debug, Clone)]
pub struct Synthesis {
    pub task: String,
    pub modalities: Vec<SynthModality>,
    pub rejected: Vec<Rejected>,
    pub stats: SearchStats,
}

impl Synthesis {
    /// The object of `robel synth --json`.
    pub fn to_json(&self, ranking: Option<&[rank::Rank]>) -> Value {
        let mut ms: Vec<Value> = self.modalities.iter().map(SynthModality::to_json).collect();
        if let Some(rk) = ranking {
            for r in rk {
                ms[r.index]["rank"] = json!(r.position);
                ms[r.index]["dominated_by"] = r.dominated_by.map_or(Value::Null, |d| json!(self.modalities[d].name));
            }
        }
        json!({"task": self.task, "count": self.modalities.len(), "modalities": ms})
    }

    /// Writes the text of `serde_json::to_string_pretty(&self.to_json(..))`
    /// with the `extra` fields added, one modality at a time: the whole
    /// document is never held in memory.
    pub fn write_json(
        &self,
        ranking: Option<&[rank::Rank]>,
        extra: BTreeMap<&str, Value>,
        w: &mut dyn std::io::Write,
    ) -> std::io::Result<()> {
        let mut fields: BTreeMap<&str, Option<Value>> = extra.into_iter().map(|(k, v)| (k, Some(v))).collect();
        fields.insert("count", Some(json!(self.modalities.len())));
        fields.insert("task", Some(json!(self.task)));
        fields.insert("modalities", None);
        let mut rank_of = vec![None; self.modalities.len()];
        for r in ranking.unwrap_or(&[]) {
            rank_of[r.index] = Some(r);
        }
        write!(w, "{{")?;
        for (i, (key, value)) in fields.iter().enumerate() {
            write!(w, "{}\n  {}: ", if i > 0 { "," } else { "" }, json!(key))?;
            if let Some(v) = value {
                write_indented(w, &serde_json::to_string_pretty(v)?, "  ")?;
                continue;
            }
            if self.modalities.is_empty() {
                write!(w, "[]")?;
                continue;
            }
            write!(w, "[")?;
            for (j, m) in self.modalities.iter().enumerate() {
                let mut v = m.to_json();
                if let Some(r) = rank_of[j] {
                    v["rank"] = json!(r.position);
                    v["dominated_by"] = r.dominated_by.map_or(Value::Null, |d| json!(self.modalities[d].name));
                }
                write!(w, "{}\n    ", if j > 0 { "," } else { "" })?;
                write_indented(w, &serde_json::to_string_pretty(&v)?, "    ")?;
            }
            write!(w, "\n  ]")?;
        }
        writeln!(w, "\n}}")
    }
}

/// `text` with every line after the first indented.
fn write_indented(w: &mut dyn std::io::Write, text: &str, indent: &str) -> std::io::Result<()> {
    for (i, line) in text.lines().enumerate() {
        if i > 0 {
            write!(w, "\n{indent}")?;
        }
        write!(w, "{line}")?;
    }
    Ok(())
}

/// Plan and modality counts of a `--count` run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Count {
    /// plans the planner produced
    pub plans: u64,
    /// modalities that also meet the task's rate requirements
    pub modalities: u64,
}

/// Synthesis of one task from one catalogue with one domain.
pub struct Synthesizer<'a> {
    domain: &'a Domain,
    catalogue: &'a Catalogue,
    task: &'a Task,
    problem: Problem,
    rates: BTreeMap<String, f64>,
    connect_as_prod: Sym,
}

impl<'a> Synthesizer<'a> {
    /// Checks the catalogue against the task (a datum nothing produces is
    /// named) and builds the planning problem.
    pub fn new(domain: &'a Domain, catalogue: &'a Catalogue, task: &'a Task) -> Result<Self> {
        task.check(catalogue)?;
        let problem = problem::problem(domain, catalogue, task)?;
        let connect_as_prod = problem.symbols.get("!connect_as_prod").ok_or_else(|| {
            Error::invalid(format!("synthesis domain \"{}\" has no operator !connect_as_prod", domain.name))
        })?;
        Ok(Synthesizer { domain, catalogue, task, problem, rates: task.rate_requirements(), connect_as_prod })
    }

    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The producer assignment a plan stands for.
    fn assignment(&self, v: &PlanView) -> Result<BTreeMap<String, String>> {
        let syms = v.symbols();
        let mut out = BTreeMap::new();
        for i in 0..v.len() {
            let (name, args) = v.step(i);
            if name != self.connect_as_prod {
                continue;
            }
            let (Some(f), Some(d)) = (args.first().and_then(|a| v.sym(*a)), args.get(1).and_then(|a| v.sym(*a))) else {
                return Err(Error::invalid("a !connect_as_prod step has non-symbol arguments"));
            };
            if let Some(other) = out.insert(syms.name(d).to_string(), syms.name(f).to_string()) {
                return Err(Error::invalid(format!(
                    "plan {} gives datum \"{}\" two producers ({other}, {}): the domain is not a synthesis domain",
                    i,
                    syms.name(d),
                    syms.name(f)
                )));
            }
        }
        Ok(out)
    }

    /// Counts the plans (and the modalities meeting the rate requirements)
    /// without keeping them: memory does not grow with the count.
    pub fn count(&self) -> Result<Count> {
        with_stack(PLANNER_STACK, || {
            let mut planner = Planner::new(self.domain, &self.problem);
            if self.rates.is_empty() {
                let stats = planner.count(&Limits::default())?;
                return Ok(Count { plans: stats.plans, modalities: stats.plans });
            }
            let mut ok = 0;
            let mut err = None;
            let stats = planner.run(&Limits::default(), |v| match self.assignment(v) {
                Ok(a) => {
                    if rate::check_rates(self.catalogue, &a, &self.rates).is_none() {
                        ok += 1;
                    }
                    Flow::Continue
                }
                Err(e) => {
                    err = Some(e);
                    Flow::Stop
                }
            })?;
            match err {
                Some(e) => Err(e),
                None => Ok(Count { plans: stats.plans, modalities: ok }),
            }
        })
    }

    /// Every modality, in the planner's order, named `<task>_s<n>`; plans
    /// failing the rate requirements are returned as rejected with the reason.
    pub fn synthesize(&self, keep_plans: bool) -> Result<Synthesis> {
        with_stack(PLANNER_STACK, || {
            let mut planner = Planner::new(self.domain, &self.problem);
            let mut found: Vec<(BTreeMap<String, String>, Option<Plan>)> = Vec::new();
            let mut err = None;
            let stats = planner.run(&Limits::default(), |v| match self.assignment(v) {
                Ok(a) => {
                    found.push((a, keep_plans.then(|| v.to_plan())));
                    Flow::Continue
                }
                Err(e) => {
                    err = Some(e);
                    Flow::Stop
                }
            })?;
            if let Some(e) = err {
                return Err(e);
            }
            let width = found.len().to_string().len();
            let (mut modalities, mut rejected) = (Vec::new(), Vec::new());
            for (i, (a, plan)) in found.into_iter().enumerate() {
                let name = format!("{}_s{:0width$}", self.task.name, i + 1);
                let reason = rate::check_rates(self.catalogue, &a, &self.rates);
                let m = SynthModality::new(name, a, self.catalogue, plan);
                match reason {
                    None => modalities.push(m),
                    Some(reason) => rejected.push(Rejected { modality: m, reason }),
                }
            }
            Ok(Synthesis { task: self.task.name.clone(), modalities, rejected, stats })
        })
    }
}
