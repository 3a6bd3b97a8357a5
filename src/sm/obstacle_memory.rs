//! A short-term memory of laser returns for the motion generators, whose
//! laser sees only the front half-plane: whatever the robot turned away from
//! a moment ago would otherwise be "free".
//!
//! Returns are kept in the map frame, one per `CELL_M` grid cell, for
//! `memory_ns` and within `keep_m` of the robot. Two readings:
//! - [`ObstacleMemory::update`] (the elastic band): every remembered point,
//!   for a clearance grid; a point in the field of view is dropped only when
//!   the scan sees through where it was.
//! - [`ObstacleMemory::update_outside_view`] (ND): the points now outside the
//!   field of view, robot frame, to fill the rear of the nearness diagram;
//!   inside the view the current scan is authoritative and every remembered
//!   point there is dropped (seen again, it is stored anew), so a person who
//!   walked away is forgotten as soon as the laser looks there. Without it, a
//!   robot beside a row of obstacles turned toward a goal behind it, saw the
//!   row, turned away from it, and the row was free again.
//!
//! Points are placed with the pose estimate, so they move with its
//! corrections; over a few seconds that error is small against the security
//! distance. Cells are kept in a `BTreeMap` so the output order, and with it
//! every run on the virtual clock, is deterministic.

use std::collections::BTreeMap;

use crate::data::{LaserScan, Pose, LASER_BEAMS};

/// Side of a memory cell, m: one remembered point per cell.
const CELL_M: f64 = 0.05;
/// How far behind its range a remembered point must lie for a beam to see through it, m.
const SEE_THROUGH_M: f64 = 0.15;

/// Laser points in the map frame, one per cell, forgotten after a while.
#[derive(Debug, Clone, Default)]
pub struct ObstacleMemory {
    /// Cell → (point, map frame; when it was last seen, ns).
    cells: BTreeMap<(i32, i32), ([f64; 2], u64)>,
}

/// A remembered point as the robot sees it now: robot frame, range, bearing.
struct Seen {
    robot_m: [f64; 2],
    range_m: f64,
    bearing_rad: f64,
}

impl ObstacleMemory {
    /// Adds `scan` taken at `pose` (map frame): forgets points older than
    /// `memory_ns` or farther than `keep_m` from the robot, and points in the
    /// field of view that the scan sees through.
    pub fn update(&mut self, scan: &LaserScan, pose: &Pose, now_ns: u64, memory_ns: u64, keep_m: f64) {
        let inc = scan.angle_increment_rad as f64;
        let range_max = scan.range_max_m as f64;
        self.retain_recent(pose, now_ns, memory_ns, keep_m, |seen| {
            let i = ((seen.bearing_rad - scan.angle_min_rad as f64) / inc).round();
            if inc.is_nan() || inc <= 0.0 || i < 0.0 || i >= LASER_BEAMS as f64 {
                return true;
            }
            let beam = scan.ranges_m[i as usize];
            if beam.is_nan() {
                return true;
            }
            let seen_to = if scan.has_return(i as usize) { beam as f64 } else { range_max };
            seen.range_m >= seen_to - SEE_THROUGH_M
        });
        self.remember(scan, pose, now_ns, f64::INFINITY);
    }

    /// Adds the returns of `scan` within `keep_m`, forgets points as
    /// [`update`](Self::update) does but every point in the field of view,
    /// and returns the remembered points outside it, robot frame.
    pub fn update_outside_view(
        &mut self,
        scan: &LaserScan,
        pose: &Pose,
        now_ns: u64,
        memory_ns: u64,
        keep_m: f64,
    ) -> Vec<[f64; 2]> {
        let (fov_lo, fov_hi) = scan.field_of_view_rad();
        let range_max = scan.range_max_m as f64;
        let mut outside = Vec::new();
        self.retain_recent(pose, now_ns, memory_ns, keep_m, |seen| {
            let in_view = (fov_lo..=fov_hi).contains(&seen.bearing_rad) && seen.range_m <= range_max;
            if !in_view {
                outside.push(seen.robot_m);
            }
            !in_view
        });
        self.remember(scan, pose, now_ns, keep_m);
        outside
    }

    /// Keeps the points seen within `memory_ns`, within `keep_m` of the robot
    /// and for which `keep` holds.
    fn retain_recent(
        &mut self,
        pose: &Pose,
        now_ns: u64,
        memory_ns: u64,
        keep_m: f64,
        mut keep: impl FnMut(&Seen) -> bool,
    ) {
        let (s, c) = pose.theta_rad.sin_cos();
        self.cells.retain(|_, (p, stamp)| {
            if now_ns.saturating_sub(*stamp) > memory_ns {
                return false;
            }
            let (dx, dy) = (p[0] - pose.x_m, p[1] - pose.y_m);
            let range_m = (dx * dx + dy * dy).sqrt();
            if range_m > keep_m {
                return false;
            }
            let robot_m = [c * dx + s * dy, -s * dx + c * dy];
            keep(&Seen { robot_m, range_m, bearing_rad: robot_m[1].atan2(robot_m[0]) })
        });
    }

