//! The nearness diagram of Minguez & Montano's ND navigation: the laser
//! scan divided into angular sectors, the diagram from the robot's centre
//! (PND) and from its boundary (RND), the discontinuities of the PND, the
//! valleys they bound, and the choice of the valley nearest to the goal.
//!
//! This module owns the perception half of ND; the situations, actions and
//! speed laws live in [`super`].
//!
//! Sectors cover the full circle in the robot frame: sector `k` spans
//! bearings `[-π + kΔ, -π + (k+1)Δ)` with `Δ = 2π / n`. The laser only sees
//! the front half-plane; a sector without any return (no beam in it — the
//! rear —, only no-return beams, or only invalid `NaN` beams) holds no
//! obstacle and counts as free (nearness 0). The rear therefore forms a free
//! region, so a goal behind the robot lies in a free valley and ND turns in
//! place toward it (its speed law gives v = 0 for a heading error ≥ 90°).
//! Unseen is not known free, though: unless a valley holds the goal, its
//! distance to the goal counts only its sectors in the field of view, and
//! of its rising discontinuities one in view is preferred to one on the edge
//! of the view (an obstacle seen beside the unseen rear, not a gap). Without
//! this, a valley reaching round the rear came "nearer" to the goal than a
//! gap in view as soon as the robot turned toward the gap, and ND turned
//! back and forth between the two in front of a long row of obstacles.
//!
//! ```
//! use robel::data::LaserScan;
//! use robel::sm::nd::diagram::NearnessDiagram;
//! let scan = LaserScan::default(); // no return at all
//! let nd = NearnessDiagram::from_scan(&scan, 144, 0.3);
//! assert!(nd.discontinuities().is_empty());
//! ```

use std::f64::consts::{PI, TAU};

use crate::data::{LaserScan, LASER_BEAMS};

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % TAU;
    if a <= -PI {
        a += TAU;
    } else if a > PI {
        a -= TAU;
    }
    a
}

/// The nearness diagram of one scan.
#[derive(Debug, Clone)]
pub struct NearnessDiagram {
    robot_radius_m: f64,
    range_max_m: f64,
    /// Bearings of the scan's first and last beams, lowest first, rad.
    fov_rad: (f64, f64),
    /// Distance from the robot's centre to the closest return of each sector, m (∞: free).
    distance_m: Vec<f64>,
    /// The closest return of each sector, robot frame (x forward, y left), m.
    point_m: Vec<[f64; 2]>,
    /// Every return of the scan and every remembered point, robot frame, m.
    returns_m: Vec<[f64; 2]>,
    /// Boundaries `j` (between sectors `j-1` and `j`) where the PND jumps by more than the robot's diameter.
    discontinuities: Vec<usize>,
}

/// A valley: a run of sectors between two consecutive discontinuities with
/// at least one *rising* side (the sector just outside is nearer than the
/// one just inside). Sectors run counter-clockwise from `start`, `len` of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valley {
    pub start: usize,
    pub len: usize,
    /// The boundary before `start` is a rising discontinuity.
    pub rising_start: bool,
    /// The boundary after the last sector is a rising discontinuity.
    pub rising_end: bool,
}

/// The valley ND heads for, and its rising discontinuity nearest to the goal (`s_rd`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChosenValley {
    pub valley: Valley,
    /// Bearing of the rising discontinuity nearest to the goal, robot frame, rad.
    pub rd_bearing_rad: f64,
    /// +1 when the valley extends counter-clockwise from that discontinuity, -1 otherwise.
    pub into_valley: f64,
    /// Angular width of the valley, rad.
    pub width_rad: f64,
    /// Whether the goal's sector lies inside the valley.
    pub contains_goal: bool,
}

impl NearnessDiagram {
    /// Builds the diagram of `scan` with `sectors` sectors for a robot of radius `robot_radius_m`.
    /// Beams without a valid return (∞, beyond range, `NaN`, ≤ 0) carry no obstacle.
    pub fn from_scan(scan: &LaserScan, sectors: usize, robot_radius_m: f64) -> Self {
        Self::from_scan_and_memory(scan, &[], sectors, robot_radius_m)
    }

