//! The policy (paper section 3.3.2): value iteration for the stochastic
//! shortest path to the goal states S_g.
//!
//! Values: V(g) = 0 on goals; elsewhere
//! V(s) = min(F, min_a Σ_{s'} P(s'|s,a)·(C(a,s,s') + γ·V(s'))) over the
//! modalities a tried in s, where a failure outcome is terminal with value F
//! (`failure_cost`), and a state where nothing was tried has V = F. The
//! policy π(s) is the minimizing modality (also when the minimum is capped at F).
//!
//! An arrival outcome (the navigation ended at its goal) is terminal too,
//! with value 0: Q(s, a) counts only its cost. The searches below therefore
//! start from the goals and from the states with an arrival outcome ("exits",
//! at the arrival's cost), and "a goal" below means either.
//!
//! [`solve`] runs Gauss–Seidel sweeps in reverse-Dijkstra order from the
//! goals (states nearest a goal first), starting, for γ = 1, from the lower
//! bound min(F, d(s)) where d is the cheapest path cost to a goal; states from
//! which no goal is reachable get F at once (with γ = 1 every policy there
//! fails or never ends). [`solve_jacobi`] is the plain synchronous baseline.
//! Both stop when the largest change of a (full) sweep is below `tolerance`,
//! or after `max_sweeps` sweeps (`converged` = false). [`solve`] skips, within
//! a sweep, the states none of whose successors moved (see its doc).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use ordered_float::OrderedFloat;

use super::prefetch::{prefetch_backups, prefetch_predecessors};
use super::split_sweep::{solve_threads, SplitSweep};
use super::{Mdp, ModalityId};

/// Parameters of a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// F.
    pub failure_cost: f64,
    /// γ, in (0, 1].
    pub discount: f64,
    pub tolerance: f64,
    pub max_sweeps: usize,
    /// Threads for the full sweeps of large solves (see [`SplitSweep`]); 1 = serial.
    pub threads: usize,
}

impl SolveOptions {
    pub fn from_config(c: &super::ControlConfig) -> Self {
        Self {
            failure_cost: c.failure_cost,
            discount: c.discount,
            tolerance: c.tolerance,
            max_sweeps: c.max_sweeps,
            threads: solve_threads(c.solve_threads),
        }
    }
}

/// Values and policy over the MDP's local states.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub values: Vec<f64>,
    /// The minimizing action (an index into the MDP's actions); `None` on goals and where nothing was tried.
    pub policy: Vec<Option<u32>>,
    pub sweeps: usize,
    pub converged: bool,
}

impl Solution {
    /// π(s) as a modality.
    pub fn modality(&self, mdp: &Mdp, s: usize) -> Option<ModalityId> {
        self.policy[s].map(|a| mdp.action_modality[a as usize])
    }
}

/// The best action of `s` and the new value (capped at F).
#[inline]
pub(super) fn backup(mdp: &Mdp, s: usize, v: &[f64], f: f64) -> (f64, Option<u32>) {
    let (mut best, mut arg) = (f64::INFINITY, None);
    for a in mdp.actions(s) {
        let q = mdp.q_value(a, v);
        if q < best {
            best = q;
            arg = Some(a as u32);
        }
    }
    (best.min(f), arg)
}

/// The new value of `s` (capped at F).
#[inline]
pub(super) fn backup_value(mdp: &Mdp, s: usize, v: &[f64], f: f64) -> f64 {
    let mut best = f;
    for a in mdp.actions(s) {
        best = best.min(mdp.q_value(a, v));
    }
    best
}

/// The reversed successor graph of an MDP: for each state, its predecessors and the arcs' costs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Predecessors {
    /// Predecessors of `t`: `start[t]..start[t + 1]`.
    pub start: Vec<u32>,
    pub source: Vec<u32>,
    pub cost: Vec<f64>,
}

