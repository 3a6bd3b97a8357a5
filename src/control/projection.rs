//! Goal projection (paper section 3.3.1): a Moore–Dijkstra search over Σ
//! from the current state s0, then route(s0, s) on each optimal path.
//!
//! The arc s → s' exists when some modality led from s to s' (failures are
//! not arcs); its weight is the cheapest C(a, s, s') over the modalities.
//! route(s0, s) holds when the optimal path's colour sequence (s0 and s
//! included) matches σ_r with repetition factors and its cost is at least
//! K · l_r; S_g is the set of such s ≠ s0.
//!
//! A decision finds S_g over Σ's compiled form ([`route_goals`]), whose
//! arcs are laid out per state ([`super::ForwardArcs`]), with a bucket queue
//! ([`BucketQueue`]) that pops in the order of one binary heap of (cost,
//! state id): the settling order, the parents and S_g are those of the plain
//! search (kept in [`super::decide_reference`]); it stops once no state left
//! can follow the route. The states reachable from s0, over which the
//! decision solves, come from [`super::ReachMemo`].

use super::bucket_queue::BucketQueue;
use super::prefetch::AHEAD_SEARCH;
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

/// The scratch arrays of [`route_goals`], kept between decisions on one
/// compiled form: sized once, and only the entries a search touched are reset.
#[derive(Debug, Default)]
pub struct GoalSearch {
    cost: Vec<f64>,
    parent: Vec<StateId>,
    /// Of settled states.
    progress: Vec<Option<MatchProgress>>,
    /// Whether a queued state's parent so far follows the route.
    following_parent: Vec<bool>,
    /// States given a cost in this search.
    touched: Vec<StateId>,
    queue: Option<BucketQueue>,
    /// States settled in the last search (for the bench's counts).
    pub settled: usize,
}

/// S_g from `source`, as [`project_route`] finds it, over Σ's compiled form
/// ([`Automaton::compiled`]): the same arcs but self-loops, which never
/// shorten a path, searched in the same order, with a bucket queue.
///
/// The search stops once no state whose optimal path follows the route's
/// colours can be settled any more: when no queued state has a following
/// parent. A state settled later takes its parent among the states settled
/// before it; a parent settled by now is, by then, its queued state's parent,
/// which does not follow; a parent settled later does not follow either (by
/// induction), and a state's progress extends its parent's. So S_g, which
/// only holds states that follow the route, is complete, in settling order;
/// when the source's colour does not start the route no state follows.
pub fn route_goals(
    compiled: &CompiledSigma,
    source: StateId,
    route: &Route,
    k: f64,
    scratch: &mut GoalSearch,
) -> Vec<StateId> {
    let runs = colour_runs(&route.colours);
    let threshold = k * route.length_m;
    let colour = |s: StateId| compiled.colours[s as usize];
    let mut goals = Vec::new();
    scratch.settled = 0;
    let Some(start) = MatchProgress::start(&runs, colour(source)) else { return goals };
    let arcs = &compiled.arcs;
    let n = compiled.colours.len();
    let GoalSearch { cost, parent, progress, following_parent, touched, queue, settled } = scratch;
    if cost.len() != n {
        *cost = vec![f64::INFINITY; n];
        *parent = vec![NO_STATE; n];
        *progress = vec![None; n];
        *following_parent = vec![false; n];
    }
    let queue = queue.get_or_insert_with(|| BucketQueue::new(0.0, 0.0));
    queue.reset(arcs.cheapest(), arcs.dearest());
    // queued states whose parent follows the route
    let mut following = 0usize;
    cost[source as usize] = 0.0;
    touched.push(source);
    queue.push(source, 0.0);
    while let Some((c, u)) = queue.pop(cost) {
        if let Some(s) = queue.upcoming(2 * AHEAD_SEARCH) {
            arcs.prefetch_range(s);
        }
        if let Some(s) = queue.upcoming(AHEAD_SEARCH) {
            arcs.prefetch(s);
        }
        *settled += 1;
        let p = if u == source {
            Some(start)
        } else {
            if std::mem::take(&mut following_parent[u as usize]) {
                following -= 1;
            }
            progress[parent[u as usize] as usize].and_then(|p| p.extend(&runs, colour(u)))
        };
        progress[u as usize] = p;
        if u != source && p.is_some_and(|p| p.complete(&runs)) && c >= threshold {
            goals.push(u);
        }
        for arc in arcs.from(u) {
            let (v, nc) = (arc.to as usize, c + arc.cost);
            if nc < cost[v] {
                if cost[v] == f64::INFINITY {
                    touched.push(arc.to);
                }
                cost[v] = nc;
                parent[v] = u;
                let follows = p.is_some();
                if follows != following_parent[v] {
                    following_parent[v] = follows;
                    if follows {
                        following += 1;
                    } else {
                        following -= 1;
                    }
                }
                queue.push(arc.to, nc);
            }
        }
        if following == 0 {
            break;
        }
    }
    for &s in touched.iter() {
        cost[s as usize] = f64::INFINITY;
        following_parent[s as usize] = false;
    }
    touched.clear();
    goals
}

/// Dijkstra over the `n` states from `source` along `arcs`, then S_g from the
/// states' colours. Arc costs are finite and >= 0 (Σ refuses others), so a
/// settled state is never improved again.
#[allow(clippy::too_many_arguments)]
fn project(
    n: usize,
    colour: impl Fn(StateId) -> Option<CellColour>,
    source: StateId,
    route: &Route,
    k: f64,
    mut queue: BucketQueue,
    arcs: impl Fn(StateId, &mut dyn FnMut(StateId, f64)),
) -> Projection {
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![NO_STATE; n];
    let mut explored = Vec::new();
    cost[source as usize] = 0.0;
    queue.push(source, 0.0);
    while let Some((c, u)) = queue.pop(&cost) {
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
