//! Success and failure of a navigation, detected from the robot's own
//! signals only: the localizer's pose and confidence, the bumper, the clock.
//! Ground truth is never an input here (it is for scoring).

use serde::{Deserialize, Serialize};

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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutcomeConfig {
    /// Reached when the estimated pose is this close to the goal (metres),
    /// unless the goal carries its own tolerance.
    pub goal_tolerance_m: f64,
    /// Failure when the best distance to the goal has not improved by
    /// `progress_m` for `no_progress_s`, and the running modality has had at
    /// least `min_attempt_s` since it was switched to (a stall of the modality
    /// before a switch is not charged to the one after it at once). A stall
    /// of twice `no_progress_s` fails whatever ran, so switching back and
    /// forth does not hide it.
    pub no_progress_s: f64,
    pub progress_m: f64,
    pub min_attempt_s: f64,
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
            min_attempt_s: 6.0,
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
    attempt_started_ns: u64,
    low_confidence_since_ns: Option<u64>,
    contacts_at_start: Option<u32>,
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
            attempt_started_ns: now_ns,
            low_confidence_since_ns: None,
            contacts_at_start: None,
        }
    }

    /// Restarts the progress watch (after a recovery), keeping the
    /// navigation's start time for the timeout.
    pub fn reset_progress(&mut self, now_ns: u64) {
        self.best_distance_m = f64::INFINITY;
        self.best_at_ns = now_ns;
        self.attempt_started_ns = now_ns;
        self.low_confidence_since_ns = None;
    }

    /// A modality switch: the new modality gets at least `min_attempt_s`
    /// before a stall fails it; the progress and localization watches go on.
    pub fn modality_switched(&mut self, now_ns: u64) {
        self.attempt_started_ns = now_ns;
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
        if d < self.best_distance_m - c.progress_m || self.best_distance_m.is_infinite() {
            self.best_distance_m = d;
            self.best_at_ns = now_ns;
        } else {
            let stalled_s = secs(now_ns - self.best_at_ns);
            let attempt_s = secs(now_ns - self.attempt_started_ns);
            if (stalled_s > c.no_progress_s && attempt_s > c.min_attempt_s) || stalled_s > 2.0 * c.no_progress_s {
                return Some(Outcome::Failed(FailureReason::NoProgress));
            }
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
    fn a_switched_modality_gets_its_minimum_attempt_before_a_stall_fails_it() {
        let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
        for t in 0..10 {
            assert_eq!(d.observe(t * S, &goal(), Some(&pose_at(5.0, 0.05)), None), None);
        }
        d.modality_switched(10 * S);
        for t in 10..17 {
            assert_eq!(d.observe(t * S, &goal(), Some(&pose_at(5.0, 0.05)), None), None, "at {t} s");
        }
        assert_eq!(
            d.observe(17 * S, &goal(), Some(&pose_at(5.0, 0.05)), None),
            Some(Outcome::Failed(FailureReason::NoProgress)),
            "stalled 17 s, the new modality for 7 s"
        );
        // Second at which a robot stalled from 0 s fails when the modality is switched every `period` s.
        let failed_at = |period: u64| {
            let mut d = OutcomeDetector::new(OutcomeConfig::default(), 0);
            (0..60u64).find(|&t| {
                if t % period == 0 {
                    d.modality_switched(t * S);
                }
                d.observe(t * S, &goal(), Some(&pose_at(5.0, 1.0)), None).is_some()
            })
        };
        // Switching every 5 s does not hide a stall for ever.
        assert_eq!(failed_at(5), Some(25), "never 6 s on one modality, but stalled over 24 s");
        assert_eq!(failed_at(8), Some(15), "stalled 15 s, 7 s into the second modality");
    }

    #[test]
    fn timeout() {
        let cfg = OutcomeConfig { timeout_s: 3.0, ..Default::default() };
        let mut d = OutcomeDetector::new(cfg, 0);
        assert_eq!(d.observe(4 * S, &goal(), None, None), Some(Outcome::Failed(FailureReason::Timeout)));
    }
}