impl Predecessors {
    pub fn of(mdp: &Mdp) -> Self {
        let n = mdp.len();
        let mut start = vec![0u32; n + 1];
        for &t in &mdp.edge_target {
            start[t as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut source = vec![0u32; mdp.edge_target.len()];
        let mut cost = vec![0f64; mdp.edge_target.len()];
        for s in 0..n {
            for e in mdp.action_edges[mdp.state_actions[s] as usize] as usize
                ..mdp.action_edges[mdp.state_actions[s + 1] as usize] as usize
            {
                let t = mdp.edge_target[e] as usize;
                let slot = fill[t] as usize;
                source[slot] = s as u32;
                cost[slot] = mdp.edge_cost[e];
                fill[t] += 1;
            }
        }
        Self { start, source, cost }
    }

    pub fn range(&self, t: usize) -> std::ops::Range<usize> {
        self.start[t] as usize..self.start[t + 1] as usize
    }
}

/// Cheapest path cost from each state to a goal (backward Dijkstra), and the settling order.
pub fn distances_to_goals(mdp: &Mdp, goals: &[u32]) -> (Vec<f64>, Vec<u32>) {
    distances_over(mdp.len(), &Predecessors::of(mdp), goals, &mdp.state_exit, None)
}

pub(super) fn distances_over(
    n: usize,
    preds: &Predecessors,
    goals: &[u32],
    exits: &[f64],
    active: Option<&[bool]>,
) -> (Vec<f64>, Vec<u32>) {
    let mut dist = vec![f64::INFINITY; n];
    let mut order = Vec::with_capacity(n);
    let mut heap = BinaryHeap::with_capacity(goals.len().max(16));
    for &g in goals {
        dist[g as usize] = 0.0;
        heap.push(Reverse((OrderedFloat(0.0), g)));
    }
    for (s, &exit) in exits.iter().enumerate() {
        if exit < dist[s] && active.is_none_or(|a| a[s]) {
            dist[s] = exit;
            heap.push(Reverse((OrderedFloat(exit), s as u32)));
        }
    }
    let mut done = vec![false; n];
    while let Some(Reverse((OrderedFloat(d), u))) = heap.pop() {
        if done[u as usize] {
            continue;
        }
        done[u as usize] = true;
        order.push(u);
        for slot in preds.range(u as usize) {
            let s = preds.source[slot] as usize;
            if active.is_some_and(|a| !a[s]) {
                continue;
            }
            let nd = d + preds.cost[slot];
            if nd < dist[s] {
                dist[s] = nd;
                heap.push(Reverse((OrderedFloat(nd), s as u32)));
            }
        }
    }
    (dist, order)
}

/// Gauss–Seidel value iteration from `goals` (local indices); see [`solve_with`].
/// The arrays are first laid out in sweep order (states nearest a goal first),
/// so that the sweeps read memory sequentially.
pub fn solve(mdp: &Mdp, goals: &[u32], opts: &SolveOptions) -> Solution {
    let n = mdp.len();
    let (mut layout, placed, _) = breadth_first(n, &Predecessors::of(mdp), goals, &mdp.state_exit, None);
    layout.extend((0..n as u32).filter(|&s| !placed[s as usize]));
    let (ordered, new_of_old) = mdp.permuted(&layout);
    let new_goals: Vec<u32> = goals.iter().map(|&g| new_of_old[g as usize]).collect();
    let solution = solve_with(&ordered, &Predecessors::of(&ordered), &new_goals, None, opts);
    let values = (0..n).map(|s| solution.values[new_of_old[s] as usize]).collect();
    // an action keeps its rank among its state's actions
    let policy = (0..n)
        .map(|s| {
            let i = new_of_old[s] as usize;
            solution.policy[i].map(|a| mdp.state_actions[s] + (a - ordered.state_actions[i]))
        })
        .collect();
    Solution { values, policy, sweeps: solution.sweeps, converged: solution.converged }
}

/// Gauss–Seidel value iteration over the states of `mdp` marked in `active`
/// (all when `None`; an active set must be closed under successors), given
/// the MDP's predecessors, towards `goals` (local indices).
///
/// Sweep order: states nearest a goal first. When every action has a
/// positive expected cost that order is a breadth-first search over the
/// predecessors and each value starts at min(F, the cost of its path in the
/// search tree) — with positive costs the capped Bellman operator has a single
/// fixed point, which value iteration reaches from any start in [0, F] (it is
/// bracketed by the iterates from 0 and from F), so the start only has to be
/// close: the tree path is a cheap estimate of the cost to go; otherwise
/// (some zero-cost action, where zero-cost cycles admit several fixed points)
/// it is a backward Dijkstra and, for γ = 1, the values start from the lower
/// bound min(F, d(s)), d the cheapest path cost to a goal. With γ = 1 the
/// states from which no goal is reachable get F at once.
///
/// Sweeps are full while their largest change is at least 1024 · `tolerance`;
/// after that a sweep backs up only the states marked dirty: a state is
/// marked when a successor's value has moved by `tolerance` or more
/// (accumulated) since it was last marked, so the residual of an unmarked
/// state stays below `tolerance`. When no state is dirty, a full verification
/// sweep decides. The solve has converged when the largest change of a full
/// sweep is below `tolerance`. Inactive states keep the value F and have no policy.
pub fn solve_with(
    mdp: &Mdp,
    preds: &Predecessors,
    goals: &[u32],
    active: Option<&[bool]>,
    opts: &SolveOptions,
) -> Solution {
    solve_from(mdp, preds, goals, active, &[], opts)
}

/// [`solve_with`] warm-started from `start` (values by local index, e.g. the
/// last solve's; states beyond its end start as without it). Used when every
/// action has a positive expected cost or γ < 1: the capped Bellman operator
/// then has a single fixed point, and any start within [0, F] is bracketed by
/// the iterates from 0 and from F, which both reach it; the stopping rule is
/// unchanged. Otherwise (zero-cost cycles, γ = 1) the start is ignored and the
/// lower bound is used, which picks the proper fixed point.
pub fn solve_from(
    mdp: &Mdp,
    preds: &Predecessors,
    goals: &[u32],
    active: Option<&[bool]>,
    start: &[f64],
    opts: &SolveOptions,
) -> Solution {
    let SolvedValues { values, sweeps, converged } = solve_values_from(mdp, preds, goals, active, start, opts);
    let mut is_goal = vec![false; mdp.len()];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let is_active = |s: usize| active.is_none_or(|a| a[s]);
    let f = opts.failure_cost;
    let policy =
        (0..mdp.len()).map(|s| if is_goal[s] || !is_active(s) { None } else { backup(mdp, s, &values, f).1 }).collect();
    Solution { values, policy, sweeps, converged }
}

/// The values of a solve, without the policy.
#[derive(Debug, Clone, PartialEq)]
pub struct SolvedValues {
    pub values: Vec<f64>,
    pub sweeps: usize,
    pub converged: bool,
}

/// [`solve_from`] without the policy: the same values, sweeps and
/// convergence. A decision needs π at one state only, read off the values,
/// so it skips the backup of every state that the policy costs.
pub fn solve_values_from(
    mdp: &Mdp,
    preds: &Predecessors,
    goals: &[u32],
    active: Option<&[bool]>,
    start: &[f64],
    opts: &SolveOptions,
) -> SolvedValues {
    let plan = SweepPlan::new(mdp, preds, goals, active, opts);
    let mut values = Vec::new();
    let (sweeps, converged) = plan.solve(mdp, preds, start, &mut values, opts);
    SolvedValues { values, sweeps, converged }
}

/// What a solve of [`solve_values_from`] computes before its sweeps: the
/// sweep order and the start values. It depends on the goals and the active
/// states, not on the warm start, so a decision keeps it while S_g and the
/// reachable states stay the same (see [`super::DecisionMemo`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepPlan {
    /// The goals it was made for.
    pub goals: Vec<u32>,
    /// The states reached from the goals, in search order, and the start of
    /// each without a warm start (the same positions).
    reached: Vec<u32>,
    fallback: Vec<f64>,
    /// Whether a warm start within [0, F] replaces the fallback.
    warm: bool,
    /// Active states no goal reaches, which start at 0 (γ < 1).
    unreached: Vec<u32>,
    /// The Gauss–Seidel order.
    sweep: Vec<u32>,
}

impl SweepPlan {
    pub fn new(mdp: &Mdp, preds: &Predecessors, goals: &[u32], active: Option<&[bool]>, opts: &SolveOptions) -> Self {
        let mut plan = Self::default();
        plan.remake(mdp, preds, goals, active, opts, &mut SearchScratch::default());
        plan
    }

