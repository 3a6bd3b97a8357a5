//! The geometry of Quinlan & Khatib's elastic band: bubbles of free space
//! along a path, their deformation by contraction and repulsion forces, and
//! the insertion and deletion that keep consecutive bubbles overlapping.
//!
//! A bubble is a point of the path with its clearance in the robot's
//! configuration space, ρ = d − R (d: distance to the nearest obstacle point,
//! R: the robot's radius), capped at `rho_max_m`: a disc of radius ρ around
//! the centre is a set of collision-free robot positions. Obstacle points
//! come from a [`ClearanceGrid`], a bucket grid built once per step that
//! answers nearest-point queries.
//!
//! One deformation iteration moves every interior bubble b_i (Gauss–Seidel,
//! endpoints fixed) by `step_gain · max(ρ_i, min_step_m) · f`, with
//! f = f_c + f_r minus its component along b_{i+1} − b_{i−1}:
//! - contraction f_c = k_c·(û(b_{i−1} − b_i) + û(b_{i+1} − b_i)),
//! - repulsion f_r = k_r·(ρ_0 − ρ_i)·∇ρ when ρ_i < ρ_0, ∇ρ the unit vector
//!   from the nearest obstacle point to b_i.
//!
//! The move is at most `max(ρ_i, min_step_m)` long, so a bubble never jumps
//! past the free space it knows. A bubble in collision (ρ < 0) moves only by
//! `min_step_m` fractions per iteration, and not at all along the band: a band
//! pushed through a wall cannot slide around it (the method's weakness).
//!
//! ```
//! use robel::sm::elastic_band::band::{Band, BandConfig, ClearanceGrid};
//! let grid = ClearanceGrid::new(&[[2.0, 1.0]], 0.3);
//! let mut band = Band::new(BandConfig::default());
//! band.reset(&grid, &[[0.0, 0.0], [4.0, 0.0]]);
//! band.deform(&grid);
//! assert!(band.first_blocked(0.05).is_none());
//! ```

/// Obstacle points bucketed in square cells for nearest-point queries.
#[derive(Debug, Clone, Default)]
pub struct ClearanceGrid {
    origin: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// `starts[c]..starts[c + 1]` index the points of cell `c` (row-major).
    starts: Vec<u32>,
    points: Vec<[f64; 2]>,
}

/// Largest number of cells along one axis; the cell grows for wider point sets.
const MAX_CELLS_PER_AXIS: usize = 400;