    /// As [`from_scan`](Self::from_scan), with obstacle points remembered
    /// from earlier scans (robot frame, m; see [`crate::sm::obstacle_memory`]):
    /// they fill the sectors the laser does not see now.
    pub fn from_scan_and_memory(
        scan: &LaserScan,
        remembered_m: &[[f64; 2]],
        sectors: usize,
        robot_radius_m: f64,
    ) -> Self {
        debug_assert!(sectors >= 8);
        let range_max_m =
            if scan.range_max_m.is_finite() && scan.range_max_m > 0.0 { scan.range_max_m as f64 } else { 8.0 };
        let mut distance_m = vec![f64::INFINITY; sectors];
        let mut point_m = vec![[0.0; 2]; sectors];
        let mut returns_m = Vec::with_capacity(LASER_BEAMS + remembered_m.len());
        let step = TAU / sectors as f64;
        let seen = (0..LASER_BEAMS).filter(|&i| scan.has_return(i)).filter_map(|i| {
            let (bearing, r) = (scan.angle_rad(i), scan.ranges_m[i] as f64);
            bearing.is_finite().then(|| (bearing, r, [r * bearing.cos(), r * bearing.sin()]))
        });
        let remembered = remembered_m
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|&p| (p[1].atan2(p[0]), p[0].hypot(p[1]), p));
        for (bearing, r, p) in seen.chain(remembered) {
            returns_m.push(p);
            let k = sector_of(bearing, step, sectors);
            if r < distance_m[k] {
                distance_m[k] = r;
                point_m[k] = p;
            }
        }
        let fov_rad = scan.field_of_view_rad();
        let mut nd = NearnessDiagram {
            robot_radius_m,
            range_max_m,
            fov_rad,
            distance_m,
            point_m,
            returns_m,
            discontinuities: Vec::new(),
        };
        nd.discontinuities =
            (0..sectors).filter(|&j| (nd.pnd(nd.prev(j)) - nd.pnd(j)).abs() > 2.0 * robot_radius_m).collect();
        nd
    }

    /// Number of sectors.
    pub fn sectors(&self) -> usize {
        self.distance_m.len()
    }

    /// Angular width of one sector, rad.
    pub fn sector_width_rad(&self) -> f64 {
        TAU / self.sectors() as f64
    }

    /// The sector holding a bearing (robot frame, rad).
    pub fn sector_of(&self, bearing_rad: f64) -> usize {
        sector_of(bearing_rad, self.sector_width_rad(), self.sectors())
    }

    /// The bearing of sector `k`'s centre, rad in (-π, π].
    pub fn bisector_rad(&self, k: usize) -> f64 {
        wrap_angle(-PI + (k as f64 + 0.5) * self.sector_width_rad())
    }

    /// The bearing of boundary `j` (between sectors `j-1` and `j`), rad.
    pub fn boundary_rad(&self, j: usize) -> f64 {
        wrap_angle(-PI + j as f64 * self.sector_width_rad())
    }

    /// PND: nearness of sector `k` seen from the robot's centre, `d_max + 2R - d` (0: free).
    pub fn pnd(&self, k: usize) -> f64 {
        let d = self.distance_m[k];
        if d.is_finite() {
            self.range_max_m + 2.0 * self.robot_radius_m - d
        } else {
            0.0
        }
    }

    /// RND: nearness of sector `k` seen from the robot's boundary, `d_max + R - d` (0: free).
    pub fn rnd(&self, k: usize) -> f64 {
        let d = self.distance_m[k];
        if d.is_finite() {
            self.range_max_m + self.robot_radius_m - d
        } else {
            0.0
        }
    }

    /// Distance from the robot's boundary to sector `k`'s closest obstacle, m (∞: free).
    pub fn clearance_m(&self, k: usize) -> f64 {
        self.distance_m[k] - self.robot_radius_m
    }

    /// The smallest clearance over the sectors whose centre bearing passes
    /// `keep`, m (∞: none holds an obstacle).
    pub fn clearance_m_where(&self, keep: impl Fn(f64) -> bool) -> f64 {
        (0..self.sectors())
            .filter(|&k| keep(self.bisector_rad(k)))
            .map(|k| self.clearance_m(k))
            .fold(f64::INFINITY, f64::min)
    }

    /// Sector `k`'s closest obstacle point, robot frame, if it has one.
    pub fn point_m(&self, k: usize) -> Option<[f64; 2]> {
        self.distance_m[k].is_finite().then_some(self.point_m[k])
    }

    /// Every laser return and remembered point, robot frame.
    pub fn returns_m(&self) -> &[[f64; 2]] {
        &self.returns_m
    }

    /// The boundaries where the PND is discontinuous, increasing.
    pub fn discontinuities(&self) -> &[usize] {
        &self.discontinuities
    }

    fn prev(&self, k: usize) -> usize {
        (k + self.sectors() - 1) % self.sectors()
    }

    /// The valleys of the diagram, counter-clockwise from bearing -π. With no
    /// discontinuity at all the whole circle is one valley without rising sides.
    pub fn valleys(&self) -> Vec<Valley> {
        let n = self.sectors();
        let ds = &self.discontinuities;
        if ds.is_empty() {
            return vec![Valley { start: 0, len: n, rising_start: false, rising_end: false }];
        }
        let mut out = Vec::new();
        for (m, &start) in ds.iter().enumerate() {
            let end = ds[(m + 1) % ds.len()]; // boundary after the region
            let len = (end + n - start - 1) % n + 1;
            let last = (start + len - 1) % n;
            let rising_start = self.pnd(self.prev(start)) > self.pnd(start);
            let rising_end = self.pnd(end % n) > self.pnd(last);
            if rising_start || rising_end {
                out.push(Valley { start, len, rising_start, rising_end });
            }
        }
        out
    }

    /// Whether a valley is wide enough for the robot: when both sides are
    /// rising and the valley spans less than a half-turn (its opening faces
    /// the robot), the obstacle points just outside them must be more than a
    /// diameter apart. A wider valley wraps around the obstacles that bound it.
    pub fn is_navigable(&self, v: &Valley) -> bool {
        if !(v.rising_start && v.rising_end) || v.len as f64 * self.sector_width_rad() >= PI {
            return true;
        }
        let n = self.sectors();
        let (Some(a), Some(b)) = (self.point_m(self.prev(v.start)), self.point_m((v.start + v.len) % n)) else {
            return true;
        };
        (a[0] - b[0]).hypot(a[1] - b[1]) > 2.0 * self.robot_radius_m
    }

    /// How far valley `v` is from the goal's sector as the laser sees it:
    /// 0 when it holds the goal, else the sectors from the goal to its nearest
    /// sector in the field of view; valleys wholly out of view come last.
    fn seen_distance(&self, v: &Valley, goal_sector: usize) -> (bool, usize) {
        if self.contains(v, goal_sector) {
            return (false, 0);
        }
        let n = self.sectors();
        let (lo, hi) = self.fov_rad;
        (0..v.len)
            .map(|i| (v.start + i) % n)
            .filter(|&k| (lo..=hi).contains(&self.bisector_rad(k)))
            .map(|k| circular_gap(goal_sector, k, n))
            .min()
            .map_or((true, self.sector_distance(v, goal_sector)), |d| (false, d))
    }

    /// Whether both sectors beside boundary `j` have their centres in the laser's field of view.
    pub fn boundary_in_view(&self, j: usize) -> bool {
        let (lo, hi) = self.fov_rad;
        let n = self.sectors();
        [(j + n - 1) % n, j % n].iter().all(|&k| (lo..=hi).contains(&self.bisector_rad(k)))
    }

    /// Whether sector `k` lies in valley `v`.
    pub fn contains(&self, v: &Valley, k: usize) -> bool {
        (k + self.sectors() - v.start) % self.sectors() < v.len
    }

    /// Sectors between `k` and valley `v` (0 inside).
    pub fn sector_distance(&self, v: &Valley, k: usize) -> usize {
        if self.contains(v, k) {
            return 0;
        }
        let n = self.sectors();
        let last = (v.start + v.len - 1) % n;
        circular_gap(k, v.start, n).min(circular_gap(k, last, n))
    }

    /// The navigable valley nearest to the goal bearing (robot frame, rad), with
    /// its rising discontinuity nearest to the goal. `None`: no navigable valley.
    pub fn choose_valley(&self, goal_bearing_rad: f64) -> Option<ChosenValley> {
        let goal_sector = self.sector_of(goal_bearing_rad);
        let mut valleys = self.valleys();
        valleys.sort_by_key(|v| self.seen_distance(v, goal_sector));
        let valley = valleys.into_iter().find(|v| self.is_navigable(v))?;
        let end = (valley.start + valley.len) % self.sectors();
        let (start_rad, end_rad) = (self.boundary_rad(valley.start), self.boundary_rad(end));
        let width_rad = valley.len as f64 * self.sector_width_rad();
        let use_start = match (valley.rising_start, valley.rising_end) {
            (true, false) => true,
            (false, true) => false,
            // Both rising: the one in view, if only one is; else the side nearer to the goal (also for an open circle).
            (true, true) if self.boundary_in_view(valley.start) != self.boundary_in_view(end) => {
                self.boundary_in_view(valley.start)
            }
            _ => wrap_angle(start_rad - goal_bearing_rad).abs() <= wrap_angle(end_rad - goal_bearing_rad).abs(),
        };
        let (rd_bearing_rad, into_valley) = if use_start { (start_rad, 1.0) } else { (end_rad, -1.0) };
        Some(ChosenValley {
            valley,
            rd_bearing_rad,
            into_valley,
            width_rad,
            contains_goal: self.contains(&valley, goal_sector),
        })
    }

    /// Whether the straight corridor of the robot's width from its centre to a
    /// goal at `goal_m` (robot frame) holds no laser return.
    pub fn straight_path_is_free(&self, goal_m: [f64; 2]) -> bool {
        let d = goal_m[0].hypot(goal_m[1]);
        if d <= f64::EPSILON {
            return true;
        }
        let u = [goal_m[0] / d, goal_m[1] / d];
        self.returns_m.iter().all(|p| {
            let along = p[0] * u[0] + p[1] * u[1];
            let across = (p[1] * u[0] - p[0] * u[1]).abs();
            along <= 0.0 || along >= d + self.robot_radius_m || across >= self.robot_radius_m
        })
    }
}

