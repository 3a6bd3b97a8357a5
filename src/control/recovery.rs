//! Recovery from a failure (paper section 3.3.2): from the parent state of
//! the failure, try a modality not yet tried there; if none is left, the task
//! fails globally.
//!
//! Under normal control "untried" is [`RecoveryRule`]: the paper's rule
//! (`untried`) means never tried in that state of Σ (and not already
//! attempted from it during this task), which turns every failure in a
//! well-learned state into a global one; `unfailed` (the default) means not
//! yet failed from that state during this task, and `unattempted` not yet
//! run from it during this task; both prefer modalities never tried there,
//! then the one whose recorded failure probability there is lowest. Under
//! initial expansion, whose rule is "then another random modality", it means
//! not yet attempted from that state during this task.
//!
//! A coarse control state recurs many times in one navigation, and π runs
//! each modality from it now and then, so "attempted during this task" soon
//! covers every modality: under `unattempted` most failures in a long
//! navigation were global at the first failure.

use schemars::JsonSchema;
use serde::Serialize;

use super::{Automaton, RecoveryRule, StrategyKind};
use crate::rng::Rng;

/// What to do after a failure.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Recovery {
    /// Run `modality` from the parent state; `candidates` were the untried ones.
    Retry { parent: String, modality: String, candidates: Vec<String> },
    /// No untried modality is left in the parent state.
    GlobalFailure { parent: String, attempted: Vec<String> },
}

/// What was run from one state during this task.
#[derive(Debug, Clone, Copy, Default)]
pub struct TaskHistory<'a> {
    /// Modalities run from the state (including the one that failed).
    pub attempted: &'a [&'a str],
    /// Modalities that failed from the state (including the one that just failed).
    pub failed: &'a [&'a str],
}

/// The recovery from a failure whose parent state is `parent`; `history`
/// says what was run, and what failed, from that state during this task.
pub fn recover(
    sigma: &Automaton,
    parent: &str,
    history: TaskHistory<'_>,
    strategy: StrategyKind,
    rule: RecoveryRule,
    rng: &mut Rng,
) -> Recovery {
    let excluding = |names: Vec<String>, excluded: &[&str]| -> Vec<String> {
        names.into_iter().filter(|m| !excluded.contains(&m.as_str())).collect()
    };
    let excluded = match (strategy, rule) {
        (StrategyKind::Normal, RecoveryRule::Unfailed) => history.failed,
        _ => history.attempted,
    };
    let never_tried: Vec<String> =
        sigma.untried(parent).into_iter().map(|a| sigma.modality_name(a).to_string()).collect();
    let untried = excluding(never_tried, excluded);
    let candidates = match (strategy, rule) {
        (StrategyKind::Normal, RecoveryRule::Untried) => untried.clone(),
        _ => excluding(sigma.modalities().to_vec(), excluded),
    };
    if candidates.is_empty() {
        return Recovery::GlobalFailure {
            parent: parent.to_string(),
            attempted: history.attempted.iter().map(|m| m.to_string()).collect(),
        };
    }
    let modality = match strategy {
        StrategyKind::Normal if untried.is_empty() => least_failing(sigma, parent, &candidates),
        StrategyKind::Normal => untried[rng.below(untried.len())].clone(),
        StrategyKind::InitialExpansion => candidates[rng.below(candidates.len())].clone(),
    };
    Recovery::Retry { parent: parent.to_string(), modality, candidates }
}

