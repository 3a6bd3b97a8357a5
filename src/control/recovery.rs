//! Recovery from a failure (paper section 3.3.2): from the parent state of
//! the failure, try a modality not yet tried there; if none is left, the task
//! fails globally.
//!
//! Under normal control "untried" is [`RecoveryRule`]: the paper's rule
//! (`untried`) means never tried in that state of Σ (and not already
//! attempted from it during this task), which turns every failure in a
//! well-learned state into a global one; `unattempted` (the default) means
//! not yet attempted from that state during this task, preferring modalities
//! never tried there, then the one whose recorded failure probability there
//! is lowest. Under initial expansion, whose rule is "then another random
//! modality", it means not yet attempted from that state during this task.

use serde::Serialize;

use super::{Automaton, RecoveryRule, StrategyKind};
use crate::rng::Rng;

/// What to do after a failure.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Recovery {
    /// Run `modality` from the parent state; `candidates` were the untried ones.
    Retry { parent: String, modality: String, candidates: Vec<String> },
    /// No untried modality is left in the parent state.
    GlobalFailure { parent: String, attempted: Vec<String> },
}

/// The recovery from a failure whose parent state is `parent`; `attempted`
/// lists the modalities already run from that state during this task
/// (including the one that failed).
pub fn recover(
    sigma: &Automaton,
    parent: &str,
    attempted: &[&str],
    strategy: StrategyKind,
    rule: RecoveryRule,
    rng: &mut Rng,
) -> Recovery {
    let unattempted = |names: Vec<String>| -> Vec<String> {
        names.into_iter().filter(|m| !attempted.contains(&m.as_str())).collect()
    };
    let untried = unattempted(sigma.untried(parent).into_iter().map(|a| sigma.modality_name(a).to_string()).collect());
    let candidates = match (strategy, rule) {
        (StrategyKind::Normal, RecoveryRule::Untried) => untried.clone(),
        (StrategyKind::Normal, RecoveryRule::Unattempted) | (StrategyKind::InitialExpansion, _) => {
            unattempted(sigma.modalities().to_vec())
        }
    };
    if candidates.is_empty() {
        return Recovery::GlobalFailure {
            parent: parent.to_string(),
            attempted: attempted.iter().map(|m| m.to_string()).collect(),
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

    #[test]
    fn untried_modalities_then_global_failure() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
        let mut rng = Rng::new(1, 0);
        a.record("p", "M1", Successor::Failure, 4.0).unwrap();
        a.record("p", "M2", Successor::State("q"), 4.0).unwrap();
        match recover(&a, "p", &["M1"], StrategyKind::Normal, RecoveryRule::Untried, &mut rng) {
            Recovery::Retry { modality, candidates, .. } => {
                assert_eq!(candidates, vec!["M3"]);
                assert_eq!(modality, "M3");
            }
            r => panic!("{r:?}"),
        }
        a.record("p", "M3", Successor::Failure, 4.0).unwrap();
        assert_eq!(
            recover(&a, "p", &["M1", "M3"], StrategyKind::Normal, RecoveryRule::Untried, &mut rng),
            Recovery::GlobalFailure { parent: "p".into(), attempted: vec!["M1".into(), "M3".into()] }
        );
        // initial expansion: another random modality not attempted during this task
        match recover(&a, "p", &["M1", "M3"], StrategyKind::InitialExpansion, RecoveryRule::Untried, &mut rng) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        assert!(matches!(
            recover(&a, "p", &["M1", "M2", "M3"], StrategyKind::InitialExpansion, RecoveryRule::Untried, &mut rng),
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
        match recover(&a, "p", &["M1"], StrategyKind::Normal, rule, &mut rng) {
            Recovery::Retry { modality, candidates, .. } => {
                assert_eq!(modality, "M3");
                assert_eq!(candidates, vec!["M2", "M3"]);
            }
            r => panic!("{r:?}"),
        }
        a.record("p", "M3", Successor::Failure, 1.0).unwrap();
        // all tried: M2 (fails half the time) before M3 (always failed); the paper's rule gives up
        match recover(&a, "p", &["M1"], StrategyKind::Normal, rule, &mut rng) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        let paper = recover(&a, "p", &["M1"], StrategyKind::Normal, RecoveryRule::Untried, &mut rng);
        assert!(matches!(paper, Recovery::GlobalFailure { .. }), "{paper:?}");
        assert!(matches!(
            recover(&a, "p", &["M1", "M2", "M3"], StrategyKind::Normal, rule, &mut rng),
            Recovery::GlobalFailure { .. }
        ));
    }
}
