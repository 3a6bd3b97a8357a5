//! The policy (paper section 3.3.2): value iteration for the stochastic
//! shortest path to the goal states S_g.
//!
//! Values: V(g) = 0 on goals; elsewhere
//! V(s) = min(F, min_a Σ_{s'} P(s'|s,a)·(C(a,s,s') + γ·V(s'))) over the
//! modalities a tried in s, where a failure outcome is terminal with value F
//! (`failure_cost`), and a state where nothing was tried has V = F. The
//! policy π(s) is the minimizing modality (also when the minimum is capped at F).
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

use super::{Mdp, ModalityId, OrderedCost};

/// Parameters of a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// F.
    pub failure_cost: f64,
    /// γ, in (0, 1].
    pub discount: f64,
    pub tolerance: f64,
    pub max_sweeps: usize,
}

impl SolveOptions {
    pub fn from_config(c: &super::ControlConfig) -> Self {
        Self { failure_cost: c.failure_cost, discount: c.discount, tolerance: c.tolerance, max_sweeps: c.max_sweeps }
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
fn backup(mdp: &Mdp, s: usize, v: &[f64], f: f64) -> (f64, Option<u32>) {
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

/// The reversed successor graph of an MDP: for each state, its predecessors and the arcs' costs.
#[derive(Debug, Clone, Default)]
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
    distances_over(mdp.len(), &Predecessors::of(mdp), goals)
}

fn distances_over(n: usize, preds: &Predecessors, goals: &[u32]) -> (Vec<f64>, Vec<u32>) {
    let mut dist = vec![f64::INFINITY; n];
    let mut order = Vec::with_capacity(n);
    let mut heap = BinaryHeap::with_capacity(goals.len().max(16));
    for &g in goals {
        dist[g as usize] = 0.0;
        heap.push(Reverse((OrderedCost(0.0), g)));
    }
    let mut done = vec![false; n];
    while let Some(Reverse((OrderedCost(d), u))) = heap.pop() {
        if done[u as usize] {
            continue;
        }
        done[u as usize] = true;
        order.push(u);
        for slot in preds.range(u as usize) {
            let s = preds.source[slot] as usize;
            let nd = d + preds.cost[slot];
            if nd < dist[s] {
                dist[s] = nd;
                heap.push(Reverse((OrderedCost(nd), s as u32)));
            }
        }
    }
    (dist, order)
}

/// Gauss–Seidel value iteration in reverse-Dijkstra order from `goals` (local indices).
///
/// A sweep backs up only the states marked dirty: a state is marked when a
/// successor's value has moved by `tolerance` or more (accumulated) since it
/// was last marked, so the residual of an unmarked state stays below
/// `tolerance`. When no state is dirty, a full verification sweep decides:
/// the solve has converged when its largest change is below `tolerance`.
pub fn solve(mdp: &Mdp, goals: &[u32], opts: &SolveOptions) -> Solution {
    let n = mdp.len();
    let mut is_goal = vec![false; n];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let (dist, order) = distances_over(n, &Predecessors::of(mdp), goals);
    let undiscounted = opts.discount >= 1.0;
    // sweep order: goal-reachable states nearest first; with γ < 1 the others follow
    let mut sweep: Vec<u32> = order.iter().copied().filter(|&s| !is_goal[s as usize]).collect();
    if !undiscounted {
        sweep.extend((0..n as u32).filter(|&s| !dist[s as usize].is_finite()));
    }
    let swept = sweep.len();
    // lay the arrays out in sweep order (sequential memory access), the rest after
    let mut layout = sweep;
    let mut placed = vec![false; n];
    for &s in &layout {
        placed[s as usize] = true;
    }
    layout.extend((0..n as u32).filter(|&s| !placed[s as usize]));
    let (ordered, new_of_old) = mdp.permuted(&layout);
    let init: Vec<f64> = layout
        .iter()
        .map(|&s| match (is_goal[s as usize], undiscounted) {
            (true, _) => 0.0,
            (false, true) => dist[s as usize].min(opts.failure_cost),
            (false, false) => 0.0,
        })
        .collect();
    let (values, sweeps, converged) = sweep_prefix(&ordered, swept, init, opts);
    let values: Vec<f64> = (0..n).map(|s| values[new_of_old[s] as usize]).collect();
    let policy = (0..n).map(|s| if is_goal[s] { None } else { backup(mdp, s, &values, opts.failure_cost).1 }).collect();
    Solution { values, policy, sweeps, converged }
}

/// Gauss–Seidel over states `0..swept` of `mdp` in index order, the others fixed at their initial values.
fn sweep_prefix(mdp: &Mdp, swept: usize, mut values: Vec<f64>, opts: &SolveOptions) -> (Vec<f64>, usize, bool) {
    let (f, tol) = (opts.failure_cost, opts.tolerance);
    let preds = Predecessors::of(mdp);
    let mut dirty = vec![false; mdp.len()];
    dirty[..swept].iter_mut().for_each(|d| *d = true);
    let mut pending = vec![0.0f64; swept];
    let (mut sweeps, mut converged) = (0, false);
    while sweeps < opts.max_sweeps {
        sweeps += 1;
        let mut any = false;
        for s in 0..swept {
            if !dirty[s] {
                continue;
            }
            any = true;
            dirty[s] = false;
            let (v, _) = backup(mdp, s, &values, f);
            pending[s] += (v - values[s]).abs();
            values[s] = v;
            if pending[s] >= tol {
                pending[s] = 0.0;
                for slot in preds.range(s) {
                    dirty[preds.source[slot] as usize] = true;
                }
            }
        }
        if any {
            continue;
        }
        // verification: a full sweep
        let mut delta: f64 = 0.0;
        for s in 0..swept {
            let (v, _) = backup(mdp, s, &values, f);
            delta = delta.max((v - values[s]).abs());
            values[s] = v;
        }
        if delta < tol {
            converged = true;
            break;
        }
        dirty[..swept].iter_mut().for_each(|d| *d = true);
        pending.iter_mut().for_each(|p| *p = 0.0);
        sweeps += 1;
    }
    // predecessors outside the swept prefix were marked but are never backed up
    (values, sweeps, converged)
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
