//! The distance to the goal through the map's free space: a wavefront
//! (Dijkstra over an 8-connected occupancy grid of the known walls, inflated
//! by the robot's radius) computed once per goal, then read at any point in
//! constant time. Progress is measured with it, so a route that first leads
//! away from the goal (out of an office, along a corridor) is progress, and
//! a robot pressed against a wall that separates it from the goal is not.
//!
//! Where the field says nothing (the point is outside the grid, more than
//! [`SNAP_M`] from a free cell, or the goal is walled off in the map) the
//! straight-line distance is used instead.
//!
//! ```
//! use robel::map::{Map, Segment};
//! use robel::supervisor::GoalDistanceField;
//! // A wall at x = 5 from y = 0 to y = 8 in a 10 m × 10 m map: the way round is by y = 8.
//! let map = Map { walls: vec![Segment::new([5.0, 0.0], [5.0, 8.0])], bounds_m: [0.0, 0.0, 10.0, 10.0], ..Map::default() };
//! let field = GoalDistanceField::new(&map, 0.3, [9.0, 1.0]);
//! let d = field.distance_m([1.0, 1.0]);
//! assert!(d > 16.0 && d < 19.0, "up past the wall's end (y = 8.3) and down again, 8-connected: {d}");
//! ```

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;

use crate::map::Map;
use crate::sm::m2d::grid::OccupancyGrid;

/// Cell size of the wavefront, metres.
pub const RESOLUTION_M: f64 = 0.1;
/// A point in a blocked cell (the estimate touching a wall) reads the
/// nearest free cell within this distance, metres.
pub const SNAP_M: f64 = 0.5;

/// Distances to one goal through the free space of a map.
#[derive(Debug, Clone)]
pub struct GoalDistanceField {
    grid: Arc<OccupancyGrid>,
    /// Metres from each cell's centre to the goal; infinite when unreachable.
    distance_m: Vec<f32>,
    goal: [f64; 2],
    /// Whether the goal's cell (or a free cell near it) seeded the wavefront.
    seeded: bool,
}

impl GoalDistanceField {
    /// The wavefront from `goal` over `map`'s walls inflated by `robot_radius_m`.
    pub fn new(map: &Map, robot_radius_m: f64, goal: [f64; 2]) -> Self {
        Self::on_grid(Arc::new(Self::grid(map, robot_radius_m)), goal)
    }

    /// The grid the wavefronts of a map spread over: built once per map and robot, shared by every goal.
    pub fn grid(map: &Map, robot_radius_m: f64) -> OccupancyGrid {
        OccupancyGrid::from_walls(&map.walls, map.bounds_m, RESOLUTION_M, robot_radius_m.max(0.0))
    }

    /// The wavefront from `goal` over a grid made by [`GoalDistanceField::grid`].
    pub fn on_grid(grid: Arc<OccupancyGrid>, goal: [f64; 2]) -> Self {
        let mut field =
            Self { distance_m: vec![f32::INFINITY; grid.width() * grid.height()], grid, goal, seeded: false };
        field.spread();
        field
    }

    fn spread(&mut self) {
        let w = self.grid.width();
        let Some((gi, gj)) = self.grid.nearest_free(self.goal, SNAP_M) else { return };
        let centre = self.grid.centre(gi, gj);
        let start = gj * w + gi;
        self.distance_m[start] = (centre[0] - self.goal[0]).hypot(centre[1] - self.goal[1]) as f32;
        self.seeded = true;
        let r = RESOLUTION_M as f32;
        let diagonal = r * std::f32::consts::SQRT_2;
        // (di, dj, cost); a diagonal move needs both orthogonal neighbours free (no corner cutting)
        let moves: [(i64, i64, f32); 8] = [
            (1, 0, r),
            (-1, 0, r),
            (0, 1, r),
            (0, -1, r),
            (1, 1, diagonal),
            (1, -1, diagonal),
            (-1, 1, diagonal),
            (-1, -1, diagonal),
        ];
        let mut heap = BinaryHeap::new();
        heap.push(Reverse(((self.distance_m[start].to_bits() as u64) << 32) | start as u64));
        while let Some(Reverse(key)) = heap.pop() {
            let c = (key & 0xFFFF_FFFF) as usize;
            let d = f32::from_bits((key >> 32) as u32);
            if d > self.distance_m[c] {
                continue; // a stale entry
            }
            let (i, j) = ((c % w) as i64, (c / w) as i64);
            for (di, dj, cost) in moves {
                let (ni, nj) = (i + di, j + dj);
                if !self.grid.is_free(ni, nj)
                    || (di != 0 && dj != 0 && !(self.grid.is_free(i + di, j) && self.grid.is_free(i, j + dj)))
                {
                    continue;
                }
                let n = nj as usize * w + ni as usize;
                let nd = d + cost;
                if nd < self.distance_m[n] {
                    self.distance_m[n] = nd;
                    heap.push(Reverse(((nd.to_bits() as u64) << 32) | n as u64));
                }
            }
        }
    }

