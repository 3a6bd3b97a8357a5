//! The control automaton Σ = {S, A, P, C} (paper section 3.3): states are
//! created when first met, every transition s —a→ s' is counted, and
//!
//! - P(s'|s, a) = n(s, a, s') / n(s, a),
//! - C(a, s, s') = the count-weighted mean cost of the observed transitions
//!   (traversal time plus control steps, see [`super::transition_cost`]).
//!
//! Failure and arrival are outcomes like any other ([`Successor`]): a
//! failure ends the modality's run (terminal, cost F in the policy), an
//! arrival ends the navigation at its goal (terminal, no further cost). The
//! modalities are fixed at creation; Σ knows which were tried in which state
//! (those with at least one recorded outcome there). Σ keeps statistics, not
//! probabilities, so two automata merge by adding them ([`Automaton::merge`]).
//!
//! States are identified by their key (see [`super::ControlState::key`]);
//! Σ reads only the key's `colour` field (for the goal projection).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::{key_colour, DecisionMemo, ForwardArcs, Mdp, Predecessors, WarmStarts};
use crate::map::CellColour;
use crate::{Error, Result};

/// Index of a state in Σ.
pub type StateId = u32;
/// Index of a modality in Σ's modality list.
pub type ModalityId = u16;

/// Where a transition s —a→ · ends: a state s' (by id, or by key when
/// recording), a failure, or the arrival at the navigation's goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Successor<S> {
    State(S),
    Failure,
    Arrival,
}

impl<S> Successor<S> {
    /// The state s', if the transition ends in one.
    pub fn state(self) -> Option<S> {
        match self {
            Successor::State(s) => Some(s),
            Successor::Failure | Successor::Arrival => None,
        }
    }

    pub fn map<T>(self, f: impl FnOnce(S) -> T) -> Successor<T> {
        match self {
            Successor::State(s) => Successor::State(f(s)),
            Successor::Failure => Successor::Failure,
            Successor::Arrival => Successor::Arrival,
        }
    }

    /// [`Successor::map`] with a fallible `f`.
    pub fn try_map<T, E>(self, f: impl FnOnce(S) -> std::result::Result<T, E>) -> std::result::Result<Successor<T>, E> {
        Ok(match self {
            Successor::State(s) => Successor::State(f(s)?),
            Successor::Failure => Successor::Failure,
            Successor::Arrival => Successor::Arrival,
        })
    }

    pub fn as_ref(&self) -> Successor<&S> {
        match self {
            Successor::State(s) => Successor::State(s),
            Successor::Failure => Successor::Failure,
            Successor::Arrival => Successor::Arrival,
        }
    }

    pub fn is_failure(&self) -> bool {
        matches!(self, Successor::Failure)
    }

    /// The successor a state key or `None` stands for in the exchange formats,
    /// where `to: null` is a failure unless `arrived` says the goal was reached.
    pub fn from_parts(to: Option<S>, arrived: bool) -> std::result::Result<Self, &'static str> {
        match (to, arrived) {
            (Some(s), false) => Ok(Successor::State(s)),
            (None, false) => Ok(Successor::Failure),
            (None, true) => Ok(Successor::Arrival),
            (Some(_), true) => Err("an arrival has no successor state: \"to\" must be null when \"arrived\" is true"),
        }
    }
}

/// The statistics of one outcome s' of (s, a).
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeStats {
    pub to: Successor<StateId>,
    /// n(s, a, s').
    pub count: u64,
    /// C(a, s, s'): mean cost of the observed transitions, seconds.
    pub mean_cost: f64,
}

/// The statistics of a modality `a` run in a state.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionStats {
    pub modality: ModalityId,
    /// n(s, a): the sum of the outcomes' counts.
    pub count: u64,
    pub outcomes: Vec<OutcomeStats>,
}

impl ActionStats {
    /// P(s'|s, a) of an outcome.
    pub fn probability(&self, outcome: &OutcomeStats) -> f64 {
        outcome.count as f64 / self.count as f64
    }

    /// The probability that running the modality here ends in failure.
    pub fn failure_probability(&self) -> f64 {
        self.outcomes.iter().filter(|o| o.to.is_failure()).map(|o| o.count).sum::<u64>() as f64 / self.count as f64
    }
}