    /// Makes the plan again for `goals` in place, in its own buffers and `scratch`'s.
    pub fn remake(
        &mut self,
        mdp: &Mdp,
        preds: &Predecessors,
        goals: &[u32],
        active: Option<&[bool]>,
        opts: &SolveOptions,
        scratch: &mut SearchScratch,
    ) {
        let n = mdp.len();
        let f = opts.failure_cost;
        let undiscounted = opts.discount >= 1.0;
        let positive = mdp.action_constant.iter().all(|&c| c > 0.0);
        self.goals.clear();
        self.goals.extend_from_slice(goals);
        self.fallback.clear();
        self.unreached.clear();
        self.warm = positive || !undiscounted;
        if positive {
            breadth_first_into(preds, goals, &mdp.state_exit, active, scratch, &mut self.reached);
            let cost = &scratch.tree_cost;
            self.fallback.extend(self.reached.iter().map(|&s| cost[s as usize].min(f)));
        } else {
            let (dist, order) = distances_over(n, preds, goals, &mdp.state_exit, active);
            // the lower bound for γ = 1; else 0 without a warm start
            self.fallback.extend(order.iter().map(|&s| if undiscounted { dist[s as usize].min(f) } else { 0.0 }));
            self.reached = order;
        }
        // scratch.seen marks the reached states (set by the search, or here)
        if !positive {
            scratch.seen.clear();
            scratch.seen.resize(n, false);
            self.reached.iter().for_each(|&s| scratch.seen[s as usize] = true);
        }
        let seen = &mut scratch.seen;
        if !undiscounted {
            let is_active = |s: usize| active.is_none_or(|a| a[s]);
            self.unreached.extend((0..n as u32).filter(|&s| is_active(s as usize) && !seen[s as usize]));
        }
        // the sweep: the reached states but the goals, then the unreached ones
        for &g in goals {
            seen[g as usize] = false;
        }
        self.sweep.clear();
        self.sweep.extend(self.reached.iter().copied().filter(|&s| seen[s as usize]));
        self.sweep.extend_from_slice(&self.unreached);
        // leave `seen` all false for the next search
        for &s in &self.reached {
            seen[s as usize] = false;
        }
    }

