//! Goal projection (paper section 3.3.1): a Moore–Dijkstra search over Σ
//! from the current state s0, then route(s0, s) on each optimal path.
//!
//! The arc s → s' exists when some modality led from s to s' (failures are
//! not arcs); its weight is the cheapest C(a, s, s') over the modalities.
//! route(s0, s) holds when the optimal path's colour sequence (s0 and s
//! included) matches σ_r with repetition factors and its cost is at least
//! K · l_r; S_g is the set of such s ≠ s0.
//!
//! A decision projects over Σ's compiled form ([`project_route_compiled`]),
//! whose arcs are laid out per state ([`super::ForwardArcs`]), with a bucket
//! queue ([`BucketQueue`]) that pops in the order of one binary heap of
//! (cost, state id): the settling order, the parents and S_g are those of the
//! plain search (kept in [`super::decide_reference`]).

use super::bucket_queue::BucketQueue;
use super::prefetch::{Ahead, AHEAD_SEARCH};
use super::{colour_runs, Automaton, CompiledSigma, MatchProgress, Route, StateId, Successor};
use crate::map::CellColour;

/// Marks "no state" in parent arrays.
pub const NO_STATE: StateId = StateId::MAX;

/// The result of the search from s0.
#[derive(Debug, Clone)]
pub struct Projection {
    pub source: StateId,
    /// States in the order Dijkstra settled them (s0 first): every state reachable from s0.
    pub explored: Vec<StateId>,
    /// Optimal path cost from s0, indexed by state (∞ if not reached).
    pub cost: Vec<f64>,
    /// Predecessor on the optimal path ([`NO_STATE`] for s0 and unreached states).
    pub parent: Vec<StateId>,
    /// S_g, in settling order.
    pub goals: Vec<StateId>,
}

impl Projection {
    /// The optimal path from s0 to `s` (both included); empty if `s` was not reached.
    pub fn path_to(&self, s: StateId) -> Vec<StateId> {
        if !self.cost[s as usize].is_finite() {
            return Vec::new();
        }
        let mut path = vec![s];
        let mut at = s;
        while self.parent[at as usize] != NO_STATE {
            at = self.parent[at as usize];
            path.push(at);
        }
        path.reverse();
        path
    }
}

/// Moore–Dijkstra from `source` over Σ, then S_g for `route` with ratio `k` (K).
pub fn project_route(sigma: &Automaton, source: StateId, route: &Route, k: f64) -> Projection {
    // one bucket: a binary heap
    project(
        sigma.states().len(),
        |s| sigma.state(s).colour,
        source,
        route,
        k,
        BucketQueue::new(0.0, 0.0),
        |_, _| {},
        |u, visit| {
            for action in &sigma.state(u).actions {
                for o in &action.outcomes {
                    if let Successor::State(v) = o.to {
                        visit(v, o.mean_cost);
                    }
                }
            }
        },
    )
}

/// [`project_route`] over Σ's compiled form ([`Automaton::compiled`]): the same
/// arcs but self-loops, which never shorten a path, and the same result.
pub fn project_route_compiled(compiled: &CompiledSigma, source: StateId, route: &Route, k: f64) -> Projection {
    let arcs = &compiled.arcs;
    project(
        compiled.colours.len(),
        |s| compiled.colours[s as usize],
        source,
        route,
        k,
        BucketQueue::new(arcs.cheapest(), arcs.dearest()),
        |s, how| match how {
            Ahead::Far => arcs.prefetch_range(s),
            Ahead::Near => arcs.prefetch(s),
        },
        |u, visit| {
            for arc in arcs.from(u) {
                visit(arc.to, arc.cost);
            }
        },
    )
}

