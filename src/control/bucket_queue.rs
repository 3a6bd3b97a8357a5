//! The route projection's priority queue: buckets of cost width Δ, the
//! current one sorted.
//!
//! A state enters the bucket ⌊cost / Δ⌋. When the search has popped every
//! state of the current bucket, the next non-empty bucket is sorted and
//! becomes current; the search pops it in order, and so knows which states
//! it expands next (see [`BucketQueue::upcoming`], for prefetching). With Δ
//! at most the cheapest arc a relaxation lands in a later bucket; a state
//! relaxed into the current bucket or an earlier one (an arc cheaper than Δ)
//! goes into a small binary heap popped alongside the sorted bucket, so Δ
//! only changes how fast the queue is, never what it pops.
//!
//! The order is exact: the bucket index is non-decreasing in the cost, so
//! every entry of the current bucket (and the heap) costs less than every
//! entry of a later bucket, and the current entries pop by (cost, state id),
//! as from a `BinaryHeap<Reverse<(OrderedFloat, StateId)>>`: a search pops the
//! states in the same order as with one binary heap. Entries superseded by a
//! cheaper cost for the same state are skipped (the caller's `cost` array
//! says which cost is current).
//!
//! An entry of the current bucket is one `u128`, the cost's bits above the
//! state id: costs are non-negative (never −0.0 or NaN: a path cost is +0.0
//! or a sum of arc costs >= 0), and such costs' bits order as
//! `f64::total_cmp` orders the costs.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::StateId;

/// At most this many buckets in the ring: Δ grows when the arcs' costs spread wider.
const MAX_BUCKETS: usize = 1024;

#[derive(Debug, Clone)]
pub struct BucketQueue {
    /// Δ (∞: one bucket, all in `late`: a plain binary heap).
    width: f64,
    /// Bucket `i` at `i % buckets.len()`, (cost, state); a slot may also hold
    /// entries of a bucket one or more turns of the ring later.
    buckets: Vec<Vec<(f64, StateId)>>,
    /// Entries in `buckets`.
    waiting: usize,
    /// The index of the current bucket.
    index: u64,
    /// The current bucket, sorted, and the position of its next entry.
    current: Vec<u128>,
    next: usize,
    /// Entries pushed into the current bucket (or an earlier one) once it was sorted.
    late: BinaryHeap<Reverse<u128>>,
}

impl BucketQueue {
    /// A queue for a search whose arcs cost between `cheapest` (> 0, or 0 when
    /// there are free arcs) and `dearest`; any positive bounds give the same
    /// order, only faster or slower.
    pub fn new(cheapest: f64, dearest: f64) -> Self {
        let mut q = Self {
            width: f64::INFINITY,
            buckets: Vec::new(),
            waiting: 0,
            index: 0,
            current: Vec::new(),
            next: 0,
            late: BinaryHeap::new(),
        };
        q.reset(cheapest, dearest);
        q
    }

    /// Empties the queue for a new search with these bounds (see
    /// [`BucketQueue::new`]), keeping its buffers' capacity.
    pub fn reset(&mut self, cheapest: f64, dearest: f64) {
        let width = if dearest > 0.0 && dearest.is_finite() {
            // the live costs span [c, c + dearest]: about dearest / Δ buckets
            let floor = dearest / (MAX_BUCKETS - 2) as f64;
            if cheapest > floor {
                cheapest
            } else {
                floor
            }
        } else {
            f64::INFINITY
        };
        let count = if width.is_finite() { ((dearest / width) as usize + 2).min(MAX_BUCKETS) } else { 1 };
        self.width = width;
        self.buckets.resize_with(count, Vec::new);
        self.buckets.iter_mut().for_each(Vec::clear);
        self.waiting = 0;
        self.index = 0;
        self.current.clear();
        self.next = 0;
        self.late.clear();
    }

    fn bucket(&self, cost: f64) -> u64 {
        (cost / self.width) as u64
    }

    /// Adds `s` at `cost`.
    pub fn push(&mut self, s: StateId, cost: f64) {
        debug_assert!(cost >= 0.0 && cost.is_sign_positive(), "a cost below +0.0: {cost}");
        let b = self.bucket(cost);
        if b <= self.index {
            self.late.push(Reverse(node(cost, s)));
        } else {
            let slot = (b % self.buckets.len() as u64) as usize;
            self.buckets[slot].push((cost, s));
            self.waiting += 1;
        }
    }

