//! The learned controller in the supervisor's loop (paper section 3.3): at
//! each control step it observes the control state (discretized with
//! hysteresis, [`Discretizer`], reset at each navigation); when the situation
//! (the state less its modality) has changed for `dwell_steps` steps it
//! records the completed transition in Σ (durably, when Σ is persistent,
//! before the next decision), updates the route and S_g, and asks
//! [`control::decide`](crate::control::decide) for the modality (with
//! learning off, a frozen Σ: no exploration, back-off for unseen states). On a
//! failure it records the failure outcome and recovers from the parent state
//! with a modality the recovery rule allows (by default one that has not
//! failed from there during this navigation); at the goal it records the last stretch
//! as an arrival outcome.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{Choice, FailureReason, ModalityPolicy, Observation};
use crate::control::{
    colour_runs, decide, hold, recover, transition_cost, Automaton, ControlConfig, ControlVariables, Decision,
    Discretizer, Learning, PersistentAutomaton, Reason, Recovery, Route, Running, StrategyKind, Successor, TaskHistory,
    Traversal,
};
use crate::error::Result;
use crate::fleet::FleetSigma;
use crate::rng::Rng;

/// Σ in memory, or backed by a journal and snapshots on disk, or that and
/// shared with a fleet (the controller then decides on the merged Σ).
pub enum SigmaStore {
    Memory(Automaton),
    Persistent(PersistentAutomaton),
    Fleet(FleetSigma),
}

impl SigmaStore {
    pub fn memory(modalities: &[String]) -> Result<Self> {
        Ok(SigmaStore::Memory(Automaton::new(modalities.to_vec())?))
    }

    pub fn open(dir: &Path, modalities: &[String], config: &ControlConfig) -> Result<Self> {
        Ok(SigmaStore::Persistent(PersistentAutomaton::open(
            dir,
            modalities,
            config.failure_cost,
            config.snapshot_every,
        )?))
    }

    pub fn automaton(&self) -> &Automaton {
        match self {
            SigmaStore::Memory(a) => a,
            SigmaStore::Persistent(p) => p.automaton(),
            SigmaStore::Fleet(f) => f.automaton(),
        }
    }

    /// This robot's own Σ (the merged one's own part, in a fleet).
    pub fn own_automaton(&self) -> &Automaton {
        match self {
            SigmaStore::Fleet(f) => f.own().automaton(),
            other => other.automaton(),
        }
    }

    /// The last transition made durable (0 for a Σ in memory).
    pub fn durable_seq(&self) -> u64 {
        match self {
            SigmaStore::Memory(_) => 0,
            SigmaStore::Persistent(p) => p.last_seq(),
            SigmaStore::Fleet(f) => f.own().last_seq(),
        }
    }

    /// Records one transition; durable on return when persistent.
    pub fn record(&mut self, from: &str, modality: &str, to: Successor<&str>, cost: f64) -> Result<()> {
        match self {
            SigmaStore::Memory(a) => a.record(from, modality, to, cost),
            SigmaStore::Persistent(p) => p.record(from, modality, to, cost).map(|_| ()),
            SigmaStore::Fleet(f) => f.record(from, modality, to, cost),
        }
    }

    /// Merges what a fleet's peers sent since the last call (a fleet only);
    /// returns how many transitions.
    pub fn sync(&mut self) -> usize {
        match self {
            SigmaStore::Fleet(f) => f.sync(),
            _ => 0,
        }
    }

    /// Writes a snapshot (persistent only).
    pub fn flush(&mut self) -> Result<()> {
        match self {
            SigmaStore::Memory(_) => Ok(()),
            SigmaStore::Persistent(p) => p.snapshot(),
            SigmaStore::Fleet(f) => f.snapshot(),
        }
    }
}

/// The transition in progress: entered `from` at `entered_ns`, running `modality`.
#[derive(Debug, Clone)]
struct Current {
    from: String,
    modality: String,
    entered_ns: u64,
    /// When the running modality was switched to (or restarted): a
    /// decision that keeps it does not move this.
    running_since_ns: u64,
    distance_m: f64,
    control_steps: u32,
    /// Estimated distance to the goal when the transition began, metres.
    goal_distance_m: Option<f64>,
    /// Who chose `modality`.
    chosen_by: ChosenBy,
}