/// Of `candidates` (all tried in `parent`), the one with the lowest recorded failure probability there (the first
/// listed on a tie).
fn least_failing(sigma: &Automaton, parent: &str, candidates: &[String]) -> String {
    let failure = |m: &String| -> f64 {
        let s = sigma.state_id(parent);
        let a = sigma.modality_id(m);
        s.zip(a).and_then(|(s, a)| sigma.action(s, a)).map_or(0.0, |x| x.failure_probability())
    };
    let mut best = &candidates[0];
    for m in &candidates[1..] {
        if failure(m) < failure(best) {
            best = m;
        }
    }
    best.clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Successor;

    /// A history in which each listed modality was run, and failed, from the state.
    fn attempted<'a>(modalities: &'a [&'a str]) -> TaskHistory<'a> {
        TaskHistory { attempted: modalities, failed: modalities }
    }

    #[test]
    fn untried_modalities_then_global_failure() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
        let mut rng = Rng::new(1, 0);
        a.record("p", "M1", Successor::Failure, 4.0).unwrap();
        a.record("p", "M2", Successor::State("q"), 4.0).unwrap();
        match recover(&a, "p", attempted(&["M1"]), StrategyKind::Normal, RecoveryRule::Untried, &mut rng) {
            Recovery::Retry { modality, candidates, .. } => {
                assert_eq!(candidates, vec!["M3"]);
                assert_eq!(modality, "M3");
            }
            r => panic!("{r:?}"),
        }
        a.record("p", "M3", Successor::Failure, 4.0).unwrap();
        assert_eq!(
            recover(&a, "p", attempted(&["M1", "M3"]), StrategyKind::Normal, RecoveryRule::Untried, &mut rng),
            Recovery::GlobalFailure { parent: "p".into(), attempted: vec!["M1".into(), "M3".into()] }
        );
        // initial expansion: another random modality not attempted during this task
        match recover(
            &a,
            "p",
            attempted(&["M1", "M3"]),
            StrategyKind::InitialExpansion,
            RecoveryRule::Untried,
            &mut rng,
        ) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        assert!(matches!(
            recover(
                &a,
                "p",
                attempted(&["M1", "M2", "M3"]),
                StrategyKind::InitialExpansion,
                RecoveryRule::Untried,
                &mut rng
            ),
            Recovery::GlobalFailure { .. }
        ));
    }

    #[test]
    fn unattempted_recovery_retries_the_least_failing_tried_modality() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
        let mut rng = Rng::new(1, 0);
        for (m, to) in [("M1", Successor::Failure), ("M2", Successor::State("q")), ("M2", Successor::Failure)] {
            a.record("p", m, to, 1.0).unwrap();
        }
        let rule = RecoveryRule::Unattempted;
        // M3 never tried in p: it comes first
        match recover(&a, "p", attempted(&["M1"]), StrategyKind::Normal, rule, &mut rng) {
            Recovery::Retry { modality, candidates, .. } => {
                assert_eq!(modality, "M3");
                assert_eq!(candidates, vec!["M2", "M3"]);
            }
            r => panic!("{r:?}"),
        }
        a.record("p", "M3", Successor::Failure, 1.0).unwrap();
        // all tried: M2 (fails half the time) before M3 (always failed); the paper's rule gives up
        match recover(&a, "p", attempted(&["M1"]), StrategyKind::Normal, rule, &mut rng) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        let paper = recover(&a, "p", attempted(&["M1"]), StrategyKind::Normal, RecoveryRule::Untried, &mut rng);
        assert!(matches!(paper, Recovery::GlobalFailure { .. }), "{paper:?}");
        assert!(matches!(
            recover(&a, "p", attempted(&["M1", "M2", "M3"]), StrategyKind::Normal, rule, &mut rng),
            Recovery::GlobalFailure { .. }
        ));
    }

    #[test]
    fn unfailed_recovery_retries_a_modality_run_but_not_failed_from_the_state() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let mut rng = Rng::new(1, 0);
        for m in ["M1", "M2"] {
            a.record("p", m, Successor::State("q"), 1.0).unwrap();
        }
        a.record("p", "M1", Successor::Failure, 1.0).unwrap();
        // M2 ran from p earlier in this task, then M1 failed there
        let history = TaskHistory { attempted: &["M2", "M1"], failed: &["M1"] };
        match recover(&a, "p", history, StrategyKind::Normal, RecoveryRule::Unfailed, &mut rng) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        let gives_up = recover(&a, "p", history, StrategyKind::Normal, RecoveryRule::Unattempted, &mut rng);
        assert!(matches!(gives_up, Recovery::GlobalFailure { .. }), "{gives_up:?}");
        // both failed from p: global failure
        let history = TaskHistory { attempted: &["M2", "M1"], failed: &["M1", "M2"] };
        let failed = recover(&a, "p", history, StrategyKind::Normal, RecoveryRule::Unfailed, &mut rng);
        assert_eq!(failed, Recovery::GlobalFailure { parent: "p".into(), attempted: vec!["M2".into(), "M1".into()] });
    }
}
