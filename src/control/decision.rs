//! The decision the supervisor asks for at each control-state change: a pure
//! function of (Σ, s0, route, strategy, Rng) returning the modality to run,
//! why, and S_g: enough for an `explain` command.
//!
//! Order of the rules: a state s0 never seen (no outcome in Σ) with a frozen
//! Σ (or under normal control with `backoff_learning`) is decided by the policy of its back-off
//! proxy (see [`super::find_proxy`]) when there is one; initial expansion
//! keeps or draws a random modality; while Σ learns, under normal control an
//! untried or under-sampled modality in s0 is run without computing π (so the
//! second visit of a state first decided by back-off explores); a frozen Σ
//! never explores, except that a state with neither outcome nor proxy gets a
//! random modality; otherwise the route is projected into Σ (S_g) and
//! value iteration over the states Dijkstra explored gives π(s0), towards S_g
//! and the arrivals at a goal Σ has seen from those states (terminal, value
//! 0). When neither exists (no state projects the route, no arrival known)
//! the choice is a one-step look-ahead: Q(a) = Σ P(s'|s0,a)·(C + γ·V(s')) with
//! V = 0 for states and F for failure, i.e. the cheapest, least failing
//! modality. [`hold`] then keeps a modality that has not yet run
//! `min_run_s`, whatever was decided.

use schemars::JsonSchema;
use serde::Serialize;

use std::sync::TryLockError;

use super::{
    expansion_choice, exploration_choice, find_proxy, key_modality, route_goals, Automaton, ControlConfig,
    DecisionMemo, Exploration, Learning, Mdp, ModalityId, Reused, Route, SolveOptions, StateId, StrategyKind,
};
use crate::rng::Rng;

/// Q(s0, a) of one modality, and how often it was run in s0.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ModalityValue {
    pub modality: String,
    /// Unbounded (never reaching a goal) is written as null, as JSON has no infinity.
    #[schemars(with = "Option<f64>")]
    pub q: f64,
    pub samples: u64,
}

/// Why a modality was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reason {
    /// Initial expansion: the running modality was kept, or a random one drawn.
    InitialExpansion { kept: bool },
    /// The modality was never tried in s0 (`untried` lists all such).
    Untried { untried: Vec<String> },
    /// The modality has fewer than `min_samples` samples in s0.
    UnderSampled { samples: u64, min_samples: u64 },
    /// π(s0) of the value iteration towards S_g.
    Policy {
        #[schemars(with = "Option<f64>")]
        value: f64,
        values: Vec<ModalityValue>,
        explored: usize,
        sweeps: usize,
        converged: bool,
    },
    /// S_g is empty and no arrival is known: one-step look-ahead.
    NoGoal { values: Vec<ModalityValue>, explored: usize },
    /// s0 was never seen (no outcome in Σ): `decided` is the policy (or
    /// look-ahead) of the seen state `proxy`, found by dropping the key fields
    /// `dropped`; `matched` seen states matched at that step.
    BackOff { proxy: String, dropped: Vec<String>, matched: usize, decided: Box<Reason> },
    /// The running modality was kept: it had run `running_s`, less than
    /// `min_run_s`, when the decision `decided` wanted `wanted`.
    Held { wanted: String, running_s: f64, min_run_s: f64, decided: Box<Reason> },
}

/// A decision, serializable for `explain` and the live view.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Decision {
    /// s0's key.
    pub state: String,
    pub modality: String,
    pub reason: Reason,
    /// S_g (keys); empty when the policy was not computed.
    pub goals: Vec<String>,
}

/// Chooses the modality to run in state `s0` (a key) for `route`; `learning`
/// says whether Σ learns from the outcome (a frozen Σ never explores).
pub fn decide(
    sigma: &Automaton,
    s0: &str,
    route: &Route,
    strategy: StrategyKind,
    learning: Learning,
    config: &ControlConfig,
    rng: &mut Rng,
) -> Decision {
    decide_with(sigma, s0, route, strategy, learning, config, rng, policy_decision)
}

/// How π(source) is computed: the modality, the reason and S_g ([`policy_decision`], or the reference
/// path of [`super::decide_reference`]).
pub(super) type PolicyDecision = fn(&Automaton, StateId, &Route, &ControlConfig) -> (String, Reason, Vec<String>);

