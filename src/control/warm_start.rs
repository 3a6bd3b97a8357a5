//! Where a solve starts: the values of the last solves, one per goal set S_g
//! (the few most recent). A solve towards a goal set solved before starts
//! from that solve's values, which are already its fixed point within the
//! tolerance; a solve towards a new goal set starts from the most recent
//! values. Decisions alternate between goal sets (a state that cannot start
//! the route solves towards the arrivals only, one that can towards its own
//! projection), and one vector for all of them sent each solve back from the
//! other set's values: tens of sweeps where one would do.

/// Goal sets whose values are kept.
pub const KEPT_GOAL_SETS: usize = 4;

/// The last solves' values by goal set, most recent first.
#[derive(Debug, Default, Clone)]
pub struct WarmStarts {
    /// (the goal set, sorted; the values by state id).
    entries: Vec<(Vec<u32>, Vec<f64>)>,
}

fn key(goals: &[u32]) -> Vec<u32> {
    let mut k = goals.to_vec();
    k.sort_unstable();
    k.dedup();
    k
}

impl WarmStarts {
    fn position(&self, key: &[u32]) -> Option<usize> {
        self.entries.iter().position(|(g, _)| g == key)
    }

    /// A copy of the values to start a solve towards `goals` from (empty when none was kept).
    pub fn get(&self, goals: &[u32]) -> Vec<f64> {
        let i = self.position(&key(goals)).unwrap_or(0);
        self.entries.get(i).map(|(_, v)| v.clone()).unwrap_or_default()
    }

    /// [`WarmStarts::get`] without a copy when `goals` were solved before (their
    /// values are taken out until [`WarmStarts::keep`] puts the new ones back).
    pub fn take(&mut self, goals: &[u32]) -> Vec<f64> {
        match self.position(&key(goals)) {
            Some(i) => self.entries.remove(i).1,
            None => self.entries.first().map(|(_, v)| v.clone()).unwrap_or_default(),
        }
    }

    /// Keeps the values of a solve towards `goals`, as the most recent; the
    /// oldest goal set beyond [`KEPT_GOAL_SETS`] is forgotten.
    pub fn keep(&mut self, goals: &[u32], values: Vec<f64>) {
        let key = key(goals);
        if let Some(i) = self.position(&key) {
            self.entries.remove(i);
        }
        self.entries.insert(0, (key, values));
        self.entries.truncate(KEPT_GOAL_SETS);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_set_solved_before_starts_from_its_own_values_in_any_order() {
        let mut w = WarmStarts::default();
        assert!(w.get(&[1]).is_empty(), "nothing kept: a cold start");
        w.keep(&[3, 1], vec![1.0, 2.0]);
        w.keep(&[], vec![5.0, 6.0]);
        assert_eq!(w.get(&[1, 3]), [1.0, 2.0], "the same set, listed in another order");
        assert_eq!(w.get(&[]), [5.0, 6.0]);
        assert_eq!(w.get(&[7]), [5.0, 6.0], "a new set: the most recent values");
        assert_eq!(w.take(&[1, 3]), [1.0, 2.0]);
        assert_eq!(w.get(&[1, 3]), [5.0, 6.0], "taken out until kept again");
    }

    #[test]
    fn only_the_most_recent_goal_sets_are_kept() {
        let mut w = WarmStarts::default();
        for g in 0..KEPT_GOAL_SETS as u32 + 1 {
            w.keep(&[g], vec![g as f64]);
        }
        assert_eq!(w.get(&[0]), [KEPT_GOAL_SETS as f64], "the oldest was forgotten");
        assert_eq!(w.get(&[1]), [1.0]);
        w.keep(&[1], vec![10.0]);
        assert_eq!(w.get(&[1]), [10.0], "kept again: replaced, not duplicated");
        assert_eq!(w.entries.len(), KEPT_GOAL_SETS);
    }
}
