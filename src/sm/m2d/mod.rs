//! `m2d`: the global path planner over the known map.
//!
//! At creation it builds an occupancy grid of the map's walls inflated by the
//! robot radius plus `margin_m` (the map is static, so once). Each run — on
//! request: by the executive when it sets a new goal, by a motion generator
//! whose path broke — plans from the current `pose` to the `goal` with A*
//! (8-connected) and shortens the path by line of sight, then publishes
//! `waypoints` (first point the robot's position, last the goal) with a new
//! `plan_id` and the goal's `goal_id`.
//!
//! A start inside the inflated zone (the robot close to a wall) is moved to
//! the nearest free cell within `snap_radius_m`; so is a goal, provided the
//! goal itself is at least the robot radius from every wall. Otherwise, or
//! when the free space does not connect them, the status is
//! [`Waypoints::STATUS_NO_PATH`] with no points. Obstacles absent from the
//! map are ignored: avoiding them is the motion generator's job.

use std::sync::Arc;

use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{Goal, PoseEstimate, Waypoints};
use crate::error::{Error, Result};
use crate::map::Map;
pub mod grid;

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: crate::sm::wiring::Wiring = crate::sm::wiring::Wiring {
    reads: &[<Goal as Datum>::NAME, <PoseEstimate as Datum>::NAME],
    writes: &[<Waypoints as Datum>::NAME],
};

use crate::sm::{parse_params, FunctionEnv};
use grid::{AStar, OccupancyGrid};

const NAME: &str = "m2d";

/// Parameters of `m2d` (`[parameters.m2d]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct M2dParams {
    /// Grid cell size, metres.
    pub resolution_m: f64,
    /// Clearance kept beyond the robot radius when inflating walls, metres.
    pub margin_m: f64,
    /// How far a blocked start or goal may be moved to the nearest free cell, metres.
    pub snap_radius_m: f64,
}

impl Default for M2dParams {
    fn default() -> Self {
        Self { resolution_m: 0.1, margin_m: 0.1, snap_radius_m: 0.5 }
    }
}

/// The planner's state: the grid, the search buffers, the map (for the
/// goal's clearance) and the plan counter.
pub struct Planner {
    map: Arc<Map>,
    grid: OccupancyGrid,
    astar: AStar,
    robot_radius_m: f64,
    snap_radius_m: f64,
}

impl Planner {
    pub fn new(map: Arc<Map>, robot_radius_m: f64, params: &M2dParams) -> Self {
        let grid =
            OccupancyGrid::from_walls(&map.walls, map.bounds_m, params.resolution_m, robot_radius_m + params.margin_m);
        Self { map, grid, astar: AStar::new(), robot_radius_m, snap_radius_m: params.snap_radius_m }
    }

    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// A shortened path from `start` to `goal` (both included), or `None`.
    pub fn plan(&mut self, start: [f64; 2], goal: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        if !start.iter().chain(goal.iter()).all(|v| v.is_finite()) {
            return None;
        }
        if self.map.clearance_m(goal[0], goal[1]) < self.robot_radius_m {
            return None;
        }
        let s = self.grid.nearest_free(start, self.snap_radius_m)?;
        let t = self.grid.nearest_free(goal, self.snap_radius_m)?;
        let cells = self.astar.plan_cells(&self.grid, s, t)?;
        let centres: Vec<[f64; 2]> = cells.iter().map(|&(i, j)| self.grid.centre(i, j)).collect();
        // The exact start and goal replace their cells' centres when they lie in
        // free cells; a snapped one keeps the free cell it was moved to.
        let mut inner: &[[f64; 2]] = &centres;
        if self.grid.is_free_at(start) && !inner.is_empty() {
            inner = &inner[1..];
        }
        if self.grid.is_free_at(goal) && !inner.is_empty() {
            inner = &inner[..inner.len() - 1];
        }
        let mut points = Vec::with_capacity(inner.len() + 2);
        points.push(start);
        points.extend_from_slice(inner);
        points.push(goal);
        let mut path = self.grid.shorten(&points);
        path.dedup_by(|a, b| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9);
        Some(path)
    }
}

/// The `m2d` sm function.
pub struct M2d {
    planner: Planner,
    plan_id: u32,
}

/// Creates `m2d`; builds the inflated grid of the map.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    Ok(Box::new(build(params, env)?))
}