/// Who chose the running modality.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChosenBy {
    /// π, the policy of the value iteration (or its one-step look-ahead),
    /// in s0 or, for a state never seen, in its back-off proxy.
    Policy,
    /// The learning strategy: initial expansion, or an untried or under-sampled modality.
    Exploration,
    /// Recovery from a failure in the parent state.
    Recovery,
}

/// Choices made during one navigation, per modality.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct ChoiceCounts {
    /// Every decision at a control-state change (or recovery).
    pub choices: BTreeMap<String, u32>,
    /// Only the decisions made by π (not exploration), back-off included.
    pub policy_choices: BTreeMap<String, u32>,
    /// The decisions made by π in the back-off proxy of a state never seen
    /// (counted in `policy_choices` too).
    pub backoff_choices: BTreeMap<String, u32>,
    /// The decisions that kept a modality which had not yet run `min_run_s`
    /// (not counted in `policy_choices`).
    pub held_choices: BTreeMap<String, u32>,
    /// Decisions made by π in states of high clutter.
    pub policy_choices_high_clutter: BTreeMap<String, u32>,
    /// Every failure, in order: where it was charged and what was seen last.
    pub failure_events: Vec<FailureEvent>,
    /// Control steps whose observed situation (the state less its modality)
    /// differed from the previous step's, before `dwell_steps` damps them:
    /// how much the discretization flickers.
    pub observed_changes: u32,
}

impl ChoiceCounts {
    /// Failures, by the modality that was running.
    pub fn failures(&self) -> BTreeMap<String, u32> {
        self.failures_where(|_| true)
    }

    /// Failures of each modality whose transition started from a high-clutter state.
    pub fn failures_high_clutter(&self) -> BTreeMap<String, u32> {
        self.failures_where(|e| is_high_clutter(&e.parent))
    }

    fn failures_where(&self, keep: impl Fn(&FailureEvent) -> bool) -> BTreeMap<String, u32> {
        let mut by_modality = BTreeMap::new();
        for e in self.failure_events.iter().filter(|e| keep(e)) {
            *by_modality.entry(e.modality.clone()).or_default() += 1;
        }
        by_modality
    }
}

/// One failure during a navigation.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FailureEvent {
    /// The modality that was running.
    pub modality: String,
    /// The state the failing transition started from: Σ charges the failure there.
    pub parent: String,
    /// The last control state observed before the failure.
    pub last_seen: Option<String>,
    pub reason: String,
    /// Seconds since the failing transition began.
    pub after_s: f64,
    /// Who chose the failing modality.
    pub chosen_by: ChosenBy,
    /// Whether Σ charged the failure to the modality (it had run at least
    /// `min_charged_attempt_s` since it was switched to, across the
    /// transitions it kept running through).
    pub charged: bool,
}

/// A choice not yet published ([`ModalityPolicy::take_choice`]).
#[derive(Debug)]
enum Unsent {
    /// The last decision.
    Decision,
    Recovery(Recovery),
}

/// The learning controller.
pub struct LearningController {
    pub sigma: SigmaStore,
    pub config: ControlConfig,
    /// The strategy in force (the experiment may start with initial expansion).
    pub strategy: StrategyKind,
    /// Learning on: transitions are recorded. Off: Σ is only used.
    pub learning: bool,
    rng: Rng,
    current: Option<Current>,
    /// Modalities attempted from each parent state during this navigation.
    attempted: BTreeMap<String, Vec<String>>,
    /// Modalities that failed from each parent state during this navigation.
    failed: BTreeMap<String, Vec<String>>,
    last_state: Option<String>,
    last_decision: Option<Decision>,
    /// The last choice, until the navigation publishes it: a decision is
    /// [`Self::last_decision`], copied only when taken (a decision's S_g can
    /// be thousands of keys, and most runs publish nothing).
    unsent: Option<Unsent>,
    last_was_policy: bool,
    route: Option<Route>,
    /// The modality run before any observation (the last one used).
    fallback: String,
    pub counts: ChoiceCounts,
    /// A new control state is accepted once observed this many control steps
    /// in a row: a variable that hovers at a threshold would otherwise make
    /// the state (and the modality) flicker at the control rate.
    pub dwell_steps: u32,
    pending: Option<(String, u32)>,
    /// The discretization with hysteresis; reset at the start of a navigation.
    discretizer: Discretizer,
    /// The state observed at the previous control step of this navigation.
    observed: Option<String>,
    /// A record that failed (e.g. the disk is full): learning continues in
    /// memory of what was decided, and the error is reported here.
    pub last_error: Option<String>,
}

