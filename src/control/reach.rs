//! The states reachable from a decision's source, which its focused solve
//! runs over, found without searching when the source's strongly connected
//! component is the last decision's.
//!
//! Two states of one strongly connected component (each reachable from the
//! other) reach the same states. A Σ merged from many robots is mostly one
//! large component, so consecutive decisions usually start in the same one:
//! [`ReachMemo`] keeps the last component's reachable set and searches only
//! when the source lies in another component. The components depend only on
//! the arcs, which a patch of the compiled form ([`super::Mdp::patch_action`])
//! never changes.

use super::prefetch::AHEAD_SEARCH;
use super::{ForwardArcs, StateId};

/// "Not yet numbered" in Tarjan's search.
const UNSEEN: u32 = u32::MAX;

/// The strongly connected component of each of the `n` states along `arcs`
/// (Tarjan's algorithm, with an explicit stack).
pub fn components(arcs: &ForwardArcs, n: usize) -> Vec<u32> {
    let mut index = vec![UNSEEN; n];
    let mut low = vec![0u32; n];
    let mut component = vec![UNSEEN; n];
    // Tarjan's stack: a state is on it while numbered and not yet in a component
    let mut open: Vec<StateId> = Vec::new();
    // the depth-first search's path: (state, position of its next arc)
    let mut path: Vec<(StateId, usize)> = Vec::new();
    let (mut next_index, mut next_component) = (0u32, 0u32);
    for root in 0..n as StateId {
        if index[root as usize] != UNSEEN {
            continue;
        }
        index[root as usize] = next_index;
        low[root as usize] = next_index;
        next_index += 1;
        open.push(root);
        path.push((root, 0));
        while let Some(top) = path.last_mut() {
            let (u, next) = (top.0, top.1);
            if let Some(arc) = arcs.from(u).get(next) {
                top.1 += 1;
                let v = arc.to as usize;
                if index[v] == UNSEEN {
                    index[v] = next_index;
                    low[v] = next_index;
                    next_index += 1;
                    open.push(arc.to);
                    path.push((arc.to, 0));
                } else if component[v] == UNSEEN {
                    low[u as usize] = low[u as usize].min(index[v]);
                }
                continue;
            }
            path.pop();
            if let Some(&(parent, _)) = path.last() {
                low[parent as usize] = low[parent as usize].min(low[u as usize]);
            }
            if low[u as usize] == index[u as usize] {
                while let Some(w) = open.pop() {
                    component[w as usize] = next_component;
                    if w == u {
                        break;
                    }
                }
                next_component += 1;
            }
        }
    }
    component
}

/// The states reachable from a source (itself included).
#[derive(Debug, Clone, Default)]
pub struct Reach {
    /// By state id.
    pub active: Vec<bool>,
    /// How many.
    pub count: usize,
    /// Whether one of them has an arrival outcome.
    pub arrivals_known: bool,
}

/// The last decision's [`Reach`], by the source's component.
#[derive(Debug, Default)]
pub struct ReachMemo {
    /// Of each state; computed at the first decision on this compiled form.
    components: Vec<u32>,
    /// The component whose reach `reach` is (none yet: `None`).
    component: Option<u32>,
    reach: Reach,
    /// Counts the searches: which set `reach` is.
    generation: u64,
    /// Scratch: the breadth-first search's queue.
    queue: Vec<StateId>,
}

impl ReachMemo {
    /// The generation of the set kept (0: none yet); each search makes a new one.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The states reachable from `source` along `arcs`; `exits[s]` is finite
    /// when s has an arrival outcome. Returns the set's generation (the same
    /// as the last call's when it did not search) and the set.
    pub fn reach(&mut self, arcs: &ForwardArcs, exits: &[f64], source: StateId) -> (u64, &Reach) {
        let n = exits.len();
        if self.components.len() != n {
            self.components = components(arcs, n);
            self.component = None;
        }
        let c = self.components[source as usize];
        if self.component == Some(c) {
            return (self.generation, &self.reach);
        }
        let reach = &mut self.reach;
        reach.active.clear();
        reach.active.resize(n, false);
        self.queue.clear();
        self.queue.push(source);
        reach.active[source as usize] = true;
        let mut head = 0;
        while head < self.queue.len() {
            if let Some(&s) = self.queue.get(head + AHEAD_SEARCH) {
                arcs.prefetch(s);
            }
            let u = self.queue[head];
            head += 1;
            for arc in arcs.from(u) {
                let v = arc.to as usize;
                if !reach.active[v] {
                    reach.active[v] = true;
                    self.queue.push(arc.to);
                }
            }
        }
        reach.count = self.queue.len();
        reach.arrivals_known = self.queue.iter().any(|&s| exits[s as usize].is_finite());
        self.component = Some(c);
        self.generation += 1;
        (self.generation, &self.reach)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Automaton, Mdp, Successor};
    use crate::rng::Rng;

    /// Components and reach against a plain search from every state, on random sparse graphs.
    #[test]
    fn a_components_reach_is_every_members_reach() {
        let mut draw = Rng::new(5, 0);
        for round in 0..40 {
            let n = 2 + draw.below(60);
            let mut sigma = Automaton::new(vec!["M1".into()]).unwrap();
            let keys: Vec<String> = (0..n).map(|i| format!("s{i}")).collect();
            for k in &keys {
                sigma.ensure_state(k).unwrap();
            }
            for _ in 0..draw.below(2 * n) {
                let (a, b) = (&keys[draw.below(n)], &keys[draw.below(n)]);
                let to = if draw.below(8) == 0 { Successor::Arrival } else { Successor::State(b.as_str()) };
                sigma.record(a, "M1", to, 1.0).unwrap();
            }
            let all: Vec<StateId> = (0..n as StateId).collect();
            let mdp = Mdp::compile(&sigma, &all, 100.0, 1.0);
            let arcs = ForwardArcs::of(&mdp);
            let plain = |s: StateId| {
                let mut seen = vec![false; n];
                let mut stack = vec![s];
                seen[s as usize] = true;
                while let Some(u) = stack.pop() {
                    for arc in arcs.from(u) {
                        if !std::mem::replace(&mut seen[arc.to as usize], true) {
                            stack.push(arc.to);
                        }
                    }
                }
                seen
            };
            let reaches: Vec<Vec<bool>> = all.iter().map(|&s| plain(s)).collect();
            let c = components(&arcs, n);
            for a in 0..n {
                for b in 0..n {
                    let mutual = reaches[a][b] && reaches[b][a];
                    assert_eq!(c[a] == c[b], mutual, "round {round}: {a} {b}");
                }
            }
            let mut memo = ReachMemo::default();
            for _ in 0..3 * n {
                let s = draw.below(n) as StateId;
                let (_, r) = memo.reach(&arcs, &mdp.state_exit, s);
                assert_eq!(r.active, reaches[s as usize], "round {round}, from {s}");
                assert_eq!(r.count, reaches[s as usize].iter().filter(|&&x| x).count());
                let arrivals = (0..n).any(|t| reaches[s as usize][t] && mdp.state_exit[t].is_finite());
                assert_eq!(r.arrivals_known, arrivals);
            }
        }
    }
}
