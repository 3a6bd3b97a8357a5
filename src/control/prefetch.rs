//! Software prefetching for the passes over a large Σ whose state order is
//! known ahead but has no locality: the Gauss–Seidel sweeps (goal-distance
//! order), the breadth-first search that orders them (its queue) and the
//! route projection's Dijkstra (its queue's current bucket, sorted).
//!
//! In a Σ merged from many robots the successors of a state lie anywhere in
//! the compiled arrays, so each state visited costs a chain of cache misses
//! (its action range, then its actions, then their edges), which the CPU
//! cannot overlap by itself. The hints here fetch those lines a few states
//! ahead, one level of the chain per step, so that each hint's address was
//! brought in by the one before. Hints change no value and no order: only
//! when memory is read.

use super::{Mdp, Predecessors};

/// States between two levels of a hint chain in a sweep: about the memory latency over one backup.
const AHEAD: usize = 4;
/// The same for a search (breadth-first, or the projection's Dijkstra), whose work per state is smaller.
pub const AHEAD_SEARCH: usize = 8;

/// Hints the CPU to bring the cache line holding `x` into the caches (nothing on other architectures).
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing into the program and never faults; SSE is part of x86-64.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

#[inline(always)]
fn prefetch_at<T>(xs: &[T], i: usize) {
    if let Some(x) = xs.get(i) {
        prefetch(x);
    }
}

/// Called before backing up `order[i]`: hints what the backups of the states
/// 4, 3, 2 and 1 × [`AHEAD`] positions later will read: their action range,
/// then their actions (constants, edge ranges), then their edges, then the
/// values of their successors.
#[inline(always)]
pub fn prefetch_backups(mdp: &Mdp, values: &[f64], order: &[u32], i: usize) {
    if let Some(&s) = order.get(i + 4 * AHEAD) {
        prefetch(&mdp.state_actions[s as usize]);
    }
    if let Some(&s) = order.get(i + 3 * AHEAD) {
        let actions = mdp.actions(s as usize);
        prefetch_at(&mdp.action_constant, actions.start);
        prefetch_at(&mdp.action_constant, actions.end.wrapping_sub(1));
        prefetch_at(&mdp.action_edges, actions.start);
        prefetch_at(&mdp.action_edges, actions.end);
    }
    if let Some(&s) = order.get(i + 2 * AHEAD) {
        prefetch_edges(mdp, s as usize, &mdp.edge_weight);
        prefetch_edges(mdp, s as usize, &mdp.edge_target);
    }
    if let Some(&s) = order.get(i + AHEAD) {
        let actions = mdp.actions(s as usize);
        let edges = mdp.action_edges[actions.start] as usize..mdp.action_edges[actions.end] as usize;
        for &t in &mdp.edge_target[edges] {
            prefetch_at(values, t as usize);
        }
    }
}

/// Hints the first and last lines of the `per_edge` entries of state `s`'s edges.
#[inline(always)]
fn prefetch_edges<T>(mdp: &Mdp, s: usize, per_edge: &[T]) {
    let actions = mdp.actions(s);
    let first = mdp.action_edges[actions.start] as usize;
    let end = mdp.action_edges[actions.end] as usize;
    if first < end {
        prefetch_at(per_edge, first);
        prefetch_at(per_edge, end - 1);
    }
}

/// Called before expanding `queue[head]` in a search over the predecessors:
/// hints the predecessor range of the states 2 × [`AHEAD_SEARCH`] positions
/// later, then the predecessors of those [`AHEAD_SEARCH`] later (when already queued).
#[inline(always)]
pub fn prefetch_predecessors(preds: &Predecessors, queue: &[u32], head: usize) {
    if let Some(&t) = queue.get(head + 2 * AHEAD_SEARCH) {
        prefetch(&preds.start[t as usize]);
    }
    if let Some(&t) = queue.get(head + AHEAD_SEARCH) {
        let range = preds.range(t as usize);
        if !range.is_empty() {
            prefetch_at(&preds.source, range.start);
            prefetch_at(&preds.source, range.end - 1);
            prefetch_at(&preds.cost, range.start);
            prefetch_at(&preds.cost, range.end - 1);
        }
    }
}
