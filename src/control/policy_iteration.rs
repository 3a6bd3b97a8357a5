//! Policy iteration for the stochastic shortest path of [`super::policy`]
//! (same values V, same cap F, same goals and arrivals), for automata whose
//! structure gives a sweep order no head start: when successors are spread
//! without order (a Σ merged from many robots), value iteration converges
//! only at the rate of the discount and of the termination probabilities,
//! hundreds of sweeps; a few policy improvements, each evaluated by a sparse
//! linear solve, reach the same fixed point.
//!
//! 1. Opening: a few Gauss–Seidel sweeps from V = F. Iterates from F stay
//!    above their image (T V ≤ V), so the greedy policy of each is proper
//!    (it terminates with probability 1) when every action costs something.
//! 2. Evaluation of the policy π: V = c_π + W_π V on the states where π
//!    runs a modality (the others hold F, the goals 0), solved by BiCGSTAB
//!    on I − W_π (W the compiled successor weights, γ folded in).
//! 3. Improvement: each state takes the action of least Q(s, a) — or the
//!    cap F — when it beats the current one by more than the tolerance.
//!    Repeat from 2 until no state changes. While the policy changes its
//!    evaluations are loose (the residual cut ten thousand times); the
//!    policy that no longer changes is evaluated to a tenth of the
//!    tolerance and improved once more.
//! 4. Finishing: [`solve_from`] (the Gauss–Seidel value iteration)
//!    warm-started from the evaluated values, with its own stopping rule,
//!    which also gives the policy. The values are therefore those of value
//!    iteration whatever the linear solves did: with positive costs or γ < 1
//!    the capped Bellman operator has one fixed point, reached from any
//!    start in [0, F]; policy iteration only makes the start exact.
//!
//! With γ = 1 and some action of zero expected cost (zero-cost cycles admit
//! several fixed points) the solve is [`solve_from`] alone.

use serde::Serialize;

use super::{solve_from, Mdp, Predecessors, Solution, SolveOptions};

/// Gauss–Seidel sweeps from F before the first policy.
const OPENING_SWEEPS: usize = 3;
/// Policy improvements before the finishing value iteration takes over.
const MAX_IMPROVEMENTS: usize = 100;
/// A loose evaluation stops when its residual is this fraction of its first.
const LOOSE_REDUCTION: f64 = 1e-4;
/// BiCGSTAB iterations per evaluation (two matrix products each).
const MAX_LINEAR_ITERATIONS: usize = 500;

/// What a policy-iteration solve did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PolicyIterationCounts {
    /// False when the problem has zero-cost actions at γ = 1 and value iteration solved it alone.
    pub policy_iteration: bool,
    pub opening_sweeps: usize,
    /// Policy evaluations (one sparse linear solve each).
    pub evaluations: usize,
    /// Products of a policy's matrix with a vector, over all evaluations.
    pub matrix_products: usize,
    /// Tight evaluations whose linear solve stopped short of its tolerance.
    pub unconverged_evaluations: usize,
    /// Sweeps of the finishing value iteration.
    pub finishing_sweeps: usize,
}

impl PolicyIterationCounts {
    /// Sweeps over every action: the opening, one per improvement, and the finishing ones.
    pub fn bellman_sweeps(&self) -> usize {
        self.opening_sweeps + self.evaluations + self.finishing_sweeps
    }
}

/// Policy iteration over the whole MDP towards `goals` (local indices).
pub fn solve_policy_iteration(mdp: &Mdp, goals: &[u32], opts: &SolveOptions) -> (Solution, PolicyIterationCounts) {
    solve_policy_iteration_from(mdp, &Predecessors::of(mdp), goals, None, opts)
}