    /// Stores the returns of `scan` taken at `pose` within `max_range_m`, seen at `now_ns`.
    fn remember(&mut self, scan: &LaserScan, pose: &Pose, now_ns: u64, max_range_m: f64) {
        for (bearing, r) in scan.returns().filter(|&(_, r)| r <= max_range_m) {
            let a = pose.theta_rad + bearing;
            let p = [pose.x_m + r * a.cos(), pose.y_m + r * a.sin()];
            if !(p[0].is_finite() && p[1].is_finite()) {
                continue;
            }
            let key = ((p[0] / CELL_M).floor() as i32, (p[1] / CELL_M).floor() as i32);
            self.cells.insert(key, (p, now_ns));
        }
    }

    /// The remembered points, map frame.
    pub fn points(&self) -> Vec<[f64; 2]> {
        self.cells.values().map(|(p, _)| *p).collect()
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    pub fn clear(&mut self) {
        self.cells.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sm::motion_scene::Scene;

    /// The memory of the tests of ND's reading, 4 s.
    const MEMORY_NS: u64 = 4_000_000_000;

    /// A scan with one return at `bearing` (robot frame) and `range`.
    fn scan_with(bearing: f64, range: f32) -> LaserScan {
        let mut scan = LaserScan::default();
        let i = ((bearing - scan.angle_rad(0)) / scan.angle_increment_rad as f64).round() as usize;
        scan.ranges_m[i] = range;
        scan.valid_beams = 1;
        scan
    }

    #[test]
    fn a_return_turned_away_from_is_remembered_behind_the_robot() {
        let mut memory = ObstacleMemory::default();
        // An obstacle 1 m ahead of a robot at the origin facing +x.
        assert!(memory
            .update_outside_view(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0, MEMORY_NS, 3.0)
            .is_empty());
        // Turned round (facing -x), nothing in view: the obstacle is 1 m behind.
        let behind = memory.update_outside_view(
            &LaserScan::default(),
            &Pose::new(0.0, 0.0, std::f64::consts::PI),
            1_000_000_000,
            MEMORY_NS,
            3.0,
        );
        assert_eq!(behind.len(), 1);
        assert!((behind[0][0] + 1.0).abs() < 0.01 && behind[0][1].abs() < 0.01, "{behind:?}");
    }

    #[test]
    fn old_far_and_in_view_points_are_forgotten() {
        let back = Pose::new(0.0, 0.0, std::f64::consts::PI);
        let mut memory = ObstacleMemory::default();
        memory.update_outside_view(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0, MEMORY_NS, 3.0);
        assert!(
            memory.update_outside_view(&LaserScan::default(), &back, 5_000_000_000, MEMORY_NS, 3.0).is_empty(),
            "older than 4 s"
        );

        memory.update_outside_view(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0, MEMORY_NS, 3.0);
        assert!(
            memory
                .update_outside_view(
                    &LaserScan::default(),
                    &Pose::new(-2.5, 0.0, std::f64::consts::PI),
                    1,
                    MEMORY_NS,
                    3.0
                )
                .is_empty(),
            "3.5 m away"
        );

        memory.update_outside_view(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0, MEMORY_NS, 3.0);
        // Facing it again with no return there: the laser sees it is gone.
        assert!(memory
            .update_outside_view(&LaserScan::default(), &Pose::new(0.0, 0.0, 0.0), 1, MEMORY_NS, 3.0)
            .is_empty());
        assert!(memory.update_outside_view(&LaserScan::default(), &back, 2, MEMORY_NS, 3.0).is_empty());
        assert!(memory.is_empty());
    }

    #[test]
    fn a_zero_memory_remembers_nothing() {
        let mut memory = ObstacleMemory::default();
        memory.update_outside_view(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0, 0, 3.0);
        assert!(memory
            .update_outside_view(&LaserScan::default(), &Pose::new(0.0, 0.0, std::f64::consts::PI), 1, 0, 3.0)
            .is_empty());
        assert!(memory.is_empty());
    }

    #[test]
    fn remembers_obstacles_just_out_of_view_for_a_while() {
        let scene = Scene::default().disc(2.0, 0.0, 0.2);
        let mut memory = ObstacleMemory::default();
        let ahead = Pose::new(0.0, 0.0, 0.0);
        memory.update(&scene.scan(&ahead, 0), &ahead, 0, 1_500_000_000, 9.0);
        let seen = memory.len();
        assert!(seen > 5);
        // Turned away: the post is behind, out of the field of view, and still remembered.
        let away = Pose::new(0.0, 0.0, std::f64::consts::PI);
        memory.update(&scene.scan(&away, 1_000_000_000), &away, 1_000_000_000, 1_500_000_000, 9.0);
        assert_eq!(memory.len(), seen);
        memory.update(&scene.scan(&away, 2_000_000_000), &away, 2_000_000_000, 1_500_000_000, 9.0);
        assert_eq!(memory.len(), 0, "forgotten after memory_s");
        // In view again, then gone: the beams see through where it was.
        memory.update(&scene.scan(&ahead, 3_000_000_000), &ahead, 3_000_000_000, 1_500_000_000, 9.0);
        assert!(memory.len() > 5);
        memory.update(&Scene::default().scan(&ahead, 3_100_000_000), &ahead, 3_100_000_000, 1_500_000_000, 9.0);
        assert_eq!(memory.len(), 0, "a point the scan sees through is dropped");
    }
}
