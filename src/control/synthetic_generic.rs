//! Generic synthetic control automata: every successor drawn uniformly from
//! all the states, so that no state order (and no sweep order) follows the
//! transitions, as in a Σ merged from many robots' experience. Used by
//! `robel automaton generate --shape generic`, `robel bench mdp` and tests.
//!
//! Every state tries every modality. An action has on average
//! [`GenericSpec::outcomes`] outcomes (at least one); each is a failure with
//! probability [`GenericSpec::failure_fraction`], else a state drawn
//! uniformly. A fraction [`GenericSpec::goal_fraction`] of the states,
//! drawn uniformly, are the goals; each of them also has an arrival outcome
//! (one of its modalities ended a navigation there), so that a decision's
//! focused solve has terminal states without the file's goal list. State
//! colours are drawn uniformly from [`GenericSpec::colours`].
//!
//! The progress-axis automata of [`super::synthetic`] favour a sweep from
//! the goals backwards; these do not: their transition graph is one large
//! strongly connected component.
//!
//! ```
//! use robel::control::synthetic_generic::{generic_automaton, GenericSpec};
//! use robel::rng::Rng;
//!
//! let spec = GenericSpec { states: 200, ..GenericSpec::default() };
//! let g = generic_automaton(&spec, &mut Rng::new(1, 0)).unwrap();
//! assert_eq!(g.sigma.states().len(), 200);
//! assert_eq!(g.goals.len(), 2);
//! ```

use super::synthetic::Synthetic;
use super::{Route, StateId, Successor};
use crate::control::Automaton;
use crate::map::CellColour;
use crate::rng::Rng;
use crate::{Error, Result};

/// The shape of a generic automaton.
#[derive(Debug, Clone, PartialEq)]
pub struct GenericSpec {
    pub states: usize,
    pub modalities: usize,
    /// Mean number of distinct outcomes of an action (at least 1).
    pub outcomes: f64,
    /// Share of the states that are goals, in [0, 1] (at least one goal).
    pub goal_fraction: f64,
    /// Share of the outcomes that are failures, in [0, 1].
    pub failure_fraction: f64,
    /// The colours state keys are drawn from (non-empty).
    pub colours: Vec<CellColour>,
}

impl Default for GenericSpec {
    /// 1,000 states, 5 modalities, 1.5 outcomes per action, 1 % goals, 3 % failures.
    fn default() -> Self {
        Self {
            states: 1000,
            modalities: 5,
            outcomes: 1.5,
            goal_fraction: 0.01,
            failure_fraction: 0.03,
            colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor],
        }
    }
}

impl GenericSpec {
    fn check(&self) -> Result<()> {
        let share = |x: f64| (0.0..=1.0).contains(&x);
        if self.states < 2 || self.modalities == 0 {
            return Err(Error::invalid(format!(
                "generic automaton: needs at least 2 states and 1 modality, found {} and {}",
                self.states, self.modalities
            )));
        }
        if !(self.outcomes.is_finite() && self.outcomes >= 1.0) {
            return Err(Error::invalid(format!(
                "generic automaton: outcomes per action must be at least 1, found {}",
                self.outcomes
            )));
        }
        if !share(self.goal_fraction) || !share(self.failure_fraction) {
            return Err(Error::invalid(format!(
                "generic automaton: goal and failure fractions must be in [0, 1], found {} and {}",
                self.goal_fraction, self.failure_fraction
            )));
        }
        if self.colours.is_empty() {
            return Err(Error::invalid("generic automaton: needs at least one colour"));
        }
        Ok(())
    }
}

