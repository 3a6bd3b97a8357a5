//! Percentiles of measured samples, one definition for the whole crate: the
//! actors' run-time statistics, the `robel bench` reports and the benchmarks
//! in `benches/` all take theirs from here.
//!
//! Method: nearest rank, no interpolation. The q-quantile of n samples is the
//! sample at 0-based rank round((n − 1)·q) in ascending order (halves round
//! up), so a percentile is always a value that was measured: of 1..=100, p50
//! is 51, p99 is 99, p100 is 100, p0 is 1. The median of an even count is the
//! upper of the two middle samples.

/// The 0-based rank of the q-quantile among `n` sorted samples (`q` clamped to 0..=1).
pub fn rank(n: usize, q: f64) -> usize {
    debug_assert!(n > 0, "no rank among no samples");
    ((n.saturating_sub(1)) as f64 * q.clamp(0.0, 1.0)).round() as usize
}

/// The q-quantile of samples sorted ascending; None if there are none.
pub fn quantile_of_sorted<T: Copy>(sorted: &[T], q: f64) -> Option<T> {
    (!sorted.is_empty()).then(|| sorted[rank(sorted.len(), q)])
}

/// The q-quantile of unsorted samples, found by selection (linear time, no
/// full sort); reorders `samples`. None if there are none.
pub fn quantile<T: Copy + Ord>(samples: &mut [T], q: f64) -> Option<T> {
    if samples.is_empty() {
        return None;
    }
    let k = rank(samples.len(), q);
    Some(*samples.select_nth_unstable(k).1)
}

/// p50 and p99 of nanosecond samples, in microseconds (0 for no samples);
/// reorders `samples`.
pub fn p50_p99_us(samples: &mut [u64]) -> (f64, f64) {
    samples.sort_unstable();
    let us = |q| quantile_of_sorted(samples, q).map_or(0.0, |ns| ns as f64 / 1e3);
    (us(0.5), us(0.99))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_of_one_to_a_hundred() {
        let sorted: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile_of_sorted(&sorted, 0.0), Some(1));
        assert_eq!(quantile_of_sorted(&sorted, 0.5), Some(51));
        assert_eq!(quantile_of_sorted(&sorted, 0.9), Some(90));
        assert_eq!(quantile_of_sorted(&sorted, 0.99), Some(99));
        assert_eq!(quantile_of_sorted(&sorted, 1.0), Some(100));
    }

    #[test]
    fn small_sets_and_the_median() {
        assert_eq!(quantile_of_sorted(&[7], 0.99), Some(7));
        // even count: the upper middle sample
        assert_eq!(quantile_of_sorted(&[1, 2, 3, 4], 0.5), Some(3));
        assert_eq!(quantile_of_sorted(&[1, 2, 3, 4, 5], 0.5), Some(3));
        // (n − 1)·q = 2.5 rounds up to rank 3
        assert_eq!(quantile_of_sorted(&[10, 20, 30, 40, 50, 60], 0.5), Some(40));
        assert_eq!(quantile_of_sorted(&[10, 20, 30, 40, 50, 60], 0.2), Some(20));
        assert_eq!(quantile_of_sorted::<u64>(&[], 0.5), None);
        // floats, sorted by the caller
        assert_eq!(quantile_of_sorted(&[0.5, 1.5, 2.5], 0.5), Some(1.5));
    }

    #[test]
    fn out_of_range_q_is_clamped() {
        assert_eq!(quantile_of_sorted(&[1, 2, 3], -1.0), Some(1));
        assert_eq!(quantile_of_sorted(&[1, 2, 3], 2.0), Some(3));
    }

    #[test]
    fn selection_agrees_with_the_sorted_rank() {
        let mut shuffled: Vec<u64> = (0..1000).map(|i| (i * 7919) % 1000).collect();
        for q in [0.0, 0.25, 0.5, 0.9, 0.99, 0.999, 1.0] {
            let mut sorted = shuffled.clone();
            sorted.sort_unstable();
            assert_eq!(quantile(&mut shuffled, q), quantile_of_sorted(&sorted, q), "q = {q}");
        }
        assert_eq!(quantile::<u64>(&mut [], 0.5), None);
    }

    #[test]
    fn p50_p99_in_microseconds() {
        let mut ns: Vec<u64> = (1..=100).rev().map(|i| i * 1000).collect();
        assert_eq!(p50_p99_us(&mut ns), (51.0, 99.0));
        assert_eq!(p50_p99_us(&mut []), (0.0, 0.0));
    }
}
