//! `/goal_pose` → robeld's `navigate`: a goal as RViz2's "2D Goal Pose"
//! sends it (`geometry_msgs/msg/PoseStamped` in the map frame) becomes a
//! `navigate` request on robeld's command socket (docs/protocol.md), the
//! same request `robel navigate x,y` makes; robel navigates to the point
//! (the goal's orientation is not used). A goal in another frame, or with a
//! non-finite position, is refused.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

use serde_json::{json, Value};

use super::msgs::PoseStamped;

/// The point of a goal in `map_frame` (an empty `frame_id` is taken as the map's).
pub fn goal_point(goal: &PoseStamped, map_frame: &str) -> Result<(f64, f64), String> {
    let frame = goal.header.frame_id.trim_start_matches('/');
    if !(frame.is_empty() || frame == map_frame.trim_start_matches('/')) {
        return Err(format!("header.frame_id \"{}\": expected the map frame \"{map_frame}\"", goal.header.frame_id));
    }
    let p = goal.pose.position;
    if !(p.x.is_finite() && p.y.is_finite()) {
        return Err(format!("field 'pose.position': expected finite x, y, found {}, {}", p.x, p.y));
    }
    Ok((p.x, p.y))
}

/// Sends `navigate` to (x, y) on robeld's socket; the task's id, or why not.
pub fn navigate(socket: &Path, x: f64, y: f64) -> Result<u64, String> {
    let stream =
        UnixStream::connect(socket).map_err(|e| format!("cannot connect to robeld at {}: {e}", socket.display()))?;
    stream.set_read_timeout(Some(Duration::from_secs(5))).map_err(|e| e.to_string())?;
    let mut line = json!({"cmd": "navigate", "target": {"x_m": x, "y_m": y}, "id": 1}).to_string();
    line.push('\n');
    (&stream).write_all(line.as_bytes()).map_err(|e| format!("robeld at {}: {e}", socket.display()))?;
    let mut reader = BufReader::new(&stream);
    loop {
        let mut reply = String::new();
        if reader.read_line(&mut reply).map_err(|e| format!("robeld at {}: {e}", socket.display()))? == 0 {
            return Err(format!("robeld at {} closed the connection", socket.display()));
        }
        let v: Value = serde_json::from_str(reply.trim_end()).map_err(|e| format!("robeld sent invalid JSON: {e}"))?;
        if v.get("ok").is_none() {
            continue;
        }
        return match (v["ok"].as_bool(), v["task"].as_u64()) {
            (Some(true), Some(task)) => Ok(task),
            _ => Err(format!("robeld refused: {v}")),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msgs::Header;

    fn goal(frame: &str, x: f64) -> PoseStamped {
        let mut g =
            PoseStamped { header: Header { frame_id: frame.into(), ..Default::default() }, ..Default::default() };
        g.pose.position.x = x;
        g.pose.position.y = 2.0;
        g
    }

    #[test]
    fn goals_in_the_map_frame_are_points() {
        assert_eq!(goal_point(&goal("map", 1.0), "map").unwrap(), (1.0, 2.0));
        assert_eq!(goal_point(&goal("", 1.0), "map").unwrap(), (1.0, 2.0));
        assert_eq!(goal_point(&goal("/map", 1.0), "map").unwrap(), (1.0, 2.0));
        assert!(goal_point(&goal("odom", 1.0), "map").unwrap_err().contains("frame_id"));
        assert!(goal_point(&goal("map", f64::NAN), "map").unwrap_err().contains("position"));
    }

    #[test]
    fn a_missing_robeld_is_named() {
        let e = navigate(Path::new("/nonexistent/robeld.sock"), 1.0, 2.0).unwrap_err();
        assert!(e.contains("/nonexistent/robeld.sock"), "{e}");
    }
}