/// Generates the automaton, its goals (in increasing id order) and a route
/// over the spec's colours (length: one metre per colour).
pub fn generic_automaton(spec: &GenericSpec, rng: &mut Rng) -> Result<Synthetic> {
    spec.check()?;
    let (n, m) = (spec.states, spec.modalities);
    let modalities: Vec<String> = (1..=m).map(|i| format!("M{i}")).collect();
    let mut sigma = Automaton::new(modalities)?;
    for i in 0..n {
        let colour = spec.colours[rng.below(spec.colours.len())];
        sigma.ensure_state(&format!("s{i},colour={colour}"))?;
    }
    // a cost factor per modality, so that the best modality differs between states
    let factor: Vec<f64> = (0..m).map(|_| rng.range(0.5, 2.0)).collect();
    let extra = spec.outcomes - 1.0;
    for s in 0..n as StateId {
        for (a, f) in factor.iter().enumerate() {
            // 1 + floor(extra) outcomes, plus one with the fractional probability
            let mut outcomes = 1 + extra.floor() as usize;
            if rng.uniform() < extra.fract() {
                outcomes += 1;
            }
            for _ in 0..outcomes {
                let to = if rng.uniform() < spec.failure_fraction {
                    Successor::Failure
                } else {
                    Successor::State(rng.below(n) as StateId)
                };
                let count = 1 + rng.below(20) as u64;
                sigma.add_ids(s, a as u16, to, count, f * rng.range(1.0, 10.0))?;
            }
        }
    }
    let goals = draw_goals(n, spec.goal_fraction, rng);
    for &g in &goals {
        let a = rng.below(m) as u16;
        sigma.add_ids(g, a, Successor::Arrival, 1 + rng.below(5) as u64, factor[a as usize] * rng.range(1.0, 10.0))?;
    }
    let route = Route::from_colours(spec.colours.clone(), spec.colours.len() as f64);
    Ok(Synthetic { sigma, goals, route })
}

/// max(1, round(fraction · n)) distinct states drawn uniformly, in increasing order.
fn draw_goals(n: usize, fraction: f64, rng: &mut Rng) -> Vec<StateId> {
    let k = ((fraction * n as f64).round() as usize).clamp(1, n);
    // a partial Fisher–Yates shuffle
    let mut ids: Vec<StateId> = (0..n as StateId).collect();
    for i in 0..k {
        let j = i + rng.below(n - i);
        ids.swap(i, j);
    }
    let mut goals = ids[..k].to_vec();
    goals.sort_unstable();
    goals
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shape_follows_the_spec_and_the_seed() {
        let spec = GenericSpec { states: 5000, ..GenericSpec::default() };
        let a = generic_automaton(&spec, &mut Rng::new(3, 0)).unwrap();
        let b = generic_automaton(&spec, &mut Rng::new(3, 0)).unwrap();
        assert_eq!(a.sigma, b.sigma, "same seed, same automaton");
        assert_eq!(a.goals, b.goals);
        assert_eq!(a.goals.len(), 50);
        let outcomes: Vec<_> = a.sigma.states().iter().flat_map(|s| &s.actions).flat_map(|x| &x.outcomes).collect();
        let actions = a.sigma.states().iter().map(|s| s.actions.len()).sum::<usize>();
        assert_eq!(actions, 5000 * 5, "every state tries every modality");
        let per_action = (outcomes.len() - 50) as f64 / actions as f64;
        assert!((per_action - 1.5).abs() < 0.05, "{per_action}");
        let failures = outcomes.iter().filter(|o| o.to == Successor::Failure).count() as f64 / outcomes.len() as f64;
        assert!((failures - 0.03).abs() < 0.01, "{failures}");
        // no order: forward and backward successors are as frequent
        let (mut forward, mut backward) = (0, 0);
        for (s, entry) in a.sigma.states().iter().enumerate() {
            for o in entry.actions.iter().flat_map(|x| &x.outcomes) {
                match o.to {
                    Successor::State(t) if t as usize > s => forward += 1,
                    Successor::State(t) if (t as usize) < s => backward += 1,
                    _ => {}
                }
            }
        }
        let ratio = forward as f64 / backward as f64;
        assert!((0.9..1.1).contains(&ratio), "{forward} forward, {backward} backward");
    }

    #[test]
    fn bad_specs_are_refused() {
        for spec in [
            GenericSpec { states: 1, ..GenericSpec::default() },
            GenericSpec { outcomes: 0.5, ..GenericSpec::default() },
            GenericSpec { goal_fraction: 1.5, ..GenericSpec::default() },
            GenericSpec { failure_fraction: -0.1, ..GenericSpec::default() },
            GenericSpec { colours: Vec::new(), ..GenericSpec::default() },
        ] {
            assert!(generic_automaton(&spec, &mut Rng::new(1, 0)).is_err(), "{spec:?}");
        }
    }
}