/// A state of Σ.
#[derive(Debug, Clone, PartialEq)]
pub struct StateEntry {
    pub key: String,
    /// The colour read from the key.
    pub colour: Option<CellColour>,
    /// The modalities tried here, in the order first tried.
    pub actions: Vec<ActionStats>,
}

/// The whole of Σ compiled for value iteration (local index = state id), with its predecessors,
/// and for the route projection its arcs and the states' colours (read without touching the
/// state entries).
#[derive(Debug)]
pub struct CompiledSigma {
    pub failure_cost: f64,
    pub discount: f64,
    pub mdp: Mdp,
    pub preds: Predecessors,
    pub arcs: ForwardArcs,
    pub colours: Vec<Option<CellColour>>,
    /// What decisions keep between them on this compiled form (see [`DecisionMemo`]).
    pub memo: Mutex<DecisionMemo>,
}

/// The last [`CompiledSigma`], dropped whenever Σ changes, and the values of
/// the last solves (by goal set and state id), kept across changes as the
/// next solve's start. Not part of Σ's value: clones start empty and comparisons ignore it.
#[derive(Default)]
struct CompiledCache(Mutex<CacheEntries>);

#[derive(Default)]
struct CacheEntries {
    compiled: Option<Arc<CompiledSigma>>,
    values: WarmStarts,
}

impl Clone for CompiledCache {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for CompiledCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for CompiledCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CompiledCache")
    }
}

impl CompiledCache {
    fn lock(&self) -> std::sync::MutexGuard<'_, CacheEntries> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn clear(&mut self) {
        self.0.get_mut().unwrap_or_else(|e| e.into_inner()).compiled = None;
    }

    /// Applies `f` to the compiled form if there is one and no decision holds
    /// it; false when there is none, it is shared, or `f` refuses.
    fn patch(&mut self, f: impl FnOnce(&mut CompiledSigma) -> bool) -> bool {
        let entries = self.0.get_mut().unwrap_or_else(|e| e.into_inner());
        entries.compiled.as_mut().and_then(Arc::get_mut).is_some_and(f)
    }
}

/// The control automaton.
#[derive(Debug, Clone, PartialEq)]
pub struct Automaton {
    modalities: Vec<String>,
    states: Vec<StateEntry>,
    index: HashMap<String, StateId>,
    transitions: u64,
    compiled: CompiledCache,
}

impl Automaton {
    /// An empty automaton over these modalities (non-empty, distinct names, at most 65 535).
    pub fn new(modalities: Vec<String>) -> Result<Self> {
        if modalities.is_empty() || modalities.len() > ModalityId::MAX as usize {
            return Err(Error::invalid(format!("automaton: needs 1 to 65535 modalities, found {}", modalities.len())));
        }
        for (i, m) in modalities.iter().enumerate() {
            if m.is_empty() || m.contains(',') || m.contains('=') {
                return Err(Error::invalid(format!(
                    "automaton: modality name \"{m}\" must be non-empty, without ',' or '='"
                )));
            }
            if modalities[..i].contains(m) {
                return Err(Error::invalid(format!("automaton: modality \"{m}\" listed twice")));
            }
        }
        Ok(Self {
            modalities,
            states: Vec::new(),
            index: HashMap::new(),
            transitions: 0,
            compiled: CompiledCache::default(),
        })
    }

    pub fn modalities(&self) -> &[String] {
        &self.modalities
    }

    pub fn modality_id(&self, name: &str) -> Option<ModalityId> {
        self.modalities.iter().position(|m| m == name).map(|i| i as ModalityId)
    }

    pub fn modality_name(&self, id: ModalityId) -> &str {
        &self.modalities[id as usize]
    }

    pub fn states(&self) -> &[StateEntry] {
        &self.states
    }

    pub fn state(&self, id: StateId) -> &StateEntry {
        &self.states[id as usize]
    }

    pub fn state_id(&self, key: &str) -> Option<StateId> {
        self.index.get(key).copied()
    }

