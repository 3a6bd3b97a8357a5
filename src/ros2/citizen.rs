//! robel on the ROS 2 side: what the executive knows, published for RViz2
//! and other nodes — its pose estimate (`datum pose`) as
//! `geometry_msgs/PoseWithCovarianceStamped` in the map frame, its current
//! plan (`datum waypoints`) as `nav_msgs/Path`, and the `map` → `odom`
//! transform on `/tf` that puts the base's odometry frame where robel's
//! localization says the robot is (the base's driver publishes `odom` →
//! `base_link`, or, with `publish_odom_tf`, the bridge from `/odom`). Stamps are the robot's clock: the stamp of the latest
//! `/odom`, the time the base's frames are known at.
//!
//! robel's modality and control state ([`ExecutiveEvent`]s from robeld's
//! event stream) go out as `std_msgs/String`, one message per change.
//! Goals from `/goal_pose` are taken by [`goals`](super::goals).

use crate::bus::{Bus, Subscriber};
use crate::data::{PoseEstimate, Waypoints};
use crate::error::{Error, Result};

use super::executive_events::ExecutiveEvent;
use super::msgs::{
    Covariance6, Header, Path, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Text,
    TfMessage, Time, Transform, TransformStamped, Vector3,
};

/// A planar pose: x (m), y (m), θ (rad).
pub type Planar = (f64, f64, f64);

/// The `map` → `odom` transform that makes `odom` → `base_link` (`odom_base`)
/// land on robel's pose in the map (`map_base`): `map_base · odom_base⁻¹`.
pub fn map_to_odom(map_base: Planar, odom_base: Planar) -> Planar {
    let (mx, my, mt) = map_base;
    let (ox, oy, ot) = odom_base;
    let t = mt - ot;
    let (c, s) = (t.cos(), t.sin());
    (mx - (c * ox - s * oy), my - (s * ox + c * oy), t.sin().atan2(t.cos()))
}

/// robel's 3×3 covariance (x, y, θ) in ROS's 6×6 (x, y, z, roll, pitch, yaw).
pub fn covariance6(c: &[f64; 9]) -> Covariance6 {
    let mut out = [0.0; 36];
    let index = [0, 1, 5];
    for (i, &r) in index.iter().enumerate() {
        for (j, &k) in index.iter().enumerate() {
            out[r * 6 + k] = c[i * 3 + j];
        }
    }
    Covariance6(out)
}

fn pose(x: f64, y: f64, theta: f64) -> Pose {
    Pose { position: Vector3 { x, y, z: 0.0 }, orientation: Quaternion::from_yaw(theta) }
}

/// The frames and topics of robel's own publications.
#[derive(Debug, Clone)]
pub struct CitizenTopics {
    pub map_frame: String,
    pub odom_frame: String,
    /// Publish `map` → `odom` (robel as the robot's localizer).
    pub map_odom: bool,
    /// Publish `odom` → this frame from `/odom` (None: the base's driver does).
    pub base_frame: Option<String>,
}

/// The publishers of robel's modality and control state (each optional).
#[derive(Default)]
pub struct ExecutivePublishers {
    pub modality: Option<ros2_client::Publisher<Text>>,
    pub control_state: Option<ros2_client::Publisher<Text>>,
}

/// What the citizen side has published.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CitizenCounts {
    pub poses: u64,
    pub plans: u64,
    pub transforms: u64,
    pub modalities: u64,
    pub control_states: u64,
}

/// Reads robel's pose and plan from the bus and publishes them on ROS 2.
pub struct Citizen {
    pose_in: Subscriber<PoseEstimate>,
    plan_in: Subscriber<Waypoints>,
    pose_out: Option<ros2_client::Publisher<PoseWithCovarianceStamped>>,
    plan_out: Option<ros2_client::Publisher<Path>>,
    tf_out: Option<ros2_client::Publisher<TfMessage>>,
    modality_out: Option<ros2_client::Publisher<Text>>,
    control_state_out: Option<ros2_client::Publisher<Text>>,
    topics: CitizenTopics,
    last_plan: Option<(u32, u32)>,
    last_odom_stamp: Option<Time>,
    pub counts: CitizenCounts,
}

impl Citizen {
    pub fn new(
        bus: &Bus,
        pose_out: Option<ros2_client::Publisher<PoseWithCovarianceStamped>>,
        plan_out: Option<ros2_client::Publisher<Path>>,
        tf_out: Option<ros2_client::Publisher<TfMessage>>,
        executive_out: ExecutivePublishers,
        topics: CitizenTopics,
    ) -> Result<Citizen> {
        Ok(Citizen {
            pose_in: bus.subscriber()?,
            plan_in: bus.subscriber()?,
            pose_out,
            plan_out,
            tf_out,
            modality_out: executive_out.modality,
            control_state_out: executive_out.control_state,
            topics,
            last_plan: None,
            last_odom_stamp: None,
            counts: CitizenCounts::default(),
        })
    }

    /// Publishes a modality switch or a control-state change.
    pub fn executive(&mut self, event: ExecutiveEvent) -> Result<()> {
        let (out, data, count) = match event {
            ExecutiveEvent::Modality(m) => (&self.modality_out, m, &mut self.counts.modalities),
            ExecutiveEvent::ControlState(k) => (&self.control_state_out, k, &mut self.counts.control_states),
        };
        if let Some(out) = out {
            out.publish(Text { data })
                .map_err(|e| Error::invalid(format!("ros2: cannot publish robel's modality or state: {e:?}")))?;
            *count += 1;
        }
        Ok(())
    }

