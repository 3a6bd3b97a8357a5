//! Recovery from a failure (paper section 3.3.2): from the parent state of
//! the failure, try a modality not yet tried there; if none is left, the task
//! fails globally.
//!
//! Under normal control "untried" means never tried in that state of Σ (and
//! not already attempted from it during this task). Under initial expansion,
//! whose rule is "then another random modality", it means not yet attempted
//! from that state during this task.

use serde::Serialize;

use super::{Automaton, StrategyKind};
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
pub fn recover(sigma: &Automaton, parent: &str, attempted: &[&str], strategy: StrategyKind, rng: &mut Rng) -> Recovery {
    let candidates: Vec<String> = match strategy {
        StrategyKind::Normal => sigma.untried(parent).into_iter().map(|a| sigma.modality_name(a).to_string()).collect(),
        StrategyKind::InitialExpansion => sigma.modalities().to_vec(),
    }
    .into_iter()
    .filter(|m| !attempted.contains(&m.as_str()))
    .collect();
    if candidates.is_empty() {
        return Recovery::GlobalFailure {
            parent: parent.to_string(),
            attempted: attempted.iter().map(|m| m.to_string()).collect(),
        };
    }
    let modality = candidates[rng.below(candidates.len())].clone();
    Recovery::Retry { parent: parent.to_string(), modality, candidates }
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
        match recover(&a, "p", &["M1"], StrategyKind::Normal, &mut rng) {
            Recovery::Retry { modality, candidates, .. } => {
                assert_eq!(candidates, vec!["M3"]);
                assert_eq!(modality, "M3");
            }
            r => panic!("{r:?}"),
        }
        a.record("p", "M3", Successor::Failure, 4.0).unwrap();
        assert_eq!(
            recover(&a, "p", &["M1", "M3"], StrategyKind::Normal, &mut rng),
            Recovery::GlobalFailure { parent: "p".into(), attempted: vec!["M1".into(), "M3".into()] }
        );
        // initial expansion: another random modality not attempted during this task
        match recover(&a, "p", &["M1", "M3"], StrategyKind::InitialExpansion, &mut rng) {
            Recovery::Retry { modality, .. } => assert_eq!(modality, "M2"),
            r => panic!("{r:?}"),
        }
        assert!(matches!(
            recover(&a, "p", &["M1", "M2", "M3"], StrategyKind::InitialExpansion, &mut rng),
            Recovery::GlobalFailure { .. }
        ));
    }
}
