//! The topological graph over cells.

use super::Cell;

/// An undirected edge between two cells (indices into `Topology::cells`),
/// with an estimated transition length (metres, centre to centre) and an
/// ease in (0, 1] (1 = easy; the route cost divides the length by it).
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    pub a: usize,
    pub b: usize,
    pub length_m: f64,
    pub ease: f64,
}

/// Cells and the edges between them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Topology {
    pub cells: Vec<Cell>,
    pub edges: Vec<Edge>,
}

impl Topology {
    /// The index of the cell with this name.
    pub fn cell_index(&self, name: &str) -> Option<usize> {
        self.cells.iter().position(|c| c.name == name)
    }

    /// The index of the cell containing a point.
    pub fn cell_index_at(&self, x: f64, y: f64) -> Option<usize> {
        self.cells.iter().position(|c| c.contains(x, y))
    }
}
