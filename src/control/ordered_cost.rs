//! A non-NaN cost with a total order, for the binary heaps of the shortest-path searches.

/// A cost known not to be NaN (debug-asserted), ordered by `f64::total_cmp`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderedCost(pub f64);

impl Eq for OrderedCost {}

impl PartialOrd for OrderedCost {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for OrderedCost {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        debug_assert!(!self.0.is_nan() && !other.0.is_nan());
        self.0.total_cmp(&other.0)
    }
}
