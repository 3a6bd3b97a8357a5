//! Grid path planning over the known map: an occupancy grid of the robot
//! centre's configuration space (walls inflated by the robot radius plus a
//! margin), A* over it with 8-connected moves, and line-of-sight path
//! shortening.
//!
//! The grid is built once from the map's wall segments (the map is static);
//! an [`AStar`] keeps its buffers between plans, so planning allocates only
//! the returned path. Obstacles absent from the map are not this module's
//! business (the motion generators avoid them).
//!
//! ```
//! use robel::map::Segment;
//! use robel::sm::m2d::grid::{AStar, OccupancyGrid};
//! let walls = [Segment::new([5.0, 0.0], [5.0, 8.0])];
//! let grid = OccupancyGrid::from_walls(&walls, [0.0, 0.0, 10.0, 10.0], 0.1, 0.4);
//! let mut astar = AStar::new();
//! let path = astar.plan(&grid, [1.0, 1.0], [9.0, 1.0]).unwrap();
//! let shortened = grid.shorten(&path);
//! // Around the wall's free end: past y = 8 + 0.4 of inflation.
//! assert!(shortened.len() >= 3 && shortened.iter().any(|p| p[1] > 8.3));
//! ```

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::map::Segment;

/// Blocked and free cells of the robot centre's configuration space.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    origin: [f64; 2],
    resolution_m: f64,
    width: usize,
    height: usize,
    blocked: Vec<bool>,
}

impl OccupancyGrid {
    /// A grid over `bounds_m` = (min x, min y, max x, max y) at `resolution_m`,
    /// where a cell is blocked when its centre lies within `inflation_m` of a
    /// wall or outside the bounds. The bounds are widened to hold every wall.
    pub fn from_walls(walls: &[Segment], bounds_m: [f64; 4], resolution_m: f64, inflation_m: f64) -> Self {
        let mut b = bounds_m;
        for w in walls {
            for p in [w.a, w.b] {
                b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
            }
        }
        let origin = [b[0] - resolution_m, b[1] - resolution_m];
        let width = (((b[2] - b[0]) / resolution_m).ceil() as usize + 2).max(1);
        let height = (((b[3] - b[1]) / resolution_m).ceil() as usize + 2).max(1);
        let mut grid = Self { origin, resolution_m, width, height, blocked: vec![false; width * height] };
        for w in walls {
            grid.block_near(w, inflation_m);
        }
        // The ring of padding cells outside the bounds is blocked, so a free
        // cell's neighbours are always inside the grid.
        for i in 0..width {
            grid.blocked[i] = true;
            grid.blocked[(height - 1) * width + i] = true;
        }
        for j in 0..height {
            grid.blocked[j * width] = true;
            grid.blocked[j * width + width - 1] = true;
        }
        grid
    }

    fn block_near(&mut self, w: &Segment, inflation_m: f64) {
        let lo = self.cell_unclamped(w.a[0].min(w.b[0]) - inflation_m, w.a[1].min(w.b[1]) - inflation_m);
        let hi = self.cell_unclamped(w.a[0].max(w.b[0]) + inflation_m, w.a[1].max(w.b[1]) + inflation_m);
        let (i0, j0) = (lo.0.max(0) as usize, lo.1.max(0) as usize);
        let (i1, j1) = ((hi.0.max(0) as usize).min(self.width - 1), (hi.1.max(0) as usize).min(self.height - 1));
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = self.centre(i, j);
                if w.distance_to(c[0], c[1]) <= inflation_m {
                    self.blocked[j * self.width + i] = true;
                }
            }
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    fn cell_unclamped(&self, x: f64, y: f64) -> (i64, i64) {
        (
            ((x - self.origin[0]) / self.resolution_m).floor() as i64,
            ((y - self.origin[1]) / self.resolution_m).floor() as i64,
        )
    }

