//! What Foxglove's 3D panel draws without set-up: robel's data turned into
//! Foxglove's well-known messages (protobuf, schemas from the SDK).
//!
//! Frames: `map` (the world), `base_link` (the robot where it believes it
//! is, from `pose`) and `base_link_true` (where it is, from
//! `ground_truth`). Topics:
//!
//! | topic          | schema                    | from                    |
//! |----------------|---------------------------|-------------------------|
//! | `/scan`        | `foxglove.LaserScan`      | `laser_scan`, `base_link` |
//! | `/tf`          | `foxglove.FrameTransform` | `pose`, `ground_truth`  |
//! | `/pose`        | `foxglove.PoseInFrame`    | `pose` (estimate), `map` |
//! | `/pose_true`   | `foxglove.PoseInFrame`    | `ground_truth`, `map`   |
//! | `/plan`        | `foxglove.SceneUpdate`    | `waypoints` (a line strip) |
//! | `/goal`        | `foxglove.SceneUpdate`    | `goal` (a disc)         |
//! | `/map`         | `foxglove.SceneUpdate`    | the map: walls, cells, obstacles (once) |
//!
//! A scan keeps every beam's published range (f32 widened to f64) except
//! that a beam with no return (a range beyond `range_max_m`) becomes +∞,
//! which Foxglove does not draw.

use foxglove::messages as fg;
use foxglove::{Encode, Schema};

use crate::data::*;
use crate::map::{CellColour, Map};

/// Topic of the scans.
pub const SCAN_TOPIC: &str = "/scan";
/// Topic of the frame transforms.
pub const TF_TOPIC: &str = "/tf";
/// Topic of the estimated pose.
pub const POSE_TOPIC: &str = "/pose";
/// Topic of the true pose.
pub const TRUE_POSE_TOPIC: &str = "/pose_true";
/// Topic of the plan.
pub const PLAN_TOPIC: &str = "/plan";
/// Topic of the elastic band.
pub const BAND_TOPIC: &str = "/band";
/// Topic of the goal.
pub const GOAL_TOPIC: &str = "/goal";
/// Topic of the map.
pub const MAP_TOPIC: &str = "/map";
/// The world frame.
pub const MAP_FRAME: &str = "map";
/// The robot, where it believes it is.
pub const ROBOT_FRAME: &str = "base_link";
/// The robot, where it is.
pub const TRUE_ROBOT_FRAME: &str = "base_link_true";

/// One encoded message for Foxglove: its topic, schema and bytes.
#[derive(Debug, Clone)]
pub struct SceneMessage {
    pub topic: &'static str,
    pub schema: Schema,
    pub message_encoding: String,
    pub data: Vec<u8>,
}

impl SceneMessage {
    /// Encodes `msg` (a well-known message) for `topic`.
    pub fn new<T: Encode>(topic: &'static str, msg: &T) -> SceneMessage {
        let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut data).expect("a Vec grows as needed");
        SceneMessage {
            topic,
            schema: T::get_schema().expect("well-known messages have a schema"),
            message_encoding: T::get_message_encoding(),
            data,
        }
    }
}

impl SceneMessage {
    /// One of robel's own messages (not a bus sample): JSON `value` with
    /// the JSON Schema `schema` named `schema_name`, on `topic`.
    pub fn json(topic: &'static str, schema_name: &str, schema: &serde_json::Value, value: &serde_json::Value) -> Self {
        SceneMessage {
            topic,
            schema: Schema::new(
                schema_name,
                "jsonschema",
                serde_json::to_vec(schema).expect("a JSON value serializes"),
            ),
            message_encoding: "json".into(),
            data: serde_json::to_vec(value).expect("a JSON value serializes"),
        }
    }
}

/// A datum's drawing, if it has one.
pub trait ToScene {
    /// Appends the messages that draw `self`.
    fn scene(&self, _out: &mut Vec<SceneMessage>) {}
}