    /// Σ compiled for value iteration with failure cost F and discount γ, with
    /// its predecessors; kept until Σ changes (or F or γ differ), so repeated
    /// decisions between two recorded transitions compile once.
    pub fn compiled(&self, failure_cost: f64, discount: f64) -> Arc<CompiledSigma> {
        let mut cache = self.compiled.lock();
        if let Some(c) = cache.compiled.as_ref().filter(|c| c.failure_cost == failure_cost && c.discount == discount) {
            return Arc::clone(c);
        }
        let all: Vec<StateId> = (0..self.states.len() as StateId).collect();
        let mdp = Mdp::compile(self, &all, failure_cost, discount);
        let preds = Predecessors::of(&mdp);
        let arcs = ForwardArcs::of(&mdp);
        let colours = self.states.iter().map(|s| s.colour).collect();
        let memo = Mutex::default();
        let c = Arc::new(CompiledSigma { failure_cost, discount, mdp, preds, arcs, colours, memo });
        cache.compiled = Some(Arc::clone(&c));
        c
    }

    /// The values to warm-start a solve towards the goal set `goals` from:
    /// those of the last solve towards the same set, else of the last solve
    /// (by state id; states added since have none; see [`WarmStarts`]).
    pub fn last_values(&self, goals: &[u32]) -> Vec<f64> {
        self.compiled.lock().values.get(goals)
    }

    /// Keeps a solve's values towards `goals` (by state id) for [`Automaton::last_values`].
    pub fn keep_values(&self, goals: &[u32], values: &[f64]) {
        self.compiled.lock().values.keep(goals, values.to_vec());
    }

    /// [`Automaton::last_values`] without a copy when `goals` were solved
    /// before: those values are taken (until [`Automaton::put_values`]).
    pub fn take_values(&self, goals: &[u32]) -> Vec<f64> {
        self.compiled.lock().values.take(goals)
    }

    /// [`Automaton::keep_values`] without a copy.
    pub fn put_values(&self, goals: &[u32], values: Vec<f64>) {
        self.compiled.lock().values.keep(goals, values);
    }

    /// The number of recorded transitions (the sum of all counts).
    pub fn transition_count(&self) -> u64 {
        self.transitions
    }

    /// The number of distinct (s, a, s') triples.
    pub fn edge_count(&self) -> usize {
        self.states.iter().flat_map(|s| &s.actions).map(|a| a.outcomes.len()).sum()
    }

    /// The state with this key, created when first met.
    pub fn ensure_state(&mut self, key: &str) -> Result<StateId> {
        if let Some(&id) = self.index.get(key) {
            return Ok(id);
        }
        if key.is_empty() {
            return Err(Error::invalid("automaton: a state key may not be empty"));
        }
        let id = StateId::try_from(self.states.len())
            .ok()
            .filter(|&id| id != StateId::MAX)
            .ok_or_else(|| Error::invalid("automaton: too many states"))?;
        self.compiled.clear();
        self.states.push(StateEntry { key: key.to_string(), colour: key_colour(key), actions: Vec::new() });
        self.index.insert(key.to_string(), id);
        Ok(id)
    }

    /// The statistics of modality `a` in state `s`, if tried there.
    pub fn action(&self, s: StateId, a: ModalityId) -> Option<&ActionStats> {
        self.states[s as usize].actions.iter().find(|x| x.modality == a)
    }

    /// n(s, a): how often `a` was run in `s` (0 if never).
    pub fn samples(&self, s: StateId, a: ModalityId) -> u64 {
        self.action(s, a).map_or(0, |x| x.count)
    }

    /// The modalities never tried in state `key` (all of them for a state not yet in Σ).
    pub fn untried(&self, key: &str) -> Vec<ModalityId> {
        let all = 0..self.modalities.len() as ModalityId;
        match self.state_id(key) {
            None => all.collect(),
            Some(s) => all.filter(|&a| self.action(s, a).is_none()).collect(),
        }
    }

    /// Records one transition `from —modality→ to` of cost `cost` (seconds).
    pub fn record(&mut self, from: &str, modality: &str, to: Successor<&str>, cost: f64) -> Result<()> {
        self.add(from, modality, to, 1, cost)
    }

    /// Checks that [`Automaton::record`] would accept this transition, without recording it.
    pub fn check(&self, from: &str, modality: &str, to: Successor<&str>, cost: f64) -> Result<()> {
        if self.modality_id(modality).is_none() {
            return Err(Error::invalid(format!(
                "automaton: modality \"{modality}\" is not one of {}",
                self.modalities.join(", ")
            )));
        }
        if !(cost.is_finite() && cost >= 0.0) {
            return Err(Error::invalid(format!("automaton: transition cost must be finite and >= 0, found {cost}")));
        }
        if from.is_empty() || to == Successor::State("") {
            return Err(Error::invalid("automaton: a state key may not be empty"));
        }
        Ok(())
    }

