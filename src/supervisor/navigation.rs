//! One navigation as a control hook: publishes the goal, asks the policy
//! for a modality at each control step and switches when it changes,
//! detects the outcome from the robot's own signals, recovers from failures
//! with the modality the policy proposes, and logs for scoring and plots.
//! Actor faults from the runtime are logged and passed to the policy; an
//! actor that failed for good or a stale input fails the modality.

use crate::actor::{ActorFactory, ActorFault, ActorGraph, ControlHook, LoopEnd};
use crate::bus::Bus;
use crate::data::Goal;
use crate::error::{Error, Result};
use crate::map::Map;
use crate::modality::ModalitySet;
use crate::record::SharedRecorder;

use std::sync::Arc;

use super::{
    FailureReason, GoalDistanceField, ModalityPolicy, NavLog, Observation, Outcome, OutcomeConfig, OutcomeDetector,
    RobotFactory, SupervisorPorts,
};

/// The supervisor of one navigation.
pub struct NavigationHook<'a> {
    pub bus: &'a Bus,
    pub ports: &'a mut SupervisorPorts,
    pub factory: &'a mut RobotFactory,
    pub modalities: &'a ModalitySet,
    pub available: &'a [String],
    pub map: &'a Map,
    pub policy: &'a mut dyn ModalityPolicy,
    pub log: &'a mut NavLog,
    pub goal: Goal,
    pub period_ns: u64,
    pub outcome_config: OutcomeConfig,
    /// The goal's wavefront over the map: progress is measured along it.
    field: Arc<GoalDistanceField>,
    detector: Option<OutcomeDetector>,
    started_ns: u64,
    pending_failure: Option<FailureReason>,
    last_estimate: Option<[f64; 2]>,
    /// The result, once the navigation ended.
    pub outcome: Option<Outcome>,
    pub failures: Vec<FailureReason>,
    pub modalities_used: Vec<String>,
    pub switches: u32,
    /// Log the pose estimate as the trajectory (a robot without a
    /// simulator has no ground truth).
    pub score_with_estimate: bool,
    /// Where each event of the log, and each choice of the policy, is written as it happens.
    pub event_recorders: Vec<SharedRecorder>,
    events_sent: usize,
}

impl<'a> NavigationHook<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        bus: &'a Bus,
        ports: &'a mut SupervisorPorts,
        factory: &'a mut RobotFactory,
        modalities: &'a ModalitySet,
        available: &'a [String],
        map: &'a Map,
        policy: &'a mut dyn ModalityPolicy,
        log: &'a mut NavLog,
        goal: Goal,
        period_ns: u64,
        outcome_config: OutcomeConfig,
        field: Arc<GoalDistanceField>,
    ) -> Self {
        Self {
            bus,
            ports,
            factory,
            modalities,
            available,
            map,
            policy,
            log,
            goal,
            period_ns,
            outcome_config,
            field,
            detector: None,
            started_ns: 0,
            pending_failure: None,
            last_estimate: None,
            outcome: None,
            failures: Vec::new(),
            modalities_used: Vec::new(),
            switches: 0,
            score_with_estimate: false,
            event_recorders: Vec::new(),
            events_sent: 0,
        }
    }

    fn switch(&mut self, graph: &mut ActorGraph, name: &str, now_ns: u64, kind: &str) -> Result<()> {
        let modality = self
            .modalities
            .get(name)
            .ok_or_else(|| Error::invalid(format!("the policy chose \"{name}\", which is not a loaded modality")))?;
        if kind == "recovery" {
            // Restart every actor: their start hooks reset transient state
            // (a trapped band, a stale plan) for the new attempt.
            graph.stop_all(now_ns);
        }
        graph.switch_to(self.bus, modality, self.available, self.factory, now_ns)?;
        graph.request("m2d");
        self.switches += 1;
        if !self.modalities_used.iter().any(|m| m == name) {
            self.modalities_used.push(name.to_string());
        }
        let at = self.last_estimate.unwrap_or([f64::NAN, f64::NAN]);
        self.log.event(secs(now_ns - self.started_ns), at, kind, name);
        Ok(())
    }

    /// A watch of the navigation begun at `started_ns`, measuring progress along the goal's wavefront.
    fn new_detector(&self, started_ns: u64) -> OutcomeDetector {
        OutcomeDetector::new(self.outcome_config.clone(), started_ns).with_distance_field(Some(self.field.clone()))
    }

    fn finish(&mut self, outcome: Outcome, now_ns: u64) -> LoopEnd {
        let at = self.last_estimate.unwrap_or([f64::NAN, f64::NAN]);
        let (kind, detail) = match &outcome {
            Outcome::Reached => ("reached", String::new()),
            Outcome::Failed(r) => ("global_failure", r.to_string()),
        };
        self.log.event(secs(now_ns - self.started_ns), at, kind, detail);
        self.outcome = Some(outcome);
        LoopEnd::Stop
    }
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl ControlHook for NavigationHook<'_> {
    fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn control(&mut self, now_ns: u64, graph: &mut ActorGraph) -> Result<LoopEnd> {
        let end = self.control_step(now_ns, graph);
        // taken only when someone listens: a choice is built when taken
        if let Some(choice) = self.event_recorders.first().and_then(|_| self.policy.take_choice()) {
            super::send_decision(&self.event_recorders, secs(now_ns - self.started_ns), &choice, now_ns)?;
        }
        self.send_events(now_ns)?;
        end
    }

    fn factory(&mut self) -> Option<&mut dyn ActorFactory> {
        Some(&mut *self.factory)
    }

    fn actor_fault(&mut self, now_ns: u64, fault: ActorFault, graph: &mut ActorGraph) -> Result<()> {
        let handled = self.handle_fault(now_ns, fault, graph);
        self.send_events(now_ns)?;
        handled
    }
}

