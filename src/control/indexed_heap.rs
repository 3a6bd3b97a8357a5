//! A min-heap of states keyed by cost with decrease-key, for the route
//! projection's Dijkstra search.
//!
//! Each state is in the heap at most once (its position is indexed), so the
//! search pops each state once and the heap holds only the frontier, instead
//! of a binary heap that also keeps every superseded (stale) entry. Keys are
//! ordered like `Reverse<(OrderedCost, StateId)>` in a `BinaryHeap`: the
//! cheapest first, equal costs by the smaller state id, so a search pops the
//! states in the same order as with the binary heap.

use std::cmp::Ordering;

use super::{OrderedCost, StateId};

/// Children per node: a shallower tree than a binary heap, and the four children share a cache line or two.
const ARITY: usize = 4;
/// "Not in the heap" in `position`.
const ABSENT: u32 = u32::MAX;

/// The heap over states `0..n`.
#[derive(Debug, Clone, Default)]
pub struct IndexedHeap {
    /// (cost, state), a 4-ary min-heap.
    nodes: Vec<(f64, StateId)>,
    /// Where each state is in `nodes`, or [`ABSENT`].
    position: Vec<u32>,
}

#[inline]
fn before(a: (f64, StateId), b: (f64, StateId)) -> bool {
    (OrderedCost(a.0), a.1).cmp(&(OrderedCost(b.0), b.1)) == Ordering::Less
}

impl IndexedHeap {
    /// An empty heap for states `0..n`.
    pub fn new(n: usize) -> Self {
        Self { nodes: Vec::new(), position: vec![ABSENT; n] }
    }

    /// Inserts `s` with `cost`, or lowers its cost to `cost` when it is in the
    /// heap already (`cost` must then not be higher than its current one).
    pub fn push_or_decrease(&mut self, s: StateId, cost: f64) {
        let i = match self.position[s as usize] {
            ABSENT => {
                self.nodes.push((cost, s));
                self.nodes.len() - 1
            }
            i => {
                debug_assert!(!before(self.nodes[i as usize], (cost, s)), "a decrease-key that increases");
                self.nodes[i as usize].0 = cost;
                i as usize
            }
        };
        self.sift_up(i);
    }

    /// Removes and returns the cheapest (cost, state).
    pub fn pop(&mut self) -> Option<(f64, StateId)> {
        let top = *self.nodes.first()?;
        self.position[top.1 as usize] = ABSENT;
        let last = self.nodes.pop().expect("not empty");
        if !self.nodes.is_empty() {
            self.nodes[0] = last;
            self.sift_down(0);
        }
        Some(top)
    }

    fn place(&mut self, i: usize, node: (f64, StateId)) {
        self.nodes[i] = node;
        self.position[node.1 as usize] = i as u32;
    }

    fn sift_up(&mut self, mut i: usize) {
        let node = self.nodes[i];
        while i > 0 {
            let parent = (i - 1) / ARITY;
            if !before(node, self.nodes[parent]) {
                break;
            }
            self.place(i, self.nodes[parent]);
            i = parent;
        }
        self.place(i, node);
    }

    fn sift_down(&mut self, mut i: usize) {
        let node = self.nodes[i];
        let n = self.nodes.len();
        loop {
            let first = ARITY * i + 1;
            if first >= n {
                break;
            }
            let mut child = first;
            for c in first + 1..(first + ARITY).min(n) {
                if before(self.nodes[c], self.nodes[child]) {
                    child = c;
                }
            }
            if !before(self.nodes[child], node) {
                break;
            }
            self.place(i, self.nodes[child]);
            i = child;
        }
        self.place(i, node);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;

    #[test]
    fn pops_in_the_binary_heaps_order_with_decreases_and_ties() {
        let mut rng = Rng::new(7, 0);
        let n = 300;
        let mut heap = IndexedHeap::new(n);
        let mut reference = BinaryHeap::new();
        let mut current = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        for round in 0..20_000 {
            if round % 3 == 0 {
                let popped = heap.pop();
                let expected = loop {
                    match reference.pop() {
                        Some(Reverse((OrderedCost(c), s))) if !done[s as usize] && c == current[s as usize] => {
                            break Some((c, s));
                        }
                        Some(_) => continue,
                        None => break None,
                    }
                };
                assert_eq!(popped, expected);
                if let Some((_, s)) = popped {
                    done[s as usize] = true;
                }
                continue;
            }
            let s = rng.below(n) as StateId;
            // few distinct costs: many ties
            let c = rng.below(40) as f64;
            if !done[s as usize] && c < current[s as usize] {
                current[s as usize] = c;
                heap.push_or_decrease(s, c);
                reference.push(Reverse((OrderedCost(c), s)));
            }
        }
    }
}