    /// The solve from `start` (values by local index, maybe shorter, see
    /// [`solve_from`]): the values replace the contents of `values`; the
    /// sweeps and whether it converged.
    pub fn solve(
        &self,
        mdp: &Mdp,
        preds: &Predecessors,
        start: &[f64],
        values: &mut Vec<f64>,
        opts: &SolveOptions,
    ) -> (usize, bool) {
        self.start_values(mdp.len(), start, values, opts);
        self.sweep(mdp, preds, values, opts)
    }

    /// The values [`SweepPlan::solve`] sweeps from, into `values`.
    pub fn start_values(&self, n: usize, start: &[f64], values: &mut Vec<f64>, opts: &SolveOptions) {
        let f = opts.failure_cost;
        values.clear();
        values.resize(n, f);
        for (&s, &fallback) in self.reached.iter().zip(&self.fallback) {
            let warm = start.get(s as usize).copied().filter(|v| self.warm && (0.0..=f).contains(v));
            values[s as usize] = warm.unwrap_or(fallback);
        }
        for &s in &self.unreached {
            values[s as usize] = 0.0;
        }
        // a goal costs nothing more, whatever it was worth when it was not a goal
        for &g in &self.goals {
            values[g as usize] = 0.0;
        }
    }

    /// The sweeps of [`SweepPlan::solve`] from `values` (as [`SweepPlan::start_values`] left them).
    pub fn sweep(&self, mdp: &Mdp, preds: &Predecessors, values: &mut [f64], opts: &SolveOptions) -> (usize, bool) {
        sweep_in_order(mdp, preds, &self.sweep, values, opts)
    }