    /// The cell (column, row) containing a point, if inside the grid.
    pub fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let (i, j) = self.cell_unclamped(x, y);
        (i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height)
            .then_some((i as usize, j as usize))
    }

    /// The centre of a cell, metres.
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [self.origin[0] + (i as f64 + 0.5) * self.resolution_m, self.origin[1] + (j as f64 + 0.5) * self.resolution_m]
    }

    /// Whether the cell is inside the grid and free.
    pub fn is_free(&self, i: i64, j: i64) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.width
            && (j as usize) < self.height
            && !self.blocked[j as usize * self.width + i as usize]
    }

    /// Whether the point is in a free cell.
    pub fn is_free_at(&self, p: [f64; 2]) -> bool {
        self.cell(p[0], p[1]).is_some_and(|(i, j)| self.is_free(i as i64, j as i64))
    }

    /// The free cell nearest to a point, within `max_m`.
    pub fn nearest_free(&self, p: [f64; 2], max_m: f64) -> Option<(usize, usize)> {
        let (ci, cj) = self.cell_unclamped(p[0], p[1]);
        let reach = (max_m / self.resolution_m).ceil() as i64;
        let mut best: Option<((usize, usize), f64)> = None;
        for j in cj - reach..=cj + reach {
            for i in ci - reach..=ci + reach {
                if self.is_free(i, j) {
                    let c = self.centre(i as usize, j as usize);
                    let d = (c[0] - p[0]).hypot(c[1] - p[1]);
                    if d <= max_m && best.is_none_or(|(_, bd)| d < bd) {
                        best = Some(((i as usize, j as usize), d));
                    }
                }
            }
        }
        best.map(|(c, _)| c)
    }

    /// Whether every cell the segment from `a` to `b` passes through is free
    /// (exact grid traversal, Amanatides & Woo).
    pub fn segment_free(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let r = self.resolution_m;
        let (ax, ay) = ((a[0] - self.origin[0]) / r, (a[1] - self.origin[1]) / r);
        let (bx, by) = ((b[0] - self.origin[0]) / r, (b[1] - self.origin[1]) / r);
        if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
            return false;
        }
        let (mut i, mut j) = (ax.floor() as i64, ay.floor() as i64);
        let (bi, bj) = (bx.floor() as i64, by.floor() as i64);
        let (dx, dy) = (bx - ax, by - ay);
        let (si, sj) = (if dx > 0.0 { 1 } else { -1 }, if dy > 0.0 { 1 } else { -1 });
        let t_delta = |d: f64| if d != 0.0 { 1.0 / d.abs() } else { f64::INFINITY };
        let t_first = |p: f64, cell: i64, d: f64| {
            if d > 0.0 {
                (cell as f64 + 1.0 - p) / d
            } else if d < 0.0 {
                (p - cell as f64) / -d
            } else {
                f64::INFINITY
            }
        };
        let (tdx, tdy) = (t_delta(dx), t_delta(dy));
        let (mut tmx, mut tmy) = (t_first(ax, i, dx), t_first(ay, j, dy));
        let steps = (bi - i).abs() + (bj - j).abs();
        if !self.is_free(i, j) {
            return false;
        }
        for _ in 0..steps {
            if tmx < tmy {
                tmx += tdx;
                i += si;
            } else {
                tmy += tdy;
                j += sj;
            }
            if !self.is_free(i, j) {
                return false;
            }
        }
        true
    }

    /// Shortens a path by line of sight: from each kept point, skips ahead to
    /// the last point still visible through free cells. The ends are kept.
    pub fn shorten(&self, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
        if path.len() <= 2 {
            return path.to_vec();
        }
        let mut out = vec![path[0]];
        let mut anchor = 0;
        for k in 1..path.len() - 1 {
            if !self.segment_free(path[anchor], path[k + 1]) {
                out.push(path[k]);
                anchor = k;
            }
        }
        out.push(path[path.len() - 1]);
        out
    }
}

/// A* search over an [`OccupancyGrid`], 8-connected (no corner cutting),
/// octile-distance heuristic. Buffers are reused between searches.
///
/// The open list is a binary heap of packed keys (f's bits above the cell
/// index: f ≥ 0, so the bits order as the values), and a closed mark per
/// cell skips stale entries.
#[derive(Debug, Default)]
pub struct AStar {
    g: Vec<f32>,
    parent: Vec<u32>,
    seen: Vec<u32>,
    closed: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<Reverse<u64>>,
    /// Nodes expanded by the last search.
    pub expanded: usize,
}

