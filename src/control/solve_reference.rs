//! The focused solve as robel ran it before the prefetch hints and the
//! values-only solve: the Gauss–Seidel value iteration of
//! [`super::solve_from`], verbatim from then, with the policy of every state. Only [`super::decide_reference`] uses it,
//! as the baseline that tests and `robel bench mdp` compare the decision
//! path with (see [`super::policy`] for the method).

use super::policy::{backup, backup_value, distances_over, MARKING_BELOW};
use super::split_sweep::{SplitSweep, MIN_SPLIT_STATES};
use super::{Mdp, Predecessors, Solution, SolveOptions};

/// [`super::solve_from`] as it was: the values and the policy of every active state.
pub fn solve_from(
    mdp: &Mdp,
    preds: &Predecessors,
    goals: &[u32],
    active: Option<&[bool]>,
    start: &[f64],
    opts: &SolveOptions,
) -> Solution {
    let n = mdp.len();
    let f = opts.failure_cost;
    let is_active = |s: usize| active.is_none_or(|a| a[s]);
    let mut is_goal = vec![false; n];
    for &g in goals {
        is_goal[g as usize] = true;
    }
    let undiscounted = opts.discount >= 1.0;
    let positive = mdp.action_constant.iter().all(|&c| c > 0.0);
    let mut values = vec![f; n];
    let mut tree_cost = Vec::new();
    let (order, reached) = if positive {
        let (order, reached, cost) = breadth_first(n, preds, goals, &mdp.state_exit, active);
        tree_cost = cost;
        (order, reached)
    } else {
        let (dist, order) = distances_over(n, preds, goals, &mdp.state_exit, active);
        if undiscounted {
            for &s in &order {
                values[s as usize] = dist[s as usize].min(f);
            }
        }
        let reached = dist.iter().map(|d| d.is_finite()).collect();
        (order, reached)
    };
    if positive || !undiscounted {
        for &s in &order {
            let warm = start.get(s as usize).copied().filter(|v| (0.0..=f).contains(v));
            let tree = tree_cost.get(s as usize).map(|c| c.min(f));
            values[s as usize] = warm.or(tree).unwrap_or(0.0);
        }
    }
    for &g in goals {
        values[g as usize] = 0.0;
    }
    let mut sweep: Vec<u32> = order.into_iter().filter(|&s| !is_goal[s as usize]).collect();
    if !undiscounted {
        for s in (0..n).filter(|&s| is_active(s) && !reached[s]) {
            values[s] = 0.0;
            sweep.push(s as u32);
        }
    }
    let (sweeps, converged) = sweep_in_order(mdp, preds, &sweep, &mut values, opts);
    let policy =
        (0..n).map(|s| if is_goal[s] || !is_active(s) { None } else { backup(mdp, s, &values, f).1 }).collect();
    Solution { values, policy, sweeps, converged }
}

/// Breadth-first search backwards from the goals and exits over the active states: the order, and which were
/// reached.
fn breadth_first(
    n: usize,
    preds: &Predecessors,
    goals: &[u32],
    exits: &[f64],
    active: Option<&[bool]>,
) -> (Vec<u32>, Vec<bool>, Vec<f64>) {
    let mut seen = vec![false; n];
    let mut tree_cost = vec![f64::INFINITY; n];
    let mut order = Vec::with_capacity(n);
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
    (order, seen, tree_cost)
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
    // dirty[s] and pending[s] live at the position of s in `sweep`; other states are never marked
    let mut position = vec![u32::MAX; mdp.len()];
    for (i, &s) in sweep.iter().enumerate() {
        position[s as usize] = i as u32;
    }
    // full sweeps while the largest change is large; then only the states marked dirty
    let mut marking = false;
    let mut dirty = vec![true; sweep.len()];
    let mut pending = vec![0.0f64; sweep.len()];
    let (mut sweeps, mut converged) = (0, false);
    let mut split = SplitSweep::default();
    while sweeps < opts.max_sweeps {
        if !marking {
            sweeps += 1;
            // as SplitSweep::run, with this file's serial sweep
            let delta = if opts.threads <= 1 || sweep.len() < MIN_SPLIT_STATES {
                full_sweep(mdp, sweep, values, f)
            } else {
                split.run(mdp, sweep, values, f, opts.threads)
            };
            if delta < tol {
                converged = true;
                break;
            }
            marking = delta < tol * MARKING_BELOW;
            continue;
        }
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
fn full_sweep(mdp: &Mdp, sweep: &[u32], values: &mut [f64], f: f64) -> f64 {
    let mut delta: f64 = 0.0;
    for &s in sweep {
        let s = s as usize;
        let v = backup_value(mdp, s, values, f);
        delta = delta.max((v - values[s]).abs());
        values[s] = v;
    }
    delta
}
