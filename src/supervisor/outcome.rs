//! Success and failure of a navigation, detected from the robot's own
//! signals only: the localizer's pose and confidence, the bumper, the clock.
//! Ground truth is never an input here (it is for scoring).

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::GoalDistanceField;
use crate::data::{Bumper, Goal, PoseEstimate};

/// Why a navigation (or a modality within it) failed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// The bumper touched an obstacle (a new contact event since the watch began).
    Contact,
    /// The estimated distance to the goal did not shrink for too long.
    NoProgress,
    /// The localizer reported itself lost: its confidence stayed below the
    /// threshold for too long, or its position inaccuracy grew too large.
    LocalizationLost,
    /// The navigation took longer than allowed.
    Timeout,
    /// An actor failed for good (its error message; restarts were used up
    /// or its policy is `never`).
    ActorError(String),
    /// An actor's input was not updated for `age_ms` (its producer fell silent).
    StaleInput { actor: String, datum: String, age_ms: u64 },
    /// No modality is left to try (recovery exhausted).
    GlobalFailure,
    /// The navigation was cancelled.
    Cancelled,
}

impl std::fmt::Display for FailureReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FailureReason::ActorError(m) => write!(f, "actor_error: {m}"),
            FailureReason::StaleInput { actor, datum, age_ms } => {
                write!(f, "stale_input{{actor={actor}, datum={datum}, age_ms={age_ms}}}")
            }
            other => {
                let s = serde_json::to_value(other).ok().and_then(|v| v.as_str().map(str::to_string));
                f.write_str(&s.unwrap_or_default())
            }
        }
    }
}

/// How a navigation ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    Reached,
    Failed(FailureReason),
}

/// Thresholds of the outcome detector. Durations in seconds of clock time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutcomeConfig {
    /// Reached when the estimated pose is this close to the goal (metres),
    /// unless the goal carries its own tolerance.
    pub goal_tolerance_m: f64,
    /// Failure when the best distance to the goal (through the map's free
    /// space, see [`GoalDistanceField`]) has not improved by `progress_m`
    /// for `no_progress_s`, whatever modality ran and however often it was
    /// switched: every policy gets the same patience.
    pub no_progress_s: f64,
    pub progress_m: f64,
    /// Failure when the localizer's confidence stays below `min_confidence`
    /// for `lost_s` (occlusion alone lowers the confidence for a while
    /// without losing the pose, hence a long default), or when its position
    /// inaccuracy (worst-axis 1-σ of its covariance) exceeds `max_inaccuracy_m`.
    pub min_confidence: f64,
    pub lost_s: f64,
    pub max_inaccuracy_m: f64,
    /// Failure when a navigation lasts longer than this.
    pub timeout_s: f64,
}

impl Default for OutcomeConfig {
    fn default() -> Self {
        Self {
            goal_tolerance_m: 0.4,
            no_progress_s: 12.0,
            progress_m: 0.3,
            min_confidence: 0.1,
            lost_s: 30.0,
            max_inaccuracy_m: 1.0,
            timeout_s: 240.0,
        }
    }
}

