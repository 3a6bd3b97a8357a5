//! Moore–Dijkstra, goal projection, value iteration and the decision, on
//! small automata whose values are computed by hand in the comments.

use robel::control::synthetic::{plain_key, synthetic_automaton, SyntheticSpec};
use robel::control::{
    decide, project_route, solve, solve_jacobi, Automaton, ControlConfig, Learning, Mdp, Reason, Route, SolveOptions,
    StateId, StrategyKind, Successor,
};
use robel::map::CellColour::{self, *};
use robel::rng::Rng;

const A: &str = "a,colour=open_area";
const B: &str = "b,colour=open_area";
const G: &str = "g,colour=corridor";
const C: &str = "c,colour=corridor";
const D: &str = "d,colour=open_area";

/// The hand-solved automaton (F = 100):
///
/// - A, M1: → G (p 1/2, cost 10), → B (p 1/2, cost 4)
/// - A, M2: → G (p 3/4, cost 6), → failure (p 1/4, cost 2)
/// - B, M1: → B (p 1/2, cost 1), → G (p 1/2, cost 3)
/// - B, M2: → A (p 1, cost 1)
/// - D, M1: → C (p 1, cost 1); C, M1: → failure (p 1, cost 5)
fn hand_automaton() -> Automaton {
    let mut s = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
    for (from, m, to, count, cost) in [
        (A, "M1", Successor::State(G), 2, 10.0),
        (A, "M1", Successor::State(B), 2, 4.0),
        (A, "M2", Successor::State(G), 3, 6.0),
        (A, "M2", Successor::Failure, 1, 2.0),
        (B, "M1", Successor::State(B), 1, 1.0),
        (B, "M1", Successor::State(G), 1, 3.0),
        (B, "M2", Successor::State(A), 1, 1.0),
        (D, "M1", Successor::State(C), 1, 1.0),
        (C, "M1", Successor::Failure, 1, 5.0),
    ] {
        s.add(from, m, to, count, cost).unwrap();
    }
    s
}

fn options(discount: f64) -> SolveOptions {
    SolveOptions { failure_cost: 100.0, discount, tolerance: 1e-12, max_sweeps: 10_000, threads: 1 }
}

#[test]
fn value_iteration_matches_the_hand_solution() {
    let sigma = hand_automaton();
    let id = |k: &str| sigma.state_id(k).unwrap() as usize;
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let goals = [id(G) as u32];
    // γ = 1:
    //   V(B) under M1: V = ½(1 + V) + ½(3 + 0)  ⇒  V(B) = 4;  under M2: 1 + V(A) = 10  ⇒  π(B) = M1
    //   V(A) under M1: ½(10 + 0) + ½(4 + 4) = 9;  under M2: ¾·6 + ¼(2 + 100) = 30  ⇒  π(A) = M1
    //   V(C) = min(100, 5 + 100) = 100;  V(D) = min(100, 1 + 100) = 100
    let mdp = Mdp::compile(&sigma, &all, 100.0, 1.0);
    for solution in [solve(&mdp, &goals, &options(1.0)), solve_jacobi(&mdp, &goals, &options(1.0))] {
        assert!(solution.converged);
        let v = &solution.values;
        assert!((v[id(A)] - 9.0).abs() < 1e-9, "{v:?}");
        assert!((v[id(B)] - 4.0).abs() < 1e-9, "{v:?}");
        assert_eq!((v[id(G)], v[id(C)], v[id(D)]), (0.0, 100.0, 100.0));
        assert_eq!(solution.modality(&mdp, id(A)), Some(0));
        assert_eq!(solution.modality(&mdp, id(B)), Some(0));
        assert_eq!(solution.modality(&mdp, id(G)), None, "no policy on goals");
    }
    // γ = ½:
    //   V(B) under M1: ½(1 + ½V) + ½·3  ⇒  ¾V = 2  ⇒  V(B) = 8/3
    //   V(A) under M1: ½·10 + ½(4 + ½·8/3) = 23/3;  under M2: ¾·6 + ¼(2 + ½·100) = 17.5
    let mdp = Mdp::compile(&sigma, &all, 100.0, 0.5);
    for solution in [solve(&mdp, &goals, &options(0.5)), solve_jacobi(&mdp, &goals, &options(0.5))] {
        assert!((solution.values[id(A)] - 23.0 / 3.0).abs() < 1e-9, "{:?}", solution.values);
        assert!((solution.values[id(B)] - 8.0 / 3.0).abs() < 1e-9, "{:?}", solution.values);
    }
}

