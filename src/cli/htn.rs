//! `robel htn plan DOMAIN PROBLEM [--all] [--json] [--tree]`: run the HTN
//! planner on SHOP files.

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, Subcommand};
use serde_json::json;

use crate::error::Result;
use crate::htn::{with_stack, Domain, Flow, Limits, Planner};

#[derive(Debug, Args)]
pub struct HtnArgs {
    #[command(subcommand)]
    pub command: HtnCommand,
}

#[derive(Debug, Subcommand)]
pub enum HtnCommand {
    /// Plan a SHOP problem: the first plan, or every plan with --all.
    Plan(PlanArgs),
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The domain file, `(defdomain NAME (...))`.
    pub domain: PathBuf,
    /// The problem file: `(defproblem NAME DOMAIN (facts) (tasks))` or
    /// `(make-problem ...)` forms, one or more.
    pub problem: PathBuf,
    /// Which problem of the file, by name (default: the first).
    #[arg(long = "problem", value_name = "NAME")]
    pub problem_name: Option<String>,
    /// Every plan (streamed as found), not only the first.
    #[arg(long)]
    pub all: bool,
    /// Print JSON: {"domain", "problem", "count", "plans": [{"cost", "steps", "tree"?}]}.
    #[arg(long)]
    pub json: bool,
    /// Also print each plan's decomposition tree.
    #[arg(long)]
    pub tree: bool,
    /// Stop after this many plans.
    #[arg(long)]
    pub max_plans: Option<u64>,
    /// Backtrack beyond this many reductions along one path.
    #[arg(long, default_value_t = 20_000)]
    pub max_depth: usize,
}

/// Exit code 0 if a plan was found, 1 if none.
pub fn run(args: HtnArgs) -> Result<i32> {
    match args.command {
        HtnCommand::Plan(a) => plan(a),
    }
}

fn plan(a: PlanArgs) -> Result<i32> {
    let domain = Domain::load(&a.domain)?;
    for w in &domain.warnings {
        eprintln!("{}: warning: {w}", a.domain.display());
    }
    let problem = domain.load_problem_named(&a.problem, a.problem_name.as_deref())?;
    let max_plans = if a.all { a.max_plans } else { Some(1) };
    let limits = Limits { max_depth: a.max_depth, max_plans };
    with_stack(512 << 20, || {
        let mut planner = Planner::new(&domain, &problem);
        let mut plans_json = Vec::new();
        let mut out = std::io::stdout().lock();
        let mut n = 0u64;
        let stats = planner.run(&limits, |v| {
            n += 1;
            let plan = v.to_plan();
            if a.json {
                plans_json.push(plan.to_json(a.tree));
            } else {
                let _ = writeln!(out, "plan {n} (cost {}):", plan.cost);
                for s in &plan.steps {
                    let _ = writeln!(out, "  {s}");
                }
                if a.tree {
                    let _ = writeln!(out, "decomposition:");
                    for line in plan.tree_text().lines() {
                        let _ = writeln!(out, "  {line}");
                    }
                }
            }
            Flow::Continue
        })?;
        if a.json {
            let v = json!({"domain": domain.name, "problem": problem.name, "count": n, "plans": plans_json});
            let _ = writeln!(out, "{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        } else {
            let cut = if stats.depth_cut { " (some paths cut by --max-depth)" } else { "" };
            let _ = writeln!(out, "{n} plan(s), {} reductions{cut}", stats.reductions);
        }
        Ok(if n > 0 { 0 } else { 1 })
    })
}
