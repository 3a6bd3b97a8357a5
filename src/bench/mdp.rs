//! `robel bench mdp`: Σ at a fleet's scale. A generic automaton (successors
//! drawn without order, [`crate::control::synthetic_generic`]) is written
//! to a temporary directory, then
//!
//! - `robel mdp solve FILE --json` is timed as a whole child process (this
//!   executable), with the default method (policy iteration) and with
//!   `--method ordered` (the ordered value iteration, the default before);
//! - in this process: the file's read and parse, the compile, and the solve
//!   by policy iteration, by the ordered value iteration and by plain Jacobi
//!   value iteration at a tight tolerance (the reference the others are
//!   compared with);
//! - the baseline: sparse value iteration with numpy and scipy
//!   (`tools/mdp_numpy.py`) on the same file, as a Python child process
//!   (`$ROBEL_BENCH_PYTHON`, else `.venv/bin/python3`, else `python3`),
//!   skipped with the reason when numpy or scipy is missing;
//! - decisions ([`decide`]: route projection and focused solve) on a
//!   generic Σ of `decision_states` states from random start states, with
//!   the controller's default configuration, beside the same decisions by
//!   the reference path ([`decide_reference`], the computation before the
//!   work on a fleet's Σ), checked identical.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use serde::Serialize;

use crate::control::synthetic_generic::{generic_automaton, GenericSpec};
use crate::control::{
    decide, decide_reference, solve, solve_jacobi, solve_policy_iteration, solve_threads, Automaton, AutomatonFile,
    ControlConfig, Decision, Learning, Mdp, PolicyIterationCounts, Reason, Route, Solution, SolveOptions, StateId,
    StrategyKind,
};
use crate::rng::Rng;
use crate::stats::p50_p99_us;
use crate::{Error, Result};

/// What to measure.
#[derive(Debug, Clone)]
pub struct MdpBenchOptions {
    pub spec: GenericSpec,
    pub discount: f64,
    pub failure_cost: f64,
    pub tolerance: f64,
    pub seed: u64,
    /// Runs of each child process (the best and the median are reported).
    pub runs: usize,
    pub decision_states: usize,
    pub decisions: usize,
    /// The baseline script.
    pub script: PathBuf,
}

/// One timed child process.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessTiming {
    pub command: String,
    pub best_s: f64,
    pub median_s: f64,
    pub runs: usize,
}

/// One in-process solve.
#[derive(Debug, Clone, Serialize)]
pub struct SolveTiming {
    pub method: String,
    pub seconds: f64,
    /// Sweeps over every action (for policy iteration: opening, improvements and finishing ones).
    pub sweeps: usize,
    pub converged: bool,
    /// Largest |V − V_ref| / max(1, |V_ref|) against the tight Jacobi reference.
    pub max_relative_difference: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_iteration: Option<PolicyIterationCounts>,
}

/// The numpy/scipy baseline's own report, or why it did not run.
#[derive(Debug, Clone, Serialize)]
pub struct NumpyTiming {
    pub python: String,
    pub ran: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
    pub load_s: f64,
    pub build_s: f64,
    pub solve_s: f64,
    pub sweeps: usize,
    pub converged: bool,
    /// |Σ V_numpy − Σ V_robel| / Σ V_robel.
    pub values_sum_relative_difference: f64,
}

/// Decisions on a generic Σ.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionTiming {
    /// `decide`, or `decide_reference`.
    pub path: String,
    pub states: usize,
    pub decisions: usize,
    /// The first decision, which compiles Σ.
    pub first_ms: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    /// The same percentiles of the thread's CPU time: without the time the thread waited
    /// for a core (the machine may be shared).
    pub cpu_p50_ms: f64,
    pub cpu_p99_ms: f64,
    /// Decisions by the policy (the others by the one-step look-ahead).
    pub by_policy: usize,
    pub mean_explored: f64,
    pub mean_sweeps: f64,
    /// For `decide`: in how many decisions the reachable states and the sweep plan were the last
    /// decision's, and the mean number of states the search for S_g settled.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reused: Option<ReuseCounts>,
}

