//! The seam between the supervisor and whatever chooses modalities: a fixed
//! choice (one modality, switched only on request) or the learned
//! controller. The supervisor calls it at each control step with what the
//! robot observes.

use crate::data::{Goal, LaserScan, PoseEstimate};
use crate::map::Map;

use super::FailureReason;
use crate::actor::{ActorFault, ActorGraph};

/// What the robot observes at a control step (its own signals only).
pub struct Observation<'a> {
    pub now_ns: u64,
    pub goal: &'a Goal,
    pub pose: Option<&'a PoseEstimate>,
    pub scan: Option<&'a LaserScan>,
    pub map: &'a Map,
    /// The modality running now (None before the first choice).
    pub modality: Option<&'a str>,
    /// Distance travelled (by the estimated pose) since the previous control step, metres.
    pub step_distance_m: f64,
    /// The estimated distance to the goal through the map's free space
    /// ([`GoalDistanceField`](super::GoalDistanceField)), metres; None without a pose estimate.
    pub goal_distance_m: Option<f64>,
}

/// Chooses the modality to run.
pub trait ModalityPolicy {
    /// A navigation to `goal` starts.
    fn begin(&mut self, _obs: &Observation<'_>) {}
    /// The modality to run now; returning the current one means no switch.
    fn choose(&mut self, obs: &Observation<'_>) -> String;
    /// The current modality failed; the modality to recover with, or None
    /// for a global failure of the navigation.
    fn recover(&mut self, obs: &Observation<'_>, reason: &FailureReason) -> Option<String>;
    /// The navigation ended (reached, or failed for good).
    fn end(&mut self, _obs: &Observation<'_>, _reached: bool) {}
    /// The runtime reported an actor fault (a restart, a failure, a stale
    /// input); a failure also reaches [`ModalityPolicy::recover`].
    fn actor_fault(&mut self, _fault: &ActorFault) {}
    /// Every control step, the running actors (for live statistics).
    fn observe_actors(&mut self, _now_ns: u64, _graph: &ActorGraph) {}
    /// How the last choice was made (for logs and `explain`).
    fn last_reason(&self) -> String {
        String::new()
    }
    /// Whether the last choice came from the policy π (as opposed to exploration).
    fn last_choice_was_policy(&self) -> bool {
        false
    }
    /// The choice made since the last call, with its reason, if any (for
    /// [`DECISION_TOPIC`](super::DECISION_TOPIC)); a navigation makes at
    /// most one per control step, and asks only when it has recorders.
    fn take_choice(&mut self) -> Option<super::Choice> {
        None
    }
}

/// One modality for the whole navigation; a failure ends it. A switch can
/// be forced with [`FixedModality::set`].
#[derive(Debug, Clone)]
pub struct FixedModality {
    pub modality: String,
}

impl FixedModality {
    pub fn new(modality: impl Into<String>) -> Self {
        Self { modality: modality.into() }
    }

    pub fn set(&mut self, modality: impl Into<String>) {
        self.modality = modality.into();
    }
}

impl ModalityPolicy for FixedModality {
    fn choose(&mut self, _obs: &Observation<'_>) -> String {
        self.modality.clone()
    }
    fn recover(&mut self, _obs: &Observation<'_>, _reason: &FailureReason) -> Option<String> {
        None
    }
    fn last_reason(&self) -> String {
        "fixed".into()
    }
}