impl LearningController {
    pub fn new(sigma: SigmaStore, config: ControlConfig, seed: u64) -> Self {
        let fallback = sigma.automaton().modalities().first().cloned().unwrap_or_default();
        Self {
            strategy: config.strategy,
            sigma,
            config,
            learning: true,
            rng: Rng::new(seed, 0xC0_17),
            current: None,
            attempted: BTreeMap::new(),
            failed: BTreeMap::new(),
            last_state: None,
            last_decision: None,
            unsent: None,
            last_was_policy: false,
            route: None,
            fallback,
            counts: ChoiceCounts::default(),
            dwell_steps: 3,
            pending: None,
            discretizer: Discretizer::default(),
            observed: None,
            last_error: None,
        }
    }

    /// The decision last made (for `explain`).
    pub fn last_decision(&self) -> Option<&Decision> {
        self.last_decision.as_ref()
    }

    /// The control state last observed.
    pub fn last_state(&self) -> Option<&str> {
        self.last_state.as_deref()
    }

    pub fn route(&self) -> Option<&Route> {
        self.route.as_ref()
    }

    fn observe_state(&mut self, obs: &Observation<'_>) -> Option<String> {
        let (scan, pose) = (obs.scan?, obs.pose?);
        if self.config.route_areas.is_some() {
            self.update_route(obs);
        }
        match ControlVariables::observe(scan, pose, obs.map, obs.modality, &self.config) {
            Ok(mut v) => {
                v.route_areas_left = self.route.as_ref().map(|r| colour_runs(&r.colours).len());
                let key = self.discretizer.discretize(&v, &self.config).key();
                tracing::trace!(
                    now_ns = obs.now_ns,
                    clutter = v.clutter,
                    angular = v.angular_variation,
                    inaccuracy_m = v.inaccuracy_m,
                    confidence = v.confidence,
                    %key,
                    "control variables"
                );
                Some(key)
            }
            Err(e) => {
                tracing::warn!(error = %e, "control state not observable");
                None
            }
        }
    }

    fn record(&mut self, from: &str, modality: &str, to: Successor<&str>, t: Traversal) {
        if !self.learning {
            return;
        }
        let result = transition_cost(&t, &self.config).and_then(|c| self.sigma.record(from, modality, to, c));
        if let Err(e) = result {
            tracing::error!(error = %e, "cannot record a transition");
            self.last_error = Some(e.to_string());
        }
    }

    fn close_current(&mut self, obs: &Observation<'_>, to: Successor<&str>) {
        let now_ns = obs.now_ns;
        if let Some(c) = self.current.take() {
            let progress_m = match (c.goal_distance_m, goal_distance(obs)) {
                (Some(a), Some(b)) => a - b,
                _ => 0.0,
            };
            let t = Traversal {
                duration_s: now_ns.saturating_sub(c.entered_ns) as f64 * 1e-9,
                distance_m: c.distance_m,
                control_steps: c.control_steps,
                progress_m,
            };
            self.record(&c.from, &c.modality, to, t);
        }
    }

    /// The route from the estimated pose to the goal.
    fn update_route(&mut self, obs: &Observation<'_>) {
        if let Some(pose) = obs.pose {
            match Route::between_points(obs.map, (pose.pose.x_m, pose.pose.y_m), (obs.goal.x_m, obs.goal.y_m)) {
                Ok(r) => self.route = r,
                Err(e) => tracing::debug!(error = %e, "no topological route"),
            }
        }
    }