/// What `decide`'s decisions found kept from the one before (see `control::DecisionMemo`).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ReuseCounts {
    pub reach: usize,
    pub plan: usize,
    /// Sweeps skipped: they would have changed no value.
    pub sweep: usize,
    pub mean_settled: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct MdpBenchReport {
    pub states: usize,
    pub entries: usize,
    pub goals: usize,
    pub file_bytes: u64,
    pub discount: f64,
    pub failure_cost: f64,
    pub tolerance: f64,
    pub processes: Vec<ProcessTiming>,
    pub read_s: f64,
    pub parse_s: f64,
    pub compile_s: f64,
    pub solves: Vec<SolveTiming>,
    pub numpy: NumpyTiming,
    /// numpy's solve alone over the whole `robel mdp solve` process (default method, best run).
    pub ratio_numpy_solve_to_process: Option<f64>,
    pub decisions: DecisionsReport,
}

/// The decisions by [`decide`] and by [`decide_reference`] on the same Σ, from the same start states.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionsReport {
    pub reference: DecisionTiming,
    pub decision: DecisionTiming,
    /// Decisions (the first included) equal between the two paths: modality, values and S_g.
    pub identical: usize,
    pub compared: usize,
}

pub fn run(opts: &MdpBenchOptions, progress: &mut dyn FnMut(&str)) -> Result<MdpBenchReport> {
    let dir = std::env::temp_dir().join(format!("robel-bench-mdp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Error::file(&dir, format!("cannot create: {e}")))?;
    let result = run_in(&dir, opts, progress);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn run_in(dir: &Path, opts: &MdpBenchOptions, progress: &mut dyn FnMut(&str)) -> Result<MdpBenchReport> {
    let file = dir.join("generic.json");
    let g = generic_automaton(&opts.spec, &mut Rng::new(opts.seed, 0))?;
    let goal_keys: Vec<String> = g.goals.iter().map(|&s| g.sigma.state(s).key.clone()).collect();
    AutomatonFile::from_automaton(&g.sigma, &goal_keys, opts.failure_cost).write(&file)?;
    let file_bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    progress(&format!(
        "generic automaton: {} states, {} (s, a, s') entries, {} goals, {:.0} MB in {}",
        g.sigma.states().len(),
        g.sigma.edge_count(),
        g.goals.len(),
        file_bytes as f64 / 1e6,
        file.display()
    ));
    let (states, entries, goals) = (g.sigma.states().len(), g.sigma.edge_count(), g.goals.len());
    drop(g);

    let exe = std::env::current_exe().map_err(|e| Error::invalid(format!("the current executable: {e}")))?;
    let discount = opts.discount.to_string();
    let tolerance = opts.tolerance.to_string();
    let mut processes = Vec::new();
    for method in [None, Some("ordered")] {
        let args = ["mdp", "solve", path_str(&file)?, "--discount", &discount, "--tolerance", &tolerance, "--json"];
        let mut args: Vec<&str> = args.to_vec();
        if let Some(m) = method {
            args.extend(["--method", m]);
        }
        let t = time_process(&exe, &args, opts.runs)?;
        progress(&format!("whole process `{}`: best {:.3} s, median {:.3} s", t.command, t.best_s, t.median_s));
        processes.push(t);
    }

    let t = Instant::now();
    let text = crate::error::read_file(&file)?;
    let read_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (sigma, goals_ids, failure_cost) = AutomatonFile::parse_automaton(&file, &text)?;
    let parse_s = t.elapsed().as_secs_f64();
    drop(text);
    let t = Instant::now();
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let mdp = Mdp::compile(&sigma, &all, failure_cost, opts.discount);
    let compile_s = t.elapsed().as_secs_f64();
    progress(&format!("in process: read {:.3} s, parse into Σ {:.3} s, compile {:.3} s", read_s, parse_s, compile_s));
    let solve_opts = SolveOptions {
        failure_cost,
        discount: opts.discount,
        tolerance: opts.tolerance,
        max_sweeps: 1_000_000,
        threads: solve_threads(0),
    };
    let t = Instant::now();
    let reference = solve_jacobi(&mdp, &goals_ids, &SolveOptions { tolerance: 1e-13, ..solve_opts });
    let reference_s = t.elapsed().as_secs_f64();
    let difference =
        |v: &[f64]| v.iter().zip(&reference.values).map(|(a, b)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f64::max);
    let timing = |method: &str, seconds: f64, solution: &Solution| SolveTiming {
        method: method.into(),
        seconds,
        sweeps: solution.sweeps,
        converged: solution.converged,
        max_relative_difference: difference(&solution.values),
        policy_iteration: None,
    };
    let mut solves = vec![timing("jacobi, tolerance 1e-13 (reference)", reference_s, &reference)];
    let t = Instant::now();
    let jacobi = solve_jacobi(&mdp, &goals_ids, &solve_opts);
    solves.push(timing("jacobi", t.elapsed().as_secs_f64(), &jacobi));
    let t = Instant::now();
    let ordered = solve(&mdp, &goals_ids, &solve_opts);
    solves.push(timing("ordered value iteration", t.elapsed().as_secs_f64(), &ordered));
    let t = Instant::now();
    let (policy, counts) = solve_policy_iteration(&mdp, &goals_ids, &solve_opts);
    let seconds = t.elapsed().as_secs_f64();
    solves.push(SolveTiming {
        sweeps: counts.bellman_sweeps(),
        policy_iteration: Some(counts),
        ..timing("policy iteration (the default)", seconds, &policy)
    });
    for s in &solves {
        progress(&format!(
            "in process: {}: {:.3} s, {} sweeps, max relative difference {:.1e}",
            s.method, s.seconds, s.sweeps, s.max_relative_difference
        ));
    }
    let values_sum: f64 = policy.values.iter().sum();
    drop((mdp, sigma, reference, jacobi, ordered, policy));

    let numpy = run_numpy(&opts.script, &file, opts, values_sum);
    match &numpy.skipped {
        Some(why) => progress(&format!("numpy/scipy baseline skipped: {why}")),
        None => progress(&format!(
            "numpy/scipy baseline ({}): json.load {:.3} s, sparse matrix {:.3} s, solve {:.3} s, {} sweeps",
            numpy.python, numpy.load_s, numpy.build_s, numpy.solve_s, numpy.sweeps
        )),
    }
    let ratio = numpy.ran.then(|| numpy.solve_s / processes[0].best_s);
    let decisions = decisions(opts, progress);
    Ok(MdpBenchReport {
        states,
        entries,
        goals,
        file_bytes,
        discount: opts.discount,
        failure_cost: opts.failure_cost,
        tolerance: opts.tolerance,
        processes,
        read_s,
        parse_s,
        compile_s,
        solves,
        numpy,
        ratio_numpy_solve_to_process: ratio,
        decisions,
    })
}

fn path_str(p: &Path) -> Result<&str> {
    p.to_str().ok_or_else(|| Error::file(p, "not a UTF-8 path"))
}

/// Runs `exe args` `runs` times, standard output discarded; fails when it fails.
fn time_process(exe: &Path, args: &[&str], runs: usize) -> Result<ProcessTiming> {
    let mut times = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let out = Command::new(exe)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .map_err(|e| Error::invalid(format!("{}: cannot start: {e}", exe.display())))?;
        times.push(t.elapsed().as_secs_f64());
        if !out.status.success() {
            return Err(Error::invalid(format!(
                "robel {}: {}: {}",
                args.join(" "),
                out.status,
                String::from_utf8_lossy(&out.stderr)
            )));
        }
    }
    times.sort_by(f64::total_cmp);
    let command =
        format!("robel {}", args.iter().map(|a| a.rsplit('/').next().unwrap_or(a)).collect::<Vec<_>>().join(" "));
    Ok(ProcessTiming {
        command,
        best_s: times[0],
        median_s: crate::stats::quantile_of_sorted(&times, 0.5).expect("one run at least"),
        runs: times.len(),
    })
}

/// `$ROBEL_BENCH_PYTHON`, else `.venv/bin/python3` if present, else `python3`.
fn python() -> String {
    if let Ok(p) = std::env::var("ROBEL_BENCH_PYTHON") {
        return p;
    }
    let venv = Path::new(".venv/bin/python3");
    if venv.exists() {
        return venv.display().to_string();
    }
    "python3".into()
}

fn run_numpy(script: &Path, file: &Path, opts: &MdpBenchOptions, values_sum: f64) -> NumpyTiming {
    let python = python();
    let mut timing = NumpyTiming {
        python: python.clone(),
        ran: false,
        skipped: None,
        load_s: 0.0,
        build_s: 0.0,
        solve_s: 0.0,
        sweeps: 0,
        converged: false,
        values_sum_relative_difference: 0.0,
    };
    let out = Command::new(&python)
        .arg(script)
        .arg(file)
        .args(["--discount", &opts.discount.to_string(), "--tolerance", &opts.tolerance.to_string()])
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            timing.skipped = Some(format!("{python}: cannot start: {e}"));
            return timing;
        }
    };
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        timing.skipped = Some(format!("{python} {}: {}: {}", script.display(), out.status, stderr.trim()));
        return timing;
    }
    #[derive(serde::Deserialize)]
    struct Printed {
        load_s: f64,
        build_s: f64,
        solve_s: f64,
        sweeps: usize,
        converged: bool,
        values_sum: f64,
    }
    match serde_json::from_slice::<Printed>(&out.stdout) {
        Ok(p) => {
            timing.ran = true;
            timing.load_s = p.load_s;
            timing.build_s = p.build_s;
            timing.solve_s = p.solve_s;
            timing.sweeps = p.sweeps;
            timing.converged = p.converged;
            timing.values_sum_relative_difference = (p.values_sum - values_sum).abs() / values_sum.abs().max(1.0);
        }
        Err(e) => timing.skipped = Some(format!("{}: unreadable output: {e}", script.display())),
    }
    timing
}