/// A Foxglove timestamp from robel's nanoseconds.
pub fn timestamp(ns: u64) -> fg::Timestamp {
    fg::Timestamp::new((ns / 1_000_000_000).min(u32::MAX as u64) as u32, (ns % 1_000_000_000) as u32)
}

fn planar_pose(p: &Pose) -> fg::Pose {
    let half = p.theta_rad / 2.0;
    fg::Pose {
        position: Some(fg::Vector3 { x: p.x_m, y: p.y_m, z: 0.0 }),
        orientation: Some(fg::Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }),
    }
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Option<fg::Color> {
    Some(fg::Color { r, g, b, a })
}

fn point(xy: [f64; 2], z: f64) -> fg::Point3 {
    fg::Point3 { x: xy[0], y: xy[1], z }
}

fn robot_pose(stamp_ns: u64, pose: &Pose, pose_topic: &'static str, child: &str, out: &mut Vec<SceneMessage>) {
    let p = planar_pose(pose);
    out.push(SceneMessage::new(
        TF_TOPIC,
        &fg::FrameTransform {
            timestamp: Some(timestamp(stamp_ns)),
            parent_frame_id: MAP_FRAME.into(),
            child_frame_id: child.into(),
            translation: p.position,
            rotation: p.orientation,
        },
    ));
    out.push(SceneMessage::new(
        pose_topic,
        &fg::PoseInFrame { timestamp: Some(timestamp(stamp_ns)), frame_id: MAP_FRAME.into(), pose: Some(p) },
    ));
}

/// The Foxglove form of a scan (see the module docs).
pub fn laser_scan(s: &LaserScan) -> fg::LaserScan {
    let n = s.ranges_m.len();
    fg::LaserScan {
        timestamp: Some(timestamp(s.stamp_ns)),
        frame_id: ROBOT_FRAME.into(),
        pose: Some(planar_pose(&Pose::new(0.0, 0.0, 0.0))),
        start_angle: s.angle_min_rad as f64,
        end_angle: s.angle_min_rad as f64 + s.angle_increment_rad as f64 * n.saturating_sub(1) as f64,
        ranges: (0..n).map(|i| if s.has_return(i) { s.ranges_m[i] as f64 } else { f64::INFINITY }).collect(),
        intensities: Vec::new(),
    }
}

impl ToScene for LaserScan {
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        out.push(SceneMessage::new(SCAN_TOPIC, &laser_scan(self)));
    }
}

impl ToScene for PoseEstimate {
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        robot_pose(self.stamp_ns, &self.pose, POSE_TOPIC, ROBOT_FRAME, out);
    }
}

impl ToScene for GroundTruth {
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        robot_pose(self.stamp_ns, &self.pose, TRUE_POSE_TOPIC, TRUE_ROBOT_FRAME, out);
    }
}

fn entity(stamp_ns: u64, id: &str) -> fg::SceneEntity {
    fg::SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: MAP_FRAME.into(),
        id: id.into(),
        ..Default::default()
    }
}

fn line(
    kind: fg::line_primitive::Type,
    points: Vec<fg::Point3>,
    thickness: f64,
    color: Option<fg::Color>,
) -> fg::LinePrimitive {
    fg::LinePrimitive {
        r#type: kind as i32,
        pose: Some(planar_pose(&Pose::new(0.0, 0.0, 0.0))),
        thickness,
        points,
        color,
        ..Default::default()
    }
}

impl ToScene for Waypoints {
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        let n = (self.len as usize).min(self.xy_m.len());
        let mut e = entity(self.stamp_ns, "plan");
        let points = self.xy_m[..n].iter().map(|p| point(*p, 0.02)).collect();
        e.lines.push(line(fg::line_primitive::Type::LineStrip, points, 0.05, colour(0.1, 0.4, 1.0, 1.0)));
        out.push(SceneMessage::new(PLAN_TOPIC, &fg::SceneUpdate { deletions: vec![], entities: vec![e] }));
    }
}