    /// Decides in `state`; `running` is the modality running and how long
    /// it has run, which the minimum run may keep.
    fn decide_in(&mut self, state: &str, obs: &Observation<'_>, running: Option<Running<'_>>) -> String {
        // a fleet's latest experience counts in this decision
        self.sigma.sync();
        if self.config.route_areas.is_none() {
            self.update_route(obs);
        }
        let route = self.route.clone().unwrap_or_else(|| Route::from_colours(Vec::new(), 0.0));
        let learning = if self.learning { Learning::On } else { Learning::Frozen };
        let d = decide(self.sigma.automaton(), state, &route, self.strategy, learning, &self.config, &mut self.rng);
        let d = hold(d, running, &self.config);
        self.last_was_policy =
            matches!(d.reason, Reason::Policy { .. } | Reason::NoGoal { .. } | Reason::BackOff { .. });
        *self.counts.choices.entry(d.modality.clone()).or_default() += 1;
        if matches!(d.reason, Reason::Held { .. }) {
            *self.counts.held_choices.entry(d.modality.clone()).or_default() += 1;
        }
        if self.last_was_policy {
            *self.counts.policy_choices.entry(d.modality.clone()).or_default() += 1;
            if matches!(d.reason, Reason::BackOff { .. }) {
                *self.counts.backoff_choices.entry(d.modality.clone()).or_default() += 1;
            }
            if is_high_clutter(state) {
                *self.counts.policy_choices_high_clutter.entry(d.modality.clone()).or_default() += 1;
            }
        }
        let modality = d.modality.clone();
        self.unsent = Some(Unsent::Decision);
        self.last_decision = Some(d);
        modality
    }
}

/// The modalities listed for `state` in a per-state history.
fn modalities_from<'a>(history: &'a BTreeMap<String, Vec<String>>, state: &str) -> Vec<&'a str> {
    history.get(state).map(|v| v.iter().map(String::as_str).collect()).unwrap_or_default()
}

/// The estimated distance to the goal through the map's free space, metres.
fn goal_distance(obs: &Observation<'_>) -> Option<f64> {
    obs.goal_distance_m
}

/// A control-state key without its modality: what the robot perceives. A
/// transition lasts until the situation changes, so a switch of modality
/// (which changes only the key's modality) stays inside the transition it
/// began, and its cost includes how the new modality then fared.
fn situation(key: &str) -> &str {
    key.rsplit_once(",modality=").map_or(key, |(s, _)| s)
}

/// Whether a control-state key has the high clutter level.
fn is_high_clutter(key: &str) -> bool {
    key.starts_with("clutter=high")
}

impl ModalityPolicy for LearningController {
    fn begin(&mut self, _obs: &Observation<'_>) {
        self.current = None;
        self.pending = None;
        self.attempted.clear();
        self.failed.clear();
        self.counts = ChoiceCounts::default();
        self.route = None;
        self.discretizer.reset();
        self.observed = None;
    }

    fn choose(&mut self, obs: &Observation<'_>) -> String {
        let Some(state) = self.observe_state(obs) else {
            self.last_was_policy = false;
            return obs.modality.map(str::to_string).unwrap_or_else(|| self.fallback.clone());
        };
        if self.observed.as_deref().is_some_and(|last| situation(last) != situation(&state)) {
            self.counts.observed_changes += 1;
        }
        self.observed = Some(state.clone());
        self.last_state = Some(state.clone());
        if let Some(c) = self.current.as_mut() {
            c.distance_m += obs.step_distance_m;
            let same = situation(&c.from) == situation(&state);
            let seen = match &mut self.pending {
                _ if same => 0,
                Some((k, n)) if *k == state => {
                    *n += 1;
                    *n
                }
                _ => {
                    self.pending = Some((state.clone(), 1));
                    1
                }
            };
            if same {
                self.pending = None;
            }
            if seen < self.dwell_steps {
                self.last_was_policy = false;
                return c.modality.clone();
            }
        }
        self.pending = None;
        let previous = self.current.as_ref().map(|c| (c.modality.clone(), c.running_since_ns, c.chosen_by));
        self.close_current(obs, Successor::State(&state));
        let running = previous
            .as_ref()
            .filter(|(m, ..)| obs.modality == Some(m.as_str()))
            .map(|(m, since, _)| Running { modality: m, running_s: obs.now_ns.saturating_sub(*since) as f64 * 1e-9 });
        let modality = self.decide_in(&state, obs, running);
        let held = matches!(self.last_decision.as_ref().map(|d| &d.reason), Some(Reason::Held { .. }));
        self.attempted.entry(state.clone()).or_default().push(modality.clone());
        let switching = obs.modality != Some(modality.as_str());
        let running_since_ns = match &previous {
            Some((m, since, _)) if !switching && *m == modality => *since,
            _ => obs.now_ns,
        };
        // a held modality is still the choice of whoever chose it
        let chosen_by = match &previous {
            Some((.., by)) if held => *by,
            _ if self.last_was_policy => ChosenBy::Policy,
            _ => ChosenBy::Exploration,
        };
        self.current = Some(Current {
            from: state,
            modality: modality.clone(),
            entered_ns: obs.now_ns,
            running_since_ns,
            distance_m: 0.0,
            control_steps: switching as u32,
            goal_distance_m: goal_distance(obs),
            chosen_by,
        });
        self.fallback = modality.clone();
        modality
    }

