//! The ROS 2 messages the bridge speaks, as serde structs whose field order
//! is the CDR wire layout of their `.msg` definitions (`sensor_msgs`,
//! `nav_msgs`, `geometry_msgs`, `std_msgs`, `builtin_interfaces`). DDS
//! matches a topic by name (`rt/<topic>`) and type name
//! (`<pkg>::msg::dds_::<Type>_`, see [`MessageType`]); nothing else of a ROS
//! installation is needed. Only the messages the bridge uses are here.

use serde::{Deserialize, Serialize};

/// A ROS 2 message type: its package and name (`sensor_msgs`, `LaserScan`).
pub trait MessageType {
    const PACKAGE: &'static str;
    const NAME: &'static str;
}

macro_rules! message_type {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl MessageType for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the clock's origin (negative seconds are before it).
    pub fn as_ns(&self) -> i128 {
        self.sec as i128 * 1_000_000_000 + self.nanosec as i128
    }

    pub fn from_ns(ns: u64) -> Time {
        Time { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/LaserScan`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    pub header: Header,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
    pub intensities: Vec<f32>,
}
message_type!(LaserScan, "sensor_msgs", "LaserScan");

/// `geometry_msgs/msg/Point`, also the layout of `Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// The rotation about z (yaw) of the quaternion, normalised first; `None`
    /// when a component is not finite or the norm is zero.
    pub fn yaw_rad(&self) -> Option<f64> {
        let n = (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt();
        if !(n.is_finite() && n > 1e-9) {
            return None;
        }
        let (x, y, z, w) = (self.x / n, self.y / n, self.z / n, self.w / n);
        Some((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
    }

    pub fn from_yaw(yaw_rad: f64) -> Quaternion {
        Quaternion { x: 0.0, y: 0.0, z: (0.5 * yaw_rad).sin(), w: (0.5 * yaw_rad).cos() }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// A row-major 6×6 covariance (`float64[36]`): a CDR array, no length.
/// (serde derives arrays only up to 32 elements, hence the tuple.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance6(pub [f64; 36]);

impl Default for Covariance6 {
    fn default() -> Self {
        Covariance6([0.0; 36])
    }
}

impl Serialize for Covariance6 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance6 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Covariance6;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance6, A::Error> {
                let mut c = [0.0; 36];
                for (i, v) in c.iter_mut().enumerate() {
                    *v = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance6(c))
            }
        }
        d.deserialize_tuple(36, Visit)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance6,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}
message_type!(Twist, "geometry_msgs", "Twist");

impl Twist {
    /// A planar base's command: forward speed (m/s) and turn rate (rad/s).
    pub fn planar(v_mps: f64, omega_radps: f64) -> Twist {
        Twist {
            linear: Vector3 { x: v_mps, ..Default::default() },
            angular: Vector3 { z: omega_radps, ..Default::default() },
        }
    }
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Covariance6,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
message_type!(Odometry, "nav_msgs", "Odometry");

/// `std_msgs/msg/Bool`: the bumper topic (true while in contact).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Bool {
    pub data: bool,
}
message_type!(Bool, "std_msgs", "Bool");

/// `std_msgs/msg/String`: robel's modality and control state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Text {
    pub data: String,
}
message_type!(Text, "std_msgs", "String");

/// `geometry_msgs/msg/PoseWithCovarianceStamped`: robel's pose estimate.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}
message_type!(PoseWithCovarianceStamped, "geometry_msgs", "PoseWithCovarianceStamped");

/// `geometry_msgs/msg/PoseStamped`: a goal from `/goal_pose`, a pose of a path.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
message_type!(PoseStamped, "geometry_msgs", "PoseStamped");

/// `nav_msgs/msg/Path`: robel's current plan.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}
message_type!(Path, "nav_msgs", "Path");

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: what `/tf` carries.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
message_type!(TfMessage, "tf2_msgs", "TFMessage");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_round_trips_through_a_quaternion() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = Quaternion::from_yaw(yaw);
            assert!((q.yaw_rad().unwrap() - yaw).abs() < 1e-12);
        }
        // An unnormalised quaternion gives the same yaw.
        let q = Quaternion::from_yaw(0.7);
        let scaled = Quaternion { x: 0.0, y: 0.0, z: q.z * 3.0, w: q.w * 3.0 };
        assert!((scaled.yaw_rad().unwrap() - 0.7).abs() < 1e-12);
        assert_eq!(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }.yaw_rad(), None);
        assert_eq!(Quaternion { x: f64::NAN, ..Default::default() }.yaw_rad(), None);
    }

    #[test]
    fn time_in_nanoseconds() {
        let t = Time::from_ns(3_000_000_007);
        assert_eq!((t.sec, t.nanosec), (3, 7));
        assert_eq!(t.as_ns(), 3_000_000_007);
    }
}
