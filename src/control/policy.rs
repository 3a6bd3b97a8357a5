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
//! Both stop when the largest change of a sweep is below `tolerance`, or
//! after `max_sweeps` sweeps (`converged` = false).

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

/// Cheapest path cost from each state to a goal (backward Dijkstra), and the settling order.
pub fn distances_to_goals(mdp: &Mdp, goals: &[u32]) -> (Vec<f64>, Vec<u32>) {
    let n = mdp.len();
    // reverse adjacency: for each target, (source, cost)
    let mut start = vec![0u32; n + 1];
    for &t in &mdp.edge_target {
        start[t as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut rev_source = vec![0u32; mdp.edge_target.len()];
    let mut rev_cost = vec![0f64; mdp.edge_target.len()];
    for s in 0..n {
        for a in mdp.actions(s) {
            for e in mdp.edges(a) {
                let t = mdp.edge_target[e] as usize;
                let slot = fill[t] as usize;
                rev_source[slot] = s as u32;
                rev_cost[slot] = mdp.edge_cost[e];
                fill[t] += 1;
            }
        }
    }
    let mut dist = vec![f64::INFINITY; n];
    let mut order = Vec::with_capacity(n);
    let mut heap = BinaryHeap::with_capacity(goals.len());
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
        for slot in start[u as usize] as usize..start[u as usize + 1] as usize {
            let s = rev_source[slot] as usize;
            let nd = d + rev_cost[slot];
            if nd < dist[s] {
                dist[s] = nd;
                heap.push(Reverse((OrderedCost(nd), s as u32)));
            }
        }
    }
    (dist, order)
}

/// Gauss–Seidel value iteration in reverse-Dijkstra order from `goals` (local indices).
pub fn solve(mdp: &Mdp, goals: &[u32], opts: &SolveOptions) -> Solution {
    let n = mdp.len();
    let f = opts.failure_cost;
    let mut is_goal = vec![false; n];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let (dist, order) = distances_to_goals(mdp, goals);
    let undiscounted = opts.discount >= 1.0;
    let mut values: Vec<f64> = if undiscounted { dist.iter().map(|&d| d.min(f)).collect() } else { vec![0.0; n] };
    // sweep order: goal-reachable states nearest first; with γ < 1 the others follow
    let mut sweep: Vec<u32> = order.into_iter().filter(|&s| !is_goal[s as usize]).collect();
    if !undiscounted {
        sweep.extend((0..n as u32).filter(|&s| !dist[s as usize].is_finite()));
    }
    let (mut sweeps, mut converged) = (0, false);
    while sweeps < opts.max_sweeps {
        sweeps += 1;
        let mut delta: f64 = 0.0;
        for &s in &sweep {
            let (v, _) = backup(mdp, s as usize, &values, f);
            delta = delta.max((v - values[s as usize]).abs());
            values[s as usize] = v;
        }
        if delta < opts.tolerance {
            converged = true;
            break;
        }
    }
    let policy = (0..n).map(|s| if is_goal[s] { None } else { backup(mdp, s, &values, f).1 }).collect();
    Solution { values, policy, sweeps, converged }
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
