//! Synthetic control automata from a seeded [`Rng`], for benchmarks, tests
//! and `robel automaton generate`.
//!
//! The states lie along a progress axis (index 0 .. n), cut into regions
//! whose colours are the route's σ_r; every state tries every modality, each
//! with a few outcomes: mostly forward (up to n/25 states ahead), sometimes
//! back, sometimes failure (one failure in 3 to 21 runs of a failing action). Each modality has its own cost factor per region, so
//! the best modality changes along the route. Goals are the last 1 % of
//! states. Nothing here is tuned to a result: it only gives Σ a realistic
//! shape (sparse, locally connected, with cycles and failures).

use super::{Automaton, Route, StateId, Successor};
use crate::map::CellColour;
use crate::rng::Rng;
use crate::Result;

/// The shape of a synthetic automaton.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticSpec {
    pub states: usize,
    pub modalities: usize,
    /// Target number of distinct (s, a, s') entries (at least one per state and modality).
    pub edges: usize,
    /// Colours of the regions along the progress axis.
    pub colours: Vec<CellColour>,
    /// Probability that an action has a failure outcome.
    pub failure_rate: f64,
}

/// A synthetic Σ with its goal states and the route whose colours it follows.
#[derive(Debug, Clone)]
pub struct Synthetic {
    pub sigma: Automaton,
    pub goals: Vec<StateId>,
    pub route: Route,
}

/// Generates the automaton; `key_of(i, colour, rng)` names state `i` (keys must be distinct).
pub fn synthetic_automaton(
    spec: &SyntheticSpec,
    mut key_of: impl FnMut(usize, CellColour, &mut Rng) -> String,
    rng: &mut Rng,
) -> Result<Synthetic> {
    let n = spec.states.max(2);
    let m = spec.modalities.max(1);
    let regions = spec.colours.len().max(1);
    let colour_of = |i: usize| spec.colours.get(i * regions / n).copied().unwrap_or(CellColour::OpenArea);
    let modalities: Vec<String> = (1..=m).map(|i| format!("M{i}")).collect();
    let mut sigma = Automaton::new(modalities.clone())?;
    let keys: Vec<String> = (0..n).map(|i| key_of(i, colour_of(i), rng)).collect();
    for k in &keys {
        sigma.ensure_state(k)?;
    }
    let factor: Vec<Vec<f64>> = (0..regions).map(|_| (0..m).map(|_| rng.range(0.5, 2.0)).collect()).collect();
    let per_action = (spec.edges as f64 / (n * m) as f64).max(1.0);
    // a transition moves up to `span` states ahead (a fifth of that back), so a
    // navigation from the first states to the goals takes a few tens of transitions
    let span = (n / 25).max(5) as i64;
    for i in 0..n {
        let region = i * regions / n;
        for (a, name) in modalities.iter().enumerate() {
            // per_action outcomes on average: the integer part, plus one with the fractional probability
            let mut outcomes = per_action.floor() as usize;
            if rng.uniform() < per_action.fract() {
                outcomes += 1;
            }
            let fails = rng.uniform() < spec.failure_rate;
            for o in 0..outcomes.max(1) {
                if fails && o == 0 {
                    sigma.add(&keys[i], name, Successor::Failure, 1, rng.range(1.0, 20.0))?;
                    continue;
                }
                let count = 2 + rng.below(19) as u64;
                let step = rng.below(span as usize + span as usize / 5 + 1) as i64 - span / 5;
                let j = (i as i64 + step).clamp(0, n as i64 - 1) as usize;
                let cost = factor[region][a] * rng.range(3.0, 10.0) * (1.0 + step.unsigned_abs() as f64 / span as f64);
                sigma.add(&keys[i], name, Successor::State(&keys[j]), count, cost)?;
            }
        }
    }
    let goals = ((n - n.div_ceil(100))..n).map(|i| i as StateId).collect();
    let route = Route::from_colours(spec.colours.clone(), regions as f64);
    Ok(Synthetic { sigma, goals, route })
}

/// A plain key `s<i>,colour=<colour>`.
pub fn plain_key(i: usize, colour: CellColour, _: &mut Rng) -> String {
    format!("s{i},colour={colour}")
}
