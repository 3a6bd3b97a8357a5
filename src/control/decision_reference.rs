//! The decision as robel computed it before the work on a fleet's Σ: a
//! Dijkstra search over the compiled edges with a binary heap that keeps
//! stale entries, and the focused solve of [`super::solve_reference`], which
//! also backs up every state for a policy the decision does not read; no
//! prefetch hints. Kept as the reference that tests and `robel bench mdp`
//! compare [`super::decide`] with: the same decisions (modality, values,
//! S_g), bit for bit.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use ordered_float::OrderedFloat;

use super::decision::{best, decide_with, modality_values};
use super::projection::goals_among;
use super::solve_reference::solve_from;
use super::{
    Automaton, ControlConfig, Decision, Learning, Mdp, Projection, Reason, Route, SolveOptions, StateId, StrategyKind,
    NO_STATE,
};
use crate::rng::Rng;

/// [`super::decide`] by the reference path.
pub fn decide_reference(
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

fn policy_decision(
    sigma: &Automaton,
    source: StateId,
    route: &Route,
    config: &ControlConfig,
) -> (String, Reason, Vec<String>) {
    let compiled = sigma.compiled(config.failure_cost, config.discount);
    let mdp = &compiled.mdp;
    let projection = project(sigma, mdp, source, route, config.route_cost_ratio);
    let goals: Vec<String> = projection.goals.iter().map(|&g| sigma.state(g).key.clone()).collect();
    let arrivals_known = projection.explored.iter().any(|&s| mdp.state_exit[s as usize].is_finite());
    if projection.goals.is_empty() && !arrivals_known {
        let zeros = vec![0.0; mdp.len()];
        let values = modality_values(sigma, mdp, source, &zeros);
        let modality = best(&values);
        return (modality, Reason::NoGoal { values, explored: projection.explored.len() }, goals);
    }
    let mut active = vec![false; mdp.len()];
    for &s in &projection.explored {
        active[s as usize] = true;
    }
    let start = sigma.last_values(&projection.goals);
    let options = SolveOptions::from_config(config);
    let solution = solve_from(mdp, &compiled.preds, &projection.goals, Some(&active), &start, &options);
    sigma.keep_values(&projection.goals, &solution.values);
    let values = modality_values(sigma, mdp, source, &solution.values);
    let modality = best(&values);
    let reason = Reason::Policy {
        value: solution.values[source as usize],
        values,
        explored: projection.explored.len(),
        sweeps: solution.sweeps,
        converged: solution.converged,
    };
    (modality, reason, goals)
}

/// The route projection over Σ's compiled form with a binary heap and stale entries.
fn project(sigma: &Automaton, mdp: &Mdp, source: StateId, route: &Route, k: f64) -> Projection {
    let n = sigma.states().len();
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![NO_STATE; n];
    let mut settled = vec![false; n];
    let mut explored = Vec::new();
    let mut heap = BinaryHeap::new();
    cost[source as usize] = 0.0;
    heap.push(Reverse((OrderedFloat(0.0), source)));
    while let Some(Reverse((OrderedFloat(c), u))) = heap.pop() {
        if settled[u as usize] {
            continue;
        }
        settled[u as usize] = true;
        explored.push(u);
        let u = u as usize;
        let edges = mdp.action_edges[mdp.state_actions[u] as usize] as usize
            ..mdp.action_edges[mdp.state_actions[u + 1] as usize] as usize;
        for (&v, &w) in mdp.edge_target[edges.clone()].iter().zip(&mdp.edge_cost[edges]) {
            let nc = c + w;
            if nc < cost[v as usize] {
                cost[v as usize] = nc;
                parent[v as usize] = u as StateId;
                heap.push(Reverse((OrderedFloat(nc), v)));
            }
        }
    }
    let goals = goals_among(&explored, &cost, &parent, |s| sigma.state(s).colour, source, route, k);
    Projection { source, explored, cost, parent, goals }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::decide;
    use crate::control::synthetic::{plain_key, synthetic_automaton, SyntheticSpec};
    use crate::control::synthetic_generic::{generic_automaton, GenericSpec};
    use crate::control::Successor;
    use crate::map::CellColour::{self, *};

    const COLOURS: [CellColour; 3] = [OpenArea, LargeDoor, Corridor];

    /// Decides from `decisions` random states with [`decide`] and [`decide_reference`], each on its own
    /// clone of `sigma` (so each warm-starts from its own last values); with `learn`, the same random
    /// transition is recorded in both between decisions. Returns how many decisions were by the policy.
    fn same_decisions(
        sigma: &Automaton,
        route: &Route,
        config: &ControlConfig,
        seed: u64,
        decisions: usize,
        learn: bool,
    ) -> usize {
        let (mut fast, mut slow) = (sigma.clone(), sigma.clone());
        let mut draw = Rng::new(seed, 1);
        let (mut rng_fast, mut rng_slow) = (Rng::new(seed, 2), Rng::new(seed, 2));
        let n = sigma.states().len();
        let m = sigma.modalities().len();
        let learning = if learn { Learning::On } else { Learning::Frozen };
        let mut by_policy = 0;
        for i in 0..decisions {
            let s0 = sigma.state(draw.below(n) as StateId).key.clone();
            let a = decide(&fast, &s0, route, StrategyKind::Normal, learning, config, &mut rng_fast);
            let b = decide_reference(&slow, &s0, route, StrategyKind::Normal, learning, config, &mut rng_slow);
            assert_eq!(a, b, "seed {seed}, decision {i} from {s0}");
            let policy = |r: &Reason| match r {
                Reason::BackOff { decided, .. } => matches!(**decided, Reason::Policy { .. }),
                r => matches!(r, Reason::Policy { .. }),
            };
            by_policy += usize::from(policy(&a.reason));
            if learn {
                let to_key = sigma.state(draw.below(n) as StateId).key.clone();
                let to = match draw.below(10) {
                    0 => Successor::Failure,
                    1 => Successor::Arrival,
                    _ => Successor::State(to_key.as_str()),
                };
                let modality = sigma.modalities()[draw.below(m)].clone();
                let cost = draw.below(12) as f64 * 0.5;
                fast.record(&s0, &modality, to, cost).unwrap();
                slow.record(&s0, &modality, to, cost).unwrap();
            }
        }
        by_policy
    }

    fn config(draw: &mut Rng) -> ControlConfig {
        ControlConfig {
            discount: [1.0, 0.95][draw.below(2)],
            failure_cost: [200.0, 50.0, 1000.0][draw.below(3)],
            route_cost_ratio: [0.0, 1.0, 3.0][draw.below(3)],
            ..ControlConfig::default()
        }
    }

    fn route(draw: &mut Rng) -> Route {
        let colours = (0..1 + draw.below(3)).map(|_| COLOURS[draw.below(3)]).collect();
        Route::from_colours(colours, draw.below(6) as f64)
    }

    #[test]
    fn decisions_on_generic_automata_are_the_references() {
        let mut draw = Rng::new(11, 0);
        let mut by_policy = 0;
        for seed in 0..24 {
            let spec = GenericSpec {
                states: [30, 200, 1500][draw.below(3)],
                modalities: 1 + draw.below(5),
                outcomes: [1.0, 1.5, 3.0][draw.below(3)],
                goal_fraction: [0.0, 0.01, 0.2][draw.below(3)],
                failure_fraction: [0.0, 0.03, 0.3][draw.below(3)],
                colours: COLOURS[..1 + draw.below(3)].to_vec(),
            };
            let g = generic_automaton(&spec, &mut Rng::new(seed, 0)).unwrap();
            let route = if draw.below(2) == 0 { g.route.clone() } else { route(&mut draw) };
            by_policy += same_decisions(&g.sigma, &route, &config(&mut draw), seed, 30, seed % 3 == 0);
        }
        assert!(by_policy > 300, "{by_policy} decisions by the policy");
    }

    #[test]
    fn decisions_on_progress_axis_automata_are_the_references() {
        let mut draw = Rng::new(12, 0);
        for seed in 0..6 {
            let spec = SyntheticSpec {
                states: [50, 400][draw.below(2)],
                modalities: 2 + draw.below(3),
                edges: 2000,
                colours: COLOURS.to_vec(),
                failure_rate: 0.1,
            };
            let g = synthetic_automaton(&spec, plain_key, &mut Rng::new(seed, 0)).unwrap();
            same_decisions(&g.sigma, &g.route, &config(&mut draw), seed, 30, seed % 2 == 0);
        }
    }

    /// Small costs on a grid of halves (zero included): ties between paths, zero-cost actions, and states
    /// where only some modalities (or none) were tried.
    #[test]
    fn decisions_with_ties_and_zero_costs_are_the_references() {
        let mut draw = Rng::new(13, 0);
        let mut by_policy = 0;
        for seed in 0..40 {
            let n = 5 + draw.below(60);
            let mut sigma = Automaton::new(vec!["M1".into(), "M2".into(), "M3".into()]).unwrap();
            let keys: Vec<String> = (0..n).map(|i| format!("s{i},colour={}", COLOURS[draw.below(3)])).collect();
            for _ in 0..n * (1 + draw.below(4)) {
                let from = &keys[draw.below(n)];
                let to = match draw.below(12) {
                    0 => Successor::Failure,
                    1 => Successor::Arrival,
                    _ => Successor::State(keys[draw.below(n)].as_str()),
                };
                let cost = draw.below(5) as f64 * 0.5;
                sigma.add(from, ["M1", "M2", "M3"][draw.below(3)], to, 1 + draw.below(3) as u64, cost).unwrap();
            }
            for k in &keys {
                sigma.ensure_state(k).unwrap();
            }
            by_policy += same_decisions(&sigma, &route(&mut draw), &config(&mut draw), seed, 25, seed % 2 == 0);
        }
        assert!(by_policy > 200, "{by_policy} decisions by the policy");
    }
}