/// The decisions alone (`robel bench mdp --only-decisions`): [`decide_reference`] and [`decide`] from
/// the same random start states of a generic Σ of `decision_states` states, each path on its own copy
/// of Σ (its own compiled form and warm start), taking turns by blocks of [`DECISION_BLOCK`] decisions
/// so that both see the same load on the machine (a block keeps its path's Σ in the caches, as
/// back-to-back decisions of one controller would); printed through `progress`.
pub fn decisions(opts: &MdpBenchOptions, progress: &mut dyn FnMut(&str)) -> DecisionsReport {
    let spec = GenericSpec { states: opts.decision_states, ..opts.spec.clone() };
    let g = generic_automaton(&spec, &mut Rng::new(opts.seed, 1)).expect("a valid spec (checked above)");
    let config = ControlConfig::default();
    let paths: [(&str, Decide); 2] = [("decide_reference", decide_reference), ("decide", decide)];
    let sigmas = [g.sigma.clone(), g.sigma.clone()];
    let mut rngs = [Rng::new(opts.seed, 2), Rng::new(opts.seed, 2)];
    let mut nanos: [Vec<u64>; 2] = Default::default();
    let mut cpu_nanos: [Vec<u64>; 2] = Default::default();
    let mut made: [Vec<Decision>; 2] = Default::default();
    let mut reused = ReuseCounts::default();
    let n = g.sigma.states().len();
    // the first decision of each path compiles Σ
    let total = opts.decisions + 1;
    for block in (0..total).step_by(DECISION_BLOCK) {
        for (p, (_, decide)) in paths.iter().enumerate() {
            for _ in block..(block + DECISION_BLOCK).min(total) {
                let rng = &mut rngs[p];
                let s0 = sigmas[p].state(rng.below(n) as StateId).key.clone();
                let (t, cpu) = (Instant::now(), thread_cpu_ns());
                let d = decide(&sigmas[p], &s0, &g.route, StrategyKind::Normal, Learning::Frozen, &config, rng);
                nanos[p].push(t.elapsed().as_nanos() as u64);
                cpu_nanos[p].push(thread_cpu_ns().saturating_sub(cpu));
                if p == 1 && !made[p].is_empty() {
                    let compiled = sigmas[p].compiled(config.failure_cost, config.discount);
                    let last = compiled.memo.lock().map(|m| m.last).unwrap_or_default();
                    reused.reach += usize::from(last.reach);
                    reused.plan += usize::from(last.plan);
                    reused.sweep += usize::from(last.sweep);
                    reused.mean_settled += last.settled as f64;
                }
                made[p].push(d);
            }
        }
    }
    let [reference, mut decision] = [0, 1].map(|p| timing(paths[p].0, n, &nanos[p], &cpu_nanos[p], &made[p]));
    reused.mean_settled /= opts.decisions.max(1) as f64;
    decision.reused = Some(reused);
    let identical = made[0].iter().zip(&made[1]).filter(|(a, b)| a == b).count();
    for d in [&reference, &decision] {
        progress(&format!(
            "decisions on a generic Σ of {} states by {}: first {:.2} ms, then p50 {:.2} ms, p99 {:.2} ms, \
             max {:.2} ms (thread CPU time p50 {:.2} ms, p99 {:.2} ms; {} of {} by the policy, {:.0} states \
             explored, {:.1} sweeps on average)",
            d.states,
            d.path,
            d.first_ms,
            d.p50_ms,
            d.p99_ms,
            d.max_ms,
            d.cpu_p50_ms,
            d.cpu_p99_ms,
            d.by_policy,
            d.decisions,
            d.mean_explored,
            d.mean_sweeps
        ));
    }
    progress(&format!(
        "decide reused the reachable states in {}, the sweep plan in {} and skipped the sweep in {} of {} \
         decisions; its search for S_g settled {:.0} states on average",
        reused.reach, reused.plan, reused.sweep, opts.decisions, reused.mean_settled
    ));
    progress(&format!("decisions identical between the two paths: {identical} of {}", made[1].len()));
    DecisionsReport { reference, decision, identical, compared: made[1].len() }
}

