//! What [`super::decide`] keeps between decisions on one compiled Σ
//! ([`super::CompiledSigma`]), so that a decision on a frozen Σ of a fleet's
//! size neither searches nor allocates what the last one already had:
//!
//! - the states reachable from the source, by strongly connected component
//!   ([`ReachMemo`]);
//! - the scratch arrays of the search for S_g ([`GoalSearch`]);
//! - the last solve's [`SweepPlan`] (sweep order and start values), reused
//!   while S_g and the reachable states are the same;
//! - a spare values buffer: the solve writes into it while reading the last
//!   values, then the two swap (see [`super::Automaton::take_values`]);
//! - values known to be a fixed point of the backup, to the bit, at some
//!   states ([`FixedPoint`]): a solve whose start values are those and whose
//!   sweep backs up only such states would change nothing, so it is skipped
//!   (one sweep, converged, the same values).
//!
//! None of it changes what is decided: each is what the decision would
//! compute again. A patch of the compiled form (a record of a known outcome)
//! changes costs and exits, so it drops the plan and the fixed point; the
//! arcs, and so the components and reachable sets, stay.

use super::{GoalSearch, Mdp, Predecessors, ReachMemo, SearchScratch, SolveOptions, SweepPlan};

#[derive(Debug, Default)]
pub struct DecisionMemo {
    pub reach: ReachMemo,
    pub search: GoalSearch,
    pub plan: PlanMemo,
    pub spare_values: Vec<f64>,
    pub fixed: FixedPoint,
    /// What the last decision reused (for `robel bench mdp`).
    pub last: Reused,
}

/// What a decision found kept, and how many states its search for S_g settled.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reused {
    pub reach: bool,
    pub plan: bool,
    /// The sweep was skipped (see [`FixedPoint`]).
    pub sweep: bool,
    pub settled: usize,
}

/// Values V and the states s where backing s up under V gives V(s) to the
/// bit (under this compiled form).
#[derive(Debug, Default)]
pub struct FixedPoint {
    values: Vec<f64>,
    states: Vec<bool>,
    /// Scratch: a solve's start values.
    before: Vec<f64>,
}

impl FixedPoint {
    /// Whether a sweep of `swept` from `values` would change no value.
    pub fn holds(&self, values: &[f64], swept: &[u32]) -> bool {
        same_bits(&self.values, values) && swept.iter().all(|&s| self.states[s as usize])
    }

    /// Before a solve from `values`: keeps them to compare with the result.
    pub fn before(&mut self, values: &[f64]) {
        self.before.clear();
        self.before.extend_from_slice(values);
    }

    /// After a solve that swept `swept` from the values given to [`FixedPoint::before`] to `values`:
    /// when none changed, the swept states are fixed under them.
    pub fn after(&mut self, values: &[f64], swept: &[u32]) {
        if !same_bits(&self.before, values) {
            return;
        }
        if !same_bits(&self.values, values) {
            self.values.clear();
            self.values.extend_from_slice(values);
            self.states.clear();
            self.states.resize(values.len(), false);
        }
        for &s in swept {
            self.states[s as usize] = true;
        }
    }

    fn forget(&mut self) {
        self.values.clear();
        self.states.clear();
    }
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl DecisionMemo {
    /// After a patch of the compiled form: the plan's start values and the fixed point are stale.
    pub fn patched(&mut self) {
        self.plan.drop_plan();
        self.fixed.forget();
    }
}

/// The last solve's plan, and the buffers a new one is made in.
#[derive(Debug, Default)]
pub struct PlanMemo {
    kept: Option<KeptPlan>,
    /// A plan's buffers while no plan is kept.
    spare: SweepPlan,
    scratch: SearchScratch,
}

/// A plan, the generation of the reachable set and the F and γ it was made with.
#[derive(Debug)]
struct KeptPlan {
    plan: SweepPlan,
    reach: u64,
    failure_cost: f64,
    discount: f64,
}

impl PlanMemo {
    fn drop_plan(&mut self) {
        if let Some(k) = self.kept.take() {
            self.spare = k.plan;
        }
    }

    /// The plan of a solve towards `goals` over the states marked `active`,
    /// of generation `reach` ([`ReachMemo::reach`]). Also says whether the
    /// kept plan was reused.
    pub fn get(
        &mut self,
        mdp: &Mdp,
        preds: &Predecessors,
        goals: &[u32],
        active: &[bool],
        reach: u64,
        opts: &SolveOptions,
    ) -> (bool, &SweepPlan) {
        let reusable = self.kept.as_ref().is_some_and(|k| {
            k.reach == reach
                && k.plan.goals == goals
                && k.failure_cost == opts.failure_cost
                && k.discount == opts.discount
        });
        if !reusable {
            self.drop_plan();
            let mut plan = std::mem::take(&mut self.spare);
            plan.remake(mdp, preds, goals, Some(active), opts, &mut self.scratch);
            self.kept = Some(KeptPlan { plan, reach, failure_cost: opts.failure_cost, discount: opts.discount });
        }
        (reusable, &self.kept.as_ref().expect("just made").plan)
    }
}