    /// The states the sweeps back up, in order.
    pub fn swept(&self) -> &[u32] {
        &self.sweep
    }
}

/// Breadth-first search backwards from the goals and exits over the active states: the order, which were
/// reached, and each reached state's cost along the search tree.
fn breadth_first(
    n: usize,
    preds: &Predecessors,
    goals: &[u32],
    exits: &[f64],
    active: Option<&[bool]>,
) -> (Vec<u32>, Vec<bool>, Vec<f64>) {
    debug_assert_eq!(exits.len(), n);
    let mut scratch = SearchScratch::default();
    let mut order = Vec::with_capacity(n);
    breadth_first_into(preds, goals, exits, active, &mut scratch, &mut order);
    (order, scratch.seen, scratch.tree_cost)
}

/// The arrays of [`breadth_first`], kept between searches: `seen` is all
/// false before a search (the caller clears the marks it leaves), and
/// `tree_cost` is read only where `seen`.
#[derive(Debug, Clone, Default)]
pub struct SearchScratch {
    seen: Vec<bool>,
    tree_cost: Vec<f64>,
}

/// [`breadth_first`] into `scratch` (which it leaves marked) and `order` (replaced).
fn breadth_first_into(
    preds: &Predecessors,
    goals: &[u32],
    exits: &[f64],
    active: Option<&[bool]>,
    scratch: &mut SearchScratch,
    order: &mut Vec<u32>,
) {
    let n = exits.len();
    if scratch.seen.len() != n || scratch.tree_cost.len() != n {
        scratch.seen = vec![false; n];
        scratch.tree_cost = vec![f64::INFINITY; n];
    }
    let SearchScratch { seen, tree_cost } = scratch;
    order.clear();
    for &g in goals {
        if !seen[g as usize] {
            seen[g as usize] = true;
            tree_cost[g as usize] = 0.0;
            order.push(g);
        }
    }
    for (s, &exit) in exits.iter().enumerate() {
        if exit.is_finite() && !seen[s] && active.is_none_or(|a| a[s]) {
            seen[s] = true;
            tree_cost[s] = exit;
            order.push(s as u32);
        }
    }
    let mut head = 0;
    while head < order.len() {
        prefetch_predecessors(preds, order, head);
        let u = order[head] as usize;
        head += 1;
        for slot in preds.range(u) {
            let s = preds.source[slot] as usize;
            if !seen[s] && active.is_none_or(|a| a[s]) {
                seen[s] = true;
                tree_cost[s] = tree_cost[u] + preds.cost[slot];
                order.push(s as u32);
            }
        }
    }
}

/// Below this many tolerances of largest change, sweeps skip the states none of whose successors moved.
pub(super) const MARKING_BELOW: f64 = 1024.0;

/// Which states of a sweep are dirty, and their changes accumulated since last marked.
struct Marks {
    /// The position of each state in the sweep (`u32::MAX` for others, never marked).
    position: Vec<u32>,
    /// By position in the sweep.
    dirty: Vec<bool>,
    pending: Vec<f64>,
}

impl Marks {
    fn new(n: usize, sweep: &[u32]) -> Self {
        let mut position = vec![u32::MAX; n];
        for (i, &s) in sweep.iter().enumerate() {
            position[s as usize] = i as u32;
        }
        Self { position, dirty: vec![true; sweep.len()], pending: vec![0.0; sweep.len()] }
    }
}

/// Gauss–Seidel over the states `sweep`, in that order; the others keep their values.
fn sweep_in_order(
    mdp: &Mdp,
    preds: &Predecessors,
    sweep: &[u32],
    values: &mut [f64],
    opts: &SolveOptions,
) -> (usize, bool) {
    let (f, tol) = (opts.failure_cost, opts.tolerance);
    // full sweeps while the largest change is large; then only the states marked dirty
    let mut marking = false;
    // built when marking starts: most warm-started solves converge before
    let mut marks: Option<Marks> = None;
    let (mut sweeps, mut converged) = (0, false);
    let mut split = SplitSweep::default();
    while sweeps < opts.max_sweeps {
        if !marking {
            sweeps += 1;
            let delta = split.run(mdp, sweep, values, f, opts.threads);
            if delta < tol {
                converged = true;
                break;
            }
            marking = delta < tol * MARKING_BELOW;
            continue;
        }
        let Marks { position, dirty, pending } = marks.get_or_insert_with(|| Marks::new(mdp.len(), sweep));
        sweeps += 1;
        let mut any = false;
        for (i, &s) in sweep.iter().enumerate() {
            if !dirty[i] {
                continue;
            }
            any = true;
            dirty[i] = false;
            let s = s as usize;
            let v = backup_value(mdp, s, values, f);
            pending[i] += (v - values[s]).abs();
            values[s] = v;
            if pending[i] >= tol {
                pending[i] = 0.0;
                for &p in &preds.source[preds.range(s)] {
                    let j = position[p as usize];
                    if j != u32::MAX {
                        dirty[j as usize] = true;
                    }
                }
            }
        }
        if any {
            continue;
        }
        // verification: a full sweep
        if full_sweep(mdp, sweep, values, f) < tol {
            converged = true;
            break;
        }
        dirty.iter_mut().for_each(|d| *d = true);
        pending.iter_mut().for_each(|p| *p = 0.0);
        sweeps += 1;
    }
    (sweeps, converged)
}

/// One Gauss–Seidel backup of every state of `sweep`, in that order; the largest change.
pub(super) fn full_sweep(mdp: &Mdp, sweep: &[u32], values: &mut [f64], f: f64) -> f64 {
    let mut delta: f64 = 0.0;
    for (i, &s) in sweep.iter().enumerate() {
        prefetch_backups(mdp, values, sweep, i);
        let s = s as usize;
        let v = backup_value(mdp, s, values, f);
        delta = delta.max((v - values[s]).abs());
        values[s] = v;
    }
    delta
}

/// Plain synchronous (Jacobi) value iteration from V = 0, in index order: the baseline.
pub fn solve_jacobi(mdp: &Mdp, goals: &[u32], opts: &SolveOptions) -> Solution {
    let n = mdp.len();
    let f = opts.failure_cost;
    let mut is_goal = vec![false; n];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let mut values = vec![0.0; n];
    let mut next = vec![0.0; n];
    let (mut sweeps, mut converged) = (0, false);
    while sweeps < opts.max_sweeps {
        sweeps += 1;
        let mut delta: f64 = 0.0;
        for s in 0..n {
            next[s] = if is_goal[s] { 0.0 } else { backup(mdp, s, &values, f).0 };
            delta = delta.max((next[s] - values[s]).abs());
        }
        std::mem::swap(&mut values, &mut next);
        if delta < opts.tolerance {
            converged = true;
            break;
        }
    }
    let policy = (0..n).map(|s| if is_goal[s] { None } else { backup(mdp, s, &values, f).1 }).collect();
    Solution { values, policy, sweeps, converged }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Automaton, StateId, Successor};