/// Dijkstra over the `n` states from `source` along `arcs`, then S_g from the
/// states' colours. Arc costs are finite and >= 0 (Σ refuses others), so a
/// settled state is never improved again. `ahead(s, how)` is told the states
/// expanded soon, far and near (see [`super::prefetch`]).
#[allow(clippy::too_many_arguments)]
fn project(
    n: usize,
    colour: impl Fn(StateId) -> Option<CellColour>,
    source: StateId,
    route: &Route,
    k: f64,
    mut queue: BucketQueue,
    ahead: impl Fn(StateId, Ahead),
    arcs: impl Fn(StateId, &mut dyn FnMut(StateId, f64)),
) -> Projection {
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![NO_STATE; n];
    let mut explored = Vec::new();
    cost[source as usize] = 0.0;
    queue.push(source, 0.0);
    while let Some((c, u)) = queue.pop(&cost) {
        if let Some(s) = queue.upcoming(2 * AHEAD_SEARCH) {
            ahead(s, Ahead::Far);
        }
        if let Some(s) = queue.upcoming(AHEAD_SEARCH) {
            ahead(s, Ahead::Near);
        }
        explored.push(u);
        arcs(u, &mut |v, w| {
            let nc = c + w;
            if nc < cost[v as usize] {
                cost[v as usize] = nc;
                parent[v as usize] = u;
                queue.push(v, nc);
            }
        });
    }
    let goals = goals_among(&explored, &cost, &parent, colour, source, route, k);
    Projection { source, explored, cost, parent, goals }
}

/// S_g: the states of `explored` (in settling order, parents first) whose
/// optimal path matches the route's colours and costs at least K · l_r.
pub(super) fn goals_among(
    explored: &[StateId],
    cost: &[f64],
    parent: &[StateId],
    colour: impl Fn(StateId) -> Option<CellColour>,
    source: StateId,
    route: &Route,
    k: f64,
) -> Vec<StateId> {
    let runs = colour_runs(&route.colours);
    let threshold = k * route.length_m;
    let mut progress: Vec<Option<MatchProgress>> = vec![None; cost.len()];
    let mut goals = Vec::new();
    for &s in explored {
        let colour = colour(s);
        let p = if s == source {
            MatchProgress::start(&runs, colour)
        } else {
            progress[parent[s as usize] as usize].and_then(|p| p.extend(&runs, colour))
        };
        progress[s as usize] = p;
        if s != source && p.is_some_and(|p| p.complete(&runs)) && cost[s as usize] >= threshold {
            goals.push(s);
        }
    }
    goals
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::CellColour::*;

    fn key(name: &str, colour: &str) -> String {
        format!("{name},colour={colour}")
    }

    #[test]
    fn dijkstra_takes_the_cheapest_modality_and_path() {
        let mut a = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let (s0, s1, s2, s3) =
            (key("a", "open_area"), key("b", "open_area"), key("c", "large_door"), key("d", "corridor"));
        a.record(&s0, "M1", Successor::State(&s1), 5.0).unwrap();
        a.record(&s0, "M2", Successor::State(&s1), 2.0).unwrap(); // cheaper modality for the same arc
        a.record(&s0, "M1", Successor::State(&s2), 10.0).unwrap(); // direct, but 10 > 2 + 3
        a.record(&s1, "M1", Successor::State(&s2), 3.0).unwrap();
        a.record(&s2, "M1", Successor::State(&s3), 4.0).unwrap();
        a.record(&s2, "M2", Successor::Failure, 0.5).unwrap(); // failure: not an arc
        let p = project_route(&a, 0, &Route::from_colours(vec![OpenArea, LargeDoor, Corridor], 5.0), 1.0);
        let id = |k: &str| a.state_id(k).unwrap();
        assert_eq!(p.cost[id(&s2) as usize], 5.0);
        assert_eq!(p.cost[id(&s3) as usize], 9.0);
        assert_eq!(p.path_to(id(&s3)), vec![id(&s0), id(&s1), id(&s2), id(&s3)]);
        assert_eq!(p.explored.len(), 4);
        assert_eq!(p.goals, vec![id(&s3)], "open open door corridor matches open+ door+ corridor+ and 9 >= 5");
        // K·l_r above the path cost prunes the goal
        let far = project_route(&a, 0, &Route::from_colours(vec![OpenArea, LargeDoor, Corridor], 10.0), 1.0);
        assert!(far.goals.is_empty());
        // a route ending in the door: s2 (cost 5 >= 0.5·4)
        let door = project_route(&a, 0, &Route::from_colours(vec![OpenArea, LargeDoor], 4.0), 0.5);
        assert_eq!(door.goals, vec![id(&s2)]);
    }
}