/// Policy iteration over the states marked in `active` (all when `None`;
/// closed under successors), given the MDP's predecessors; see the module doc.
/// Inactive states keep the value F and have no policy, as in [`solve_from`].
pub fn solve_policy_iteration_from(
    mdp: &Mdp,
    preds: &Predecessors,
    goals: &[u32],
    active: Option<&[bool]>,
    opts: &SolveOptions,
) -> (Solution, PolicyIterationCounts) {
    let mut counts = PolicyIterationCounts::default();
    let positive = mdp.action_constant.iter().all(|&c| c > 0.0);
    if !(positive || opts.discount < 1.0) {
        let solution = solve_from(mdp, preds, goals, active, &[], opts);
        counts.finishing_sweeps = solution.sweeps;
        return (solution, counts);
    }
    counts.policy_iteration = true;
    let n = mdp.len();
    let f = opts.failure_cost;
    let mut values = vec![f; n];
    for &g in goals {
        values[g as usize] = 0.0;
    }
    let mut is_goal = vec![false; n];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let states: Vec<u32> =
        (0..n as u32).filter(|&s| !is_goal[s as usize] && active.is_none_or(|a| a[s as usize])).collect();
    for _ in 0..OPENING_SWEEPS {
        for &s in &states {
            values[s as usize] = greedy(mdp, s as usize, &values, f).0;
        }
        counts.opening_sweeps += 1;
    }
    // None: the cap F (give up)
    let mut policy: Vec<Option<u32>> = vec![None; n];
    for &s in &states {
        policy[s as usize] = greedy(mdp, s as usize, &values, f).1;
    }
    let switch_margin = opts.tolerance.max(f * 1e-13);
    let linear_tolerance = (opts.tolerance * 0.1).max(f * 1e-14);
    let mut system = PolicySystem::default();
    // evaluations are loose (the residual cut by LOOSE_REDUCTION) while the policy changes; the
    // policy that no longer changes is evaluated again to `linear_tolerance` and improved once more
    let mut tight = false;
    while counts.evaluations < MAX_IMPROVEMENTS {
        counts.evaluations += 1;
        system.build(mdp, &states, &policy, &values);
        let outcome = system.solve(linear_tolerance, if tight { 0.0 } else { LOOSE_REDUCTION });
        counts.matrix_products += outcome.products;
        if tight && !outcome.converged {
            counts.unconverged_evaluations += 1;
        }
        if !system.store(&mut values, f) {
            break; // a breakdown: the finishing value iteration takes the values as they are
        }
        let mut changed = 0;
        for &s in &states {
            let s = s as usize;
            let current = policy[s].map_or(f, |a| mdp.q_value(a as usize, &values));
            let (best, arg) = greedy(mdp, s, &values, f);
            if best < current - switch_margin {
                policy[s] = arg;
                changed += 1;
            }
        }
        if changed == 0 {
            if tight {
                break;
            }
            tight = true;
        }
    }
    for v in &mut values {
        *v = v.clamp(0.0, f);
    }
    let solution = solve_from(mdp, preds, goals, active, &values, opts);
    counts.finishing_sweeps = solution.sweeps;
    (solution, counts)
}

/// min(F, min_a Q(s, a)) and the minimizing action (`None` when F is the least).
#[inline]
fn greedy(mdp: &Mdp, s: usize, v: &[f64], f: f64) -> (f64, Option<u32>) {
    let (mut best, mut arg) = (f, None);
    for a in mdp.actions(s) {
        let q = mdp.q_value(a, v);
        if q < best {
            best = q;
            arg = Some(a as u32);
        }
    }
    (best, arg)
}

/// (I − W_π) x = b over the states where π runs a modality, in compressed rows:
/// row `i` is state `rows[i]`; successors held fixed (goals, capped states,
/// inactive ones) are folded into `b`.
#[derive(Debug, Default)]
struct PolicySystem {
    rows: Vec<u32>,
    row_of: Vec<u32>,
    start: Vec<u32>,
    column: Vec<u32>,
    weight: Vec<f64>,
    b: Vec<f64>,
    x: Vec<f64>,
}

/// How a linear solve ended.
struct LinearOutcome {
    products: usize,
    converged: bool,
}

const NOT_A_ROW: u32 = u32::MAX;

impl PolicySystem {
    fn build(&mut self, mdp: &Mdp, states: &[u32], policy: &[Option<u32>], values: &[f64]) {
        self.rows.clear();
        self.rows.extend(states.iter().copied().filter(|&s| policy[s as usize].is_some()));
        self.row_of.clear();
        self.row_of.resize(mdp.len(), NOT_A_ROW);
        for (i, &s) in self.rows.iter().enumerate() {
            self.row_of[s as usize] = i as u32;
        }
        self.start.clear();
        self.column.clear();
        self.weight.clear();
        self.b.clear();
        self.x.clear();
        self.start.push(0);
        for &s in &self.rows {
            let a = policy[s as usize].expect("a row runs a modality") as usize;
            let mut b = mdp.action_constant[a];
            for e in mdp.edges(a) {
                let t = mdp.edge_target[e];
                match self.row_of[t as usize] {
                    NOT_A_ROW => b += mdp.edge_weight[e] * values[t as usize],
                    j => {
                        self.column.push(j);
                        self.weight.push(mdp.edge_weight[e]);
                    }
                }
            }
            self.start.push(self.column.len() as u32);
            self.b.push(b);
            self.x.push(values[s as usize]);
        }
    }