    /// The goal this field leads to.
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// The distance from `p` to the goal through free space, metres, or
    /// None where the field says nothing (see the module's docs).
    pub fn route_distance_m(&self, p: [f64; 2]) -> Option<f64> {
        if !(self.seeded && p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let (i, j) = match self.grid.cell(p[0], p[1]) {
            Some((i, j)) if self.grid.is_free(i as i64, j as i64) => (i, j),
            _ => self.grid.nearest_free(p, SNAP_M)?,
        };
        let d = self.distance_m[j * self.grid.width() + i];
        let centre = self.grid.centre(i, j);
        d.is_finite().then(|| d as f64 + (centre[0] - p[0]).hypot(centre[1] - p[1]))
    }

    /// The distance from `p` to the goal through free space where the field
    /// knows it, else in a straight line, metres.
    pub fn distance_m(&self, p: [f64; 2]) -> f64 {
        self.route_distance_m(p).unwrap_or_else(|| (p[0] - self.goal[0]).hypot(p[1] - self.goal[1]))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::map::Segment;

    /// Two rooms side by side (x 0–10 and 10–20, y 0–10), joined by a 1 m door at y 8.5–9.5.
    pub(crate) fn two_rooms() -> Map {
        let walls = vec![
            Segment::new([0.0, 0.0], [20.0, 0.0]),
            Segment::new([20.0, 0.0], [20.0, 10.0]),
            Segment::new([20.0, 10.0], [0.0, 10.0]),
            Segment::new([0.0, 10.0], [0.0, 0.0]),
            Segment::new([10.0, 0.0], [10.0, 8.5]),
            Segment::new([10.0, 9.5], [10.0, 10.0]),
        ];
        Map { walls, bounds_m: [0.0, 0.0, 20.0, 10.0], ..Map::default() }
    }

    #[test]
    fn leaving_a_room_towards_its_door_is_progress() {
        let field = GoalDistanceField::new(&two_rooms(), 0.3, [12.0, 1.0]);
        // in the left room, 2 m from the goal in a straight line but behind the wall
        let behind = field.distance_m([8.0, 1.0]);
        let nearer_the_door = field.distance_m([8.0, 5.0]);
        let in_the_door = field.distance_m([10.0, 9.0]);
        assert!(behind > 15.0, "round by the door: {behind}");
        assert!(nearer_the_door < behind - 3.0, "moving away from the goal, towards the door: {nearer_the_door}");
        assert!(in_the_door < nearer_the_door, "{in_the_door}");
        // straight lines agree with the field in the goal's own room (within the grid's octile error)
        let open = field.distance_m([18.0, 1.0]);
        assert!((open - 6.0).abs() < 0.3, "{open}");
    }

    #[test]
    fn where_the_field_says_nothing_the_straight_line_is_used() {
        let map = two_rooms();
        let field = GoalDistanceField::new(&map, 0.3, [12.0, 1.0]);
        assert_eq!(field.route_distance_m([-50.0, 5.0]), None, "outside the map");
        assert_eq!(field.distance_m([-50.0, 5.0]), (62.0f64).hypot(4.0));
        // a point touching a wall reads the free cell next to it
        assert!(field.route_distance_m([10.2, 5.0]).is_some());
        // a goal walled off (the door closed) leaves the other room without a route
        let mut closed = map.clone();
        closed.walls.push(Segment::new([10.0, 8.5], [10.0, 9.5]));
        let field = GoalDistanceField::new(&closed, 0.3, [12.0, 1.0]);
        assert_eq!(field.route_distance_m([8.0, 1.0]), None);
        assert_eq!(field.distance_m([8.0, 1.0]), 4.0);
        assert!(field.route_distance_m([15.0, 5.0]).is_some());
    }
}