/// Watches one navigation (or one modality's attempt) and reports how it ended.
#[derive(Debug, Clone)]
pub struct OutcomeDetector {
    config: OutcomeConfig,
    started_ns: u64,
    best_distance_m: f64,
    best_at_ns: u64,
    low_confidence_since_ns: Option<u64>,
    contacts_at_start: Option<u32>,
    /// Distances to the goal through free space (None: straight lines).
    field: Option<Arc<GoalDistanceField>>,
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl OutcomeDetector {
    pub fn new(config: OutcomeConfig, now_ns: u64) -> Self {
        Self {
            config,
            started_ns: now_ns,
            best_distance_m: f64::INFINITY,
            best_at_ns: now_ns,
            low_confidence_since_ns: None,
            contacts_at_start: None,
            field: None,
        }
    }

    /// Measures progress along `field` (the goal's wavefront) instead of in a straight line.
    pub fn with_distance_field(mut self, field: Option<Arc<GoalDistanceField>>) -> Self {
        self.field = field;
        self
    }

    /// Restarts the progress watch (after a recovery), keeping the
    /// navigation's start time for the timeout.
    pub fn reset_progress(&mut self, now_ns: u64) {
        self.best_distance_m = f64::INFINITY;
        self.best_at_ns = now_ns;
        self.low_confidence_since_ns = None;
    }

    /// One observation; `Some` when the navigation has ended.
    pub fn observe(
        &mut self,
        now_ns: u64,
        goal: &Goal,
        pose: Option<&PoseEstimate>,
        bumper: Option<&Bumper>,
    ) -> Option<Outcome> {
        let c = &self.config;
        if let Some(b) = bumper {
            let base = *self.contacts_at_start.get_or_insert(b.contacts);
            if b.contacts > base {
                return Some(Outcome::Failed(FailureReason::Contact));
            }
        }
        if secs(now_ns.saturating_sub(self.started_ns)) > c.timeout_s {
            return Some(Outcome::Failed(FailureReason::Timeout));
        }
        let pose = pose?;
        let d = (pose.pose.x_m - goal.x_m).hypot(pose.pose.y_m - goal.y_m);
        let tolerance = if goal.tolerance_m > 0.0 { goal.tolerance_m } else { c.goal_tolerance_m };
        if d <= tolerance {
            return Some(Outcome::Reached);
        }
        let to_go = self.field.as_ref().map_or(d, |f| f.distance_m([pose.pose.x_m, pose.pose.y_m]));
        if to_go < self.best_distance_m - c.progress_m || self.best_distance_m.is_infinite() {
            self.best_distance_m = to_go;
            self.best_at_ns = now_ns;
        } else if secs(now_ns - self.best_at_ns) > c.no_progress_s {
            return Some(Outcome::Failed(FailureReason::NoProgress));
        }
        if pose.position_sigma_m() > c.max_inaccuracy_m {
            return Some(Outcome::Failed(FailureReason::LocalizationLost));
        }
        if pose.confidence < c.min_confidence {
            let since = *self.low_confidence_since_ns.get_or_insert(now_ns);
            if secs(now_ns - since) > c.lost_s {
                return Some(Outcome::Failed(FailureReason::LocalizationLost));
            }
        } else {
            self.low_confidence_since_ns = None;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn pose_at(x: f64, confidence: f64) -> PoseEstimate {
        let mut p = PoseEstimate { confidence, ..Default::default() };
        p.pose.x_m = x;
        p
    }

    fn goal() -> Goal {
        Goal { x_m: 10.0, ..Default::default() }
    }

    #[test]
    fn reached_within_tolerance() {
        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        assert_eq!(d.observe(S, &goal(), Some(&pose_at(5.0, 1.0)), None), None);
        assert_eq!(d.observe(2 * S, &goal(), Some(&pose_at(9.7, 1.0)), None), Some(Outcome::Reached));
    }

    #[test]
    fn no_progress_after_the_configured_time() {
        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        for t in 0..12 {
            assert_eq!(d.observe(t * S, &goal(), Some(&pose_at(5.0 + 0.01 * t as f64, 1.0)), None), None);
        }
        assert_eq!(
            d.observe(13 * S, &goal(), Some(&pose_at(5.1, 1.0)), None),
            Some(Outcome::Failed(FailureReason::NoProgress))
        );
    }

    #[test]
    fn contact_and_lost_localization() {
        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        let b0 = Bumper { contacts: 2, contact: 1, ..Default::default() };
        assert_eq!(d.observe(0, &goal(), None, Some(&b0)), None, "contacts from before the watch do not count");
        let b1 = Bumper { contacts: 3, ..Default::default() };
        assert_eq!(d.observe(S, &goal(), None, Some(&b1)), Some(Outcome::Failed(FailureReason::Contact)));

        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        let mut out = None;
        for t in 0..40 {
            out = out.or(d.observe(t * S, &goal(), Some(&pose_at(t as f64 * 0.2, 0.05)), None));
        }
        assert_eq!(out, Some(Outcome::Failed(FailureReason::LocalizationLost)));

        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        let mut p = pose_at(1.0, 0.9);
        p.covariance[0] = 1.5 * 1.5;
        assert_eq!(d.observe(S, &goal(), Some(&p), None), Some(Outcome::Failed(FailureReason::LocalizationLost)));
    }

    #[test]
    fn a_stall_fails_after_the_same_time_whatever_runs() {
        // the detector is not told of switches: a controller that switches
        // modalities gets the patience of a single modality, no more
        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        let failed_at = (0..60u64).find(|&t| d.observe(t * S, &goal(), Some(&pose_at(5.0, 1.0)), None).is_some());
        assert_eq!(failed_at, Some(13), "stalled over 12 s");
    }

    #[test]
    fn leaving_a_room_towards_its_door_is_progress() {
        // two rooms (x 0–10 and 10–20) and a door (y 8.5–9.5 in the wall x = 10)
        // to the goal at (12, 1): the way out of the first room goes away from the goal
        let map = super::super::route_distance::tests::two_rooms();
        let goal = Goal { x_m: 12.0, y_m: 1.0, ..Default::default() };
        let field = Some(Arc::new(GoalDistanceField::new(&map, 0.3, [12.0, 1.0])));
        let pose = |y: f64| {
            let mut p = pose_at(8.0, 1.0);
            p.pose.y_m = y;
            p
        };
        // 0.25 m/s from (8, 1) up towards the door: 20 s of moving away from the goal
        let walk = |d: &mut OutcomeDetector| {
            (0..=20u64).find_map(|t| d.observe(t * S, &goal, Some(&pose(1.0 + 0.25 * t as f64)), None))
        };
        let mut along_the_route = OutcomeDetector::new(OutcomeConfig::default(), 0).with_distance_field(field);
        assert_eq!(walk(&mut along_the_route), None, "progress through the free space");
        let mut straight = OutcomeDetector::new(OutcomeConfig::default(), 0);
        assert_eq!(walk(&mut straight), Some(Outcome::Failed(FailureReason::NoProgress)), "as the crow flies: a stall");
    }

    #[test]
    fn timeout() {
        let cfg = OutcomeConfig { timeout_s: 3.0, ..Default::default() };
        let mut d = OutcomeDetector::new(cfg, 0);
        assert_eq!(d.observe(4 * S, &goal(), None, None), Some(Outcome::Failed(FailureReason::Timeout)));
    }
}