/// [`decide`] with π(source) computed by `policy_decision`.
#[allow(clippy::too_many_arguments)]
pub(super) fn decide_with(
    sigma: &Automaton,
    s0: &str,
    route: &Route,
    strategy: StrategyKind,
    learning: Learning,
    config: &ControlConfig,
    rng: &mut Rng,
    policy_decision: PolicyDecision,
) -> Decision {
    let name = |a: ModalityId| sigma.modality_name(a).to_string();
    // seen: Σ has an outcome from s0
    let seen = sigma.state_id(s0).filter(|&s| !sigma.state(s).actions.is_empty());
    let backs_off = learning == Learning::Frozen || (strategy == StrategyKind::Normal && config.backoff_learning);
    if let (None, true) = (seen, backs_off) {
        if let Some(proxy) = find_proxy(sigma, s0, &config.backoff) {
            let (modality, decided, goals) = policy_decision(sigma, proxy.state, route, config);
            let reason = Reason::BackOff {
                proxy: sigma.state(proxy.state).key.clone(),
                dropped: proxy.dropped,
                matched: proxy.matched,
                decided: Box::new(decided),
            };
            return Decision { state: s0.to_string(), modality, reason, goals };
        }
    }
    let explored = match (learning, strategy) {
        (Learning::On, StrategyKind::InitialExpansion) => Some(expansion_choice(sigma, key_modality(s0), rng)),
        (Learning::On, StrategyKind::Normal) => exploration_choice(sigma, s0, config.min_samples, rng),
        // nothing known, nothing to back off to: a random modality
        (Learning::Frozen, _) if seen.is_none() => exploration_choice(sigma, s0, 1, rng),
        (Learning::Frozen, _) => None,
    };
    if let Some(e) = explored {
        let reason = match &e {
            Exploration::Expansion { kept, .. } => Reason::InitialExpansion { kept: *kept },
            Exploration::Untried { untried, .. } => {
                Reason::Untried { untried: untried.iter().map(|&a| name(a)).collect() }
            }
            Exploration::UnderSampled { samples, .. } => {
                Reason::UnderSampled { samples: *samples, min_samples: config.min_samples }
            }
        };
        return Decision { state: s0.to_string(), modality: name(e.modality()), reason, goals: Vec::new() };
    }
    let source = seen.expect("no exploration: some modality was tried in s0");
    let (modality, reason, goals) = policy_decision(sigma, source, route, config);
    Decision { state: s0.to_string(), modality, reason, goals }
}

/// The modality running when a decision is made, and for how long it has
/// run since it was switched to (or restarted).
#[derive(Debug, Clone, Copy)]
pub struct Running<'a> {
    pub modality: &'a str,
    pub running_s: f64,
}

/// Applies the minimum run (`min_run_s`) to `decision`: a modality that has
/// run less than that is kept, whatever the decision wanted: each switch
/// restarts the modality's functions (a plan is lost, a band rebuilt), and
/// with a grace period (`min_charged_attempt_s` > 0) a modality that never
/// runs that long is never charged for its failures. Off by default: it
/// measured worse than switching freely (docs/control.md).
pub fn hold(decision: Decision, running: Option<Running<'_>>, config: &ControlConfig) -> Decision {
    match running {
        Some(r) if r.modality != decision.modality && r.running_s < config.min_run_s => Decision {
            modality: r.modality.to_string(),
            reason: Reason::Held {
                wanted: decision.modality,
                running_s: r.running_s,
                min_run_s: config.min_run_s,
                decided: Box::new(decision.reason),
            },
            ..decision
        },
        _ => decision,
    }
}