#[test]
fn ordered_gauss_seidel_agrees_with_jacobi_on_random_automata() {
    for seed in 0..5 {
        let spec = SyntheticSpec {
            states: 300,
            modalities: 3,
            edges: 2000,
            colours: vec![OpenArea, LargeDoor, Corridor],
            failure_rate: 0.2,
        };
        let syn = synthetic_automaton(&spec, plain_key, &mut Rng::new(seed, 0)).unwrap();
        let all: Vec<StateId> = (0..syn.sigma.states().len() as StateId).collect();
        for discount in [1.0, 0.9] {
            let mdp = Mdp::compile(&syn.sigma, &all, 1000.0, discount);
            let opts =
                SolveOptions { failure_cost: 1000.0, discount, tolerance: 1e-10, max_sweeps: 1_000_000, threads: 1 };
            let (gs, jacobi) = (solve(&mdp, &syn.goals, &opts), solve_jacobi(&mdp, &syn.goals, &opts));
            assert!(gs.converged && jacobi.converged);
            assert!(gs.sweeps < jacobi.sweeps, "ordering pays: {} vs {} sweeps", gs.sweeps, jacobi.sweeps);
            for s in 0..mdp.len() {
                assert!((gs.values[s] - jacobi.values[s]).abs() < 1e-6, "seed {seed} γ {discount} state {s}");
            }
        }
    }
}

#[test]
fn projection_needs_as_many_states_as_a_repeated_route_colour() {
    // route through two neighbouring corridor cells then a narrow door: ⟨corridor, corridor, narrow_door⟩
    let mut sigma = Automaton::new(vec!["M1".into()]).unwrap();
    let (s0, d1, c2, d2) =
        ("s0,colour=corridor", "d1,colour=narrow_door", "c2,colour=corridor", "d2,colour=narrow_door");
    sigma.record(s0, "M1", Successor::State(d1), 1.0).unwrap();
    sigma.record(s0, "M1", Successor::State(c2), 2.0).unwrap();
    sigma.record(c2, "M1", Successor::State(d2), 2.0).unwrap();
    let route = Route::from_colours(vec![Corridor, Corridor, NarrowDoor], 2.0);
    let p = project_route(&sigma, 0, &route, 1.0);
    let id = |k: &str| sigma.state_id(k).unwrap();
    assert_eq!(p.goals, vec![id(d2)], "d1's path ⟨corridor, narrow_door⟩ has one corridor state only");
    // with the single-cell route ⟨corridor, narrow_door⟩ both doors qualify (costs 1 and 4 >= 1·1)
    let p = project_route(&sigma, 0, &Route::from_colours(vec![Corridor, NarrowDoor], 1.0), 1.0);
    assert_eq!(p.goals, vec![id(d1), id(d2)]);
    // K·l_r = 1.5 prunes d1 (path cost 1)
    let p = project_route(&sigma, 0, &Route::from_colours(vec![Corridor, NarrowDoor], 1.5), 1.0);
    assert_eq!(p.goals, vec![id(d2)]);
}

