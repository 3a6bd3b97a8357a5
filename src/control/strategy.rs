//! The learning strategies (paper section 3.3.3): which modality to run
//! without computing the policy.
//!
//! - Initial expansion: a random modality is pursued until it succeeds or
//!   fails fatally; then (see [`super::recover`]) another random one.
//! - Normal control: in a state where a modality is untried, a random untried
//!   one is run "without any computation of π" (the paper's experiment); in a
//!   state where a modality has fewer than `min_samples` samples, a random one
//!   among the least sampled is run; otherwise the policy decides.
//!
//! Both gather statistics, so both apply only while Σ learns
//! ([`Learning::On`]); a frozen Σ ([`Learning::Frozen`]) never explores.

use super::{Automaton, ModalityId};
use crate::rng::Rng;

/// Whether Σ learns from the decisions' outcomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Learning {
    /// Transitions are recorded: exploring gathers statistics.
    On,
    /// Σ is used unchanged: exploring is pointless, π (or back-off) decides.
    Frozen,
}

/// A modality chosen to gather statistics, and why.
#[derive(Debug, Clone, PartialEq)]
pub enum Exploration {
    /// Initial expansion: keep the running modality (`kept`) or draw a new one.
    Expansion { modality: ModalityId, kept: bool },
    /// A modality never tried in this state.
    Untried { modality: ModalityId, untried: Vec<ModalityId> },
    /// A modality with fewer than `min_samples` samples here.
    UnderSampled { modality: ModalityId, samples: u64 },
}

impl Exploration {
    pub fn modality(&self) -> ModalityId {
        match self {
            Exploration::Expansion { modality, .. }
            | Exploration::Untried { modality, .. }
            | Exploration::UnderSampled { modality, .. } => *modality,
        }
    }
}

/// Initial expansion: the running modality if any, else a uniformly random one.
pub fn expansion_choice(sigma: &Automaton, running: Option<&str>, rng: &mut Rng) -> Exploration {
    match running.and_then(|m| sigma.modality_id(m)) {
        Some(modality) => Exploration::Expansion { modality, kept: true },
        None => Exploration::Expansion { modality: rng.below(sigma.modalities().len()) as ModalityId, kept: false },
    }
}

/// Normal control's exploration in state `key`, or `None` when every modality
/// has at least `min_samples` samples there (the policy decides).
pub fn exploration_choice(sigma: &Automaton, key: &str, min_samples: u64, rng: &mut Rng) -> Option<Exploration> {
    let untried = sigma.untried(key);
    if !untried.is_empty() {
        let modality = untried[rng.below(untried.len())];
        return Some(Exploration::Untried { modality, untried });
    }
    let s = sigma.state_id(key)?;
    let counts: Vec<(ModalityId, u64)> =
        (0..sigma.modalities().len() as ModalityId).map(|a| (a, sigma.samples(s, a))).collect();
    let least = counts.iter().map(|c| c.1).min()?;
    if least >= min_samples {
        return None;
    }
    let candidates: Vec<ModalityId> = counts.iter().filter(|c| c.1 == least).map(|c| c.0).collect();
    Some(Exploration::UnderSampled { modality: candidates[rng.below(candidates.len())], samples: least })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Successor;

    #[test]
    fn untried_first_then_least_sampled_then_none() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
        let mut rng = Rng::new(3, 0);
        a.record("s", "M1", Successor::State("t"), 1.0).unwrap();
        match exploration_choice(&a, "s", 2, &mut rng).unwrap() {
            Exploration::Untried { modality, untried } => {
                assert_eq!(untried, vec![1, 2]);
                assert!(untried.contains(&modality));
            }
            e => panic!("{e:?}"),
        }
        a.record("s", "M2", Successor::State("t"), 1.0).unwrap();
        a.record("s", "M2", Successor::State("t"), 1.0).unwrap();
        a.record("s", "M3", Successor::Failure, 1.0).unwrap();
        a.record("s", "M3", Successor::Failure, 1.0).unwrap();
        assert_eq!(
            exploration_choice(&a, "s", 2, &mut rng),
            Some(Exploration::UnderSampled { modality: 0, samples: 1 }),
            "M1 is the only one below 2 samples"
        );
        assert_eq!(exploration_choice(&a, "s", 1, &mut rng), None);
        assert!(matches!(exploration_choice(&a, "unknown", 1, &mut rng), Some(Exploration::Untried { .. })));
        assert_eq!(expansion_choice(&a, Some("M2"), &mut rng), Exploration::Expansion { modality: 1, kept: true });
        let drawn: std::collections::HashSet<_> =
            (0..50).map(|_| expansion_choice(&a, None, &mut rng).modality()).collect();
        assert_eq!(drawn.len(), 3, "every modality can be drawn");
    }
}
