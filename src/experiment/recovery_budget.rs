//! The same recovery budget for every policy compared: after a failure a
//! navigation goes on, up to `recoveries` times, whatever chooses the
//! modalities. The wrapped policy recovers first (a learning controller
//! records the failure in Σ and applies its own recovery rule); when its
//! rule gives up inside the budget, the modality that failed least in this
//! navigation is restarted (a single modality restarts itself).

use std::collections::BTreeMap;

use crate::actor::{ActorFault, ActorGraph};
use crate::supervisor::{FailureReason, ModalityPolicy, Observation};

/// A policy with a fixed number of recoveries per navigation.
pub struct RecoveryBudget<'p> {
    inner: &'p mut dyn ModalityPolicy,
    recoveries: usize,
    /// The modalities a fallback restart may use, in order of preference on ties.
    modalities: Vec<String>,
    failures: BTreeMap<String, u32>,
    used: usize,
}

impl<'p> RecoveryBudget<'p> {
    pub fn new(inner: &'p mut dyn ModalityPolicy, recoveries: usize, modalities: Vec<String>) -> Self {
        Self { inner, recoveries, modalities, failures: BTreeMap::new(), used: 0 }
    }

    /// The modality that failed least in this navigation.
    fn least_failed(&self) -> Option<String> {
        self.modalities.iter().min_by_key(|m| self.failures.get(*m).copied().unwrap_or(0)).cloned()
    }
}

impl ModalityPolicy for RecoveryBudget<'_> {
    fn begin(&mut self, obs: &Observation<'_>) {
        self.failures.clear();
        self.used = 0;
        self.inner.begin(obs);
    }

    fn choose(&mut self, obs: &Observation<'_>) -> String {
        self.inner.choose(obs)
    }

    fn recover(&mut self, obs: &Observation<'_>, reason: &FailureReason) -> Option<String> {
        if let Some(m) = obs.modality {
            *self.failures.entry(m.to_string()).or_default() += 1;
        }
        let proposed = self.inner.recover(obs, reason);
        self.used += 1;
        if self.used > self.recoveries {
            return None;
        }
        proposed.or_else(|| self.least_failed())
    }

    fn end(&mut self, obs: &Observation<'_>, reached: bool) {
        self.inner.end(obs, reached)
    }

    fn actor_fault(&mut self, fault: &ActorFault) {
        self.inner.actor_fault(fault)
    }

    fn observe_actors(&mut self, now_ns: u64, graph: &ActorGraph) {
        self.inner.observe_actors(now_ns, graph)
    }

    fn last_reason(&self) -> String {
        self.inner.last_reason()
    }

    fn last_choice_was_policy(&self) -> bool {
        self.inner.last_choice_was_policy()
    }

    fn take_choice(&mut self) -> Option<crate::supervisor::Choice> {
        self.inner.take_choice()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Goal;
    use crate::map::Map;
    use crate::supervisor::FixedModality;

    #[test]
    fn every_policy_gets_the_same_number_of_recoveries() {
        let (goal, map) = (Goal::default(), Map::default());
        let obs = Observation {
            now_ns: 0,
            goal: &goal,
            pose: None,
            scan: None,
            map: &map,
            modality: Some("M2"),
            step_distance_m: 0.0,
            goal_distance_m: None,
        };
        // a single modality never recovers by itself: the budget restarts it
        let mut fixed = FixedModality::new("M2");
        let mut budget = RecoveryBudget::new(&mut fixed, 3, vec!["M2".into()]);
        budget.begin(&obs);
        let restarts: Vec<_> = (0..4).map(|_| budget.recover(&obs, &FailureReason::NoProgress)).collect();
        assert_eq!(restarts, [Some("M2".into()), Some("M2".into()), Some("M2".into()), None]);
        // a new navigation has the whole budget again
        budget.begin(&obs);
        assert_eq!(budget.recover(&obs, &FailureReason::Contact), Some("M2".into()));
        // with several modalities, the one that failed least is restarted
        let mut fixed = FixedModality::new("M2");
        let mut budget = RecoveryBudget::new(&mut fixed, 5, vec!["M1".into(), "M2".into()]);
        budget.begin(&obs);
        assert_eq!(budget.recover(&obs, &FailureReason::NoProgress), Some("M1".into()), "M2 failed once, M1 never");
    }
}