fn build(params: &toml::Table, env: &mut FunctionEnv) -> Result<M2d> {
    let p: M2dParams = parse_params(NAME, params)?;
    for (key, v, min) in
        [("resolution_m", p.resolution_m, 0.01), ("margin_m", p.margin_m, 0.0), ("snap_radius_m", p.snap_radius_m, 0.0)]
    {
        if !(v.is_finite() && v >= min) {
            return Err(Error::invalid(format!(
                "parameters of \"{NAME}\": key '{key}': expected a number >= {min}, found {v}"
            )));
        }
    }
    let b = env.map.bounds_m;
    let cells = ((b[2] - b[0]) / p.resolution_m).abs() * ((b[3] - b[1]) / p.resolution_m).abs();
    if !cells.is_finite() || cells > 5e7 {
        return Err(Error::invalid(format!(
            "parameters of \"{NAME}\": key 'resolution_m': {} m gives {cells:.0} cells over the map bounds {b:?}; too many",
            p.resolution_m
        )));
    }
    Ok(M2d { planner: Planner::new(env.map.clone(), env.robot.radius_m, &p), plan_id: 0 })
}

impl SmFunction for M2d {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let (Some(goal), Some(pose)) = (io.latest::<Goal>(), io.latest::<PoseEstimate>()) else { return Ok(()) };
        let start = [pose.pose.x_m, pose.pose.y_m];
        if !start.iter().all(|v| v.is_finite()) {
            return Err(Error::actor(NAME, format!("cannot plan from a non-finite pose {:?}", pose.pose)));
        }
        self.plan_id = self.plan_id.wrapping_add(1);
        let now = io.now_ns();
        let mut w = match self.planner.plan(start, [goal.x_m, goal.y_m]) {
            Some(path) => Waypoints::from_points(now, self.plan_id, &path),
            None => Waypoints {
                stamp_ns: now,
                plan_id: self.plan_id,
                status: Waypoints::STATUS_NO_PATH,
                ..Default::default()
            },
        };
        w.goal_id = goal.goal_id;
        io.publish(w);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::device::{Devices, RobotSpec};
    use crate::map::Segment;
    use crate::rng::Rng;

    fn rect(walls: &mut Vec<Segment>, x0: f64, y0: f64, x1: f64, y1: f64) {
        walls.push(Segment::new([x0, y0], [x1, y0]));
        walls.push(Segment::new([x1, y0], [x1, y1]));
        walls.push(Segment::new([x1, y1], [x0, y1]));
        walls.push(Segment::new([x0, y1], [x0, y0]));
    }

    /// A 40 m × 30 m hall: outer walls, two rows of offices with doors off a
    /// central corridor, and mapped furniture in the open half; ~600 segments.
    fn hall() -> Map {
        let mut walls = Vec::new();
        rect(&mut walls, 0.0, 0.0, 40.0, 30.0);
        // Offices along y in [0, 8] and [22, 30] for x in [0, 20]: 4 m wide, doors 1 m.
        for k in 0..5 {
            let x = 4.0 * k as f64;
            for (y0, y1, door_y) in [(0.0, 8.0, 8.0), (22.0, 30.0, 22.0)] {
                walls.push(Segment::new([x + 4.0, y0], [x + 4.0, y1]));
                walls.push(Segment::new([x, door_y], [x + 1.5, door_y]));
                walls.push(Segment::new([x + 2.5, door_y], [x + 4.0, door_y]));
            }
        }
        // Furniture in x in [22, 39]: 0.6 m boxes on a jittered lattice, each of 4 segments.
        let mut rng = Rng::new(42, 0);
        while walls.len() < 600 {
            let (cx, cy) = (rng.range(22.5, 39.0), rng.range(1.0, 29.0));
            if (cy - 15.0).abs() < 1.5 {
                continue; // keep a passage along y = 15
            }
            rect(&mut walls, cx - 0.3, cy - 0.3, cx + 0.3, cy + 0.3);
        }
        Map { walls, bounds_m: [0.0, 0.0, 40.0, 30.0], ..Default::default() }
    }

    fn env(map: Map) -> FunctionEnv {
        FunctionEnv { map: Arc::new(map), robot: RobotSpec::default(), devices: Devices::default(), seed: 0 }
    }

