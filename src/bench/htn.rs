//! HTN planner speed on SHOP3's example domains (`robel bench htn`): per
//! problem, the time to the first plan (median of repeated runs, planner
//! set-up included) and the time to enumerate every plan where there are
//! at most `all_max` of them (else "more than all_max"). A search that
//! stops with an error (UM-Translog's enumeration reaches the
//! `!!do-nothing` it never defines, as SHOP3's would) is reported as such.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::error::Result;
use crate::htn::{with_stack, Domain, Flow, Limits, Planner};

/// The examples: domain file, problem file, problem name (default: the first).
pub const CASES: &[(&str, &str, Option<&str>)] = &[
    ("blocks-block2.lisp", "blocks-problem100.lisp", None),
    ("depots-depots.lisp", "depots-pfile01.lisp", None),
    ("depots-depots.lisp", "depots-pfile02.lisp", None),
    ("logistic-logistic.lisp", "logistic-log_ran_problems_15.lisp", Some("log-ran-15-1")),
    ("logistic-logistic.lisp", "logistic-log_ran_problems_15.lisp", Some("log-ran-15-2")),
    ("logistic-logistic.lisp", "logistic-log_ran_problems_15.lisp", Some("log-ran-15-3")),
    ("umt2-umt2.lisp", "umt2-pfile1.lisp", None),
    ("umt2-umt2.lisp", "umt2-pfile2.lisp", None),
    ("umt2-umt2.lisp", "umt2-pfile3.lisp", None),
    ("rovers-domain.lisp", "rovers-p01.lisp", None),
    ("rovers-domain.lisp", "rovers-p02.lisp", None),
    ("rovers-domain.lisp", "rovers-p03.lisp", None),
    ("satellite-adlsat-pure.lisp", "satellite-p01.lisp", None),
    ("satellite-adlsat-pure.lisp", "satellite-p02.lisp", None),
    ("satellite-adlsat-pure.lisp", "satellite-p03.lisp", None),
];

/// One problem's measurements.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub problem: String,
    /// steps of the first plan (None: no plan)
    pub steps: Option<usize>,
    pub first_ms: f64,
    /// every plan: their number and the time, when at most `all_max`
    pub plans: Option<u64>,
    pub all_ms: Option<f64>,
    /// the enumeration of every plan stopped with this error
    pub all_error: Option<String>,
}

/// Runs every case of `dir` (the fixtures folder).
pub fn run(dir: &Path, repeat: u32, all_max: u64, line: &mut dyn FnMut(String)) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for &(dfile, pfile, name) in CASES {
        let domain = Domain::load(&dir.join(dfile))?;
        let problem = domain.load_problem_named(&dir.join(pfile), name)?;
        let label = format!("{} {}", domain.name, problem.name);
        let row = with_stack(512 << 20, || -> Result<Row> {
            let mut times = Vec::new();
            let mut steps = None;
            for _ in 0..repeat.max(1) {
                let t = Instant::now();
                let plan = Planner::new(&domain, &problem).first_plan()?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                steps = plan.map(|p| p.steps.len());
            }
            times.sort_by(f64::total_cmp);
            let t = Instant::now();
            let limits = Limits { max_plans: Some(all_max + 1), ..Limits::default() };
            let all = Planner::new(&domain, &problem).run(&limits, |_| Flow::Continue);
            let all_ms = t.elapsed().as_secs_f64() * 1e3;
            let finite = all.as_ref().is_ok_and(|s| s.plans <= all_max && !s.depth_cut);
            Ok(Row {
                problem: label.clone(),
                steps,
                first_ms: crate::stats::quantile_of_sorted(&times, 0.5).expect("one run at least"),
                plans: all.as_ref().ok().filter(|_| finite).map(|s| s.plans),
                all_ms: finite.then_some(all_ms),
                all_error: all.err().map(|e| e.to_string()),
            })
        })?;
        let all = match (row.plans, row.all_ms, &row.all_error) {
            (_, _, Some(e)) => format!("stopped: {e}"),
            (Some(n), Some(ms), _) => format!("{n} plan(s) in {ms:.2} ms"),
            _ => format!("more than {all_max} plans"),
        };
        let steps = row.steps.map_or("no plan".to_string(), |n| format!("{n} steps"));
        line(format!("{label:<40} first plan {:>9.3} ms ({steps}); all: {all}", row.first_ms));
        rows.push(row);
    }
    Ok(rows)
}
