//! A min-heap of states keyed by cost with decrease-key, for the route
//! projection's Dijkstra search.
//!
//! Each state is in the heap at most once (its position is indexed), so the
//! search pops each state once and the heap holds only the frontier, instead
//! of a binary heap that also keeps every superseded (stale) entry. Keys are
//! ordered like `Reverse<(OrderedCost, StateId)>` in a `BinaryHeap`: the
//! cheapest first, equal costs by the smaller state id, so a search pops the
//! states in the same order as with the binary heap.
//!
//! A node is one `u128`, the cost's bits above the state id: costs are
//! non-negative (never −0.0 or NaN: a path cost is +0.0 or a sum of arc costs
//! >= 0), and such costs' bits order as `f64::total_cmp` orders the costs, so
//! one integer comparison (without branches to mispredict) orders two nodes.

use super::StateId;

/// Children per node: a shallower tree than a binary heap, and the four children share a cache line or two.
const ARITY: usize = 4;
/// "Not in the heap" in `position`.
const ABSENT: u32 = u32::MAX;

/// The heap over states `0..n`.
#[derive(Debug, Clone, Default)]
pub struct IndexedHeap {
    /// (cost bits << 32) | state, a 4-ary min-heap.
    nodes: Vec<u128>,
    /// Where each state is in `nodes`, or [`ABSENT`].
    position: Vec<u32>,
}

#[inline]
fn node(cost: f64, s: StateId) -> u128 {
    debug_assert!(cost >= 0.0 && cost.is_sign_positive(), "a cost below +0.0: {cost}");
    (u128::from(cost.to_bits()) << 32) | u128::from(s)
}

#[inline]
fn state(node: u128) -> StateId {
    node as StateId
}

impl IndexedHeap {
    /// An empty heap for states `0..n`.
    pub fn new(n: usize) -> Self {
        Self { nodes: Vec::new(), position: vec![ABSENT; n] }
    }

    /// Inserts `s` with `cost`, or lowers its cost to `cost` when it is in the
    /// heap already (`cost` must then not be higher than its current one).
    pub fn push_or_decrease(&mut self, s: StateId, cost: f64) {
        let new = node(cost, s);
        let i = match self.position[s as usize] {
            ABSENT => {
                self.nodes.push(new);
                self.nodes.len() - 1
            }
            i => {
                debug_assert!(new <= self.nodes[i as usize], "a decrease-key that increases");
                i as usize
            }
        };
        self.sift_up(i, new);
    }

    /// The cheapest state, left in the heap.
    pub fn peek(&self) -> Option<StateId> {
        self.nodes.first().map(|&n| state(n))
    }

    /// Removes and returns the cheapest (cost, state).
    pub fn pop(&mut self) -> Option<(f64, StateId)> {
        let top = *self.nodes.first()?;
        self.position[state(top) as usize] = ABSENT;
        let last = self.nodes.pop().expect("not empty");
        if !self.nodes.is_empty() {
            self.sift_down(last);
        }
        Some((f64::from_bits((top >> 32) as u64), state(top)))
    }

    fn place(&mut self, i: usize, node: u128) {
        self.nodes[i] = node;
        self.position[state(node) as usize] = i as u32;
    }

    /// Moves `node`, bound for slot `i`, up to its place.
    fn sift_up(&mut self, mut i: usize, node: u128) {
        while i > 0 {
            let parent = (i - 1) / ARITY;
            if node >= self.nodes[parent] {
                break;
            }
            self.place(i, self.nodes[parent]);
            i = parent;
        }
        self.place(i, node);
    }

    /// Moves `node`, bound for the root, down to its place.
    fn sift_down(&mut self, node: u128) {
        let n = self.nodes.len();
        let mut i = 0;
        loop {
            let first = ARITY * i + 1;
            if first >= n {
                break;
            }
            let (mut child, mut least) = (first, self.nodes[first]);
            for c in first + 1..(first + ARITY).min(n) {
                let x = self.nodes[c];
                if x < least {
                    (child, least) = (c, x);
                }
            }
            if least >= node {
                break;
            }
            self.place(i, least);
            i = child;
        }
        self.place(i, node);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::OrderedCost;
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