const NO_PARENT: u32 = u32::MAX;

impl AStar {
    pub fn new() -> Self {
        Self::default()
    }

    /// The cell-centre path from the start cell to the goal cell (both given
    /// as points), or `None` when either is blocked or no path exists.
    pub fn plan(&mut self, grid: &OccupancyGrid, start: [f64; 2], goal: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let s = grid.cell(start[0], start[1])?;
        let t = grid.cell(goal[0], goal[1])?;
        self.plan_cells(grid, s, t).map(|cells| cells.iter().map(|&(i, j)| grid.centre(i, j)).collect())
    }

    /// The cell path from `s` to `t`, both included.
    pub fn plan_cells(
        &mut self,
        grid: &OccupancyGrid,
        s: (usize, usize),
        t: (usize, usize),
    ) -> Option<Vec<(usize, usize)>> {
        let w = grid.width;
        let n = w * grid.height;
        if !grid.is_free(s.0 as i64, s.1 as i64) || !grid.is_free(t.0 as i64, t.1 as i64) {
            return None;
        }
        if self.seen.len() != n {
            self.g = vec![f32::INFINITY; n];
            self.parent = vec![NO_PARENT; n];
            self.seen = vec![0; n];
            self.closed = vec![0; n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.seen.iter_mut().for_each(|x| *x = 0);
            self.closed.iter_mut().for_each(|x| *x = 0);
            self.generation = 1;
        }
        let gen = self.generation;
        self.heap.clear();
        self.expanded = 0;
        let (ti, tj) = (t.0 as i64, t.1 as i64);
        let h = |c: usize| -> f32 {
            let (dx, dy) = (((c % w) as i64 - ti).abs() as f32, ((c / w) as i64 - tj).abs() as f32);
            dx.max(dy) + (std::f32::consts::SQRT_2 - 1.0) * dx.min(dy)
        };
        let key = |f: f32, c: usize| Reverse(((f.to_bits() as u64) << 32) | c as u64);
        let start = s.1 * w + s.0;
        let goal = t.1 * w + t.0;
        self.seen[start] = gen;
        self.g[start] = 0.0;
        self.parent[start] = NO_PARENT;
        self.heap.push(key(h(start), start));
        let wi = w as isize;
        // (offset, cost, the two orthogonal cells a diagonal move passes between).
        let moves: [(isize, f32, isize, isize); 8] = [
            (1, 1.0, 0, 0),
            (-1, 1.0, 0, 0),
            (wi, 1.0, 0, 0),
            (-wi, 1.0, 0, 0),
            (wi + 1, std::f32::consts::SQRT_2, 1, wi),
            (-wi + 1, std::f32::consts::SQRT_2, 1, -wi),
            (wi - 1, std::f32::consts::SQRT_2, -1, wi),
            (-wi - 1, std::f32::consts::SQRT_2, -1, -wi),
        ];
        let blocked = &grid.blocked;
        while let Some(Reverse(k)) = self.heap.pop() {
            let c = (k & 0xFFFF_FFFF) as usize;
            if self.closed[c] == gen {
                continue; // a stale entry
            }
            self.closed[c] = gen;
            self.expanded += 1;
            if c == goal {
                return Some(self.trace(w, goal as u32));
            }
            let gc = self.g[c];
            for &(off, cost, side_a, side_b) in &moves {
                // A free cell is never on the blocked border ring: its neighbours are in the grid.
                let nc = (c as isize + off) as usize;
                if blocked[nc]
                    || (side_a != 0
                        && (blocked[(c as isize + side_a) as usize] || blocked[(c as isize + side_b) as usize]))
                {
                    continue;
                }
                let ng = gc + cost;
                if self.seen[nc] != gen || ng < self.g[nc] {
                    self.seen[nc] = gen;
                    self.g[nc] = ng;
                    self.parent[nc] = c as u32;
                    self.heap.push(key(ng + h(nc), nc));
                }
            }
        }
        None
    }

    fn trace(&self, w: usize, goal: u32) -> Vec<(usize, usize)> {
        let mut cells = Vec::new();
        let mut c = goal;
        while c != NO_PARENT {
            cells.push((c as usize % w, c as usize / w));
            c = self.parent[c as usize];
        }
        cells.reverse();
        cells
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walls_box(w: f64, h: f64) -> Vec<Segment> {
        vec![
            Segment::new([0.0, 0.0], [w, 0.0]),
            Segment::new([w, 0.0], [w, h]),
            Segment::new([w, h], [0.0, h]),
            Segment::new([0.0, h], [0.0, 0.0]),
        ]
    }

    #[test]
    fn inflation_blocks_cells_near_walls_only() {
        let grid = OccupancyGrid::from_walls(&walls_box(4.0, 4.0), [0.0, 0.0, 4.0, 4.0], 0.1, 0.4);
        assert!(!grid.is_free_at([0.3, 2.0]) && !grid.is_free_at([2.0, 3.65]));
        assert!(grid.is_free_at([0.5, 2.0]) && grid.is_free_at([2.0, 2.0]));
        assert!(!grid.is_free_at([-5.0, 2.0]) && !grid.is_free_at([f64::NAN, 2.0]));
    }

    #[test]
    fn a_star_finds_the_optimal_length_in_open_space() {
        let grid = OccupancyGrid::from_walls(&walls_box(10.0, 10.0), [0.0, 0.0, 10.0, 10.0], 0.1, 0.3);
        let mut a = AStar::new();
        let path = a.plan(&grid, [1.05, 1.05], [8.05, 4.05]).unwrap();
        let len: f64 = path.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
        // Octile distance: 30 diagonal + 40 straight cells.
        assert!((len - (3.0 * std::f64::consts::SQRT_2 + 4.0)).abs() < 1e-6, "{len}");
        let short = grid.shorten(&path);
        assert_eq!(short.len(), 2);
    }

    #[test]
    fn a_wall_with_a_door_is_passed_through_the_door() {
        let mut walls = walls_box(10.0, 6.0);
        walls.push(Segment::new([5.0, 0.0], [5.0, 2.5]));
        walls.push(Segment::new([5.0, 3.5], [5.0, 6.0]));
        let grid = OccupancyGrid::from_walls(&walls, [0.0, 0.0, 10.0, 6.0], 0.1, 0.4);
        let mut a = AStar::new();
        let path = a.plan(&grid, [1.0, 1.0], [9.0, 1.0]).unwrap();
        assert!(path.iter().any(|p| (p[0] - 5.0).abs() < 0.06 && (p[1] - 3.0).abs() < 0.11));
        let short = grid.shorten(&path);
        assert!(short.len() >= 3 && short.len() <= 5, "{short:?}");
        for w in short.windows(2) {
            assert!(grid.segment_free(w[0], w[1]));
        }
        // Close the door: no path.
        walls.push(Segment::new([5.0, 2.5], [5.0, 3.5]));
        let grid = OccupancyGrid::from_walls(&walls, [0.0, 0.0, 10.0, 6.0], 0.1, 0.4);
        assert!(a.plan(&grid, [1.0, 1.0], [9.0, 1.0]).is_none());
    }

    #[test]
    fn segment_traversal_sees_thin_obstacles_and_diagonals_do_not_cut_corners() {
        let walls = vec![Segment::new([2.0, 0.0], [2.0, 4.0])];
        let grid = OccupancyGrid::from_walls(&walls, [0.0, 0.0, 4.0, 5.0], 0.1, 0.05);
        assert!(!grid.segment_free([1.0, 1.0], [3.0, 3.0]));
        assert!(grid.segment_free([1.0, 1.0], [1.0, 3.0]));
        assert!(grid.segment_free([3.0, 4.3], [1.0, 4.3]));
        assert!(grid.nearest_free([2.0, 2.0], 0.5).is_some_and(|(i, j)| grid.is_free(i as i64, j as i64)));
    }
}