#[test]
fn decision_explores_then_follows_the_policy() {
    let config = ControlConfig { failure_cost: 100.0, min_samples: 1, ..Default::default() };
    let route = Route::from_colours(vec![CellColour::OpenArea, CellColour::Corridor], 1.0);
    let mut rng = Rng::new(5, 0);
    // a new state: every modality untried, chosen without computing π
    let d = decide(
        &Automaton::new(vec!["M1".into(), "M2".into()]).unwrap(),
        A,
        &route,
        StrategyKind::Normal,
        Learning::On,
        &config,
        &mut rng,
    );
    assert!(matches!(&d.reason, Reason::Untried { untried } if untried.len() == 2), "{d:?}");
    assert!(d.goals.is_empty());
    // the hand automaton: S_g = {G} (A → G costs 10 >= K·l_r = 1; C is corridor too, but unreachable from A)
    let sigma = hand_automaton();
    let d = decide(&sigma, A, &route, StrategyKind::Normal, Learning::On, &config, &mut rng);
    assert_eq!(d.modality, "M1");
    assert_eq!(d.goals, vec![G.to_string()]);
    match &d.reason {
        Reason::Policy { value, values, explored, converged, .. } => {
            assert!((value - 9.0).abs() < 1e-9);
            assert_eq!(*explored, 3, "A, G, B");
            assert!(converged);
            let q: Vec<(String, f64)> = values.iter().map(|v| (v.modality.clone(), v.q)).collect();
            assert!((q[0].1 - 9.0).abs() < 1e-9 && (q[1].1 - 30.0).abs() < 1e-9, "{q:?}");
        }
        r => panic!("{r:?}"),
    }
    let explained = serde_json::to_value(&d).unwrap();
    assert_eq!(explained["reason"]["kind"], "policy");
    // under-sampled: with min_samples 2, B's modalities (1 sample each) are explored
    let d = decide(
        &sigma,
        B,
        &route,
        StrategyKind::Normal,
        Learning::On,
        &ControlConfig { min_samples: 2, ..config.clone() },
        &mut rng,
    );
    assert!(matches!(d.reason, Reason::UnderSampled { samples: 1, min_samples: 2 }), "{d:?}");
    // a route no state projects: one-step look-ahead (M1: 7 + 0, M2: ¾·6 + ¼·(2 + 100) = 30)
    let d = decide(
        &sigma,
        A,
        &Route::from_colours(vec![NarrowDoor], 1.0),
        StrategyKind::Normal,
        Learning::On,
        &config,
        &mut rng,
    );
    match &d.reason {
        Reason::NoGoal { values, .. } => {
            assert_eq!(d.modality, "M1");
            assert!((values[0].q - 7.0).abs() < 1e-9 && (values[1].q - 30.0).abs() < 1e-9, "{values:?}");
        }
        r => panic!("{r:?}"),
    }
    // initial expansion keeps the running modality named in the state key
    let running = "clutter=low,angular=low,inacc=low,conf=high,colour=open_area,modality=M2";
    let d = decide(&sigma, running, &route, StrategyKind::InitialExpansion, Learning::On, &config, &mut rng);
    assert_eq!((d.modality.as_str(), &d.reason), ("M2", &Reason::InitialExpansion { kept: true }));
}

#[test]
fn split_sweeps_reach_the_serial_fixed_point_and_repeat_exactly() {
    let spec = SyntheticSpec {
        states: 2 * robel::control::MIN_SPLIT_STATES,
        modalities: 3,
        edges: 200_000,
        colours: vec![OpenArea, LargeDoor, Corridor],
        failure_rate: 0.2,
    };
    let syn = synthetic_automaton(&spec, plain_key, &mut Rng::new(7, 0)).unwrap();
    let all: Vec<StateId> = (0..syn.sigma.states().len() as StateId).collect();
    let mdp = Mdp::compile(&syn.sigma, &all, 1000.0, 1.0);
    let opts =
        |threads| SolveOptions { failure_cost: 1000.0, discount: 1.0, tolerance: 1e-9, max_sweeps: 100_000, threads };
    let serial = solve(&mdp, &syn.goals, &opts(1));
    let split = solve(&mdp, &syn.goals, &opts(3));
    assert!(serial.converged && split.converged);
    let worst = serial.values.iter().zip(&split.values).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "same fixed point: largest difference {worst}");
    let same = (0..mdp.len()).filter(|&s| serial.policy[s] == split.policy[s]).count();
    assert!(same as f64 >= 0.999 * mdp.len() as f64, "same policy almost everywhere (ties aside): {same}");
    assert_ne!(serial.sweeps, split.sweeps, "the split sweep ran (Jacobi between pieces changes the sweep count)");
    let again = solve(&mdp, &syn.goals, &opts(3));
    assert_eq!(again, split, "a split solve does not depend on timing");
}
