//! The robot's prior knowledge of its environment: the metric map (wall
//! segments known to the robot) and the topological graph (cells coloured by
//! navigation features, edges with lengths and ease).
//!
//! The simulator's world file contains a map plus what the robot does not
//! know (unmapped and moving obstacles); the sm functions and the controller
//! see only this module's [`Map`]. Geometry queries use parry2d.

mod cell;
mod segment;
mod topology;

pub use cell::{polygon_contains, Cell, CellColour};
pub use segment::{normalize_angle, Segment};
pub use topology::{Edge, Topology};

/// What the robot knows of the world before it moves.
#[derive(Debug, Clone, Default)]
pub struct Map {
    /// Walls and fixed furniture, as segments in the map frame.
    pub walls: Vec<Segment>,
    /// The topological graph: cells that partition the free space, and edges.
    pub topology: Topology,
    /// Axis-aligned bounds of the map: (min x, min y, max x, max y), metres.
    pub bounds_m: [f64; 4],
}

impl Map {
    /// The cell containing a point, if any.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<&Cell> {
        self.topology.cells.iter().find(|c| c.contains(x_m, y_m))
    }

    /// Distance from a point to the nearest known wall, in metres.
    pub fn clearance_m(&self, x_m: f64, y_m: f64) -> f64 {
        self.walls.iter().map(|w| w.distance_to(x_m, y_m)).fold(f64::INFINITY, f64::min)
    }
}