fn sector_of(bearing_rad: f64, step: f64, sectors: usize) -> usize {
    let k = ((wrap_angle(bearing_rad) + PI) / step).floor();
    (k.max(0.0) as usize) % sectors
}

fn circular_gap(a: usize, b: usize, n: usize) -> usize {
    let d = (a + n - b) % n;
    d.min(n - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scan whose beams see `f(bearing)` metres (∞: no return).
    fn scan_of(f: impl Fn(f64) -> f64) -> LaserScan {
        let mut s = LaserScan::default();
        for i in 0..LASER_BEAMS {
            s.ranges_m[i] = f(s.angle_rad(i)) as f32;
        }
        s
    }

    #[test]
    fn a_gap_in_view_is_nearer_than_a_valley_reaching_round_the_unseen_rear() {
        use crate::data::Pose;
        use crate::sm::motion_scene::Scene;
        // Chairs (0.5 m, 0.06 m apart) across the way at x = 8, but for a 1.2 m
        // gap at y ≈ 19.1; the robot is in front of the row at y = 17.3, turned
        // 0.4 rad toward the gap; the goal is at bearing ≈ -0.49, behind the row.
        let mut scene = Scene::default();
        for (y0, y1, n) in [(10.43, 18.23, 15), (19.93, 26.75, 13)] {
            for k in 0..n {
                let y = y0 + (y1 - y0) * k as f64 / (n - 1) as f64;
                scene = scene.rect(7.75, y - 0.25, 8.25, y + 0.25);
            }
        }
        let pose = Pose::new(7.14, 17.34, 0.40);
        let nd = NearnessDiagram::from_scan(&scene.scan(&pose, 0), 144, 0.3);
        let (dx, dy) = (25.0 - pose.x_m, 15.8 - pose.y_m);
        let goal_bearing = wrap_angle(dy.atan2(dx) - pose.theta_rad);
        assert!((goal_bearing + 0.49).abs() < 0.02, "{goal_bearing}");
        // The valley from the row's upper part round the rear to the right edge
        // of the view touches the view's edge nearer to the goal than the gap does.
        let rear = nd.valleys().into_iter().find(|v| v.len as f64 * nd.sector_width_rad() > PI).expect("rear valley");
        assert!(nd.sector_distance(&rear, nd.sector_of(goal_bearing)) < nd.sector_of(0.7) - nd.sector_of(goal_bearing));
        let chosen = nd.choose_valley(goal_bearing).expect("a valley");
        assert!(chosen.width_rad < 1.0, "the gap, not the rear: {chosen:?}");
        let gap_bearing = wrap_angle((19.08 - pose.y_m).atan2(7.75 - pose.x_m) - pose.theta_rad);
        assert!((chosen.rd_bearing_rad - gap_bearing).abs() < 0.4, "{chosen:?} vs the gap at {gap_bearing}");
        assert!(chosen.rd_bearing_rad.abs() < std::f64::consts::FRAC_PI_2, "a discontinuity in view: {chosen:?}");
    }

    #[test]
    fn sectors_cover_the_circle_and_angles_round_trip() {
        let nd = NearnessDiagram::from_scan(&LaserScan::default(), 144, 0.3);
        for k in 0..144 {
            assert_eq!(nd.sector_of(nd.bisector_rad(k)), k);
        }
        assert_eq!(nd.sector_of(-PI), 0);
        assert_eq!(nd.sector_of(PI), 0, "π and -π are the same bearing");
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    }

    #[test]
    fn free_space_is_one_open_valley_containing_the_goal() {
        let nd = NearnessDiagram::from_scan(&LaserScan::default(), 144, 0.3);
        let v = nd.choose_valley(0.3).unwrap();
        assert!(v.contains_goal && v.valley.len == 144);
        assert!(nd.straight_path_is_free([3.0, 1.0]));
    }

    #[test]
    fn a_wall_with_a_gap_gives_a_gap_valley_with_two_rising_sides() {
        // A wall at x = 2 with a 1.2 m gap centred on y = 0; nothing beyond it.
        let scan = scan_of(|a| {
            if a.cos() <= 1e-6 {
                return f64::INFINITY;
            }
            let r = 2.0 / a.cos();
            if (r * a.sin()).abs() < 0.6 {
                f64::INFINITY
            } else {
                r
            }
        });
        let nd = NearnessDiagram::from_scan(&scan, 144, 0.3);
        let chosen = nd.choose_valley(0.0).unwrap();
        assert!(chosen.contains_goal);
        assert!(chosen.valley.rising_start && chosen.valley.rising_end);
        let half_gap = (0.6f64).atan2(2.0);
        assert!((chosen.width_rad - 2.0 * half_gap).abs() < 2.0 * nd.sector_width_rad(), "{chosen:?}");
        assert!(nd.is_navigable(&chosen.valley));
        assert!(!nd.straight_path_is_free([4.0, 1.5]));
        assert!(nd.straight_path_is_free([4.0, 0.0]));
        // The same gap is too narrow for a robot of radius 0.7 m.
        let fat = NearnessDiagram::from_scan(&scan, 144, 0.7);
        assert!(fat.valleys().iter().all(|v| v.len > 20 || !fat.is_navigable(v)));
    }

    #[test]
    fn rnd_is_pnd_minus_the_radius_and_free_sectors_are_zero() {
        let scan = scan_of(|a| if a.abs() < 0.1 { 1.0 } else { f64::NAN });
        let nd = NearnessDiagram::from_scan(&scan, 144, 0.3);
        let k = nd.sector_of(0.0);
        assert!((nd.pnd(k) - nd.rnd(k) - 0.3).abs() < 1e-9);
        assert!((nd.clearance_m(k) - 0.7).abs() < 1e-6);
        assert_eq!(nd.pnd(nd.sector_of(2.0)), 0.0, "NaN beams carry no obstacle");
        assert_eq!(nd.pnd(nd.sector_of(PI)), 0.0, "the unseen rear is free");
    }
}