/// π(source) over the modalities tried there: the route projected from
/// `source` and value iteration (or the one-step look-ahead); the modality,
/// the reason and S_g.
fn policy_decision(
    sigma: &Automaton,
    source: StateId,
    route: &Route,
    config: &ControlConfig,
) -> (String, Reason, Vec<String>) {
    // Σ compiled once per (Σ, F, γ): repeated decisions between two records share it
    let compiled = sigma.compiled(config.failure_cost, config.discount);
    let mdp = &compiled.mdp;
    // what the last decision on this compiled form kept; a decision made meanwhile on another thread
    // computes it all again and copies the warm start (none while the holder has taken it: it then
    // starts cold, to the same fixed point within the tolerance)
    let mut own = DecisionMemo::default();
    let mut guard = match compiled.memo.try_lock() {
        Ok(g) => Some(g),
        Err(TryLockError::Poisoned(e)) => Some(e.into_inner()),
        Err(TryLockError::WouldBlock) => None,
    };
    let held = guard.is_some();
    let memo = guard.as_deref_mut().unwrap_or(&mut own);
    // the solve is focused on the states reachable from the source (a closed subset)
    let last_generation = memo.reach.generation();
    let (generation, reach) = memo.reach.reach(&compiled.arcs, &mdp.state_exit, source);
    let goal_ids = route_goals(&compiled, source, route, config.route_cost_ratio, &mut memo.search);
    memo.last =
        Reused { reach: generation == last_generation, plan: false, sweep: false, settled: memo.search.settled };
    let goals: Vec<String> = goal_ids.iter().map(|&g| sigma.state(g).key.clone()).collect();
    if goal_ids.is_empty() && !reach.arrivals_known {
        // one-step look-ahead: successors valued 0, failure F (already in the constant)
        let zeros = vec![0.0; mdp.len()];
        let values = modality_values(sigma, mdp, source, &zeros);
        let modality = best(&values);
        return (modality, Reason::NoGoal { values, explored: reach.count }, goals);
    }
    let explored = reach.count;
    let options = SolveOptions::from_config(config);
    // the sweep order and start values: the last decision's when S_g and the reachable states are the same
    let (reused, plan) = memo.plan.get(mdp, &compiled.preds, &goal_ids, &reach.active, generation, &options);
    // warm-started from the last decision's values (Σ and S_g change little between decisions),
    // solving into the spare buffer; π is read at the source only: the values suffice
    memo.last.plan = reused;
    let start = if held { sigma.take_values(&goal_ids) } else { sigma.last_values(&goal_ids) };
    let mut values = std::mem::take(&mut memo.spare_values);
    plan.start_values(mdp.len(), &start, &mut values, &options);
    // a sweep that would change nothing: its first full sweep's change is 0, below the tolerance
    let unchanged = options.max_sweeps >= 1 && options.tolerance > 0.0 && memo.fixed.holds(&values, plan.swept());
    let (sweeps, converged) = if unchanged {
        (1, true)
    } else {
        memo.fixed.before(&values);
        let solved = plan.sweep(mdp, &compiled.preds, &mut values, &options);
        memo.fixed.after(&values, plan.swept());
        solved
    };
    memo.last.sweep = unchanged;
    let q = modality_values(sigma, mdp, source, &values);
    let value = values[source as usize];
    if held {
        sigma.put_values(&goal_ids, values);
        memo.spare_values = start;
    } else {
        sigma.keep_values(&goal_ids, &values);
    }
    let modality = best(&q);
    let reason = Reason::Policy { value, values: q, explored, sweeps, converged };
    (modality, reason, goals)
}

/// Q(source, a) given the values `v`, for each modality a tried in `source`.
pub(super) fn modality_values(sigma: &Automaton, mdp: &Mdp, source: StateId, v: &[f64]) -> Vec<ModalityValue> {
    mdp.actions(source as usize)
        .map(|a| ModalityValue {
            modality: sigma.modality_name(mdp.action_modality[a]).to_string(),
            q: mdp.q_value(a, v),
            samples: sigma.samples(source, mdp.action_modality[a]),
        })
        .collect()
}

