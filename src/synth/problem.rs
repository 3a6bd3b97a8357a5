//! The planning problem of a synthesis: the manifests' data-flow model and
//! the task as initial facts of `modalities/synthesis.shop`, and the single
//! task `(synthesize)`.

use std::collections::BTreeSet;

use super::task::Task;
use crate::actor::Catalogue;
use crate::error::Result;
use crate::htn::{Atom, Domain, Problem, Term};

/// CPU shares are given to the planner as integer micro-cores, so sums are
/// exact and do not depend on the order the planner adds them in.
pub fn micro_cores(cores: f64) -> f64 {
    (cores * 1e6).round()
}

fn syms(items: impl IntoIterator<Item = impl Into<String>>) -> Term {
    Term::list(items.into_iter().map(|s| Term::Sym(s.into())).collect())
}

/// The budget (micro-cores) of a task without `cpu_budget`.
pub const UNLIMITED: f64 = 1e15;

/// The initial facts describing `catalogue` and `task`.
pub fn facts(catalogue: &Catalogue, task: &Task) -> Vec<Atom> {
    let mut out = Vec::new();
    for m in catalogue.functions.values() {
        let f = || Term::sym(&m.name);
        out.push(Atom::new("function", vec![f()]));
        for d in &m.produces {
            out.push(Atom::new("produces", vec![f(), Term::sym(d)]));
        }
        out.push(Atom::new("needs", vec![f(), syms(m.needs.iter().cloned())]));
        let devices: BTreeSet<&String> = m.resources.devices.iter().collect();
        for v in devices {
            out.push(Atom::new("device", vec![f(), Term::sym(v)]));
        }
        out.push(Atom::new("cpu", vec![f(), Term::Num(micro_cores(m.resources.cpu))]));
    }
    for d in &task.available {
        out.push(Atom::new("available", vec![Term::sym(d)]));
    }
    out.push(Atom::new("targets", vec![syms(task.targets.iter().cloned())]));
    let budget = task.cpu_budget.map_or(UNLIMITED, micro_cores);
    out.push(Atom::new("cpu_budget", vec![Term::Num(budget)]));
    out.push(Atom::new("cpu_used", vec![Term::Num(0.0)]));
    out
}

/// The synthesis problem for `domain` (which must define `synthesize`).
pub fn problem(domain: &Domain, catalogue: &Catalogue, task: &Task) -> Result<Problem> {
    domain.problem_from(
        &format!("synthesize_{}", task.name),
        &facts(catalogue, task),
        &[Atom::new("synthesize", vec![])],
    )
}

/// The facts as a SHOP `defproblem` (for `robel htn plan` and inspection).
pub fn problem_text(domain_name: &str, catalogue: &Catalogue, task: &Task) -> String {
    let mut s = format!("(defproblem synthesize_{} {domain_name}\n  (", task.name);
    for (i, a) in facts(catalogue, task).iter().enumerate() {
        if i > 0 {
            s.push_str("\n   ");
        }
        s.push_str(&a.to_string());
    }
    s.push_str(")\n  ((synthesize)))\n");
    s
}
