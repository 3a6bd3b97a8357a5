//! The paper's figures from an experiment's records: Fig. 5 (size of Σ per
//! navigation), Fig. 6 (share of M1 among the policy's choices per
//! navigation) and the failures of each modality per phase.

use std::path::Path;

use super::chart::{bar_chart_svg, write, LineChart, Series};
use super::paper::{policy_share, NavRecord};
use crate::error::Result;

fn phase_markers(records: &[NavRecord]) -> Vec<(f64, String)> {
    let mut markers = Vec::new();
    for w in records.windows(2) {
        if w[1].phase != w[0].phase {
            markers.push((w[0].n as f64 + 0.5, format!("phase {}", w[1].phase)));
        }
    }
    markers
}

/// Writes `fig5_graph_size.svg`, `fig6_m1_share.svg` and `failures_per_phase.svg` into `dir`.
pub fn write_all(dir: &Path, records: &[NavRecord], title: &str) -> Result<()> {
    let fig5 = LineChart {
        title: format!("Fig. 5 — size of the control automaton ({title})"),
        x_label: "navigation".into(),
        y_label: "count".into(),
        series: vec![
            Series {
                label: "states".into(),
                colour: "#1d3557",
                points: records.iter().map(|r| (r.n as f64, Some(r.states as f64))).collect(),
            },
            Series {
                label: "transitions".into(),
                colour: "#e63946",
                points: records.iter().map(|r| (r.n as f64, Some(r.transitions as f64))).collect(),
            },
        ],
        markers: phase_markers(records),
        y_range: None,
    };
    write(&dir.join("fig5_graph_size.svg"), &fig5.to_svg())?;
    let high_clutter_m2 = |r: &NavRecord| {
        let total: u32 = r.policy_choices_high_clutter.values().sum();
        (total > 0).then(|| *r.policy_choices_high_clutter.get("M2").unwrap_or(&0) as f64 * 100.0 / total as f64)
    };
    let fig6 = LineChart {
        title: format!("Fig. 6 — choices of π per navigation ({title})"),
        x_label: "navigation".into(),
        y_label: "% of π's choices".into(),
        series: vec![
            Series {
                label: "M1 (all states)".into(),
                colour: "#2a9d8f",
                points: records.iter().map(|r| (r.n as f64, policy_share(r, "M1").map(|s| 100.0 * s))).collect(),
            },
            Series {
                label: "M2 (high clutter)".into(),
                colour: "#f4a261",
                points: records.iter().map(|r| (r.n as f64, high_clutter_m2(r))).collect(),
            },
        ],
        markers: phase_markers(records),
        y_range: Some((0.0, 105.0)),
    };
    write(&dir.join("fig6_m1_share.svg"), &fig6.to_svg())?;
    let phases = records.iter().map(|r| r.phase).max().unwrap_or(0);
    let mut bars = Vec::new();
    for p in 1..=phases {
        for m in ["M1", "M2"] {
            let n: u32 =
                records.iter().filter(|r| r.phase == p).map(|r| *r.failures_by_modality.get(m).unwrap_or(&0)).sum();
            bars.push((format!("phase {p} {m}"), n as f64));
        }
    }
    write(
        &dir.join("failures_per_phase.svg"),
        &bar_chart_svg(&format!("Failures per phase ({title})"), "failures", &bars),
    )
}