/// The modality of the lowest Q (the first of equal ones).
pub(super) fn best(values: &[ModalityValue]) -> String {
    let mut best = &values[0];
    for v in values {
        if v.q < best.q {
            best = v;
        }
    }
    best.modality.clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Successor;
    use crate::map::CellColour::*;

    #[test]
    fn a_record_between_decisions_is_seen() {
        let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let (s0, s1) = ("a,colour=open_area", "b,colour=corridor");
        sigma.record(s0, "M1", Successor::State(s1), 5.0).unwrap();
        sigma.record(s0, "M2", Successor::State(s1), 9.0).unwrap();
        let route = Route::from_colours(vec![OpenArea, Corridor], 3.0);
        let config = ControlConfig::default();
        let mut rng = Rng::new(1, 0);
        assert_eq!(decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut rng).modality, "M1");
        assert_eq!(decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut rng).modality, "M1");
        // M1 now fails half the time: the compiled Σ must be rebuilt
        sigma.record(s0, "M1", Successor::Failure, 1.0).unwrap();
        let d = decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut rng);
        assert_eq!(d.modality, "M2");
        match d.reason {
            Reason::Policy { value, .. } => assert_eq!(value, 9.0),
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn arrivals_alone_give_a_policy() {
        // no state projects the route (one colour, no corridor in Σ), but s1 has arrivals:
        // from s0, M1 reaches s1 (cost 2) where M2 arrives for 3; M2 from s0 arrives for 8
        let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let (s0, s1) = ("a,colour=open_area", "b,colour=open_area");
        sigma.record(s0, "M1", Successor::State(s1), 2.0).unwrap();
        sigma.record(s0, "M2", Successor::Arrival, 8.0).unwrap();
        sigma.record(s1, "M1", Successor::Arrival, 6.0).unwrap();
        sigma.record(s1, "M2", Successor::Arrival, 3.0).unwrap();
        let route = Route::from_colours(vec![Corridor], 10.0);
        let config = ControlConfig::default();
        let d = decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut Rng::new(1, 0));
        assert!(d.goals.is_empty(), "{:?}", d.goals);
        assert_eq!(d.modality, "M1");
        match d.reason {
            Reason::Policy { value, values, .. } => {
                assert_eq!(value, 5.0, "2 to s1, then 3 to arrive");
                assert_eq!(values[1].q, 8.0);
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn a_modality_run_less_than_the_minimum_is_held() {
        let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let s0 = "a,colour=open_area,modality=M1";
        sigma.record(s0, "M1", Successor::Arrival, 9.0).unwrap();
        sigma.record(s0, "M2", Successor::Arrival, 4.0).unwrap();
        let route = Route::from_colours(vec![OpenArea], 5.0);
        let config = ControlConfig { min_run_s: 6.0, ..ControlConfig::default() };
        let decide_now = |running| {
            let d = decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut Rng::new(1, 0));
            hold(d, running, &config)
        };
        let held = decide_now(Some(Running { modality: "M1", running_s: 2.5 }));
        assert_eq!(held.modality, "M1");
        match &held.reason {
            Reason::Held { wanted, running_s, min_run_s, decided } => {
                assert_eq!((wanted.as_str(), *running_s, *min_run_s), ("M2", 2.5, 6.0));
                assert!(matches!(**decided, Reason::Policy { value, .. } if value == 4.0), "{decided:?}");
            }
            r => panic!("{r:?}"),
        }
        assert_eq!(serde_json::to_value(&held).unwrap()["reason"]["kind"], "held");
        // long enough, already the wanted one, nothing running, or no minimum: the decision stands
        assert_eq!(decide_now(Some(Running { modality: "M1", running_s: 6.0 })).modality, "M2");
        assert_eq!(decide_now(Some(Running { modality: "M2", running_s: 0.1 })).modality, "M2");
        assert_eq!(decide_now(None).modality, "M2");
        let paper = ControlConfig { min_run_s: 0.0, ..config.clone() };
        let d = decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &paper, &mut Rng::new(1, 0));
        assert_eq!(hold(d, Some(Running { modality: "M1", running_s: 0.0 }), &paper).modality, "M2");
    }

    const HALL: &str = "clutter=low,angular=low,inacc=low,conf=high,areas=1,colour=open_area,modality=M1";

    /// The hall state: M2 arrives for 4, M1 for 9 (π = M2, against the modality order).
    fn hall_sigma() -> Automaton {
        let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        sigma.record(HALL, "M1", Successor::Arrival, 9.0).unwrap();
        sigma.record(HALL, "M2", Successor::Arrival, 4.0).unwrap();
        sigma
    }

    #[test]
    fn an_unseen_state_takes_the_policy_of_its_coarser_seen_state() {
        let sigma = hall_sigma();
        let unseen = HALL.replace("areas=1", "areas=3");
        let route = Route::from_colours(vec![OpenArea], 5.0);
        let config = ControlConfig { backoff_learning: true, ..ControlConfig::default() };
        for learning in [Learning::On, Learning::Frozen] {
            let d = decide(&sigma, &unseen, &route, StrategyKind::Normal, learning, &config, &mut Rng::new(1, 0));
            assert_eq!((d.state.as_str(), d.modality.as_str()), (unseen.as_str(), "M2"));
            match &d.reason {
                Reason::BackOff { proxy, dropped, matched, decided } => {
                    assert_eq!((proxy.as_str(), dropped.as_slice(), *matched), (HALL, &["areas".to_string()][..], 1));
                    assert!(matches!(**decided, Reason::Policy { value, .. } if value == 4.0), "{decided:?}");
                }
                r => panic!("{r:?}"),
            }
            let explained = serde_json::to_value(&d).unwrap();
            assert_eq!(explained["reason"]["kind"], "back_off");
            assert_eq!(explained["reason"]["decided"]["kind"], "policy");
        }
        // back-off off, or not while learning (the default): the paper's rule, a random untried modality
        let paper = ControlConfig { backoff: Vec::new(), ..config.clone() };
        let d = decide(&sigma, &unseen, &route, StrategyKind::Normal, Learning::On, &paper, &mut Rng::new(1, 0));
        assert!(matches!(&d.reason, Reason::Untried { untried } if untried.len() == 2), "{d:?}");
        let d = decide(
            &sigma,
            &unseen,
            &route,
            StrategyKind::Normal,
            Learning::On,
            &ControlConfig::default(),
            &mut Rng::new(1, 0),
        );
        assert!(matches!(&d.reason, Reason::Untried { untried } if untried.len() == 2), "{d:?}");
        let d = decide(&sigma, &unseen, &route, StrategyKind::Normal, Learning::Frozen, &paper, &mut Rng::new(1, 0));
        assert!(
            matches!(&d.reason, Reason::Untried { untried } if untried.len() == 2),
            "frozen without back-off: {d:?}"
        );
    }

    #[test]
    fn a_frozen_sigma_never_explores_and_a_learning_one_explores_on_the_second_visit() {
        // s0 was seen with M1 only (M1 arrives for 9): M2 is untried there
        let mut sigma = hall_sigma();
        let s0 = HALL.replace("angular=low", "angular=high");
        sigma.record(&s0, "M1", Successor::Arrival, 9.0).unwrap();
        let route = Route::from_colours(vec![OpenArea], 5.0);
        let config = ControlConfig::default();
        let mut rng = Rng::new(3, 0);
        for strategy in [StrategyKind::Normal, StrategyKind::InitialExpansion] {
            for _ in 0..20 {
                let d = decide(&sigma, &s0, &route, strategy, Learning::Frozen, &config, &mut rng);
                assert_eq!(d.modality, "M1", "π over the tried modalities");
                assert!(matches!(d.reason, Reason::Policy { .. }), "{d:?}");
            }
        }
        let d = decide(&sigma, &s0, &route, StrategyKind::Normal, Learning::On, &config, &mut rng);
        assert_eq!(d.modality, "M2");
        assert!(matches!(&d.reason, Reason::Untried { untried } if untried == &["M2".to_string()]), "{d:?}");
        // no proxy (the clutter is never dropped): frozen or not, a random modality
        let nowhere = HALL.replace("clutter=low", "clutter=high");
        let d = decide(&sigma, &nowhere, &route, StrategyKind::Normal, Learning::Frozen, &config, &mut rng);
        assert!(matches!(&d.reason, Reason::Untried { untried } if untried.len() == 2), "{d:?}");
        // initial expansion while learning keeps the running modality, unseen state or not
        let unseen = HALL.replace("areas=1", "areas=2").replace("modality=M1", "modality=M2");
        let d = decide(&sigma, &unseen, &route, StrategyKind::InitialExpansion, Learning::On, &config, &mut rng);
        assert_eq!((d.modality.as_str(), &d.reason), ("M2", &Reason::InitialExpansion { kept: true }));
    }
}