    /// y = (I − W) p.
    fn product(&self, p: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let (lo, hi) = (self.start[i] as usize, self.start[i + 1] as usize);
            let mut acc = p[i];
            for (&j, &w) in self.column[lo..hi].iter().zip(&self.weight[lo..hi]) {
                acc -= w * p[j as usize];
            }
            *yi = acc;
        }
    }

    /// BiCGSTAB from the current `x` until the largest residual is below
    /// `tolerance`, or below `reduction` times the first one.
    fn solve(&mut self, tolerance: f64, reduction: f64) -> LinearOutcome {
        let m = self.rows.len();
        let mut products = 0;
        if m == 0 {
            return LinearOutcome { products, converged: true };
        }
        let mut r = vec![0.0; m];
        self.product(&self.x, &mut r);
        products += 1;
        for (ri, bi) in r.iter_mut().zip(&self.b) {
            *ri = bi - *ri;
        }
        let tolerance = tolerance.max(reduction * max_abs(&r));
        if max_abs(&r) < tolerance {
            return LinearOutcome { products, converged: true };
        }
        let r_hat = r.clone();
        let (mut p, mut v, mut s, mut t) = (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
        for _ in 0..MAX_LINEAR_ITERATIONS {
            let rho_next = dot(&r_hat, &r);
            if rho_next == 0.0 || !rho_next.is_finite() {
                break;
            }
            let beta = (rho_next / rho) * (alpha / omega);
            rho = rho_next;
            for i in 0..m {
                p[i] = r[i] + beta * (p[i] - omega * v[i]);
            }
            self.product(&p, &mut v);
            products += 1;
            let rv = dot(&r_hat, &v);
            if rv == 0.0 || !rv.is_finite() {
                break;
            }
            alpha = rho / rv;
            for i in 0..m {
                s[i] = r[i] - alpha * v[i];
            }
            if max_abs(&s) < tolerance {
                for (x, pi) in self.x.iter_mut().zip(&p) {
                    *x += alpha * pi;
                }
                return LinearOutcome { products, converged: true };
            }
            self.product(&s, &mut t);
            products += 1;
            let tt = dot(&t, &t);
            if tt == 0.0 || !tt.is_finite() {
                break;
            }
            omega = dot(&t, &s) / tt;
            for i in 0..m {
                self.x[i] += alpha * p[i] + omega * s[i];
                r[i] = s[i] - omega * t[i];
            }
            if max_abs(&r) < tolerance {
                return LinearOutcome { products, converged: true };
            }
            if omega == 0.0 {
                break;
            }
        }
        LinearOutcome { products, converged: false }
    }

    /// Writes the solution into `values` (by state); false, writing nothing,
    /// when it is not finite or leaves [0, F] by more than rounding.
    fn store(&self, values: &mut [f64], f: f64) -> bool {
        let slack = f * 1e-9;
        if !self.x.iter().all(|x| x.is_finite() && (-slack..=f + slack).contains(x)) {
            return false;
        }
        for (&s, &x) in self.rows.iter().zip(&self.x) {
            values[s as usize] = x;
        }
        true
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::synthetic_generic::{generic_automaton, GenericSpec};
    use crate::control::{solve_jacobi, Automaton, StateId, Successor};
    use crate::rng::Rng;

    fn opts(discount: f64) -> SolveOptions {
        SolveOptions { failure_cost: 200.0, discount, tolerance: 1e-9, max_sweeps: 100_000, threads: 1 }
    }

    fn assert_close(a: &[f64], b: &[f64], what: &str) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            let scale = x.abs().max(y.abs()).max(1.0);
            assert!((x - y).abs() <= 1e-6 * scale, "{what}: state {i}: {x} vs {y}");
        }
    }

    /// A random Σ with cycles, self-loops, failures, arrivals, states that reach no goal and untried states.
    fn random_sigma(rng: &mut Rng, n: usize) -> (Automaton, Vec<StateId>) {
        let mut s = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
        for i in 0..n {
            s.ensure_state(&format!("s{i}")).unwrap();
        }
        // the last quarter only leads among itself or fails: no goal reachable from there
        let closed = n - n / 4;
        for i in 0..n - 2 {
            for a in 0..3u16 {
                if rng.uniform() < 0.2 {
                    continue; // untried here
                }
                for _ in 0..1 + rng.below(3) {
                    let to = match rng.below(12) {
                        0 => Successor::Failure,
                        1 if i < closed => Successor::Arrival,
                        2 => Successor::State(i as StateId), // a self-loop
                        _ if i >= closed => Successor::State((closed + rng.below(n - closed)) as StateId),
                        _ => Successor::State(rng.below(n) as StateId),
                    };
                    s.add_ids(i as StateId, a, to, 1 + rng.below(9) as u64, rng.range(0.5, 20.0)).unwrap();
                }
            }
        }
        let goals = (0..n / 20).map(|_| rng.below(closed) as StateId).collect();
        (s, goals)
    }

    #[test]
    fn policy_iteration_matches_tight_value_iteration_on_random_automata() {
        let mut rng = Rng::new(18, 0);
        for case in 0..40 {
            let n = 5 + rng.below(200);
            let (sigma, mut goals) = random_sigma(&mut rng, n);
            if case % 5 == 0 {
                goals.clear(); // arrivals only, or nothing reachable
            }
            let all: Vec<StateId> = (0..n as StateId).collect();
            for discount in [1.0, 0.95, 0.6] {
                let mdp = Mdp::compile(&sigma, &all, 200.0, discount);
                let tight = SolveOptions { tolerance: 1e-13, ..opts(discount) };
                let reference = solve_jacobi(&mdp, &goals, &tight);
                assert!(reference.converged);
                let (solution, counts) = solve_policy_iteration(&mdp, &goals, &opts(discount));
                assert!(solution.converged, "case {case}, γ {discount}: {counts:?}");
                assert!(counts.policy_iteration, "costs are positive");
                assert_close(&solution.values, &reference.values, &format!("case {case}, γ {discount}"));
            }
        }
    }

    #[test]
    fn generic_automata_take_few_improvements() {
        let spec = GenericSpec { states: 3000, ..GenericSpec::default() };
        let g = generic_automaton(&spec, &mut Rng::new(5, 0)).unwrap();
        let all: Vec<StateId> = (0..spec.states as StateId).collect();
        let mdp = Mdp::compile(&g.sigma, &all, 1000.0, 0.95);
        let o = SolveOptions { failure_cost: 1000.0, ..opts(0.95) };
        let reference = solve_jacobi(&mdp, &g.goals, &SolveOptions { tolerance: 1e-13, ..o });
        let (solution, counts) = solve_policy_iteration(&mdp, &g.goals, &o);
        assert_close(&solution.values, &reference.values, "generic");
        assert!(counts.unconverged_evaluations == 0, "{counts:?}");
        assert!(counts.finishing_sweeps < 5 && counts.evaluations < 20, "{counts:?}");
    }

    #[test]
    fn zero_cost_cycles_at_gamma_one_leave_it_to_value_iteration() {
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("a", "M1", Successor::State("b"), 1, 0.0).unwrap();
        s.add("b", "M1", Successor::State("a"), 1, 0.0).unwrap();
        s.add("a", "M2", Successor::State("g"), 1, 5.0).unwrap();
        let mdp = Mdp::compile(&s, &[0, 1, 2], 100.0, 1.0);
        let (solution, counts) = solve_policy_iteration(&mdp, &[2], &opts(1.0));
        assert!(!counts.policy_iteration);
        assert_eq!(&solution.values[..2], &[5.0, 5.0]);
    }

    #[test]
    fn a_focused_solve_matches_the_focused_value_iteration() {
        let mut rng = Rng::new(4, 0);
        let (sigma, goals) = random_sigma(&mut rng, 120);
        let all: Vec<StateId> = (0..120).collect();
        let mdp = Mdp::compile(&sigma, &all, 200.0, 1.0);
        let preds = Predecessors::of(&mdp);
        // the states reachable from the last quarter: a closed subset
        let mut active = vec![false; 120];
        let mut stack: Vec<u32> = (90..120).collect();
        while let Some(u) = stack.pop() {
            if !std::mem::replace(&mut active[u as usize], true) {
                stack.extend(mdp.actions(u as usize).flat_map(|a| mdp.edges(a)).map(|e| mdp.edge_target[e]));
            }
        }
        let tight = SolveOptions { tolerance: 1e-13, ..opts(1.0) };
        let reference = solve_from(&mdp, &preds, &goals, Some(&active), &[], &tight);
        let (solution, _) = solve_policy_iteration_from(&mdp, &preds, &goals, Some(&active), &opts(1.0));
        assert_close(&solution.values, &reference.values, "focused");
        for s in 0..120 {
            assert_eq!(solution.policy[s].is_none(), reference.policy[s].is_none(), "state {s}");
        }
    }
}
