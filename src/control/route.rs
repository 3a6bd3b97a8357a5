//! The topological route (paper section 3.3.1): the cheapest path in the
//! cell graph from the cell of the current pose to the goal's cell, with
//! edge cost `length_m / ease`. It gives the colour sequence σ_r of the
//! traversed cells (both ends included) and the length l_r (sum of the edges'
//! `length_m`).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use ordered_float::OrderedFloat;

use crate::map::{CellColour, Map, Topology};
use crate::{Error, Result};

/// A route through the topological graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Cell indices, from the start cell to the goal cell.
    pub cells: Vec<usize>,
    /// σ_r: the colours of `cells`.
    pub colours: Vec<CellColour>,
    /// l_r: the route's length, metres.
    pub length_m: f64,
}

impl Route {
    /// A route given directly by its colours and length (e.g. from a test or a log).
    pub fn from_colours(colours: Vec<CellColour>, length_m: f64) -> Self {
        Self { cells: Vec::new(), colours, length_m }
    }

    /// The cheapest route from cell `from` to cell `to`; `None` when the goal's
    /// cell is not connected to the start. A bad edge (unknown cell, length not
    /// finite or negative, ease outside (0, 1]) is an error naming it.
    pub fn plan(topology: &Topology, from: usize, to: usize) -> Result<Option<Route>> {
        let n = topology.cells.len();
        for (name, c) in [("start", from), ("goal", to)] {
            if c >= n {
                return Err(Error::invalid(format!("route: {name} cell {c} is not in the topology ({n} cells)")));
            }
        }
        let mut adjacency: Vec<Vec<(usize, f64, f64)>> = vec![Vec::new(); n];
        for (i, e) in topology.edges.iter().enumerate() {
            if e.a >= n || e.b >= n {
                return Err(Error::invalid(format!("topology edge {i}: cell {} or {} does not exist", e.a, e.b)));
            }
            if !(e.length_m.is_finite() && e.length_m >= 0.0 && e.ease > 0.0 && e.ease <= 1.0) {
                return Err(Error::invalid(format!(
                    "topology edge {i} ({} - {}): needs length_m >= 0 and 0 < ease <= 1, found {} and {}",
                    topology.cells[e.a].name, topology.cells[e.b].name, e.length_m, e.ease
                )));
            }
            adjacency[e.a].push((e.b, e.length_m / e.ease, e.length_m));
            adjacency[e.b].push((e.a, e.length_m / e.ease, e.length_m));
        }
        let mut cost = vec![f64::INFINITY; n];
        let mut parent: Vec<Option<(usize, f64)>> = vec![None; n];
        let mut heap = BinaryHeap::new();
        cost[from] = 0.0;
        heap.push(Reverse((OrderedFloat(0.0), from)));
        while let Some(Reverse((OrderedFloat(c), u))) = heap.pop() {
            if c > cost[u] {
                continue;
            }
            if u == to {
                break;
            }
            for &(v, w, len) in &adjacency[u] {
                if c + w < cost[v] {
                    cost[v] = c + w;
                    parent[v] = Some((u, len));
                    heap.push(Reverse((OrderedFloat(c + w), v)));
                }
            }
        }
        if !cost[to].is_finite() {
            return Ok(None);
        }
        let (mut cells, mut length_m, mut at) = (vec![to], 0.0, to);
        while let Some((p, len)) = parent[at] {
            cells.push(p);
            length_m += len;
            at = p;
        }
        cells.reverse();
        let colours = cells.iter().map(|&c| topology.cells[c].colour).collect();
        Ok(Some(Route { cells, colours, length_m }))
    }

    /// The route from the cell containing `(x, y)` to the cell containing the
    /// goal `(gx, gy)`; an error when either point is outside every cell.
    pub fn between_points(map: &Map, (x, y): (f64, f64), (gx, gy): (f64, f64)) -> Result<Option<Route>> {
        let from = map
            .topology
            .cell_index_at(x, y)
            .ok_or_else(|| Error::invalid(format!("route: position ({x:.2}, {y:.2}) is in no topological cell")))?;
        let to = map
            .topology
            .cell_index_at(gx, gy)
            .ok_or_else(|| Error::invalid(format!("route: goal ({gx:.2}, {gy:.2}) is in no topological cell")))?;
        Route::plan(&map.topology, from, to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Cell, Edge};

    fn square(name: &str, colour: CellColour, x: f64) -> Cell {
        Cell { name: name.into(), colour, polygon: vec![[x, 0.0], [x + 1.0, 0.0], [x + 1.0, 1.0], [x, 1.0]] }
    }

    #[test]
    fn cheapest_route_divides_length_by_ease() {
        use CellColour::*;
        // a -(10, ease 0.2: cost 50)- d   and   a -(4)- b -(4)- c -(4)- d : cost 12
        let topology = Topology {
            cells: vec![
                square("a", OpenArea, 0.0),
                square("b", LargeDoor, 1.0),
                square("c", Corridor, 2.0),
                square("d", OpenArea, 3.0),
            ],
            edges: vec![
                Edge { a: 0, b: 3, length_m: 10.0, ease: 0.2 },
                Edge { a: 0, b: 1, length_m: 4.0, ease: 1.0 },
                Edge { a: 1, b: 2, length_m: 4.0, ease: 1.0 },
                Edge { a: 2, b: 3, length_m: 4.0, ease: 1.0 },
            ],
        };
        let r = Route::plan(&topology, 0, 3).unwrap().unwrap();
        assert_eq!(r.cells, vec![0, 1, 2, 3]);
        assert_eq!(r.colours, vec![OpenArea, LargeDoor, Corridor, OpenArea]);
        assert!((r.length_m - 12.0).abs() < 1e-12);
        let map = Map { topology: topology.clone(), ..Default::default() };
        assert_eq!(Route::between_points(&map, (0.5, 0.5), (3.5, 0.5)).unwrap().unwrap(), r);
        assert!(Route::between_points(&map, (9.0, 9.0), (3.5, 0.5))
            .unwrap_err()
            .to_string()
            .contains("no topological"));
        let same = Route::plan(&topology, 2, 2).unwrap().unwrap();
        assert_eq!((same.cells.clone(), same.length_m), (vec![2], 0.0));
        let mut cut = topology.clone();
        cut.edges.retain(|e| e.b != 3);
        assert_eq!(Route::plan(&cut, 0, 3).unwrap(), None);
        let mut bad = topology;
        bad.edges[1].ease = 0.0;
        assert!(Route::plan(&bad, 0, 3).unwrap_err().to_string().contains("topology edge 1"));
    }
}
