//! The bridge's configuration: the `[ros2]` table of its own TOML file
//! (`robel ros2 bridge --config FILE`), every key but `world` optional with
//! ROS 2's defaults, and the ROS 2 environment (`ROS_DOMAIN_ID`,
//! `ROS_LOCALHOST_ONLY`, `ROS_AUTOMATIC_DISCOVERY_RANGE`) for what the file
//! leaves out. docs/ros2.md lists the keys.
//!
//! ```toml
//! [ros2]
//! world = "open_hall"          # robeld's world: the robot's wheel base and top speeds (required)
//! scan_topic = "/scan"
//! cmd_vel_watchdog_ms = 500
//! ```

use std::path::Path;

use serde::Deserialize;

use crate::error::{parse_toml, read_file, Error, Result};

/// A topic's delivery guarantee.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// Samples may be lost; a best-effort reader matches any writer.
    BestEffort,
    /// Lost samples are resent; a reliable reader never matches a best-effort writer.
    Reliable,
}

/// Which peers discovery looks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiscoveryRange {
    /// The machine's networks (multicast): ROS 2's default.
    Subnet,
    /// This machine only, over loopback (`ROS_LOCALHOST_ONLY=1`).
    Localhost,
}

/// The `[ros2]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// The world file (or name in config/worlds/) robeld drives: its `[robot]`
    /// gives the wheel base and top speeds. No default: the wheel base must
    /// be the one robeld's odometry integrates with.
    pub world: String,
    /// The DDS domain; absent: `ROS_DOMAIN_ID`, else 0.
    pub domain_id: Option<u16>,
    /// Absent: `localhost` when `ROS_LOCALHOST_ONLY=1` or
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, else `subnet`.
    pub discovery_range: Option<DiscoveryRange>,
    /// The bridge's ROS 2 node name and namespace.
    pub node_name: String,
    pub namespace: String,
    pub scan_topic: String,
    pub scan_reliability: Reliability,
    /// The laser's bearing in the robot frame (π: mounted backwards), rad.
    pub laser_yaw_rad: f64,
    pub odom_topic: String,
    pub odom_reliability: Reliability,
    pub cmd_vel_topic: String,
    pub cmd_vel_reliability: Reliability,
    /// No fresh motor command from robel for this long: a zero Twist is published.
    pub cmd_vel_watchdog_ms: u64,
    /// `std_msgs/msg/Bool`, true while in contact; empty: no bumper.
    pub bumper_topic: String,
    pub bumper_reliability: Reliability,
    /// robel's pose estimate (`geometry_msgs/msg/PoseWithCovarianceStamped`); empty: not published.
    pub pose_topic: String,
    /// robel's current plan (`nav_msgs/msg/Path`); empty: not published.
    pub plan_topic: String,
    /// The modality robel runs (`std_msgs/msg/String`, on each switch, from
    /// robeld's events); empty: not published.
    pub modality_topic: String,
    /// robel's control state, its key (`std_msgs/msg/String`, on each
    /// change, from robeld's events); empty: not published.
    pub control_state_topic: String,
    /// Goals (`geometry_msgs/msg/PoseStamped` in `map_frame`, as RViz2 sends them) become
    /// `navigate` requests to robeld; empty: not taken.
    pub goal_topic: String,
    pub goal_reliability: Reliability,
    /// Publish `map_frame` → `odom_frame` on `/tf` (robel as the robot's localizer).
    pub publish_tf: bool,
    /// Publish `odom_frame` → `base_frame` on `/tf` from `/odom` (for a base
    /// whose driver does not; most do, hence off).
    pub publish_odom_tf: bool,
    pub base_frame: String,
    pub map_frame: String,
    pub odom_frame: String,
    /// Nothing on the sensor topics after this long: an error naming them (repeated each period).
    pub discovery_timeout_s: f64,
    /// A status line with the counts every this many seconds (0: never).
    pub status_period_s: f64,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Ros2Config {
            world: String::new(),
            domain_id: None,
            discovery_range: None,
            node_name: "robel_bridge".into(),
            namespace: "/".into(),
            scan_topic: "/scan".into(),
            scan_reliability: Reliability::BestEffort,
            laser_yaw_rad: 0.0,
            odom_topic: "/odom".into(),
            odom_reliability: Reliability::BestEffort,
            cmd_vel_topic: "/cmd_vel".into(),
            cmd_vel_reliability: Reliability::Reliable,
            cmd_vel_watchdog_ms: 500,
            bumper_topic: String::new(),
            bumper_reliability: Reliability::BestEffort,
            pose_topic: "/robel/pose".into(),
            plan_topic: "/robel/plan".into(),
            modality_topic: "/robel/modality".into(),
            control_state_topic: "/robel/control_state".into(),
            goal_topic: "/goal_pose".into(),
            goal_reliability: Reliability::Reliable,
            publish_tf: true,
            publish_odom_tf: false,
            base_frame: "base_link".into(),
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            discovery_timeout_s: 10.0,
            status_period_s: 30.0,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    ros2: Ros2Config,
}

/// The environment a bridge reads (a seam for tests): `ROS_DOMAIN_ID` etc.
pub type Env<'a> = &'a dyn Fn(&str) -> Option<String>;

