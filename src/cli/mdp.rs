//! `robel mdp solve FILE`: value iteration over an automaton file (the
//! exchange format of `robel::control::AutomatonFile`), printing each state's
//! value and policy.

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use crate::control::{
    solve, solve_jacobi, solve_policy_iteration, solve_threads, Automaton, AutomatonFile, Mdp, Solution, SolveOptions,
    StateId,
};
use crate::{Error, Result};

#[derive(Debug, Args)]
pub struct MdpArgs {
    #[command(subcommand)]
    pub command: MdpCommand,
}

#[derive(Debug, Subcommand)]
pub enum MdpCommand {
    /// Solves the stochastic shortest path to the goal states; prints values and policy.
    Solve(SolveArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Policy iteration (sparse linear solves), finished by the ordered value iteration:
    /// a dozen sweeps where value iteration needs hundreds (see docs/control.md).
    Policy,
    /// Gauss–Seidel sweeps in reverse-Dijkstra order from the goals.
    Ordered,
    /// Plain synchronous value iteration (the baseline).
    Jacobi,
}

#[derive(Debug, Args)]
pub struct SolveArgs {
    /// The automaton file (JSON exchange format).
    pub file: PathBuf,
    /// Goal states (default: the file's "goals"); comma-separated and/or repeated.
    /// State keys may themselves contain commas: pieces are joined until they name a state.
    #[arg(long, num_args = 1)]
    pub goals: Vec<String>,
    /// γ, the discount of the successor's value, in (0, 1].
    #[arg(long, default_value_t = 1.0)]
    pub discount: f64,
    /// Stop when the largest change of a sweep is below this.
    #[arg(long, default_value_t = 1e-9)]
    pub tolerance: f64,
    /// Give up after this many sweeps.
    #[arg(long, default_value_t = 100_000)]
    pub max_sweeps: usize,
    #[arg(long, value_enum, default_value_t = Method::Policy)]
    pub method: Method,
    /// Threads for the full sweeps of solves of at least 20,000 states (0: one per core, 1: serial).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print `{"values": {..}, "policy": {..}, "iterations": n, "converged": b}`.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: MdpArgs) -> Result<i32> {
    match args.command {
        MdpCommand::Solve(a) => run_solve(a),
    }
}

/// Splits goal arguments into state keys, joining comma-separated pieces until they name a state of Σ.
pub fn parse_goals(sigma: &Automaton, args: &[String]) -> Result<Vec<StateId>> {
    let mut goals = Vec::new();
    for arg in args {
        let mut current = String::new();
        for piece in arg.split(',') {
            if !current.is_empty() {
                current.push(',');
            }
            current.push_str(piece);
            if let Some(s) = sigma.state_id(&current) {
                goals.push(s);
                current.clear();
            }
        }
        if !current.is_empty() {
            return Err(Error::invalid(format!("--goals: \"{current}\" is not a state of the automaton")));
        }
    }
    Ok(goals)
}

fn run_solve(args: SolveArgs) -> Result<i32> {
    if !(args.discount > 0.0 && args.discount <= 1.0) {
        return Err(Error::invalid(format!("--discount: expected 0 < γ <= 1, found {}", args.discount)));
    }
    if args.tolerance.is_nan() || args.tolerance <= 0.0 || args.max_sweeps == 0 {
        return Err(Error::invalid("--tolerance must be positive and --max-sweeps at least 1"));
    }
    let (sigma, file_goals, failure_cost) = AutomatonFile::read_automaton(&args.file)?;
    let goals = if args.goals.is_empty() { file_goals } else { parse_goals(&sigma, &args.goals)? };
    let opts = SolveOptions {
        failure_cost,
        discount: args.discount,
        tolerance: args.tolerance,
        max_sweeps: args.max_sweeps,
        threads: solve_threads(args.threads),
    };
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let mdp = Mdp::compile(&sigma, &all, opts.failure_cost, opts.discount);
    let started = std::time::Instant::now();
    let mut counts = None;
    let solution = match args.method {
        Method::Policy => {
            let (solution, c) = solve_policy_iteration(&mdp, &goals, &opts);
            counts = Some(c);
            solution
        }
        Method::Ordered => solve(&mdp, &goals, &opts),
        Method::Jacobi => solve_jacobi(&mdp, &goals, &opts),
    };
    let elapsed = started.elapsed();
    if !solution.converged {
        eprintln!("robel mdp solve: not converged after {} sweeps", solution.sweeps);
    }
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let io = |e: std::io::Error| Error::Io(e);
    if args.json {
        write_json(&mut out, &sigma, &mdp, &solution).map_err(io)?;
    } else {
        let width = sigma.states().iter().map(|s| s.key.len()).max().unwrap_or(5).max(5);
        writeln!(out, "{:width$}  {:>14}  policy", "state", "value").map_err(io)?;
        let mut is_goal = vec![false; sigma.states().len()];
        for &g in &goals {
            is_goal[g as usize] = true;
        }
        for (i, s) in sigma.states().iter().enumerate() {
            let pi =
                solution.modality(&mdp, i).map_or(if is_goal[i] { "(goal)" } else { "-" }, |a| sigma.modality_name(a));
            writeln!(out, "{:width$}  {:>14.6}  {pi}", s.key, solution.values[i]).map_err(io)?;
        }
        writeln!(
            out,
            "# {} states, {} goals, {} sweeps ({}), solved in {:.3} ms",
            sigma.states().len(),
            goals.len(),
            solution.sweeps,
            if solution.converged { "converged" } else { "not converged" },
            elapsed.as_secs_f64() * 1e3
        )
        .map_err(io)?;
        if let Some(c) = counts.filter(|c| c.policy_iteration) {
            writeln!(
                out,
                "# policy iteration: {} opening sweeps, {} evaluations ({} matrix products), {} finishing sweeps",
                c.opening_sweeps, c.evaluations, c.matrix_products, c.finishing_sweeps
            )
            .map_err(io)?;
        }
    }
    out.flush().map_err(io)?;
    Ok(if solution.converged { 0 } else { 1 })
}

/// `{"converged": b, "iterations": n, "policy": {..}, "values": {..}}`, keys
/// sorted (as serde_json's map writes them), streamed without building a tree.
fn write_json(out: &mut impl Write, sigma: &Automaton, mdp: &Mdp, solution: &Solution) -> std::io::Result<()> {
    let states = sigma.states();
    let mut order: Vec<usize> = (0..states.len()).collect();
    order.sort_unstable_by(|&a, &b| states[a].key.cmp(&states[b].key));
    write!(out, "{{\"converged\":{},\"iterations\":{},\"policy\":{{", solution.converged, solution.sweeps)?;
    let mut first = true;
    for &i in &order {
        if let Some(a) = solution.modality(mdp, i) {
            if !std::mem::take(&mut first) {
                out.write_all(b",")?;
            }
            serde_json::to_writer(&mut *out, &states[i].key)?;
            out.write_all(b":")?;
            serde_json::to_writer(&mut *out, sigma.modality_name(a))?;
        }
    }
    out.write_all(b"},\"values\":{")?;
    for (k, &i) in order.iter().enumerate() {
        if k > 0 {
            out.write_all(b",")?;
        }
        serde_json::to_writer(&mut *out, &states[i].key)?;
        out.write_all(b":")?;
        serde_json::to_writer(&mut *out, &solution.values[i])?;
    }
    out.write_all(b"}}\n")
}
