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
//! assert!(s.iter().any(|m| m.functions.contains("nd")));
//! ```

pub mod dot;
pub mod index;
pub mod json;
pub mod layered;
pub mod modalities;
pub mod problem;
pub mod rank;
pub mod rate;
mod task;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde_json::{json, Value};

pub use modalities::Synthesis;
pub use task::{RateRequirement, Task};

use index::{CatalogueIndex, NO_PRODUCER};
use modalities::Found;

use crate::actor::Catalogue;
use crate::error::{Error, Result};
use crate::htn::{with_stack, Domain, Flow, Limits, Plan, PlanView, Planner, Problem, Sym};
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

/// Reads plans back as rows of producer ids, and checks their rates.
struct RowReader<'s> {
    index: CatalogueIndex,
    connect_as_prod: Sym,
    /// function / datum id of each problem symbol (`NO_PRODUCER` for none)
    function_of: Vec<u32>,
    datum_of: Vec<u32>,
    required: Vec<(u32, f64)>,
    catalogue: &'s Catalogue,
    rates_required: &'s BTreeMap<String, f64>,
    row: Vec<u32>,
    functions: Vec<u32>,
    rates: Vec<f64>,
}

impl<'s> RowReader<'s> {
    fn new(s: &'s Synthesizer) -> RowReader<'s> {
        let index = CatalogueIndex::new(s.catalogue, Some(s.task));
        let syms = &s.problem.symbols;
        let lookup = |f: &dyn Fn(&str) -> Option<u32>| -> Vec<u32> {
            (0..syms.len() as Sym).map(|y| f(syms.name(y)).unwrap_or(NO_PRODUCER)).collect()
        };
        let function_of = lookup(&|n| index.function_id(n));
        let datum_of = lookup(&|n| index.datum_id(n));
        let required = s.rates.iter().filter_map(|(d, &r)| index.datum_id(d).map(|d| (d, r))).collect();
        let width = index.data.len();
        RowReader {
            index,
            connect_as_prod: s.connect_as_prod,
            function_of,
            datum_of,
            required,
            catalogue: s.catalogue,
            rates_required: &s.rates,
            row: vec![NO_PRODUCER; width],
            functions: Vec::new(),
            rates: Vec::new(),
        }
    }

    /// The id of symbol `y` in `table` (by its name when the search made it).
    fn id(table: &[u32], y: Sym, v: &PlanView, by_name: impl Fn(&str) -> Option<u32>, what: &str) -> Result<u32> {
        let name = v.symbols().name(y);
        table.get(y as usize).copied().filter(|&i| i != NO_PRODUCER).or_else(|| by_name(name)).ok_or_else(|| {
            Error::invalid(format!(
                "a !connect_as_prod step names {name}, which is no {what} of the catalogue: the domain is not a synthesis domain"
            ))
        })
    }

    /// Reads the producer assignment of a plan into `row`, with its
    /// functions and their rates; whether it meets the rate requirements.
    fn read(&mut self, v: &PlanView) -> Result<bool> {
        self.row.fill(NO_PRODUCER);
        for i in 0..v.len() {
            let (name, args) = v.step(i);
            if name != self.connect_as_prod {
                continue;
            }
            let (Some(f), Some(d)) = (args.first().and_then(|a| v.sym(*a)), args.get(1).and_then(|a| v.sym(*a))) else {
                return Err(Error::invalid("a !connect_as_prod step has non-symbol arguments"));
            };
            let ix = &self.index;
            let fid = Self::id(&self.function_of, f, v, |n| ix.function_id(n), "function")?;
            let did = Self::id(&self.datum_of, d, v, |n| ix.datum_id(n), "datum")?;
            let slot = &mut self.row[did as usize];
            if *slot != NO_PRODUCER {
                return Err(Error::invalid(format!(
                    "plan {} gives datum \"{}\" two producers ({}, {}): the domain is not a synthesis domain",
                    i,
                    self.index.data[did as usize],
                    self.index.function_names[*slot as usize],
                    self.index.function_names[fid as usize]
                )));
            }
            *slot = fid;
        }
        self.index.functions_of(&self.row, &mut self.functions);
        rate::effective_rates_of(&self.index, &self.row, &self.functions, &mut self.rates);
        Ok(rate::meets_rates(&self.functions, &self.rates, &self.row, &self.required))
    }

    /// Why the modality last read misses the rate requirements.
    fn rate_reason(&self, m: &SynthModality) -> String {
        rate::check_rates(self.catalogue, &m.producers, self.rates_required).unwrap_or_default()
    }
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

    /// Counts the plans (and the modalities meeting the rate requirements)
    /// without keeping them: memory does not grow with the count.
    pub fn count(&self) -> Result<Count> {
        with_stack(PLANNER_STACK, || {
            let mut planner = Planner::new(self.domain, &self.problem);
            if self.rates.is_empty() {
                let stats = planner.count(&Limits::default())?;
                return Ok(Count { plans: stats.plans, modalities: stats.plans });
            }
            let mut reader = RowReader::new(self);
            let mut ok = 0;
            let mut err = None;
            let stats = planner.run(&Limits::default(), |v| match reader.read(v) {
                Ok(meets) => {
                    ok += meets as u64;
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
            let mut reader = RowReader::new(self);
            let mut out = Synthesis::new(self.task.name.clone(), reader.index.clone());
            // rejected plans: (number, row, functions, rates, plan), named once all are counted
            let mut rejected = Vec::new();
            let mut number = 0u32;
            let mut err = None;
            let stats = planner.run(&Limits::default(), |v| match reader.read(v) {
                Ok(meets) => {
                    number += 1;
                    let plan = keep_plans.then(|| v.to_plan());
                    if meets {
                        let (row, functions, rates) = (&reader.row, &reader.functions, &reader.rates);
                        out.push(Found { number, row, functions, rates, plan });
                    } else {
                        rejected.push((
                            number,
                            reader.row.clone(),
                            reader.functions.clone(),
                            reader.rates.clone(),
                            plan,
                        ));
                    }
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
            out.set_plan_count(number as usize);
            out.stats = stats;
            for (number, row, functions, rates, plan) in rejected {
                let m = modalities::materialize(&reader.index, out.name_of(number), &row, &functions, &rates, plan);
                let reason = reader.rate_reason(&m);
                out.rejected.push(Rejected { modality: m, reason });
            }
            Ok(out)
        })
    }
}