    fn opts() -> SolveOptions {
        SolveOptions { failure_cost: 100.0, discount: 1.0, tolerance: 1e-12, max_sweeps: 10_000, threads: 1 }
    }

    #[test]
    fn zero_cost_cycles_take_the_lower_bound_start() {
        // a ↔ b at cost 0, a → g at cost 5: from V = 0 the cycle would stay at 0;
        // from the lower bound d(a) = d(b) = 5 the values are 5 (the proper policy)
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("a", "M1", Successor::State("b"), 1, 0.0).unwrap();
        s.add("b", "M1", Successor::State("a"), 1, 0.0).unwrap();
        s.add("a", "M2", Successor::State("g"), 1, 5.0).unwrap();
        let all: Vec<StateId> = (0..3).collect();
        let mdp = Mdp::compile(&s, &all, 100.0, 1.0);
        let g = s.state_id("g").unwrap();
        let sol = solve(&mdp, &[g], &opts());
        assert!(sol.converged);
        assert_eq!(sol.values[s.state_id("a").unwrap() as usize], 5.0);
        assert_eq!(sol.values[s.state_id("b").unwrap() as usize], 5.0);
    }

    #[test]
    fn focused_solve_matches_the_whole_solve_on_its_states() {
        // positive costs (breadth-first order, start at the tree costs); "x" does not reach s0's part of Σ
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("s0", "M1", Successor::State("t"), 3, 2.0).unwrap();
        s.add("s0", "M1", Successor::State("s0"), 1, 1.0).unwrap();
        s.add("s0", "M2", Successor::Failure, 1, 1.0).unwrap();
        s.add("s0", "M2", Successor::State("g"), 3, 9.0).unwrap();
        s.add("t", "M1", Successor::State("g"), 1, 4.0).unwrap();
        s.add("t", "M2", Successor::State("s0"), 1, 1.0).unwrap();
        s.add("x", "M1", Successor::State("s0"), 1, 1.0).unwrap();
        let n = s.states().len();
        let all: Vec<StateId> = (0..n as StateId).collect();
        let mdp = Mdp::compile(&s, &all, 100.0, 1.0);
        let preds = Predecessors::of(&mdp);
        let g = s.state_id("g").unwrap();
        let whole = solve_with(&mdp, &preds, &[g], None, &opts());
        let mut active = vec![true; n];
        active[s.state_id("x").unwrap() as usize] = false;
        let focused = solve_with(&mdp, &preds, &[g], Some(&active), &opts());
        // V(t) = 4; V(s0) under M1: ¾(2 + 4) + ¼(1 + V) ⇒ V = (4.5 + 0.25)/0.75 = 19/3
        for sol in [&whole, &focused] {
            assert!(sol.converged);
            assert!((sol.values[0] - 19.0 / 3.0).abs() < 1e-9, "{:?}", sol.values);
            assert!((sol.values[s.state_id("t").unwrap() as usize] - 4.0).abs() < 1e-12);
        }
        assert_eq!(focused.policy[s.state_id("x").unwrap() as usize], None);
        assert!(whole.policy[s.state_id("x").unwrap() as usize].is_some());
    }