    fn recover(&mut self, obs: &Observation<'_>, reason: &FailureReason) -> Option<String> {
        self.sigma.sync();
        let mut charged = true;
        if let Some(c) = &self.current {
            let after_s = obs.now_ns.saturating_sub(c.entered_ns) as f64 * 1e-9;
            let ran_s = obs.now_ns.saturating_sub(c.running_since_ns) as f64 * 1e-9;
            charged = ran_s >= self.config.min_charged_attempt_s;
            self.counts.failure_events.push(FailureEvent {
                modality: c.modality.clone(),
                parent: c.from.clone(),
                last_seen: self.last_state.clone(),
                reason: reason.to_string(),
                after_s,
                chosen_by: c.chosen_by,
                charged,
            });
        }
        let parent = self.current.as_ref().map(|c| c.from.clone()).or_else(|| self.last_state.clone())?;
        // the task's history counts every failure, charged or not, so recovery still runs out
        if let Some(c) = &self.current {
            self.failed.entry(parent.clone()).or_default().push(c.modality.clone());
        }
        if charged {
            self.close_current(obs, Successor::Failure);
        } else {
            // too short to say anything of the modality: the attempt is dropped unrecorded
            self.current = None;
        }
        tracing::info!(%parent, %reason, "failure; recovering from the parent state");
        let (attempted, failed) = (modalities_from(&self.attempted, &parent), modalities_from(&self.failed, &parent));
        let history = TaskHistory { attempted: &attempted, failed: &failed };
        let recovery =
            recover(self.sigma.automaton(), &parent, history, self.strategy, self.config.recovery, &mut self.rng);
        self.unsent = Some(Unsent::Recovery(recovery.clone()));
        match recovery {
            Recovery::Retry { modality, .. } => {
                self.attempted.entry(parent.clone()).or_default().push(modality.clone());
                *self.counts.choices.entry(modality.clone()).or_default() += 1;
                self.last_was_policy = false;
                self.current = Some(Current {
                    from: parent,
                    modality: modality.clone(),
                    entered_ns: obs.now_ns,
                    running_since_ns: obs.now_ns,
                    distance_m: 0.0,
                    control_steps: 1,
                    goal_distance_m: goal_distance(obs),
                    chosen_by: ChosenBy::Recovery,
                });
                self.fallback = modality.clone();
                Some(modality)
            }
            Recovery::GlobalFailure { .. } => None,
        }
    }

    fn end(&mut self, obs: &Observation<'_>, reached: bool) {
        if reached {
            // The last stretch ends at the goal: an arrival outcome, terminal
            // like a failure but without its cost, so a navigation through
            // one uniform area still teaches what each modality costs there.
            self.close_current(obs, Successor::Arrival);
        }
        self.current = None;
        self.pending = None;
    }

    fn last_reason(&self) -> String {
        self.last_decision.as_ref().map(|d| format!("{:?}", d.reason)).unwrap_or_default()
    }

    fn last_choice_was_policy(&self) -> bool {
        self.last_was_policy
    }