impl ToScene for Goal {
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        let mut e = entity(self.stamp_ns, "goal");
        let d = (2.0 * self.tolerance_m).max(0.1);
        e.cylinders.push(fg::CylinderPrimitive {
            pose: Some(planar_pose(&Pose::new(self.x_m, self.y_m, 0.0))),
            size: Some(fg::Vector3 { x: d, y: d, z: 0.02 }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: colour(0.1, 0.8, 0.2, 0.6),
        });
        out.push(SceneMessage::new(GOAL_TOPIC, &fg::SceneUpdate { deletions: vec![], entities: vec![e] }));
    }
}

impl ToScene for ElasticBand {
    /// The band's centre line, and each bubble as a flat disc (red while the band is blocked).
    fn scene(&self, out: &mut Vec<SceneMessage>) {
        let bubbles = self.as_slice();
        let mut e = entity(self.stamp_ns, "band");
        let centre = bubbles.iter().map(|b| point([b[0], b[1]], 0.03)).collect();
        e.lines.push(line(fg::line_primitive::Type::LineStrip, centre, 0.03, colour(1.0, 0.55, 0.0, 1.0)));
        let (r, g) = if self.state == ElasticBand::STATE_BLOCKED { (0.9, 0.1) } else { (1.0, 0.7) };
        for b in bubbles {
            let d = 2.0 * b[2].max(0.0);
            e.cylinders.push(fg::CylinderPrimitive {
                pose: Some(planar_pose(&Pose::new(b[0], b[1], 0.0))),
                size: Some(fg::Vector3 { x: d, y: d, z: 0.01 }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: colour(r, g, 0.1, 0.15),
            });
        }
        out.push(SceneMessage::new(BAND_TOPIC, &fg::SceneUpdate { deletions: vec![], entities: vec![e] }));
    }
}

impl ToScene for WheelEncoders {}
impl ToScene for OdoPose {}
impl ToScene for SpeedRef {}
impl ToScene for Bumper {}
impl ToScene for Motion {}

fn cell_colour(c: CellColour) -> Option<fg::Color> {
    let (r, g, b) = match c {
        CellColour::Corridor => (0.95, 0.75, 0.2),
        CellColour::CorridorWithLandmarks => (0.9, 0.5, 0.1),
        CellColour::LargeDoor => (0.2, 0.7, 0.9),
        CellColour::NarrowDoor => (0.8, 0.2, 0.8),
        CellColour::ConfinedArea => (0.9, 0.2, 0.2),
        CellColour::OpenArea => (0.3, 0.8, 0.3),
    };
    colour(r, g, b, 0.8)
}

/// An obstacle's outline, map frame: a polygon when `closed`, else a polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    pub points: Vec<[f64; 2]>,
    pub closed: bool,
}