    /// Whether the modality or the control state is published (robeld's events are then followed).
    pub fn follows_the_executive(&self) -> bool {
        self.modality_out.is_some() || self.control_state_out.is_some()
    }

    /// Publishes what is new on robel's side; `odom` is the latest `/odom`
    /// (its stamp and pose in the odom frame), without which nothing is stamped.
    pub fn step(&mut self, odom: Option<(Time, Planar)>) -> Result<()> {
        let fresh_pose = self.pose_in.refresh()?;
        let fresh_plan = self.plan_in.refresh()?;
        let Some((stamp, odom_base)) = odom else { return Ok(()) };
        let header = |frame: &str| Header { stamp, frame_id: frame.to_string() };
        let err = |what: &str, e: String| Error::invalid(format!("ros2: cannot publish {what}: {e}"));
        if let (true, Some(p)) = (fresh_pose, self.pose_in.latest().copied()) {
            let map_base = (p.pose.x_m, p.pose.y_m, p.pose.theta_rad);
            if let Some(out) = &self.pose_out {
                let pose = PoseWithCovariance {
                    pose: pose(map_base.0, map_base.1, map_base.2),
                    covariance: covariance6(&p.covariance),
                };
                out.publish(PoseWithCovarianceStamped { header: header(&self.topics.map_frame), pose })
                    .map_err(|e| err("the pose", format!("{e:?}")))?;
                self.counts.poses += 1;
            }
            if let (Some(out), true) = (&self.tf_out, self.topics.map_odom) {
                let (x, y, t) = map_to_odom(map_base, odom_base);
                let transform = Transform { translation: Vector3 { x, y, z: 0.0 }, rotation: Quaternion::from_yaw(t) };
                let tf = TransformStamped {
                    header: header(&self.topics.map_frame),
                    child_frame_id: self.topics.odom_frame.clone(),
                    transform,
                };
                out.publish(TfMessage { transforms: vec![tf] }).map_err(|e| err("/tf", format!("{e:?}")))?;
                self.counts.transforms += 1;
            }
        }
        if let (Some(base), Some(out)) = (&self.topics.base_frame, &self.tf_out) {
            if self.last_odom_stamp != Some(stamp) {
                self.last_odom_stamp = Some(stamp);
                let (x, y, t) = odom_base;
                let transform = Transform { translation: Vector3 { x, y, z: 0.0 }, rotation: Quaternion::from_yaw(t) };
                let tf = TransformStamped {
                    header: header(&self.topics.odom_frame),
                    child_frame_id: base.clone(),
                    transform,
                };
                out.publish(TfMessage { transforms: vec![tf] }).map_err(|e| err("/tf", format!("{e:?}")))?;
                self.counts.transforms += 1;
            }
        }
        if let (true, Some(w), Some(out)) = (fresh_plan, self.plan_in.latest().copied(), &self.plan_out) {
            if self.last_plan != Some((w.goal_id, w.plan_id)) {
                self.last_plan = Some((w.goal_id, w.plan_id));
                let n = if w.status == 0 { (w.len as usize).min(w.xy_m.len()) } else { 0 };
                let poses = w.xy_m[..n]
                    .iter()
                    .map(|&[x, y]| PoseStamped { header: header(&self.topics.map_frame), pose: pose(x, y, 0.0) })
                    .collect();
                out.publish(Path { header: header(&self.topics.map_frame), poses })
                    .map_err(|e| err("the plan", format!("{e:?}")))?;
                self.counts.plans += 1;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_to_odom_composes_back_to_the_map_pose() {
        let map_base = (3.0, 4.0, 0.8);
        let odom_base = (1.0, -0.5, -0.4);
        let (x, y, t) = map_to_odom(map_base, odom_base);
        // map_odom · odom_base = map_base
        let (c, s) = (t.cos(), t.sin());
        let back = (x + c * odom_base.0 - s * odom_base.1, y + s * odom_base.0 + c * odom_base.1, t + odom_base.2);
        assert!((back.0 - map_base.0).abs() < 1e-12 && (back.1 - map_base.1).abs() < 1e-12);
        assert!((back.2 - map_base.2).abs() < 1e-12);
        // The odom frame at the start pose: map → odom is that pose.
        let start = (1.5, 1.5, 0.3);
        let (x, y, t) = map_to_odom(start, (0.0, 0.0, 0.0));
        assert!((x - 1.5).abs() < 1e-12 && (y - 1.5).abs() < 1e-12 && (t - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_covariance_lands_on_x_y_and_yaw() {
        let c = covariance6(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!((c.0[0], c.0[1], c.0[5]), (1.0, 2.0, 3.0));
        assert_eq!((c.0[6], c.0[7], c.0[11]), (4.0, 5.0, 6.0));
        assert_eq!((c.0[30], c.0[31], c.0[35]), (7.0, 8.0, 9.0));
        assert_eq!(c.0.iter().filter(|v| **v != 0.0).count(), 9);
    }
}
