//! Σ compiled for value iteration: compressed sparse rows over a subset of
//! its states, with γ and the failure cost F folded in.
//!
//! For each action (state, tried modality) the compiled form keeps
//!
//! - `constant` = Σ_{s'} P(s'|s,a)·C(a,s,s') + γ·P(failure|s,a)·F (an
//!   arrival at the goal is terminal: its cost, and nothing after it),
//! - `self_loop` = γ·P(s|s,a),
//! - the other successors s' with weight γ·P(s'|s,a),
//!
//! so that Q(s, a) = (constant + Σ weight·V(s')) / (1 − self_loop) solves the
//! self-loop exactly. The stored constant and weights are already divided by
//! (1 − self_loop) (constant ∞ when the action only loops), so the inner loop
//! is one multiply-add per successor, without a division.

use super::{ActionStats, Automaton, ModalityId, Predecessors, StateEntry, StateId, Successor};

/// "Not in the subset" in the global-to-local map.
const OUTSIDE: u32 = u32::MAX;

/// The compiled MDP over local state indices `0..n`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mdp {
    /// Local index → Σ state.
    pub states: Vec<StateId>,
    /// Actions of local state `i`: `state_actions[i]..state_actions[i + 1]`.
    pub state_actions: Vec<u32>,
    pub action_modality: Vec<ModalityId>,
    /// (Σ P·C + γ·P(failure)·F) / (1 − self_loop), ∞ when self_loop ≥ 1.
    pub action_constant: Vec<f64>,
    /// γ·P(s|s, a).
    pub action_self_loop: Vec<f64>,
    /// Successors of action `j`: `action_edges[j]..action_edges[j + 1]`.
    pub action_edges: Vec<u32>,
    pub edge_target: Vec<u32>,
    /// γ·P(s'|s, a) / (1 − self_loop).
    pub edge_weight: Vec<f64>,
    /// C(a, s, s') of each edge (for the backward search that orders the sweeps).
    pub edge_cost: Vec<f64>,
    /// Per state, the cheapest mean cost of an arrival outcome of its actions (∞ if none):
    /// like the goals, where the backward search that orders the sweeps starts.
    pub state_exit: Vec<f64>,
}

impl Mdp {
    /// Compiles the states `subset` of Σ (each listed once). Successors outside
    /// the subset are treated like failures (value F); a closed subset, such
    /// as the states reachable from s0, has none.
    pub fn compile(sigma: &Automaton, subset: &[StateId], failure_cost: f64, discount: f64) -> Mdp {
        let mut local = vec![OUTSIDE; sigma.states().len()];
        for (i, &s) in subset.iter().enumerate() {
            local[s as usize] = i as u32;
        }
        let mut m = Mdp { states: subset.to_vec(), ..Default::default() };
        let actions: usize = subset.iter().map(|&s| sigma.state(s).actions.len()).sum();
        let edges: usize = subset.iter().flat_map(|&s| &sigma.state(s).actions).map(|a| a.outcomes.len()).sum();
        m.state_actions.reserve(subset.len() + 1);
        m.action_modality.reserve(actions);
        m.action_constant.reserve(actions);
        m.action_self_loop.reserve(actions);
        m.action_edges.reserve(actions + 1);
        m.edge_target.reserve(edges);
        m.edge_weight.reserve(edges);
        m.edge_cost.reserve(edges);
        m.state_exit.reserve(subset.len());
        m.state_actions.push(0);
        m.action_edges.push(0);
        let mut scratch = Vec::new();
        for (i, &s) in subset.iter().enumerate() {
            let mut exit = f64::INFINITY;
            for action in &sigma.state(s).actions {
                let form =
                    compile_action(action, i as u32, |t| local[t as usize], failure_cost, discount, &mut scratch);
                exit = exit.min(form.exit);
                for &(t, w, c) in &scratch {
                    m.edge_target.push(t);
                    m.edge_weight.push(w);
                    m.edge_cost.push(c);
                }
                m.action_modality.push(action.modality);
                m.action_constant.push(form.constant);
                m.action_self_loop.push(form.self_loop);
                m.action_edges.push(m.edge_target.len() as u32);
            }
            m.state_actions.push(m.action_modality.len() as u32);
            m.state_exit.push(exit);
        }
        m
    }