/// The map as one scene: `walls` (the map's segments), `cells` (the
/// topological cells' outlines, coloured by kind, with their names) and
/// `obstacles` (outlines the caller gives, e.g. the simulator's
/// obstacles), at time `stamp_ns`.
pub fn map_scene(stamp_ns: u64, map: &Map, obstacles: &[Outline]) -> SceneMessage {
    let mut walls = entity(stamp_ns, "walls");
    let points = map.walls.iter().flat_map(|s| [point(s.a, 0.0), point(s.b, 0.0)]).collect();
    walls.lines.push(line(fg::line_primitive::Type::LineList, points, 0.06, colour(0.8, 0.8, 0.8, 1.0)));
    let mut cells = entity(stamp_ns, "cells");
    for c in &map.topology.cells {
        let points = c.polygon.iter().map(|p| point(*p, 0.0)).collect();
        cells.lines.push(line(fg::line_primitive::Type::LineLoop, points, 0.02, cell_colour(c.colour)));
        let centre = c.centre();
        cells.texts.push(fg::TextPrimitive {
            pose: Some(planar_pose(&Pose::new(centre[0], centre[1], 0.0))),
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color: colour(1.0, 1.0, 1.0, 0.8),
            text: c.name.clone(),
        });
    }
    let mut obs = entity(stamp_ns, "obstacles");
    for o in obstacles {
        let points = o.points.iter().map(|p| point(*p, 0.0)).collect();
        let kind = if o.closed { fg::line_primitive::Type::LineLoop } else { fg::line_primitive::Type::LineStrip };
        obs.lines.push(line(kind, points, 0.04, colour(1.0, 0.4, 0.1, 1.0)));
    }
    SceneMessage::new(MAP_TOPIC, &fg::SceneUpdate { deletions: vec![], entities: vec![walls, cells, obs] })
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    #[test]
    fn a_scan_keeps_its_ranges_and_drops_no_returns() {
        let mut s = LaserScan {
            stamp_ns: 1_500_000_000,
            valid_beams: 3,
            angle_min_rad: -1.0,
            angle_increment_rad: 0.005,
            range_max_m: 8.0,
            ..Default::default()
        };
        s.ranges_m.fill(9.0);
        s.ranges_m[..3].copy_from_slice(&[1.0, 2.5, 0.1]);
        let mut out = Vec::new();
        s.scene(&mut out);
        assert_eq!((out.len(), out[0].topic, out[0].schema.name.as_str()), (1, SCAN_TOPIC, "foxglove.LaserScan"));
        assert_eq!(out[0].message_encoding, "protobuf");
        let back = fg::LaserScan::decode(out[0].data.as_slice()).unwrap();
        assert_eq!(back.ranges.len(), LASER_BEAMS);
        assert_eq!(back.ranges[..4], [1.0, 2.5, 0.1f32 as f64, f64::INFINITY]);
        assert_eq!((back.start_angle, back.end_angle), (-1.0, -1.0 + 0.005f32 as f64 * 360.0));
        let t = back.timestamp.unwrap();
        assert_eq!((t.sec(), t.nsec()), (1, 500_000_000));
    }

    #[test]
    fn a_pose_is_a_transform_and_a_pose_in_frame() {
        let p =
            PoseEstimate { stamp_ns: 5, pose: Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2), ..Default::default() };
        let mut out = Vec::new();
        p.scene(&mut out);
        let names: Vec<_> = out.iter().map(|m| (m.topic, m.schema.name.as_str())).collect();
        assert_eq!(names, [(TF_TOPIC, "foxglove.FrameTransform"), (POSE_TOPIC, "foxglove.PoseInFrame")]);
        let tf = fg::FrameTransform::decode(out[0].data.as_slice()).unwrap();
        assert_eq!((tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()), (MAP_FRAME, ROBOT_FRAME));
        let q = tf.rotation.unwrap();
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_band_is_a_line_and_a_disc_per_bubble() {
        let b = ElasticBand::from_bubbles(7, 3, ElasticBand::STATE_BLOCKED, &[[0.0, 0.0, 0.5], [1.0, 0.5, 0.25]]);
        let mut out = Vec::new();
        b.scene(&mut out);
        assert_eq!((out.len(), out[0].topic, out[0].schema.name.as_str()), (1, BAND_TOPIC, "foxglove.SceneUpdate"));
        let update = fg::SceneUpdate::decode(out[0].data.as_slice()).unwrap();
        let e = &update.entities[0];
        assert_eq!((e.id.as_str(), e.frame_id.as_str(), e.lines[0].points.len()), ("band", MAP_FRAME, 2));
        let discs: Vec<f64> = e.cylinders.iter().map(|c| c.size.unwrap().x).collect();
        assert_eq!(discs, [1.0, 0.5], "a disc of the bubble's diameter");
        assert!(e.cylinders[0].color.unwrap().g < 0.5, "red while blocked");
    }
}
