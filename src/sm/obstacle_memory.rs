//! A short-term memory of laser returns for a reactive motion generator
//! whose laser sees only the front half-plane.
//!
//! Without it, whatever the robot turned away from a moment ago is "free":
//! a robot beside a row of obstacles turns toward a goal behind it, sees the
//! row, turns away from it, and the row is free again (ND's back-and-forth in
//! front of a row). The memory keeps returns in the map frame, one per
//! `CELL_M` grid cell, for `memory_s` and within `radius_m` of the robot, and
//! gives back those now outside the laser's field of view, in the robot
//! frame. Inside the field of view the current scan is authoritative: a
//! remembered point there is dropped (seen again, it is stored anew), so a
//! person who walked away is forgotten as soon as the laser looks there.
//!
//! Points are placed with the pose estimate, so they move with its
//! corrections; over a few seconds that error is small against the security
//! distance. Cells are kept in a `BTreeMap` so the output order, and with it
//! every run on the virtual clock, is deterministic.

use std::collections::BTreeMap;

use crate::data::{LaserScan, Pose, LASER_BEAMS};

/// Side of a memory cell, m: one remembered point per cell.
const CELL_M: f64 = 0.05;

/// A remembered return: where in the map frame, and when it was last seen.
#[derive(Debug, Clone, Copy)]
struct Remembered {
    point_m: [f64; 2],
    seen_ns: u64,
}

/// The memory (see the module docs).
#[derive(Debug, Clone)]
pub struct ObstacleMemory {
    memory_ns: u64,
    radius_m: f64,
    cells: BTreeMap<(i64, i64), Remembered>,
}

impl ObstacleMemory {
    /// Keeps returns for `memory_s` seconds within `radius_m` of the robot;
    /// `memory_s = 0` remembers nothing.
    pub fn new(memory_s: f64, radius_m: f64) -> Self {
        Self { memory_ns: (memory_s.max(0.0) * 1e9) as u64, radius_m, cells: BTreeMap::new() }
    }

    /// Whether anything is remembered at all.
    pub fn is_enabled(&self) -> bool {
        self.memory_ns > 0 && self.radius_m > 0.0
    }

    /// Forgets everything (a restart of the function).
    pub fn clear(&mut self) {
        self.cells.clear();
    }

    /// Number of remembered points.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Takes in `scan` seen from `pose` (map frame) at `now_ns` and returns the
    /// remembered points outside the scan's field of view, robot frame.
    pub fn update(&mut self, scan: &LaserScan, pose: &Pose, now_ns: u64) -> Vec<[f64; 2]> {
        if !self.is_enabled() {
            return Vec::new();
        }
        let (sin, cos) = pose.theta_rad.sin_cos();
        let to_robot = |p: [f64; 2]| {
            let (dx, dy) = (p[0] - pose.x_m, p[1] - pose.y_m);
            [cos * dx + sin * dy, -sin * dx + cos * dy]
        };
        let (fov_lo, fov_hi) = field_of_view(scan);
        let range_max = scan.range_max_m as f64;
        let (memory_ns, radius_m) = (self.memory_ns, self.radius_m);
        let mut behind = Vec::new();
        self.cells.retain(|_, r| {
            let q = to_robot(r.point_m);
            let (range, bearing) = (q[0].hypot(q[1]), q[1].atan2(q[0]));
            let in_view = (fov_lo..=fov_hi).contains(&bearing) && range <= range_max;
            let keep = now_ns.saturating_sub(r.seen_ns) <= memory_ns && range <= radius_m && !in_view;
            if keep {
                behind.push(q);
            }
            keep
        });
        for (bearing, range) in scan.returns() {
            if range > radius_m || !bearing.is_finite() {
                continue;
            }
            let (s, c) = (pose.theta_rad + bearing).sin_cos();
            let p = [pose.x_m + range * c, pose.y_m + range * s];
            let cell = ((p[0] / CELL_M).floor() as i64, (p[1] / CELL_M).floor() as i64);
            self.cells.insert(cell, Remembered { point_m: p, seen_ns: now_ns });
        }
        behind
    }
}

/// The bearings of the scan's first and last beams, lowest first.
fn field_of_view(scan: &LaserScan) -> (f64, f64) {
    let (a, b) = (scan.angle_rad(0), scan.angle_rad(LASER_BEAMS - 1));
    (a.min(b), a.max(b))
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut memory = ObstacleMemory::new(4.0, 3.0);
        // An obstacle 1 m ahead of a robot at the origin facing +x.
        assert!(memory.update(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0).is_empty());
        // Turned round (facing -x), nothing in view: the obstacle is 1 m behind.
        let behind = memory.update(&LaserScan::default(), &Pose::new(0.0, 0.0, std::f64::consts::PI), 1_000_000_000);
        assert_eq!(behind.len(), 1);
        assert!((behind[0][0] + 1.0).abs() < 0.01 && behind[0][1].abs() < 0.01, "{behind:?}");
    }

    #[test]
    fn old_far_and_in_view_points_are_forgotten() {
        let back = Pose::new(0.0, 0.0, std::f64::consts::PI);
        let mut memory = ObstacleMemory::new(4.0, 3.0);
        memory.update(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0);
        assert!(memory.update(&LaserScan::default(), &back, 5_000_000_000).is_empty(), "older than 4 s");

        memory.update(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0);
        assert!(
            memory.update(&LaserScan::default(), &Pose::new(-2.5, 0.0, std::f64::consts::PI), 1).is_empty(),
            "3.5 m away"
        );

        memory.update(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0);
        // Facing it again with no return there: the laser sees it is gone.
        assert!(memory.update(&LaserScan::default(), &Pose::new(0.0, 0.0, 0.0), 1).is_empty());
        assert!(memory.update(&LaserScan::default(), &back, 2).is_empty());
        assert!(memory.is_empty());
    }

    #[test]
    fn a_zero_memory_remembers_nothing() {
        let mut memory = ObstacleMemory::new(0.0, 3.0);
        memory.update(&scan_with(0.0, 1.0), &Pose::new(0.0, 0.0, 0.0), 0);
        assert!(memory.update(&LaserScan::default(), &Pose::new(0.0, 0.0, std::f64::consts::PI), 1).is_empty());
        assert!(memory.is_empty());
    }
}