    fn check_path(planner: &Planner, map: &Map, path: &[[f64; 2]], start: [f64; 2], goal: [f64; 2]) {
        assert_eq!(path[0], start);
        assert_eq!(*path.last().unwrap(), goal);
        for w in path.windows(2) {
            // Sample each leg: never closer to a wall than the robot radius.
            let n = 1 + ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / 0.02) as usize;
            for k in 0..=n {
                let t = k as f64 / n as f64;
                let (x, y) = (w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1]));
                assert!(map.clearance_m(x, y) >= 0.3, "({x:.2}, {y:.2}) too close to a wall");
            }
        }
        let _ = planner;
    }

    #[test]
    fn plans_across_a_40_by_30_hall_from_an_office_to_the_far_corner() {
        let map = hall();
        assert!(map.walls.len() >= 600);
        let mut planner = Planner::new(Arc::new(map.clone()), 0.3, &M2dParams::default());
        let (start, goal) = ([2.0, 2.0], [38.5, 28.5]);
        let path = planner.plan(start, goal).expect("a path exists");
        // A plan is a function of the map, start and goal: planning again gives the same path.
        // (Planning time is measured by `robel bench route-distance`, not here.)
        assert_eq!(planner.plan(start, goal).as_deref(), Some(path.as_slice()));
        check_path(&planner, &map, &path, start, goal);
        // Out of the office through its door (x in [0, 4], y = 8).
        assert!(path.iter().any(|p| p[0] > 1.4 && p[0] < 2.6 && (p[1] - 8.0).abs() < 0.5), "{path:?}");
        let len: f64 = path.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
        let straight = (goal[0] - start[0]).hypot(goal[1] - start[1]);
        assert!(len >= straight && len < 1.3 * straight, "{len} vs {straight}");
        assert!(path.len() < 30);
    }

    #[test]
    fn publishes_waypoints_with_plan_and_goal_ids_and_no_path_when_unreachable() {
        let mut walls = Vec::new();
        rect(&mut walls, 0.0, 0.0, 10.0, 10.0);
        rect(&mut walls, 6.0, 6.0, 9.0, 9.0); // a closed room
        let mut f =
            build(&toml::Table::new(), &mut env(Map { walls, bounds_m: [0.0, 0.0, 10.0, 10.0], ..Default::default() }))
                .unwrap();
        let mut io = MemoryIo::new();
        // Nothing known yet: nothing published.
        io.step(&mut f, 1).unwrap();
        assert!(io.published::<Waypoints>().is_none());
        io.put(PoseEstimate { pose: crate::data::Pose::new(1.0, 1.0, 0.0), ..Default::default() });
        io.put(Goal { goal_id: 7, x_m: 5.0, y_m: 9.0, tolerance_m: 0.2, ..Default::default() });
        io.step(&mut f, 2).unwrap();
        let w = io.published::<Waypoints>().unwrap();
        assert_eq!((w.status, w.goal_id, w.plan_id, w.stamp_ns), (Waypoints::STATUS_OK, 7, 1, 2));
        assert_eq!(w.as_slice(), &[[1.0, 1.0], [5.0, 9.0]]);
        // Inside the closed room: unreachable.
        io.put(Goal { goal_id: 8, x_m: 7.5, y_m: 7.5, tolerance_m: 0.2, ..Default::default() });
        io.step(&mut f, 3).unwrap();
        let w = io.published::<Waypoints>().unwrap();
        assert_eq!((w.status, w.goal_id, w.plan_id, w.len), (Waypoints::STATUS_NO_PATH, 8, 2, 0));
        // On a wall, outside the map, NaN: no path, no panic.
        for (x, y) in [(5.0, 0.0), (50.0, 5.0), (f64::NAN, 1.0)] {
            io.put(Goal { goal_id: 9, x_m: x, y_m: y, ..Default::default() });
            io.step(&mut f, 4).unwrap();
            assert_eq!(io.published::<Waypoints>().unwrap().status, Waypoints::STATUS_NO_PATH);
        }
        // A NaN pose is an error naming the function.
        io.put(PoseEstimate { pose: crate::data::Pose::new(f64::NAN, 1.0, 0.0), ..Default::default() });
        let e = io.step(&mut f, 5).unwrap_err().to_string();
        assert!(e.contains("m2d"), "{e}");
    }

    #[test]
    fn a_start_close_to_a_wall_is_snapped_out() {
        let mut walls = Vec::new();
        rect(&mut walls, 0.0, 0.0, 10.0, 4.0);
        let map = Map { walls, bounds_m: [0.0, 0.0, 10.0, 4.0], ..Default::default() };
        let mut planner = Planner::new(Arc::new(map), 0.3, &M2dParams::default());
        let path = planner.plan([1.0, 0.32], [9.0, 2.0]).unwrap();
        assert_eq!(path[0], [1.0, 0.32]);
        assert!(path.len() >= 3 && planner.grid().is_free_at(path[1]), "{path:?}");
    }

    #[test]
    fn an_unknown_parameter_is_named() {
        let params: toml::Table = toml::from_str("resolution = 0.2").unwrap();
        let e = create(&params, &mut env(Map::default())).err().unwrap().to_string();
        assert!(e.contains("m2d") && e.contains("resolution"), "{e}");
        let params: toml::Table = toml::from_str("resolution_m = 0.0").unwrap();
        let e = create(&params, &mut env(Map::default())).err().unwrap().to_string();
        assert!(e.contains("resolution_m"), "{e}");
    }
}