/// Decisions a path makes before the other takes its turn.
const DECISION_BLOCK: usize = 25;

type Decide = fn(&Automaton, &str, &Route, StrategyKind, Learning, &ControlConfig, &mut Rng) -> Decision;

/// The CPU time of the calling thread, ns (0 where it cannot be read).
fn thread_cpu_ns() -> u64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes only the timespec it is given
    if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } != 0 {
        return 0;
    }
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// The timings of one path's decisions (`nanos[0]`, `cpu_nanos[0]`, `made[0]`: the first, which compiled Σ).
fn timing(path: &str, states: usize, nanos: &[u64], cpu_nanos: &[u64], made: &[Decision]) -> DecisionTiming {
    let (mut by_policy, mut explored, mut sweeps) = (0, 0usize, 0usize);
    for d in &made[1..] {
        match d.reason {
            Reason::Policy { explored: e, sweeps: s, .. } => {
                by_policy += 1;
                explored += e;
                sweeps += s;
            }
            Reason::NoGoal { explored: e, .. } => explored += e,
            _ => {}
        }
    }
    let mut samples = nanos[1..].to_vec();
    let max_ms = samples.iter().copied().max().unwrap_or(0) as f64 / 1e6;
    let (p50, p99) = p50_p99_us(&mut samples);
    let count = samples.len().max(1) as f64;
    let (cpu_p50, cpu_p99) = p50_p99_us(&mut cpu_nanos[1..].to_vec());
    DecisionTiming {
        path: path.to_string(),
        states,
        decisions: samples.len(),
        first_ms: nanos[0] as f64 / 1e6,
        p50_ms: p50 / 1e3,
        p99_ms: p99 / 1e3,
        max_ms,
        cpu_p50_ms: cpu_p50 / 1e3,
        cpu_p99_ms: cpu_p99 / 1e3,
        by_policy,
        mean_explored: explored as f64 / count,
        mean_sweeps: sweeps as f64 / by_policy.max(1) as f64,
        reused: None,
    }
}