    /// Adds `count` transitions of mean cost `mean_cost` (used by import, merge and the journal).
    pub fn add(&mut self, from: &str, modality: &str, to: Successor<&str>, count: u64, mean_cost: f64) -> Result<()> {
        self.check(from, modality, to, mean_cost)?;
        let a = self.modality_id(modality).expect("checked");
        if count == 0 {
            return Err(Error::invalid("automaton: a transition count must be at least 1"));
        }
        let s = self.ensure_state(from)?;
        let t = to.try_map(|k| self.ensure_state(k))?;
        self.add_ids(s, a, t, count, mean_cost)
    }

    /// [`Automaton::add`] for states and a modality already in Σ, by id.
    pub fn add_ids(
        &mut self,
        s: StateId,
        a: ModalityId,
        t: Successor<StateId>,
        count: u64,
        mean_cost: f64,
    ) -> Result<()> {
        let n = self.states.len();
        if s as usize >= n || t.state().is_some_and(|t| t as usize >= n) || a as usize >= self.modalities.len() {
            return Err(Error::invalid("automaton: state or modality id out of range"));
        }
        if !(mean_cost.is_finite() && mean_cost >= 0.0) {
            return Err(Error::invalid(format!(
                "automaton: transition cost must be finite and >= 0, found {mean_cost}"
            )));
        }
        if count == 0 {
            return Err(Error::invalid("automaton: a transition count must be at least 1"));
        }
        let actions = &mut self.states[s as usize].actions;
        let known = actions.iter().any(|x| x.modality == a && x.outcomes.iter().any(|o| o.to == t));
        let action = match actions.iter().position(|x| x.modality == a) {
            Some(i) => &mut actions[i],
            None => {
                actions.push(ActionStats { modality: a, count: 0, outcomes: Vec::new() });
                actions.last_mut().expect("just pushed")
            }
        };
        action.count += count;
        match action.outcomes.iter_mut().find(|o| o.to == t) {
            Some(o) => {
                let n = o.count + count;
                o.mean_cost += (mean_cost - o.mean_cost) * (count as f64 / n as f64);
                o.count = n;
            }
            None => action.outcomes.push(OutcomeStats { to: t, count, mean_cost }),
        }
        self.transitions += count;
        // a known outcome changes only numbers: patch the compiled form in place
        let entry = &self.states[s as usize];
        if !(known
            && self.compiled.patch(|c| {
                let patched = c.mdp.patch_action(&mut c.preds, s, entry, a, c.failure_cost, c.discount);
                if patched {
                    c.arcs.refresh(&c.mdp, s);
                    c.memo.get_mut().unwrap_or_else(|e| e.into_inner()).patched();
                }
                patched
            }))
        {
            self.compiled.clear();
        }
        Ok(())
    }

