//! A bridge between robel's device services and a ROS 2 robot's topics,
//! over DDS with a pure-Rust stack (`rustdds`, `ros2-client`): no ROS
//! installation is needed on the robot's computer. The bridge is a base
//! process like `robel sim serve`: robeld (`robot.kind = "hardware"`) reads
//! its devices from it and cannot tell.
//!
//! | module | owns |
//! |---|---|
//! | [`msgs`] | the ROS 2 messages as CDR serde structs, their type names |
//! | [`config`] | the `[ros2]` table, the ROS 2 environment (domain, discovery range) |
//! | [`participant`] | the DDS participant for a domain and a discovery range |
//! | [`laser`] | `/scan` resampled onto robel's laser layout, or refused |
//! | [`odom`] | `/odom` poses turned into cumulative wheel travel |
//! | [`stamps`] | ROS stamps checked for order, robel's monotonic stamps |
//! | [`watchdog`] | robel's motor commands to `/cmd_vel`, a zero Twist on silence |
//! | [`citizen`] | robel's pose estimate, plan and `map` → `odom` published on ROS 2 |
//! | [`goals`] | `/goal_pose` → a `navigate` request on robeld's command socket |
//! | [`executive_events`] | robeld's modality switches and control-state changes, from its event stream |
//! | [`sensors`] | the sensor messages forwarded to the device services, one at a time |
//! | [`status`] | the counts: received, forwarded, refused and why |
//! | [`bridge`] | the process's loop |
//!
//! It imports `bus`, `data`, `error` and nothing above them (robeld is
//! reached over its socket's protocol, not through `daemon`). docs/ros2.md
//! says how to run it on a robot.

pub mod bridge;
pub mod citizen;
pub mod config;
pub mod executive_events;
pub mod goals;
pub mod laser;
pub mod msgs;
pub mod odom;
pub mod participant;
pub mod sensors;
pub mod stamps;
pub mod status;
pub mod watchdog;

pub use bridge::{serve, BridgeSettings, RobotGeometry};
pub use config::Ros2Config;
pub use status::BridgeReport;
