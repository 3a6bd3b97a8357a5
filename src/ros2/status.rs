//! The bridge's counts, its status while it runs and its report at the
//! end: per topic what was received, forwarded and refused (with the last
//! reason), the watchdog's stops, what robel published on ROS 2.

use serde::Serialize;

use super::citizen::CitizenCounts;

/// The counts of one direction of one topic.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TopicCounts {
    pub topic: String,
    pub received: u64,
    pub forwarded: u64,
    pub refused: u64,
    /// Why the last refused message was refused.
    pub last_refusal: Option<String>,
}

impl TopicCounts {
    pub fn new(topic: &str) -> TopicCounts {
        TopicCounts { topic: topic.to_string(), ..Default::default() }
    }

    /// Counts a refusal, logging the first and every hundredth.
    pub fn refuse(&mut self, reason: String) {
        self.refused += 1;
        if self.refused == 1 || self.refused.is_multiple_of(100) {
            tracing::warn!(topic = self.topic, refused = self.refused, "refused: {reason}");
        }
        self.last_refusal = Some(reason);
    }
}

/// `/cmd_vel`'s counts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CommandCounts {
    pub topic: String,
    /// robel's motor commands published as Twists.
    pub commands: u64,
    /// Zero Twists the watchdog published.
    pub watchdog_stops: u64,
    pub publish_errors: u64,
}

/// What a bridge did; also its status while it runs.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeReport {
    pub seconds: f64,
    pub domain_id: u16,
    pub discovery_range: String,
    pub scan: TopicCounts,
    pub odom: TopicCounts,
    /// Odometry poses that jumped further than the base can move: re-based, not taken as motion.
    pub odom_jumps: u64,
    pub bumper: Option<TopicCounts>,
    pub cmd_vel: CommandCounts,
    /// What robel published on the ROS 2 side (pose, plan, `/tf`).
    pub robel: CitizenCounts,
    /// Goals: `forwarded` are the navigate requests robeld accepted.
    pub goals: Option<TopicCounts>,
}