    fn take_choice(&mut self) -> Option<Choice> {
        match self.unsent.take()? {
            Unsent::Decision => self.last_decision.clone().map(Choice::Decision),
            Unsent::Recovery(r) => Some(Choice::Recovery(r)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::RecoveryRule;
    use crate::data::{Goal, LaserScan, PoseEstimate};
    use crate::map::Map;

    /// A goal 10 m ahead in an empty map, a confident pose, and two scans:
    /// nothing within 8 m (open) and everything at 0.4 m (cluttered).
    struct Scene {
        map: Map,
        goal: Goal,
        pose: PoseEstimate,
        open: LaserScan,
        cluttered: LaserScan,
    }

    impl Scene {
        fn new() -> Self {
            let scan_at = |range_m: f32| {
                let mut s = LaserScan::default();
                s.ranges_m.iter_mut().for_each(|r| *r = range_m);
                s
            };
            Self {
                map: Map::default(),
                goal: Goal { x_m: 10.0, y_m: 0.0, tolerance_m: 0.3, ..Default::default() },
                pose: PoseEstimate { confidence: 0.9, ..Default::default() },
                open: scan_at(8.0),
                cluttered: scan_at(0.4),
            }
        }

        /// What the robot observes at `now_ns` with `scan`, running M1.
        fn observe<'a>(&'a self, scan: &'a LaserScan, now_ns: u64) -> Observation<'a> {
            Observation {
                now_ns,
                goal: &self.goal,
                pose: Some(&self.pose),
                scan: Some(scan),
                map: &self.map,
                modality: Some("M1"),
                step_distance_m: 0.1,
                goal_distance_m: None,
            }
        }
    }

    #[test]
    fn the_situation_is_the_key_without_its_modality() {
        let a = "clutter=low,angular=low,inacc=low,conf=high,colour=open_area,modality=M1";
        let b = "clutter=low,angular=low,inacc=low,conf=high,colour=open_area,modality=M2";
        assert_eq!(situation(a), situation(b));
        assert_ne!(situation(a), situation(&a.replace("clutter=low", "clutter=high")));
        assert!(is_high_clutter(&a.replace("clutter=low", "clutter=high")));
    }

    /// Drives the controller through one state (open, then cluttered) so that
    /// both modalities are run from the open state; then the one running fails there.
    fn fail_after_running_both_from_one_state(rule: RecoveryRule) -> (String, Option<String>) {
        fail_after(rule, 10.0, ControlConfig::default().min_charged_attempt_s).0
    }

    /// As above, the failure `after_s` seconds into the last transition,
    /// with `min_charged_attempt_s` set as given; also the controller.
    fn fail_after(
        rule: RecoveryRule,
        after_s: f64,
        min_charged_attempt_s: f64,
    ) -> ((String, Option<String>), LearningController) {
        let config = ControlConfig { recovery: rule, min_charged_attempt_s, ..ControlConfig::default() };
        let modalities = ["M1".to_string(), "M2".to_string()];
        let mut c = LearningController::new(SigmaStore::memory(&modalities).unwrap(), config, 7);
        c.dwell_steps = 1;
        let scene = Scene::new();
        let (open, cluttered) = (&scene.open, &scene.cluttered);
        let obs = |scan, now_ns| scene.observe(scan, now_ns);
        c.begin(&obs(open, 0));
        let mut run_from_open = Vec::new();
        for (i, scan) in [open, cluttered, open].into_iter().enumerate() {
            let m = c.choose(&obs(scan, i as u64 * 1_000_000_000));
            if std::ptr::eq(scan, open) {
                run_from_open.push(m);
            }
        }
        run_from_open.sort();
        assert_eq!(run_from_open, ["M1", "M2"], "each modality untried in turn");
        let failing = c.current.as_ref().unwrap().modality.clone();
        let at_ns = 2_000_000_000 + (after_s * 1e9) as u64;
        let retry = c.recover(&obs(open, at_ns), &FailureReason::NoProgress);
        ((failing, retry), c)
    }

    #[test]
    fn a_failure_soon_after_a_modality_was_chosen_is_not_charged_to_it() {
        let failures_in_sigma = |c: &LearningController| {
            let sigma = c.sigma.automaton();
            let outcomes = sigma.states().iter().flat_map(|s| s.actions.iter().flat_map(|a| a.outcomes.iter()));
            outcomes.filter(|o| o.to.is_failure()).map(|o| o.count).sum::<u64>()
        };
        let ((failing, retry), c) = fail_after(RecoveryRule::Unfailed, 2.0, 6.0);
        assert_eq!(failures_in_sigma(&c), 0, "2 s of {failing}: nothing said of it");
        assert!(!c.counts.failure_events[0].charged);
        assert!(retry.is_some(), "recovery goes on");
        assert!(c.failed.values().any(|v| v.contains(&failing)), "the task's history counts it: recovery runs out");
        let (_, c) = fail_after(RecoveryRule::Unfailed, 7.0, 6.0);
        assert_eq!(failures_in_sigma(&c), 1);
        assert!(c.counts.failure_events[0].charged);
        // the default charges every failure, however soon
        let (_, c) = fail_after(RecoveryRule::Unfailed, 0.5, ControlConfig::default().min_charged_attempt_s);
        assert_eq!(failures_in_sigma(&c), 1);
        assert!(c.counts.failure_events[0].charged);
    }

    #[test]
    fn a_modality_kept_through_short_transitions_is_charged_for_its_whole_run() {
        // one modality: every decision keeps it; the situation changes every 2 s
        let mut c =
            LearningController::new(SigmaStore::memory(&["M1".to_string()]).unwrap(), ControlConfig::default(), 5);
        c.dwell_steps = 1;
        let scene = Scene::new();
        let (open, cluttered) = (&scene.open, &scene.cluttered);
        let obs = |scan, now_s: u64| scene.observe(scan, now_s * 1_000_000_000);
        c.begin(&obs(open, 0));
        for (t, scan) in [(0, open), (2, cluttered), (4, open), (6, cluttered), (8, open)] {
            assert_eq!(c.choose(&obs(scan, t)), "M1");
        }
        c.recover(&obs(open, 9), &FailureReason::NoProgress);
        let e = &c.counts.failure_events[0];
        assert!(e.after_s < 2.0 && e.charged, "1 s into the transition, 9 s into M1's run: {e:?}");
    }

    #[test]
    fn a_modality_run_less_than_min_run_s_is_held_then_switched() {
        let modalities = ["M1".to_string(), "M2".to_string()];
        let scene = Scene::new();
        let (open, cluttered) = (&scene.open, &scene.cluttered);
        let obs = |scan, now_s: u64| scene.observe(scan, now_s * 1_000_000_000);
        let key_of = |scan| {
            let mut c = LearningController::new(SigmaStore::memory(&modalities).unwrap(), ControlConfig::default(), 1);
            c.dwell_steps = 1;
            c.begin(&obs(scan, 0));
            c.choose(&obs(scan, 0));
            c.last_state().unwrap().to_string()
        };
        let (open_key, cluttered_key) = (key_of(open), key_of(cluttered));
        // M1 is best in the open, M2 among clutter
        let mut sigma = Automaton::new(modalities.to_vec()).unwrap();
        for (key, m1, m2) in [(&open_key, 5.0, 50.0), (&cluttered_key, 50.0, 5.0)] {
            sigma.record(key, "M1", Successor::Arrival, m1).unwrap();
            sigma.record(key, "M2", Successor::Arrival, m2).unwrap();
        }
        let config = ControlConfig { min_run_s: 6.0, ..ControlConfig::default() };
        let mut c = LearningController::new(SigmaStore::Memory(sigma), config, 2);
        c.learning = false;
        c.dwell_steps = 1;
        c.begin(&obs(open, 0));
        assert_eq!(c.choose(&obs(open, 0)), "M1");
        assert_eq!(c.choose(&obs(cluttered, 2)), "M1", "M1 has run 2 s of its 6");
        match &c.last_decision().unwrap().reason {
            Reason::Held { wanted, running_s, .. } => assert_eq!((wanted.as_str(), *running_s), ("M2", 2.0)),
            r => panic!("{r:?}"),
        }
        assert_eq!(c.counts.held_choices, BTreeMap::from([("M1".to_string(), 1)]));
        assert_eq!(c.counts.policy_choices, BTreeMap::from([("M1".to_string(), 1)]), "a held choice is not π's");
        assert_eq!(c.choose(&obs(open, 4)), "M1");
        assert_eq!(c.choose(&obs(cluttered, 7)), "M2", "M1 has run 7 s");
        assert!(matches!(c.last_decision().unwrap().reason, Reason::Policy { .. }));
    }

    #[test]
    fn recovery_retries_a_modality_that_ran_from_the_parent_state_but_did_not_fail_there() {
        let (failing, retry) = fail_after_running_both_from_one_state(RecoveryRule::Unfailed);
        let other = if failing == "M1" { "M2" } else { "M1" };
        assert_eq!(retry.as_deref(), Some(other));
        let (_, retry) = fail_after_running_both_from_one_state(RecoveryRule::Unattempted);
        assert_eq!(retry, None, "both were attempted from that state: a global failure");
    }

    #[test]
    fn an_unseen_state_backs_off_while_learning_and_a_frozen_controller_never_explores() {
        let modalities = ["M1".to_string(), "M2".to_string()];
        let config = ControlConfig { backoff_learning: true, ..ControlConfig::default() };
        let mut c = LearningController::new(SigmaStore::memory(&modalities).unwrap(), config, 3);
        c.dwell_steps = 1;
        let map = Map::default();
        let goal = Goal { x_m: 10.0, y_m: 0.0, tolerance_m: 0.3, ..Default::default() };
        let pose = PoseEstimate { confidence: 0.9, ..Default::default() };
        let mut open = LaserScan::default();
        open.ranges_m.iter_mut().for_each(|r| *r = 8.0);
        // the same clutter (nothing within 3 m) but a range jump every 10 beams: angular high
        let mut jagged = open;
        jagged.ranges_m.iter_mut().enumerate().for_each(|(i, r)| *r = if (i / 10) % 2 == 0 { 8.0 } else { 4.0 });
        let obs = |scan, now_ns| Observation {
            now_ns,
            goal: &goal,
            pose: Some(&pose),
            scan: Some(scan),
            map: &map,
            modality: Some("M1"),
            step_distance_m: 0.1,
            goal_distance_m: None,
        };
        let kind = |c: &LearningController| {
            serde_json::to_value(c.last_decision().unwrap()).unwrap()["reason"]["kind"].clone()
        };
        c.begin(&obs(&open, 0));
        c.choose(&obs(&open, 0));
        assert_eq!(kind(&c), "untried", "Σ is empty: nothing to back off to");
        let first = c.choose(&obs(&jagged, 1_000_000_000));
        assert!(c.last_state().unwrap().contains("angular=high"), "{:?}", c.last_state());
        assert_eq!(kind(&c), "back_off", "the jagged state is new: the open state's π decides");
        assert_eq!(c.counts.backoff_choices, BTreeMap::from([(first.clone(), 1)]));
        assert_eq!(c.counts.policy_choices, c.counts.backoff_choices, "a back-off choice is π's");
        c.choose(&obs(&open, 2_000_000_000));
        c.choose(&obs(&jagged, 3_000_000_000));
        assert_eq!(kind(&c), "untried", "the second visit explores the modality back-off did not run");
        assert_eq!(c.counts.observed_changes, 3);
        c.learning = false;
        c.begin(&obs(&open, 0));
        for i in 0..20 {
            c.choose(&obs(if i % 2 == 0 { &open } else { &jagged }, i * 1_000_000_000));
            assert!(kind(&c) == "policy" || kind(&c) == "no_goal", "step {i}: {}", kind(&c));
        }
        assert_eq!(c.counts.choices, c.counts.policy_choices, "frozen: every choice is π's");
    }

    #[test]
    fn with_route_areas_the_state_says_how_many_areas_are_left() {
        // the building: offices either side of a corridor (y 10–12), a narrow door each
        let world = crate::sim::World::load(Path::new("config/worlds/building.toml")).unwrap();
        let mut config = ControlConfig { route_areas: Some(3), ..ControlConfig::default() };
        let pose = PoseEstimate { pose: crate::data::Pose::new(5.0, 15.0, 0.0), confidence: 0.9, ..Default::default() };
        let mut scan = LaserScan::default();
        scan.ranges_m.iter_mut().for_each(|r| *r = 2.0);
        let state_towards = |config: &ControlConfig, x_m: f64, y_m: f64| {
            let modalities = ["M1".to_string(), "M2".to_string()];
            let mut c = LearningController::new(SigmaStore::memory(&modalities).unwrap(), config.clone(), 1);
            let goal = Goal { x_m, y_m, tolerance_m: 0.3, ..Default::default() };
            let obs = Observation {
                now_ns: 0,
                goal: &goal,
                pose: Some(&pose),
                scan: Some(&scan),
                map: &world.map,
                modality: None,
                step_distance_m: 0.0,
                goal_distance_m: None,
            };
            c.begin(&obs);
            c.choose(&obs);
            c.last_state().unwrap().to_string()
        };
        // from the office at (5, 15): a goal in it, in its door (7.5, 12), in the corridor, in another office
        assert!(state_towards(&config, 6.0, 16.0).contains(",areas=1,colour=confined_area,"));
        assert!(state_towards(&config, 7.5, 12.0).contains(",areas=2,"));
        assert!(state_towards(&config, 25.0, 11.0).contains(",areas=3,"), "office, door, corridor");
        assert!(state_towards(&config, 25.0, 5.0).contains(",areas=3,"), "five areas, counted as three or more");
        config.route_areas = None;
        assert!(!state_towards(&config, 25.0, 5.0).contains("areas="), "off by default: the paper's variables");
    }
}