    /// Adds another automaton's statistics to this one: counts add, mean costs
    /// combine weighted by count. Modalities unknown here are appended.
    pub fn merge(&mut self, other: &Automaton) -> Result<()> {
        for m in &other.modalities {
            if self.modality_id(m).is_none() {
                if self.modalities.len() == ModalityId::MAX as usize {
                    return Err(Error::invalid("automaton merge: too many modalities"));
                }
                self.modalities.push(m.clone());
            }
        }
        for s in &other.states {
            self.ensure_state(&s.key)?;
        }
        for s in &other.states {
            for a in &s.actions {
                for o in &a.outcomes {
                    let to = o.to.map(|t| other.state(t).key.as_str());
                    self.add(&s.key, other.modality_name(a.modality), to, o.count, o.mean_cost)?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sigma() -> Automaton {
        Automaton::new(vec!["M1".into(), "M2".into()]).unwrap()
    }

    #[test]
    fn statistics_give_probabilities_and_mean_costs() {
        let mut a = sigma();
        a.record("s", "M1", Successor::State("t"), 10.0).unwrap();
        a.record("s", "M1", Successor::State("t"), 20.0).unwrap();
        a.record("s", "M1", Successor::State("u"), 5.0).unwrap();
        a.record("s", "M1", Successor::Failure, 3.0).unwrap();
        let s = a.state_id("s").unwrap();
        let stats = a.action(s, 0).unwrap();
        assert_eq!(stats.count, 4);
        let t = &stats.outcomes[0];
        assert_eq!((t.count, t.mean_cost), (2, 15.0));
        assert_eq!(stats.probability(t), 0.5);
        assert_eq!(stats.failure_probability(), 0.25);
        assert_eq!(a.states().len(), 3, "s, t and u; failure is not a state");
        assert_eq!(a.untried("s"), vec![1]);
        assert_eq!(a.untried("t"), vec![0, 1]);
        assert_eq!(a.untried("never-seen"), vec![0, 1]);
        assert_eq!(a.samples(s, 0), 4);
        assert_eq!(a.transition_count(), 4);
        assert_eq!(a.edge_count(), 3);
        assert!(a.record("s", "M3", Successor::Failure, 1.0).unwrap_err().to_string().contains("M3"));
        assert!(a.record("s", "M1", Successor::Failure, f64::NAN).is_err());
    }

    #[test]
    fn merge_adds_counts_and_weights_costs() {
        let mut a = sigma();
        a.add("s", "M1", Successor::State("t"), 3, 10.0).unwrap();
        let mut b = Automaton::new(vec!["M2".into(), "M1".into(), "M3".into()]).unwrap();
        b.add("s", "M1", Successor::State("t"), 1, 30.0).unwrap();
        b.add("s", "M3", Successor::Failure, 2, 4.0).unwrap();
        b.add("v", "M2", Successor::State("s"), 1, 1.0).unwrap();
        a.merge(&b).unwrap();
        assert_eq!(a.modalities(), &["M1", "M2", "M3"]);
        let s = a.state_id("s").unwrap();
        let o = &a.action(s, 0).unwrap().outcomes[0];
        assert_eq!(o.count, 4);
        assert!((o.mean_cost - 15.0).abs() < 1e-12, "(3·10 + 1·30) / 4");
        assert_eq!(a.action(s, 2).unwrap().failure_probability(), 1.0);
        assert_eq!(a.transition_count(), 7);
    }

    #[test]
    fn bad_modality_lists_are_rejected() {
        assert!(Automaton::new(vec![]).is_err());
        assert!(Automaton::new(vec!["M1".into(), "M1".into()]).unwrap_err().to_string().contains("twice"));
        assert!(Automaton::new(vec!["a,b".into()]).is_err());
    }

    #[test]
    fn records_of_known_outcomes_patch_the_compiled_form_exactly() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let keys = ["s", "t", "u"];
        let mut rng = crate::rng::Rng::new(7, 0);
        let pick = |rng: &mut crate::rng::Rng| match rng.below(5) {
            0 => Successor::Failure,
            1 => Successor::Arrival,
            i => Successor::State(keys[i - 2]),
        };
        for _ in 0..40 {
            let (from, m) = (keys[rng.below(3)], ["M1", "M2"][rng.below(2)]);
            a.record(from, m, pick(&mut rng), rng.range(0.0, 10.0)).unwrap();
        }
        let mut patched = 0;
        for _ in 0..200 {
            let before = a.compiled(100.0, 0.9);
            drop(before);
            let (from, m) = (keys[rng.below(3)], ["M1", "M2"][rng.below(2)]);
            a.record(from, m, pick(&mut rng), rng.range(0.0, 10.0)).unwrap();
            let cached = a.compiled.lock().compiled.clone();
            if let Some(c) = cached {
                patched += 1;
                let all: Vec<StateId> = (0..a.states().len() as StateId).collect();
                let fresh = Mdp::compile(&a, &all, 100.0, 0.9);
                assert_eq!(c.mdp, fresh);
                assert_eq!(c.preds, Predecessors::of(&fresh));
                // the projection's arcs follow the patch; their cost bounds may be looser
                let arcs = ForwardArcs::of(&fresh);
                for s in 0..a.states().len() as StateId {
                    assert_eq!(c.arcs.from(s), arcs.from(s));
                }
                assert!(c.arcs.cheapest() <= arcs.cheapest() && c.arcs.dearest() >= arcs.dearest());
            }
        }
        assert!(patched > 100, "most records hit a known outcome: {patched}");
        // a decision holding the compiled form keeps it unchanged: the record recompiles instead
        let held = a.compiled(100.0, 0.9);
        a.record("s", "M1", Successor::Failure, 1.0).unwrap();
        assert!(!Arc::ptr_eq(&held, &a.compiled(100.0, 0.9)));
    }
}