impl ClearanceGrid {
    /// Buckets `points` (map frame, m) in cells of `cell_m` metres (> 0).
    pub fn new(points: &[[f64; 2]], cell_m: f64) -> Self {
        debug_assert!(cell_m > 0.0);
        let pts: Vec<[f64; 2]> = points.iter().copied().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
        if pts.is_empty() {
            return Self { cell_m, ..Self::default() };
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &pts {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell_m = cell_m.max(span / (MAX_CELLS_PER_AXIS - 1) as f64);
        let nx = ((hi[0] - lo[0]) / cell_m) as usize + 1;
        let ny = ((hi[1] - lo[1]) / cell_m) as usize + 1;
        let cell_of = |p: &[f64; 2]| {
            let ix = (((p[0] - lo[0]) / cell_m) as usize).min(nx - 1);
            let iy = (((p[1] - lo[1]) / cell_m) as usize).min(ny - 1);
            iy * nx + ix
        };
        let mut starts = vec![0u32; nx * ny + 1];
        for p in &pts {
            starts[cell_of(p) + 1] += 1;
        }
        for c in 0..nx * ny {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut points = vec![[0.0; 2]; pts.len()];
        for p in &pts {
            let c = cell_of(p);
            points[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        Self { origin: lo, cell_m, nx, ny, starts, points }
    }

    /// Number of obstacle points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The obstacle point nearest to `p` and its distance, if one is closer than `max_m`.
    pub fn nearest(&self, p: [f64; 2], max_m: f64) -> Option<([f64; 2], f64)> {
        if self.points.is_empty() || !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let cx = ((p[0] - self.origin[0]) / self.cell_m).floor() as i64;
        let cy = ((p[1] - self.origin[1]) / self.cell_m).floor() as i64;
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let reach = cx.max(nx - 1 - cx).max(cy).max(ny - 1 - cy).max(0);
        let mut best_d2 = max_m * max_m;
        let mut best = None;
        let visit = |ix: i64, iy: i64, best_d2: &mut f64, best: &mut Option<[f64; 2]>| {
            if ix < 0 || iy < 0 || ix >= nx || iy >= ny {
                return;
            }
            let c = (iy * nx + ix) as usize;
            for q in &self.points[self.starts[c] as usize..self.starts[c + 1] as usize] {
                let d2 = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                if d2 < *best_d2 {
                    *best_d2 = d2;
                    *best = Some(*q);
                }
            }
        };
        for k in 0..=reach {
            let lower = (k - 1).max(0) as f64 * self.cell_m;
            if lower * lower >= best_d2 {
                break;
            }
            for iy in (cy - k).max(0)..=(cy + k).min(ny - 1) {
                if iy == cy - k || iy == cy + k {
                    for ix in (cx - k).max(0)..=(cx + k).min(nx - 1) {
                        visit(ix, iy, &mut best_d2, &mut best);
                    }
                } else {
                    visit(cx - k, iy, &mut best_d2, &mut best);
                    if k > 0 {
                        visit(cx + k, iy, &mut best_d2, &mut best);
                    }
                }
            }
        }
        best.map(|q| (q, best_d2.sqrt()))
    }
}

/// One bubble: its centre (map frame, m), its configuration-space clearance
/// ρ (m, negative in collision) and the obstacle point that limits it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bubble {
    pub center: [f64; 2],
    pub rho_m: f64,
    pub obstacle: Option<[f64; 2]>,
}

/// The band's constants.
#[derive(Debug, Clone, PartialEq)]
pub struct BandConfig {
    /// Radius of the robot, m.
    pub robot_radius_m: f64,
    /// Largest bubble radius, m (limits the nearest-point search).
    pub rho_max_m: f64,
    /// λ: a bubble is inserted between two whose centres are farther than λ(ρ_i + ρ_{i+1}).
    pub overlap: f64,
    /// k_c, contraction gain (dimensionless).
    pub contraction_gain: f64,
    /// k_r, repulsion gain, 1/m.
    pub repulsion_gain: f64,
    /// ρ_0, clearance under which repulsion acts, m.
    pub influence_m: f64,
    /// α, step per unit force and unit bubble radius (dimensionless).
    pub step_gain: f64,
    /// Radius used to scale the step of bubbles smaller than it (and in collision), m.
    pub min_step_m: f64,
    /// Closest spacing at which bubbles are still inserted, m.
    pub min_spacing_m: f64,
    /// Largest number of bubbles.
    pub max_bubbles: usize,
}

impl Default for BandConfig {
    fn default() -> Self {
        Self {
            robot_radius_m: 0.3,
            rho_max_m: 2.0,
            overlap: 0.7,
            contraction_gain: 0.5,
            repulsion_gain: 2.0,
            influence_m: 0.5,
            step_gain: 0.5,
            min_step_m: 0.05,
            min_spacing_m: 0.05,
            max_bubbles: 100,
        }
    }
}

/// A sequence of bubbles from the robot (first) to a sub-goal (last).
#[derive(Debug, Clone)]
pub struct Band {
    cfg: BandConfig,
    bubbles: Vec<Bubble>,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    norm(sub(a, b))
}

fn unit(a: [f64; 2]) -> [f64; 2] {
    let n = norm(a);
    if n > 1e-12 {
        [a[0] / n, a[1] / n]
    } else {
        [0.0, 0.0]
    }
}

impl Band {
    pub fn new(cfg: BandConfig) -> Self {
        Self { cfg, bubbles: Vec::new() }
    }

    pub fn config(&self) -> &BandConfig {
        &self.cfg
    }

    pub fn bubbles(&self) -> &[Bubble] {
        &self.bubbles
    }

    pub fn is_empty(&self) -> bool {
        self.bubbles.is_empty()
    }

    /// The bubble centred at `c`.
    pub fn bubble_at(&self, grid: &ClearanceGrid, c: [f64; 2]) -> Bubble {
        let reach = self.cfg.robot_radius_m + self.cfg.rho_max_m;
        match grid.nearest(c, reach) {
            Some((q, d)) => {
                Bubble { center: c, rho_m: (d - self.cfg.robot_radius_m).min(self.cfg.rho_max_m), obstacle: Some(q) }
            }
            None => Bubble { center: c, rho_m: self.cfg.rho_max_m, obstacle: None },
        }
    }

    /// Replaces the band by bubbles on `points` (robot first, sub-goal last), then fills the gaps.
    pub fn reset(&mut self, grid: &ClearanceGrid, points: &[[f64; 2]]) {
        self.bubbles = points.iter().map(|&p| self.bubble_at(grid, p)).collect();
        self.regulate(grid);
    }

    /// Moves the first bubble to the robot and drops bubbles it has passed.
    pub fn set_start(&mut self, grid: &ClearanceGrid, robot: [f64; 2]) {
        if self.bubbles.is_empty() {
            return;
        }
        self.bubbles[0] = self.bubble_at(grid, robot);
        // Drop b_1 once the robot is abreast of it or beyond, along b_1 → b_2.
        while self.bubbles.len() >= 3 {
            let (b0, b1, b2) = (self.bubbles[0].center, self.bubbles[1].center, self.bubbles[2].center);
            let (to_robot, onward) = (sub(b0, b1), sub(b2, b1));
            let passed = to_robot[0] * onward[0] + to_robot[1] * onward[1] >= 0.0;
            if passed || dist(b0, b1) < self.cfg.min_spacing_m {
                self.bubbles.remove(1);
            } else {
                break;
            }
        }
    }

    /// Appends path points at the end; the old end becomes an interior bubble.
    pub fn extend(&mut self, grid: &ClearanceGrid, points: &[[f64; 2]]) {
        for &p in points {
            let b = self.bubble_at(grid, p);
            self.bubbles.push(b);
        }
    }

    /// Recomputes every bubble's clearance from `grid` (new obstacle points).
    pub fn refresh(&mut self, grid: &ClearanceGrid) {
        for i in 0..self.bubbles.len() {
            self.bubbles[i] = self.bubble_at(grid, self.bubbles[i].center);
        }
    }

    /// One deformation iteration of the interior bubbles, then insertion and deletion.
    pub fn deform(&mut self, grid: &ClearanceGrid) {
        let c = &self.cfg;
        for i in 1..self.bubbles.len().saturating_sub(1) {
            let (prev, cur, next) = (self.bubbles[i - 1].center, self.bubbles[i], self.bubbles[i + 1].center);
            let (up, un) = (unit(sub(prev, cur.center)), unit(sub(next, cur.center)));
            let mut f = [c.contraction_gain * (up[0] + un[0]), c.contraction_gain * (up[1] + un[1])];
            let t = unit(sub(next, prev));
            if cur.rho_m < c.influence_m {
                if let Some(q) = cur.obstacle {
                    let mut g = unit(sub(cur.center, q));
                    if g == [0.0, 0.0] {
                        g = [-t[1], t[0]];
                    }
                    let k = c.repulsion_gain * (c.influence_m - cur.rho_m);
                    f = [f[0] + k * g[0], f[1] + k * g[1]];
                }
            }
            let along = f[0] * t[0] + f[1] * t[1];
            f = [f[0] - along * t[0], f[1] - along * t[1]];
            let scale = cur.rho_m.max(c.min_step_m);
            let mut step = [c.step_gain * scale * f[0], c.step_gain * scale * f[1]];
            let len = norm(step);
            if len > scale {
                step = [step[0] * scale / len, step[1] * scale / len];
            }
            let moved = [cur.center[0] + step[0], cur.center[1] + step[1]];
            self.bubbles[i] = self.bubble_at(grid, moved);
        }
        self.regulate(grid);
    }

    /// Inserts bubbles between non-overlapping neighbours and deletes those
    /// whose neighbours already overlap (endpoints kept).
    pub fn regulate(&mut self, grid: &ClearanceGrid) {
        let (lambda, eps) = (self.cfg.overlap, self.cfg.min_spacing_m);
        let mut i = 0;
        while i + 1 < self.bubbles.len() && self.bubbles.len() < self.cfg.max_bubbles {
            let (a, b) = (self.bubbles[i], self.bubbles[i + 1]);
            let d = dist(a.center, b.center);
            if d > lambda * (a.rho_m.max(eps) + b.rho_m.max(eps)) && d > 2.0 * eps {
                let mid = [0.5 * (a.center[0] + b.center[0]), 0.5 * (a.center[1] + b.center[1])];
                let m = self.bubble_at(grid, mid);
                self.bubbles.insert(i + 1, m);
            } else {
                i += 1;
            }
        }
        let mut i = 1;
        while i + 1 < self.bubbles.len() {
            let (a, b) = (self.bubbles[i - 1], self.bubbles[i + 1]);
            if dist(a.center, b.center) < lambda * (a.rho_m.max(0.0) + b.rho_m.max(0.0)) {
                self.bubbles.remove(i);
            } else {
                i += 1;
            }
        }
    }

    /// The first bubble (after the robot's) whose clearance is below
    /// `margin_m`, or that does not overlap its successor: where the band is
    /// not collision-free. `None`: the band is a free path.
    pub fn first_blocked(&self, margin_m: f64) -> Option<usize> {
        let b = &self.bubbles;
        (1..b.len()).find(|&i| {
            b[i].rho_m < margin_m
                || (i + 1 < b.len() && dist(b[i].center, b[i + 1].center) > b[i].rho_m + b[i + 1].rho_m)
        })
    }

    /// Arc length along the centres from the band's start to bubble `i`, m.
    pub fn arc_length_to(&self, i: usize) -> f64 {
        self.bubbles.windows(2).take(i).map(|w| dist(w[0].center, w[1].center)).sum()
    }

    /// Length of the band along its centres, m.
    pub fn length_m(&self) -> f64 {
        self.bubbles.windows(2).map(|w| dist(w[0].center, w[1].center)).sum()
    }

    /// The point at arc length `s_m` along the band from its start (the end beyond it).
    pub fn point_at(&self, s_m: f64) -> Option<[f64; 2]> {
        let mut left = s_m.max(0.0);
        for w in self.bubbles.windows(2) {
            let d = dist(w[0].center, w[1].center);
            if d >= left && d > 0.0 {
                let t = left / d;
                let (a, b) = (w[0].center, w[1].center);
                return Some([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
            left -= d;
        }
        self.bubbles.last().map(|b| b.center)
    }

    /// The smallest clearance of the bubbles within `s_m` of the start along the band, m.
    pub fn min_rho_within(&self, s_m: f64) -> f64 {
        let mut arc = 0.0;
        let mut min = f64::INFINITY;
        for (i, b) in self.bubbles.iter().enumerate() {
            if i > 0 {
                arc += dist(self.bubbles[i - 1].center, b.center);
            }
            if i > 0 && arc > s_m {
                break;
            }
            min = min.min(b.rho_m);
        }
        min
    }

    /// The largest curvature (turning angle per unit length) of the band's
    /// polyline at the bubbles within `s_m` of the start, 1/m.
    pub fn max_curvature_within(&self, s_m: f64) -> f64 {
        let b = &self.bubbles;
        let mut arc = 0.0;
        let mut kappa: f64 = 0.0;
        for i in 1..b.len().saturating_sub(1) {
            let (u, w) = (sub(b[i].center, b[i - 1].center), sub(b[i + 1].center, b[i].center));
            let (lu, lw) = (norm(u), norm(w));
            arc += lu;
            if arc > s_m {
                break;
            }
            if lu < 1e-9 || lw < 1e-9 {
                continue;
            }
            let turn = (u[0] * w[1] - u[1] * w[0]).atan2(u[0] * w[0] + u[1] * w[1]).abs();
            kappa = kappa.max(turn / (0.5 * (lu + lw)));
        }
        kappa
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_nearest(points: &[[f64; 2]], p: [f64; 2]) -> f64 {
        points.iter().map(|q| dist(*q, p)).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn nearest_matches_brute_force() {
        let mut rng = crate::rng::Rng::new(3, 0);
        let pts: Vec<[f64; 2]> = (0..500).map(|_| [rng.range(-5.0, 5.0), rng.range(-3.0, 3.0)]).collect();
        let grid = ClearanceGrid::new(&pts, 0.3);
        for _ in 0..300 {
            let p = [rng.range(-8.0, 8.0), rng.range(-6.0, 6.0)];
            let want = brute_nearest(&pts, p);
            match grid.nearest(p, 2.0) {
                Some((_, d)) => assert!((d - want).abs() < 1e-12, "{p:?}: {d} vs {want}"),
                None => assert!(want >= 2.0, "{p:?}: missed {want}"),
            }
        }
        assert!(ClearanceGrid::new(&[], 0.3).nearest([0.0, 0.0], 5.0).is_none());
        assert!(grid.nearest([f64::NAN, 0.0], 5.0).is_none());
    }

    #[test]
    fn a_free_straight_band_stays_straight_and_sparse() {
        let grid = ClearanceGrid::new(&[], 0.3);
        let mut band = Band::new(BandConfig::default());
        band.reset(&grid, &[[0.0, 0.0], [10.0, 0.0]]);
        for _ in 0..10 {
            band.deform(&grid);
        }
        assert!(band.bubbles().iter().all(|b| b.center[1].abs() < 1e-9 && b.rho_m == 2.0));
        assert!(band.bubbles().len() <= 6, "{}", band.bubbles().len());
        assert!(band.first_blocked(0.05).is_none());
        assert!((band.length_m() - 10.0).abs() < 1e-9);
    }

    #[test]
    fn repulsion_pushes_the_band_off_an_obstacle_beside_it() {
        // Obstacle points of a small disc (r 0.15) whose surface is 0.15 m from the path.
        let pts: Vec<[f64; 2]> = (0..24)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 24.0;
                [5.0 + 0.15 * a.cos(), 0.3 + 0.15 * a.sin()]
            })
            .collect();
        let grid = ClearanceGrid::new(&pts, 0.3);
        let mut band = Band::new(BandConfig::default());
        band.reset(&grid, &[[0.0, 0.0], [10.0, 0.0]]);
        assert!(band.first_blocked(0.05).is_some(), "the straight band crosses the robot's footprint");
        for _ in 0..30 {
            band.deform(&grid);
        }
        assert!(band.first_blocked(0.05).is_none(), "{:?}", band.bubbles());
        let lowest = band.bubbles().iter().map(|b| b.center[1]).fold(f64::INFINITY, f64::min);
        assert!(lowest < -0.1, "the band bends away from the obstacle: {lowest}");
        assert_eq!(band.bubbles()[0].center, [0.0, 0.0]);
        assert_eq!(band.bubbles().last().unwrap().center, [10.0, 0.0]);
    }

    #[test]
    fn a_band_through_a_wall_stays_blocked() {
        let pts: Vec<[f64; 2]> = (0..=120).map(|k| [5.0, -6.0 + 0.1 * k as f64]).collect();
        let grid = ClearanceGrid::new(&pts, 0.3);
        let mut band = Band::new(BandConfig::default());
        band.reset(&grid, &[[0.0, 0.0], [10.0, 0.0]]);
        for _ in 0..50 {
            band.deform(&grid);
        }
        assert!(band.first_blocked(0.05).is_some());
        assert!(band.bubbles().len() <= BandConfig::default().max_bubbles);
    }

    #[test]
    fn set_start_drops_bubbles_behind_the_robot() {
        let grid = ClearanceGrid::new(&[[1.0, 0.5], [2.0, 0.5]], 0.3);
        let mut band = Band::new(BandConfig::default());
        band.reset(&grid, &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]);
        band.set_start(&grid, [1.5, 0.0]);
        assert!(band.bubbles()[1].center[0] > 1.5);
        assert!((band.point_at(0.25).unwrap()[0] - 1.75).abs() < 1e-9);
    }
}