impl Ros2Config {
    /// Reads the `[ros2]` table of `path`; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Ros2Config> {
        let file: File = parse_toml(path, &read_file(path)?)?;
        file.ros2.check().map_err(|e| Error::file(path, e))?;
        Ok(file.ros2)
    }

    pub fn parse(text: &str) -> std::result::Result<Ros2Config, String> {
        let file: File = toml::from_str(text).map_err(|e| e.to_string())?;
        file.ros2.check()?;
        Ok(file.ros2)
    }

    /// Checks what serde cannot; the error names the key.
    pub fn check(&self) -> std::result::Result<(), String> {
        for (key, topic) in
            [("scan_topic", &self.scan_topic), ("odom_topic", &self.odom_topic), ("cmd_vel_topic", &self.cmd_vel_topic)]
        {
            if topic.is_empty() {
                return Err(format!("key 'ros2.{key}': expected a topic name, found \"\""));
            }
        }
        if !(1..=60_000).contains(&self.cmd_vel_watchdog_ms) {
            return Err(format!(
                "key 'ros2.cmd_vel_watchdog_ms': expected 1 to 60000, found {}",
                self.cmd_vel_watchdog_ms
            ));
        }
        if !(self.discovery_timeout_s.is_finite() && self.discovery_timeout_s > 0.0) {
            return Err(format!(
                "key 'ros2.discovery_timeout_s': expected a positive number, found {}",
                self.discovery_timeout_s
            ));
        }
        if !(self.status_period_s.is_finite() && self.status_period_s >= 0.0) {
            return Err(format!("key 'ros2.status_period_s': expected 0 or more, found {}", self.status_period_s));
        }
        if !self.laser_yaw_rad.is_finite() {
            return Err(format!("key 'ros2.laser_yaw_rad': expected a finite angle, found {}", self.laser_yaw_rad));
        }
        if self.domain_id.is_some_and(|d| d > 232) {
            return Err(format!("key 'ros2.domain_id': expected 0 to 232, found {}", self.domain_id.unwrap_or(0)));
        }
        Ok(())
    }

    /// The domain: the file's, else `ROS_DOMAIN_ID`, else 0.
    pub fn domain(&self, env: Env) -> Result<u16> {
        if let Some(d) = self.domain_id {
            return Ok(d);
        }
        match env("ROS_DOMAIN_ID").filter(|v| !v.trim().is_empty()) {
            None => Ok(0),
            Some(v) => match v.trim().parse::<u16>() {
                Ok(d) if d <= 232 => Ok(d),
                _ => Err(Error::invalid(format!("ROS_DOMAIN_ID: expected a domain from 0 to 232, found \"{v}\""))),
            },
        }
    }

    /// The discovery range: the file's, else the ROS 2 environment's.
    pub fn range(&self, env: Env) -> DiscoveryRange {
        if let Some(r) = self.discovery_range {
            return r;
        }
        let localhost_only = env("ROS_LOCALHOST_ONLY").is_some_and(|v| v.trim() == "1");
        let range_localhost =
            env("ROS_AUTOMATIC_DISCOVERY_RANGE").is_some_and(|v| v.trim().eq_ignore_ascii_case("LOCALHOST"));
        if localhost_only || range_localhost {
            DiscoveryRange::Localhost
        } else {
            DiscoveryRange::Subnet
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &'static [(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn defaults_are_ros2s() {
        let c = Ros2Config::parse("").unwrap();
        assert_eq!(c.scan_topic, "/scan");
        assert_eq!(c.scan_reliability, Reliability::BestEffort);
        assert_eq!(c.cmd_vel_reliability, Reliability::Reliable);
        assert_eq!(c.domain(&env(&[])).unwrap(), 0);
        assert_eq!(c.range(&env(&[])), DiscoveryRange::Subnet);
    }

    #[test]
    fn the_environment_gives_domain_and_range_unless_the_file_does() {
        let c = Ros2Config::parse("[ros2]\nscan_topic = \"/base/scan\"\n").unwrap();
        assert_eq!(c.scan_topic, "/base/scan");
        assert_eq!(c.domain(&env(&[("ROS_DOMAIN_ID", "42")])).unwrap(), 42);
        assert!(c.domain(&env(&[("ROS_DOMAIN_ID", "x")])).unwrap_err().to_string().contains("ROS_DOMAIN_ID"));
        assert_eq!(c.range(&env(&[("ROS_LOCALHOST_ONLY", "1")])), DiscoveryRange::Localhost);
        assert_eq!(c.range(&env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")])), DiscoveryRange::Localhost);
        assert_eq!(c.range(&env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")])), DiscoveryRange::Subnet);
        let c = Ros2Config::parse("[ros2]\ndomain_id = 3\ndiscovery_range = \"subnet\"\n").unwrap();
        assert_eq!(c.domain(&env(&[("ROS_DOMAIN_ID", "42")])).unwrap(), 3);
        assert_eq!(c.range(&env(&[("ROS_LOCALHOST_ONLY", "1")])), DiscoveryRange::Subnet);
    }

    #[test]
    fn bad_keys_are_named() {
        for (text, key) in [
            ("[ros2]\nscan_topics = \"/s\"\n", "scan_topics"),
            ("[ros2]\ncmd_vel_watchdog_ms = 0\n", "cmd_vel_watchdog_ms"),
            ("[ros2]\nscan_reliability = \"sometimes\"\n", "sometimes"),
            ("[ros2]\nodom_topic = \"\"\n", "odom_topic"),
            ("[ros2]\ndomain_id = 300\n", "domain_id"),
            ("[robot]\n", "robot"),
        ] {
            let e = Ros2Config::parse(text).unwrap_err();
            assert!(e.contains(key), "{key}: {e}");
        }
    }
}
