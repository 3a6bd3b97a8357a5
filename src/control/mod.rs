//! The controller (paper section 3): control variables and their
//! discretization into control states, topological routes, the control
//! automaton Σ and its persistence, the projection of a route into Σ (goal
//! states S_g), the policy (value iteration for the stochastic shortest
//! path, and policy iteration for large automata without order), the learning strategies, recovery, and the decision the supervisor
//! asks for at each control-state change.
//!
//! Everything here is pure and single-threaded: no clock, no bus, no thread.
//! The supervisor observes ([`ControlVariables::observe`] →
//! [`ControlState::from_variables`]), plans the route ([`Route::between_points`]),
//! calls [`decide`], records each completed transition
//! ([`PersistentAutomaton::record`] with [`transition_cost`]) and on failure
//! calls [`recover`].
//!
//! ```
//! use robel::control::{decide, Automaton, ControlConfig, Learning, Route, StrategyKind, Successor};
//! use robel::map::CellColour::*;
//! use robel::rng::Rng;
//!
//! let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
//! let (s0, s1) = ("a,colour=open_area", "b,colour=corridor");
//! for (m, cost) in [("M1", 5.0), ("M1", 5.0), ("M2", 9.0), ("M2", 9.0)] {
//!     sigma.record(s0, m, Successor::State(s1), cost).unwrap();
//! }
//! let route = Route::from_colours(vec![OpenArea, Corridor], 3.0);
//! let config = ControlConfig::default();
//! let d = decide(&sigma, s0, &route, StrategyKind::Normal, Learning::On, &config, &mut Rng::new(1, 0));
//! assert_eq!(d.modality, "M1");
//! assert_eq!(d.goals, vec![s1.to_string()]);
//! ```
//!
//! This module imports `data`, `map`, `rng` and `error`; it does not run
//! modalities, detect success or failure, or touch the bus.

mod angular;
mod automaton;
mod backoff;
mod bucket_queue;
mod clutter;
mod config;
mod cost;
mod decision;
mod decision_memo;
mod decision_reference;
mod exchange;
mod forward_arcs;
mod hysteresis;
mod journal;
pub mod journal_repair;
mod level;
mod matching;
mod mdp;
mod policy;
mod policy_iteration;
mod prefetch;
mod projection;
mod reach;
mod recovery;
mod route;
mod solve_reference;
mod split_sweep;
mod state;
mod strategy;
pub mod synthetic;
pub mod synthetic_generic;
mod unmapped;
mod variables;
mod warm_start;

pub use angular::angular_variation;
pub use automaton::{ActionStats, Automaton, CompiledSigma, ModalityId, OutcomeStats, StateEntry, StateId, Successor};
pub use backoff::{default_backoff_order, find_proxy, Proxy, KEY_FIELDS};
pub use clutter::cluttering;
pub use config::{ControlConfig, RecoveryRule, StrategyKind, Thresholds};
pub use cost::{transition_cost, Traversal};
pub use decision::{decide, hold, Decision, ModalityValue, Reason, Running};
pub use decision_memo::{DecisionMemo, Reused};
pub use decision_reference::decide_reference;
pub use exchange::{json_error_message, write_atomically, AutomatonFile, TransitionEntry};
pub use forward_arcs::{ForwardArc, ForwardArcs};
pub use hysteresis::{level_with_hysteresis, Discretizer, Margins};
pub use journal::{load_snapshot, scan, BadLine, JournalEntry, PersistentAutomaton, Scan, JOURNAL_FILE, SNAPSHOT_FILE};
pub use level::Level;
pub use matching::{colour_runs, matches_route, ColourRun, MatchProgress};
pub use mdp::Mdp;
pub use policy::{
    distances_to_goals, solve, solve_from, solve_jacobi, solve_values_from, solve_with, Predecessors, SearchScratch,
    Solution, SolveOptions, SolvedValues, SweepPlan,
};
pub use policy_iteration::{solve_policy_iteration, solve_policy_iteration_from, PolicyIterationCounts};
pub use projection::{project_route, route_goals, GoalSearch, Projection, NO_STATE};
pub use reach::{components, Reach, ReachMemo};
pub use recovery::{recover, Recovery, TaskHistory};
pub use route::Route;
pub use split_sweep::{solve_threads, SplitSweep, MIN_SPLIT_STATES};
pub use state::{key_colour, key_modality, ControlState};
pub use strategy::{expansion_choice, exploration_choice, Exploration, Learning};
pub use unmapped::unmapped_share;
pub use variables::ControlVariables;
pub use warm_start::{WarmStarts, KEPT_GOAL_SETS};