    #[test]
    fn arrivals_are_terminal_without_goals() {
        // a —M1→ b (cost 1); b —M1→ arrival (cost 2) or failure (p ½); a —M2→ arrival (cost 10)
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("a", "M1", Successor::State("b"), 2, 1.0).unwrap();
        s.add("b", "M1", Successor::Arrival, 1, 2.0).unwrap();
        s.add("b", "M1", Successor::Failure, 1, 4.0).unwrap();
        s.add("a", "M2", Successor::Arrival, 1, 10.0).unwrap();
        let mdp = Mdp::compile(&s, &[0, 1], 100.0, 1.0);
        assert_eq!(mdp.state_exit, vec![10.0, 2.0]);
        let sol = solve(&mdp, &[], &opts());
        assert!(sol.converged);
        // V(b) = ½·2 + ½·(4 + 100) = 53; Q(a, M1) = 1 + 53 = 54 > Q(a, M2) = 10
        assert_eq!(sol.values, vec![10.0, 53.0]);
        assert_eq!(sol.modality(&mdp, 0), Some(1));
        assert_eq!(solve_jacobi(&mdp, &[], &opts()).values, sol.values);
    }

    #[test]
    fn a_warm_start_reaches_the_same_values() {
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("s0", "M1", Successor::State("t"), 3, 2.0).unwrap();
        s.add("s0", "M1", Successor::State("s0"), 1, 1.0).unwrap();
        s.add("s0", "M2", Successor::State("g"), 3, 9.0).unwrap();
        s.add("t", "M1", Successor::State("g"), 1, 4.0).unwrap();
        s.add("t", "M2", Successor::State("s0"), 1, 1.0).unwrap();
        let all: Vec<StateId> = (0..3).collect();
        let mdp = Mdp::compile(&s, &all, 100.0, 1.0);
        let preds = Predecessors::of(&mdp);
        let g = s.state_id("g").unwrap();
        let cold = solve_with(&mdp, &preds, &[g], None, &opts());
        for start in [vec![100.0, 100.0, 0.0], vec![0.0, 50.0], cold.values.clone()] {
            let warm = solve_from(&mdp, &preds, &[g], None, &start, &opts());
            assert!(warm.converged);
            for (a, b) in warm.values.iter().zip(&cold.values) {
                assert!((a - b).abs() < 1e-9, "{:?} vs {:?}", warm.values, cold.values);
            }
            assert_eq!(warm.policy, cold.policy);
        }
        let from_solution = solve_from(&mdp, &preds, &[g], None, &cold.values, &opts());
        assert!(from_solution.sweeps < cold.sweeps, "{} vs {}", from_solution.sweeps, cold.sweeps);
    }

    #[test]
    fn a_state_that_became_a_goal_starts_at_zero_from_a_warm_start() {
        // t was worth 4 while g was the goal; with t the goal, s0 must see V(t) = 0, as from a cold start
        let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        s.add("s0", "M1", Successor::State("t"), 1, 2.0).unwrap();
        s.add("s0", "M2", Successor::State("g"), 1, 3.0).unwrap();
        s.add("t", "M1", Successor::State("g"), 1, 4.0).unwrap();
        let all: Vec<StateId> = (0..3).collect();
        let mdp = Mdp::compile(&s, &all, 100.0, 1.0);
        let preds = Predecessors::of(&mdp);
        let (s0, t, g) = (0usize, s.state_id("t").unwrap(), s.state_id("g").unwrap());
        let before = solve_with(&mdp, &preds, &[g], None, &opts());
        assert_eq!((before.values[s0], before.values[t as usize]), (3.0, 4.0));
        let cold = solve_with(&mdp, &preds, &[t], None, &opts());
        let warm = solve_from(&mdp, &preds, &[t], None, &before.values, &opts());
        assert_eq!(warm.values[t as usize], 0.0, "a goal costs nothing more");
        assert_eq!((warm.values[s0], cold.values[s0]), (2.0, 2.0));
        assert_eq!(warm.modality(&mdp, s0), Some(0), "M1 reaches the new goal t");
        let reference = crate::control::solve_reference::solve_from(&mdp, &preds, &[t], None, &before.values, &opts());
        assert_eq!(reference.values, warm.values);
    }
}