impl NavigationHook<'_> {
    /// Writes the events logged since the last call to the event recorders.
    fn send_events(&mut self, now_ns: u64) -> Result<()> {
        super::send_events(&self.event_recorders, &self.log.events, &mut self.events_sent, now_ns)
    }

    fn control_step(&mut self, now_ns: u64, graph: &mut ActorGraph) -> Result<LoopEnd> {
        self.ports.refresh()?;
        self.policy.observe_actors(now_ns, graph);
        self.goal.stamp_ns = now_ns;
        self.ports.goal.publish(&self.goal)?;
        let pose = self.ports.pose.latest().copied();
        let estimate = pose.map(|p| [p.pose.x_m, p.pose.y_m]);
        let step_distance_m = match (estimate, self.last_estimate) {
            (Some(a), Some(b)) => (a[0] - b[0]).hypot(a[1] - b[1]),
            _ => 0.0,
        };
        let scored = match self.score_with_estimate {
            false => self.ports.truth.latest().map(|t| t.pose),
            true => pose.map(|p| p.pose),
        };
        if let Some(t) = scored {
            self.log.record([t.x_m, t.y_m, t.theta_rad], estimate);
        }
        if estimate.is_some() {
            self.last_estimate = estimate;
        }
        if let Some(w) = self.ports.waypoints.latest() {
            if w.goal_id == self.goal.goal_id && w.status == crate::data::Waypoints::STATUS_OK {
                self.log.planned = w.as_slice().to_vec();
            }
        }
        let scan = self.ports.scan.latest().copied();
        let current = graph.current().map(|m| m.name.clone());
        let obs = Observation {
            now_ns,
            goal: &self.goal,
            pose: pose.as_ref(),
            scan: scan.as_ref(),
            map: self.map,
            modality: current.as_deref(),
            step_distance_m,
            goal_distance_m: estimate.map(|p| self.field.distance_m(p)),
        };

        let Some(detector) = self.detector.as_mut() else {
            // First control step: start the navigation.
            self.started_ns = now_ns;
            self.policy.begin(&obs);
            let first = self.policy.choose(&obs);
            self.detector = Some(self.new_detector(now_ns));
            self.switch(graph, &first, now_ns, "switch")?;
            return Ok(LoopEnd::Continue);
        };

        let observed = match self.pending_failure.take() {
            Some(reason) => Some(Outcome::Failed(reason)),
            None => detector.observe(now_ns, &self.goal, pose.as_ref(), self.ports.bumper.latest()),
        };
        match observed {
            Some(Outcome::Reached) => {
                self.policy.end(&obs, true);
                Ok(self.finish(Outcome::Reached, now_ns))
            }
            Some(Outcome::Failed(reason)) => {
                self.failures.push(reason.clone());
                let at = self.last_estimate.unwrap_or([f64::NAN, f64::NAN]);
                self.log.event(secs(now_ns - self.started_ns), at, "failure", reason.to_string());
                let terminal = matches!(reason, FailureReason::Timeout);
                match (terminal, self.policy.recover(&obs, &reason)) {
                    (false, Some(next)) => {
                        let mut fresh = self.new_detector(self.started_ns);
                        fresh.reset_progress(now_ns);
                        self.detector = Some(fresh);
                        self.switch(graph, &next, now_ns, "recovery")?;
                        Ok(LoopEnd::Continue)
                    }
                    _ => {
                        self.policy.end(&obs, false);
                        graph.stop_all(now_ns);
                        let final_reason = if terminal { reason } else { FailureReason::GlobalFailure };
                        Ok(self.finish(Outcome::Failed(final_reason), now_ns))
                    }
                }
            }
            None => {
                let next = self.policy.choose(&obs);
                if current.as_deref() != Some(next.as_str()) {
                    self.switch(graph, &next, now_ns, "switch")?;
                }
                Ok(LoopEnd::Continue)
            }
        }
    }

    fn handle_fault(&mut self, now_ns: u64, fault: ActorFault, _graph: &mut ActorGraph) -> Result<()> {
        let kind = match &fault {
            ActorFault::Restarting { .. } => "actor_restarting",
            ActorFault::Restarted { .. } => "actor_restarted",
            ActorFault::Failed { .. } => "actor_failed",
            ActorFault::StaleInput { .. } => "stale_input",
        };
        let at = self.last_estimate.unwrap_or([f64::NAN, f64::NAN]);
        self.log.event(secs(now_ns.saturating_sub(self.started_ns)), at, kind, fault.to_string());
        self.policy.actor_fault(&fault);
        let reason = match fault {
            ActorFault::Failed { .. } => FailureReason::ActorError(fault.to_string()),
            ActorFault::StaleInput { actor, datum, age_ms } => FailureReason::StaleInput { actor, datum, age_ms },
            ActorFault::Restarting { .. } | ActorFault::Restarted { .. } => return Ok(()),
        };
        tracing::warn!(%reason, "the modality fails");
        self.pending_failure.get_or_insert(reason);
        Ok(())
    }
}