    /// The same MDP with its states renumbered: new state `i` is old state
    /// `order[i]` (`order` a permutation of `0..len`). Returns it with the
    /// map old → new. Used to lay the arrays out in sweep order.
    pub fn permuted(&self, order: &[u32]) -> (Mdp, Vec<u32>) {
        debug_assert_eq!(order.len(), self.len());
        let mut new_of_old = vec![0u32; self.len()];
        for (i, &s) in order.iter().enumerate() {
            new_of_old[s as usize] = i as u32;
        }
        let mut m = Mdp {
            states: order.iter().map(|&s| self.states[s as usize]).collect(),
            state_actions: Vec::with_capacity(self.state_actions.len()),
            action_modality: Vec::with_capacity(self.action_modality.len()),
            action_constant: Vec::with_capacity(self.action_constant.len()),
            action_self_loop: Vec::with_capacity(self.action_self_loop.len()),
            action_edges: Vec::with_capacity(self.action_edges.len()),
            edge_target: Vec::with_capacity(self.edge_target.len()),
            edge_weight: Vec::with_capacity(self.edge_weight.len()),
            edge_cost: Vec::with_capacity(self.edge_cost.len()),
            state_exit: order.iter().map(|&s| self.state_exit[s as usize]).collect(),
        };
        m.state_actions.push(0);
        m.action_edges.push(0);
        for &s in order {
            for a in self.actions(s as usize) {
                for e in self.edges(a) {
                    m.edge_target.push(new_of_old[self.edge_target[e] as usize]);
                    m.edge_weight.push(self.edge_weight[e]);
                    m.edge_cost.push(self.edge_cost[e]);
                }
                m.action_modality.push(self.action_modality[a]);
                m.action_constant.push(self.action_constant[a]);
                m.action_self_loop.push(self.action_self_loop[a]);
                m.action_edges.push(m.edge_target.len() as u32);
            }
            m.state_actions.push(m.action_modality.len() as u32);
        }
        (m, new_of_old)
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn actions(&self, s: usize) -> std::ops::Range<usize> {
        self.state_actions[s] as usize..self.state_actions[s + 1] as usize
    }

    pub fn edges(&self, a: usize) -> std::ops::Range<usize> {
        self.action_edges[a] as usize..self.action_edges[a + 1] as usize
    }

    /// Brings the compiled form of Σ's state `s` (`entry`), modality `a`, up to
    /// date in place after a record that added to an outcome already there, in
    /// a form compiled over all of Σ in state order (local index = state id),
    /// with its predecessors. The action's probabilities, costs and the
    /// state's exit change; its successors do not. Returns false, changing
    /// nothing, when the action's successors differ (compile again then).
    pub fn patch_action(
        &mut self,
        preds: &mut Predecessors,
        s: StateId,
        entry: &StateEntry,
        a: ModalityId,
        failure_cost: f64,
        discount: f64,
    ) -> bool {
        let su = s as usize;
        let (Some(j), Some(action)) =
            (self.actions(su).find(|&j| self.action_modality[j] == a), entry.actions.iter().find(|x| x.modality == a))
        else {
            return false;
        };
        let mut scratch = Vec::new();
        let form = compile_action(action, s, |t| t, failure_cost, discount, &mut scratch);
        let edges = self.edges(j);
        if scratch.len() != edges.len() || scratch.iter().zip(&self.edge_target[edges.clone()]).any(|(e, &t)| e.0 != t)
        {
            return false;
        }
        self.action_constant[j] = form.constant;
        self.action_self_loop[j] = form.self_loop;
        let first = self.action_edges[self.state_actions[su] as usize] as usize;
        for (e, &(t, w, c)) in edges.zip(&scratch) {
            self.edge_weight[e] = w;
            self.edge_cost[e] = c;
            // the k-th arc s → t in s's edge order is the k-th slot of source s among t's predecessors
            let k = self.edge_target[first..e].iter().filter(|&&x| x == t).count();
            let slot = preds.range(t as usize).filter(|&p| preds.source[p] == s).nth(k);
            if let Some(slot) = slot {
                preds.cost[slot] = c;
            }
        }
        self.state_exit[su] = entry
            .actions
            .iter()
            .flat_map(|x| &x.outcomes)
            .filter(|o| o.to == Successor::Arrival)
            .map(|o| o.mean_cost)
            .fold(f64::INFINITY, f64::min);
        true
    }

    /// Q(s, a) of action `a` given the values `v`.
    #[inline]
    pub fn q_value(&self, a: usize, v: &[f64]) -> f64 {
        let mut acc = self.action_constant[a];
        let edges = self.edges(a);
        for (&w, &t) in self.edge_weight[edges.clone()].iter().zip(&self.edge_target[edges]) {
            acc += w * v[t as usize];
        }
        acc
    }
}

/// One action compiled: see the module doc.
struct ActionForm {
    constant: f64,
    self_loop: f64,
    /// The cheapest arrival outcome's mean cost (∞ if none).
    exit: f64,
}

/// Compiles one action of the state with local index `own`; its successors,
/// as (local target, weight, cost), replace the contents of `edges`.
fn compile_action(
    action: &ActionStats,
    own: u32,
    local: impl Fn(StateId) -> u32,
    failure_cost: f64,
    discount: f64,
    edges: &mut Vec<(u32, f64, f64)>,
) -> ActionForm {
    edges.clear();
    let n = action.count as f64;
    let (mut constant, mut self_loop, mut exit) = (0.0, 0.0, f64::INFINITY);
    for o in &action.outcomes {
        let p = o.count as f64 / n;
        constant += p * o.mean_cost;
        match o.to.map(&local) {
            Successor::Arrival => exit = exit.min(o.mean_cost),
            Successor::Failure | Successor::State(OUTSIDE) => constant += discount * p * failure_cost,
            Successor::State(t) if t == own => self_loop += discount * p,
            Successor::State(t) => edges.push((t, discount * p, o.mean_cost)),
        }
    }
    if self_loop < 1.0 {
        let scale = 1.0 / (1.0 - self_loop);
        constant *= scale;
        edges.iter_mut().for_each(|e| e.1 *= scale);
    } else {
        constant = f64::INFINITY;
    }
    ActionForm { constant, self_loop, exit }
}
