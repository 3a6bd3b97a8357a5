//! Σ's arcs s → s' laid out for the route projection's Dijkstra search: per
//! state, its compiled edges' targets and costs C(a, s, s') side by side, in
//! the compiled edge order (so the search relaxes the same arcs in the same
//! order as over [`Mdp`]'s edges). The search reads one contiguous run per
//! state settled, instead of a state's action range, then its actions' edge
//! ranges, then two edge arrays: in a Σ without locality each of those is a
//! cache miss.

use super::prefetch::prefetch;
use super::{Mdp, StateId};

/// An arc: its target state and its cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForwardArc {
    pub to: StateId,
    pub cost: f64,
}

/// The arcs of every state of an [`Mdp`] compiled over all of Σ in state order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ForwardArcs {
    /// Arcs of state `s`: `start[s]..start[s + 1]`.
    start: Vec<u32>,
    arcs: Vec<ForwardArc>,
    /// Bounds of the arcs' costs (the cheapest above 0), for the search's
    /// queue: after [`ForwardArcs::refresh`] only bounds, maybe loose.
    cheapest: f64,
    dearest: f64,
}

impl ForwardArcs {
    pub fn of(mdp: &Mdp) -> Self {
        let start = mdp.state_actions.iter().map(|&a| mdp.action_edges[a as usize]).collect();
        let arcs = mdp.edge_target.iter().zip(&mdp.edge_cost).map(|(&to, &cost)| ForwardArc { to, cost }).collect();
        let mut a = Self { start, arcs, cheapest: f64::INFINITY, dearest: 0.0 };
        for &cost in &mdp.edge_cost {
            a.widen(cost);
        }
        a
    }

    fn widen(&mut self, cost: f64) {
        if cost > 0.0 {
            self.cheapest = self.cheapest.min(cost);
        }
        self.dearest = self.dearest.max(cost);
    }

    /// The cheapest arc cost above 0 (∞ if none); a lower bound.
    pub fn cheapest(&self) -> f64 {
        self.cheapest
    }

    /// The dearest arc cost (0 if none); an upper bound.
    pub fn dearest(&self) -> f64 {
        self.dearest
    }

    /// The arcs of `s`.
    pub fn from(&self, s: StateId) -> &[ForwardArc] {
        &self.arcs[self.start[s as usize] as usize..self.start[s as usize + 1] as usize]
    }

    /// Copies the costs of state `s`'s edges again, after [`Mdp::patch_action`] changed them.
    pub fn refresh(&mut self, mdp: &Mdp, s: StateId) {
        let range = self.start[s as usize] as usize..self.start[s as usize + 1] as usize;
        for (arc, &cost) in self.arcs[range.clone()].iter_mut().zip(&mdp.edge_cost[range.clone()]) {
            arc.cost = cost;
        }
        for &cost in &mdp.edge_cost[range] {
            self.widen(cost);
        }
    }

    /// Hints the cache line of where the arcs of `s` are (see [`super::prefetch`]).
    pub fn prefetch_range(&self, s: StateId) {
        prefetch(&self.start[s as usize]);
    }

    /// Hints the cache lines of the arcs of `s`.
    pub fn prefetch(&self, s: StateId) {
        let (first, end) = (self.start[s as usize] as usize, self.start[s as usize + 1] as usize);
        if first < end {
            prefetch(&self.arcs[first]);
            prefetch(&self.arcs[end - 1]);
        }
    }
}