    /// Removes and returns the cheapest (cost, state) whose cost is still `cost[state]`.
    pub fn pop(&mut self, cost: &[f64]) -> Option<(f64, StateId)> {
        loop {
            let sorted = self.current.get(self.next).copied();
            let late = self.late.peek().map(|r| r.0);
            let n = match (sorted, late) {
                (Some(a), Some(b)) if b < a => self.late.pop().expect("peeked").0,
                (Some(a), _) => {
                    self.next += 1;
                    a
                }
                (None, Some(_)) => self.late.pop().expect("peeked").0,
                (None, None) if self.waiting == 0 => return None,
                (None, None) => {
                    self.index += 1;
                    self.open_bucket(cost);
                    continue;
                }
            };
            let (c, s) = (f64::from_bits((n >> 32) as u64), n as StateId);
            if c.to_bits() == cost[s as usize].to_bits() {
                return Some((c, s));
            }
        }
    }

    /// The state `k` places after the last popped in the current bucket's
    /// order (maybe a superseded entry, maybe preceded by a late one).
    pub fn upcoming(&self, k: usize) -> Option<StateId> {
        self.current.get(self.next + k).map(|&n| n as StateId)
    }

    /// Makes bucket `index` current: its entries leave its slot (superseded ones are dropped) and are sorted.
    fn open_bucket(&mut self, cost: &[f64]) {
        let slot = (self.index % self.buckets.len() as u64) as usize;
        let mut entries = std::mem::take(&mut self.buckets[slot]);
        let before = entries.len();
        self.current.clear();
        self.next = 0;
        entries.retain(|&(c, s)| {
            if self.bucket(c) > self.index {
                return true; // a later turn of the ring
            }
            if c.to_bits() == cost[s as usize].to_bits() {
                self.current.push(node(c, s));
            }
            false
        });
        self.waiting -= before - entries.len();
        self.buckets[slot] = entries;
        self.current.sort_unstable();
    }
}

#[inline]
fn node(cost: f64, s: StateId) -> u128 {
    (u128::from(cost.to_bits()) << 32) | u128::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use ordered_float::OrderedFloat;

    /// A Dijkstra-like use (costs never below the last popped one) with many ties, against a binary heap.
    #[test]
    fn pops_in_the_binary_heaps_order() {
        for (seed, (cheapest, dearest, step)) in
            [(0.5, 20.0, 0.5), (0.0, 3.0, 0.5), (1e-6, 1e6, 7.0), (0.0, 0.0, 0.0), (3.0, 3.0, 1.0)]
                .into_iter()
                .enumerate()
        {
            let mut rng = Rng::new(seed as u64, 0);
            let n = 400;
            let mut queue = BucketQueue::new(cheapest, dearest);
            let mut reference = BinaryHeap::new();
            let mut cost = vec![f64::INFINITY; n];
            let mut done = vec![false; n];
            let mut last = 0.0;
            let mut popped = 0;
            for round in 0..30_000 {
                if round % 3 == 0 {
                    let got = queue.pop(&cost);
                    let expected = loop {
                        match reference.pop() {
                            Some(Reverse((OrderedFloat(c), s))) if !done[s as usize] && c == cost[s as usize] => {
                                break Some((c, s));
                            }
                            Some(_) => continue,
                            None => break None,
                        }
                    };
                    assert_eq!(got, expected, "seed {seed}, round {round}");
                    if let Some((c, s)) = got {
                        done[s as usize] = true;
                        last = c;
                        popped += 1;
                    }
                    continue;
                }
                // an arc from the last popped state: at least `cheapest`, in multiples of `step`
                let s = rng.below(n) as StateId;
                let c = last + cheapest + (rng.below(8) as f64) * step;
                if !done[s as usize] && c < cost[s as usize] {
                    cost[s as usize] = c;
                    queue.push(s, c);
                    reference.push(Reverse((OrderedFloat(c), s)));
                }
            }
            assert!(popped > 300, "seed {seed}: {popped}");
        }
    }
}
