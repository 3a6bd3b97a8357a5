//! Graphviz export: the HTN decomposition of a modality's plan (the paper's
//! Fig. 2) and its data-flow graph, functions as boxes and data as ellipses
//! (Fig. 3 and 4).

use std::fmt::Write;

use super::SynthModality;
use crate::actor::Catalogue;
use crate::htn::Plan;

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

fn quote(s: &str) -> String {
    format!("\"{}\"", esc(s))
}

/// The decomposition tree of `plan` as a DOT digraph.
pub fn htn_dot(name: &str, plan: &Plan) -> String {
    let mut s =
        format!("digraph {} {{\n  rankdir=TB;\n  node [fontname=\"Helvetica\"];\n", quote(&format!("{name}_htn")));
    for (i, n) in plan.tree.iter().enumerate() {
        let shape = if n.method.is_some() { "ellipse" } else { "box" };
        let label = match &n.method {
            Some((_, branch)) if !branch.starts_with("branch") => {
                format!("{}\\n[{}]", esc(&n.task.to_string()), esc(branch))
            }
            _ => esc(&n.task.to_string()),
        };
        let _ = writeln!(s, "  n{i} [shape={shape}, label=\"{label}\"];");
        if let Some(p) = n.parent {
            let _ = writeln!(s, "  n{p} -> n{i};");
        }
    }
    s.push_str("}\n");
    s
}

/// The data flow of a modality: available data, data and functions; an edge
/// from each producer to its datum and from each datum to its consumers.
pub fn dataflow_dot(m: &SynthModality, catalogue: &Catalogue, available: &[String]) -> String {
    let mut s = format!(
        "digraph {} {{\n  rankdir=LR;\n  node [fontname=\"Helvetica\"];\n",
        quote(&format!("{}_dataflow", m.name))
    );
    let mut data: Vec<&str> = m.producers.keys().map(String::as_str).collect();
    for f in &m.functions {
        if let Some(man) = catalogue.get(f) {
            data.extend(man.needs.iter().map(String::as_str));
        }
    }
    data.sort_unstable();
    data.dedup();
    for d in &data {
        let style = if available.iter().any(|a| a == d) { ", style=dashed" } else { "" };
        let _ = writeln!(s, "  {} [shape=ellipse{style}];", quote(d));
    }
    for f in &m.functions {
        let rate = m.rates.get(f).map_or(String::new(), |r| format!("\\n{}", super::rate::hz(*r)));
        let _ = writeln!(s, "  {} [shape=box, style=bold, label=\"{}{rate}\"];", quote(&format!("f:{f}")), esc(f));
    }
    for (d, f) in &m.producers {
        let _ = writeln!(s, "  {} -> {};", quote(&format!("f:{f}")), quote(d));
    }
    for f in &m.functions {
        if let Some(man) = catalogue.get(f) {
            for d in &man.needs {
                let _ = writeln!(s, "  {} -> {};", quote(d), quote(&format!("f:{f}")));
            }
        }
    }
    s.push_str("}\n");
    s
}
