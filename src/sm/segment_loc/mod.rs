//! `segment_loc`: segment-based localization (Moutarlier & Chatila), an
//! extended Kalman filter over the pose (x, y, θ) that predicts with the
//! odometry increments and corrects with laser line segments matched to the
//! map's walls.
//!
//! **Prediction.** Between two `odo_pose` samples the relative motion
//! (expressed in the first pose's frame) is applied to the estimate; the
//! covariance takes the motion Jacobian and the odometry's own covariance
//! growth over the interval, Q_o = P_o2 − F_o P_o1 F_oᵀ, rotated into the
//! estimate's frame, plus a small slip noise of this function
//! (`slip_var_m2_per_m`, `slip_var_rad2_per_rad`).
//!
//! **Correction.** Lines are extracted from the scan by split-and-merge and
//! fitted in (α, r) with a covariance ([`lines`]). For map line
//! (α_j, r_j) and pose (x, y, θ) the predicted observation is
//! α̂ = α_j − θ, r̂ = r_j − (x cos α_j + y sin α_j), with Jacobian
//! H = [[0, 0, −1], [−cos α_j, −sin α_j, 0]]; when r̂ < 0 (the robot on the
//! far side of the line from the origin) r̂ and the r row of H change sign
//! and α̂ turns by π. A segment is matched to the map wall with the smallest
//! Mahalanobis distance vᵀS⁻¹v below `gate_chi2` (χ²₂) among the walls within
//! laser range whose segment (not only its infinite line) overlaps the
//! extracted segment and whose overlapping part is not hidden behind another
//! wall from the predicted pose. All matches update the state at once (Joseph form).
//!
//! **Confidence** in [0, 1]: per scan, √(share of extracted segments matched ×
//! share of returns lying on matched segments) ÷ max(1, NIS), NIS being the
//! mean normalized innovation squared per degree of freedom; smoothed over
//! scans by `confidence_smoothing`. It falls when the laser is occluded by
//! unmapped obstacles (their returns match nothing) and decays when scans stop.
//! Inaccuracy is the covariance: with few matches it grows with the
//! odometry; in a long featureless corridor only parallel walls are seen, so
//! only the across-corridor direction and the heading are corrected while
//! the along-corridor variance keeps growing (the paper's weakness).
//!
//! The filter starts at the first `odo_pose` (odometry starts at the robot's
//! known start pose) with covariance diag(`initial_sigma_xy_m`²,
//! `initial_sigma_xy_m`², `initial_sigma_theta_rad`²).

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector3};

use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{LaserScan, OdoPose, Pose, PoseCovariance, PoseEstimate, LASER_BEAMS};
use crate::error::{Error, Result};
use crate::map::{normalize_angle, Segment};
pub mod lines;

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: crate::sm::wiring::Wiring = crate::sm::wiring::Wiring {
    reads: &[<LaserScan as Datum>::NAME, <OdoPose as Datum>::NAME],
    writes: &[<PoseEstimate as Datum>::NAME],
};

use crate::sm::{parse_params, FunctionEnv};
use lines::{LineExtractionParams, LineFeature};

const NAME: &str = "segment_loc";

/// Parameters of `segment_loc` (`[parameters.segment_loc]`, line extraction
/// in `[parameters.segment_loc.extraction]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentLocParams {
    /// Initial standard deviation of x and y, metres.
    pub initial_sigma_xy_m: f64,
    /// Initial standard deviation of θ, radians.
    pub initial_sigma_theta_rad: f64,
    /// Mahalanobis gate for a match, χ² with 2 degrees of freedom (5.99: 95 %).
    pub gate_chi2: f64,
    /// Along-wall slack when checking that an extracted segment overlaps a map wall, metres
    /// (twice the position standard deviation is added).
    pub overlap_margin_m: f64,
    /// Position variance added per metre travelled, for slip the odometry does not model, m²/m.
    pub slip_var_m2_per_m: f64,
    /// Heading variance added per radian turned, rad²/rad.
    pub slip_var_rad2_per_rad: f64,
    /// Standard deviation of a map wall's distance r (map accuracy), metres; added to the
    /// measurement noise.
    pub map_sigma_m: f64,
    /// Standard deviation of a map wall's angle α, radians; added to the measurement noise.
    pub map_sigma_rad: f64,
    /// Weight of the newest scan in the smoothed confidence, in (0, 1].
    pub confidence_smoothing: f64,
    /// Without a new scan for this long, the confidence decays as if scans matched nothing, seconds.
    pub scan_timeout_s: f64,
    pub extraction: LineExtractionParams,
}

impl Default for SegmentLocParams {
    fn default() -> Self {
        Self {
            initial_sigma_xy_m: 0.05,
            initial_sigma_theta_rad: 0.02,
            gate_chi2: 5.99,
            overlap_margin_m: 0.3,
            slip_var_m2_per_m: 1e-4,
            slip_var_rad2_per_rad: 1e-4,
            map_sigma_m: 0.01,
            map_sigma_rad: 0.005,
            confidence_smoothing: 0.5,
            scan_timeout_s: 0.5,
            extraction: LineExtractionParams::default(),
        }
    }
}

impl SegmentLocParams {
    fn validate(&self) -> Result<()> {
        let e = self.extraction;
        let positive = [
            ("initial_sigma_xy_m", self.initial_sigma_xy_m),
            ("initial_sigma_theta_rad", self.initial_sigma_theta_rad),
            ("gate_chi2", self.gate_chi2),
            ("scan_timeout_s", self.scan_timeout_s),
            ("extraction.split_threshold_m", e.split_threshold_m),
            ("extraction.point_sigma_m", e.point_sigma_m),
        ];
        let non_negative = [
            ("overlap_margin_m", self.overlap_margin_m),
            ("slip_var_m2_per_m", self.slip_var_m2_per_m),
            ("slip_var_rad2_per_rad", self.slip_var_rad2_per_rad),
            ("map_sigma_m", self.map_sigma_m),
            ("map_sigma_rad", self.map_sigma_rad),
            ("extraction.gap_min_m", e.gap_min_m),
            ("extraction.gap_factor", e.gap_factor),
            ("extraction.min_length_m", e.min_length_m),
        ];
        let bad = |key: &str, what: &str, v: f64| {
            Err(Error::invalid(format!("parameters of \"{NAME}\": key '{key}': expected {what}, found {v}")))
        };
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, "a positive number", v);
            }
        }
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, "a non-negative number", v);
            }
        }
        if !(self.confidence_smoothing > 0.0 && self.confidence_smoothing <= 1.0) {
            return bad("confidence_smoothing", "a number in (0, 1]", self.confidence_smoothing);
        }
        if e.min_points < 3 {
            return bad("extraction.min_points", "at least 3", e.min_points as f64);
        }
        Ok(())
    }
}

/// A map wall with its infinite line in Hessian form.
#[derive(Debug, Clone, Copy)]
struct MapLine {
    segment: Segment,
    alpha_rad: f64,
    r_m: f64,
}

/// What one scan's correction found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScanReport {
    pub extracted: usize,
    pub matched: usize,
    pub valid_points: usize,
    pub matched_points: usize,
    /// Mean normalized innovation squared per degree of freedom of the matches (0 without any).
    pub nis: f64,
}

impl ScanReport {
    /// This scan's contribution to the confidence (see the module doc).
    pub fn confidence(&self) -> f64 {
        if self.extracted == 0 || self.valid_points == 0 {
            return 0.0;
        }
        let segments = self.matched as f64 / self.extracted as f64;
        let points = self.matched_points as f64 / self.valid_points as f64;
        (segments * points).sqrt() / self.nis.max(1.0)
    }
}

/// One accepted match: the innovation, its Jacobian and measurement noise.
struct Match {
    v: [f64; 2],
    h: [[f64; 3]; 2],
    r: Matrix2<f64>,
    d2: f64,
}

/// The filter: state, covariance, the map's lines and the bookkeeping of
/// the odometry and scans it has consumed.
#[derive(Debug, Clone)]
pub struct Localizer {
    params: SegmentLocParams,
    lines: Vec<MapLine>,
    x: Vector3<f64>,
    p: Matrix3<f64>,
    initialized: bool,
    last_odo: Option<OdoPose>,
    last_scan_ns: Option<u64>,
    confidence: f64,
    last_report: ScanReport,
}

impl Localizer {
    pub fn new(params: SegmentLocParams, walls: &[Segment]) -> Self {
        let lines = walls
            .iter()
            .filter(|w| w.length_m() > 1e-6 && w.a.iter().chain(w.b.iter()).all(|v| v.is_finite()))
            .map(|w| {
                let (alpha_rad, r_m) = w.line_alpha_r();
                MapLine { segment: *w, alpha_rad, r_m }
            })
            .collect();
        Self {
            params,
            lines,
            x: Vector3::zeros(),
            p: Matrix3::zeros(),
            initialized: false,
            last_odo: None,
            last_scan_ns: None,
            confidence: 0.0,
            last_report: ScanReport::default(),
        }
    }

    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    pub fn pose(&self) -> Pose {
        Pose::new(self.x[0], self.x[1], self.x[2])
    }

    pub fn covariance(&self) -> Matrix3<f64> {
        self.p
    }

    pub fn confidence(&self) -> f64 {
        self.confidence
    }

    /// What the last correction found.
    pub fn last_report(&self) -> ScanReport {
        self.last_report
    }

    /// Consumes an odometry sample: initializes the filter from the first,
    /// predicts with the increment from the previous one afterwards. A
    /// non-finite sample is ignored; one older than the previous (odometry
    /// restarted) only becomes the new reference.
    pub fn predict(&mut self, odo: &OdoPose) {
        let e = &odo.estimate;
        let finite =
            [e.pose.x_m, e.pose.y_m, e.pose.theta_rad].iter().chain(e.covariance.iter()).all(|v| v.is_finite());
        if !finite {
            return;
        }
        let Some(last) = self.last_odo.replace(*odo) else {
            if !self.initialized {
                let (sxy, sth) = (self.params.initial_sigma_xy_m, self.params.initial_sigma_theta_rad);
                self.x = Vector3::new(e.pose.x_m, e.pose.y_m, normalize_angle(e.pose.theta_rad));
                self.p = Matrix3::from_diagonal(&Vector3::new(sxy * sxy, sxy * sxy, sth * sth));
                self.initialized = true;
            }
            return;
        };
        if odo.stamp_ns < last.stamp_ns || odo.travelled_m < last.travelled_m {
            return;
        }
        let (p1, p2) = (last.estimate.pose, e.pose);
        let (dxw, dyw) = (p2.x_m - p1.x_m, p2.y_m - p1.y_m);
        let (c1, s1) = (p1.theta_rad.cos(), p1.theta_rad.sin());
        let (lx, ly) = (c1 * dxw + s1 * dyw, -s1 * dxw + c1 * dyw);
        let dth = normalize_angle(p2.theta_rad - p1.theta_rad);
        // The odometry's covariance growth over the interval, in the odometry frame.
        let fo = Matrix3::new(1.0, 0.0, -dyw, 0.0, 1.0, dxw, 0.0, 0.0, 1.0);
        let q_odo = e.covariance_matrix() - fo * last.estimate.covariance_matrix() * fo.transpose();
        let q_odo = positive_part(&(0.5 * (q_odo + q_odo.transpose())));
        // Rotated into the estimate's frame.
        let phi = self.x[2] - p1.theta_rad;
        let rot = Matrix3::new(phi.cos(), -phi.sin(), 0.0, phi.sin(), phi.cos(), 0.0, 0.0, 0.0, 1.0);
        let dist = lx.hypot(ly);
        let slip = Matrix3::from_diagonal(&Vector3::new(
            self.params.slip_var_m2_per_m * dist,
            self.params.slip_var_m2_per_m * dist,
            self.params.slip_var_rad2_per_rad * dth.abs(),
        ));
        let (c, s) = (self.x[2].cos(), self.x[2].sin());
        let (gx, gy) = (c * lx - s * ly, s * lx + c * ly);
        let f = Matrix3::new(1.0, 0.0, -gy, 0.0, 1.0, gx, 0.0, 0.0, 1.0);
        self.x += Vector3::new(gx, gy, dth);
        self.x[2] = normalize_angle(self.x[2]);
        self.p = f * self.p * f.transpose() + rot * q_odo * rot.transpose() + slip;
    }

    /// Corrects with a scan (once per scan stamp), and updates the confidence.
    pub fn correct(&mut self, scan: &LaserScan) -> ScanReport {
        if !self.initialized || self.last_scan_ns == Some(scan.stamp_ns) {
            return self.last_report;
        }
        self.last_scan_ns = Some(scan.stamp_ns);
        let (points, spacing) = scan_points(scan);
        let features = lines::extract_lines(&points, &spacing, &self.params.extraction);
        let mut report = ScanReport { extracted: features.len(), valid_points: points.len(), ..Default::default() };
        let range_max = scan.range_max_m as f64;
        let near: Vec<usize> = (0..self.lines.len())
            .filter(|&j| self.lines[j].segment.distance_to(self.x[0], self.x[1]) <= range_max + 0.5)
            .collect();
        let sigma_xy = self.p.fixed_view::<2, 2>(0, 0).symmetric_eigenvalues().max().max(0.0).sqrt();
        let margin = self.params.overlap_margin_m + 2.0 * sigma_xy.min(2.0);
        let mut matches = Vec::new();
        for f in &features {
            if let Some(m) = self.best_match(f, &near, margin) {
                report.matched += 1;
                report.matched_points += f.n_points;
                matches.push(m);
            }
        }
        if !matches.is_empty() {
            report.nis = matches.iter().map(|m| m.d2).sum::<f64>() / (2.0 * matches.len() as f64);
            self.update(&matches);
        }
        self.blend_confidence(report.confidence());
        self.last_report = report;
        report
    }

    /// Lets the confidence decay when no scan arrived for `scan_timeout_s`.
    pub fn age(&mut self, now_ns: u64) {
        let timeout_ns = (self.params.scan_timeout_s * 1e9) as u64;
        let last = self.last_scan_ns.unwrap_or(0);
        if self.initialized && now_ns.saturating_sub(last) > timeout_ns {
            self.blend_confidence(0.0);
        }
    }

    fn blend_confidence(&mut self, instant: f64) {
        let b = self.params.confidence_smoothing;
        self.confidence = ((1.0 - b) * self.confidence + b * instant).clamp(0.0, 1.0);
    }

    /// The estimate as the `pose` datum.
    pub fn estimate(&self, stamp_ns: u64) -> PoseEstimate {
        let mut e = PoseEstimate { stamp_ns, pose: self.pose(), confidence: self.confidence, ..Default::default() };
        e.set_covariance(&self.p);
        e
    }

    fn best_match(&self, f: &LineFeature, near: &[usize], margin: f64) -> Option<Match> {
        let (x, y, th) = (self.x[0], self.x[1], self.x[2]);
        let (c, s) = (th.cos(), th.sin());
        let to_map = |q: [f64; 2]| [x + c * q[0] - s * q[1], y + s * q[0] + c * q[1]];
        let (e1, e2) = (to_map(f.start), to_map(f.end));
        let map_noise = Matrix2::new(self.params.map_sigma_rad.powi(2), 0.0, 0.0, self.params.map_sigma_m.powi(2));
        let mut candidates: Vec<(f64, usize, Match)> = Vec::new();
        for &j in near {
            let line = &self.lines[j];
            let (z_hat, h) = observe(line, &self.x);
            let v = [normalize_angle(f.alpha_rad - z_hat[0]), f.r_m - z_hat[1]];
            let hm = nalgebra::Matrix2x3::new(h[0][0], h[0][1], h[0][2], h[1][0], h[1][1], h[1][2]);
            let r = f.covariance + map_noise;
            let sm = hm * self.p * hm.transpose() + r;
            let Some(s_inv) = sm.try_inverse() else { continue };
            let vv = nalgebra::Vector2::new(v[0], v[1]);
            let d2 = (vv.transpose() * s_inv * vv)[(0, 0)];
            if !(d2.is_finite() && d2 < self.params.gate_chi2) {
                continue;
            }
            if overlap_midpoint(&line.segment, e1, e2, margin).is_none() {
                continue;
            }
            candidates.push((d2, j, Match { v, h, r, d2 }));
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        candidates.into_iter().find(|(_, j, _)| self.visible(*j, e1, e2, margin, near)).map(|(_, _, m)| m)
    }

    /// Whether the part of wall `j` the segment overlaps is in sight of the
    /// predicted position (no other nearby wall crosses the line of sight).
    fn visible(&self, j: usize, e1: [f64; 2], e2: [f64; 2], margin: f64, near: &[usize]) -> bool {
        let Some(q) = overlap_midpoint(&self.lines[j].segment, e1, e2, margin) else { return false };
        let o = [self.x[0], self.x[1]];
        let (dx, dy) = (q[0] - o[0], q[1] - o[1]);
        let len = dx.hypot(dy);
        if len < 0.05 {
            return true;
        }
        let k = (len - 0.03) / len;
        let q = [o[0] + k * dx, o[1] + k * dy];
        near.iter().filter(|&&i| i != j).all(|&i| !segments_cross(o, q, &self.lines[i].segment))
    }

    /// The batch EKF update with all matches (Joseph form).
    fn update(&mut self, matches: &[Match]) {
        let m = 2 * matches.len();
        let mut h = DMatrix::<f64>::zeros(m, 3);
        let mut v = DVector::<f64>::zeros(m);
        let mut r = DMatrix::<f64>::zeros(m, m);
        for (k, mt) in matches.iter().enumerate() {
            for row in 0..2 {
                for col in 0..3 {
                    h[(2 * k + row, col)] = mt.h[row][col];
                }
                v[2 * k + row] = mt.v[row];
                for col in 0..2 {
                    r[(2 * k + row, 2 * k + col)] = mt.r[(row, col)];
                }
            }
        }
        let p = DMatrix::from_column_slice(3, 3, self.p.as_slice());
        let s = &h * &p * h.transpose() + &r;
        let Some(s_inv) = s.try_inverse() else { return };
        let k = &p * h.transpose() * s_inv;
        let dx = &k * v;
        if !dx.iter().all(|d| d.is_finite()) {
            return;
        }
        let i_kh = DMatrix::<f64>::identity(3, 3) - &k * &h;
        let p_new = &i_kh * &p * i_kh.transpose() + &k * r * k.transpose();
        self.x += Vector3::new(dx[0], dx[1], dx[2]);
        self.x[2] = normalize_angle(self.x[2]);
        let p3 = Matrix3::from_column_slice(p_new.as_slice());
        self.p = 0.5 * (p3 + p3.transpose());
    }
}

/// The predicted observation (α̂, r̂) of a map line from pose `x`, and its
/// Jacobian with respect to (x, y, θ).
fn observe(line: &MapLine, x: &Vector3<f64>) -> ([f64; 2], [[f64; 3]; 2]) {
    let (ca, sa) = (line.alpha_rad.cos(), line.alpha_rad.sin());
    let r_hat = line.r_m - (x[0] * ca + x[1] * sa);
    let a_hat = line.alpha_rad - x[2];
    if r_hat >= 0.0 {
        ([normalize_angle(a_hat), r_hat], [[0.0, 0.0, -1.0], [-ca, -sa, 0.0]])
    } else {
        ([normalize_angle(a_hat + std::f64::consts::PI), -r_hat], [[0.0, 0.0, -1.0], [ca, sa, 0.0]])
    }
}

/// The scan's returns as robot-frame points, and the expected spacing from
/// each to the next (range × angular step × beams between them).
fn scan_points(scan: &LaserScan) -> (Vec<[f64; 2]>, Vec<f64>) {
    let idx: Vec<usize> = (0..LASER_BEAMS).filter(|&i| scan.has_return(i)).collect();
    let inc = scan.angle_increment_rad as f64;
    let points: Vec<[f64; 2]> = idx
        .iter()
        .map(|&i| {
            let (a, r) = (scan.angle_rad(i), scan.ranges_m[i] as f64);
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    let spacing = (0..idx.len())
        .map(|k| {
            let beams = if k + 1 < idx.len() { (idx[k + 1] - idx[k]) as f64 } else { 1.0 };
            scan.ranges_m[idx[k]] as f64 * inc * beams
        })
        .collect();
    (points, spacing)
}

/// The middle of the part of `wall` covered by the segment e1–e2 projected
/// onto it, if they overlap by at least half the segment's projected length
/// (the wall's ends extended by `margin`).
fn overlap_midpoint(wall: &Segment, e1: [f64; 2], e2: [f64; 2], margin: f64) -> Option<[f64; 2]> {
    let len = wall.length_m();
    let u = [(wall.b[0] - wall.a[0]) / len, (wall.b[1] - wall.a[1]) / len];
    let t = |p: [f64; 2]| (p[0] - wall.a[0]) * u[0] + (p[1] - wall.a[1]) * u[1];
    let (t1, t2) = (t(e1), t(e2));
    let (lo, hi) = (t1.min(t2), t1.max(t2));
    let overlap = hi.min(len + margin) - lo.max(-margin);
    if overlap < 0.5 * (hi - lo) || overlap <= 0.0 {
        return None;
    }
    let mid = (0.5 * (lo.max(0.0) + hi.min(len))).clamp(0.0, len);
    Some([wall.a[0] + mid * u[0], wall.a[1] + mid * u[1]])
}

/// Whether segment p–q and `wall` cross (proper intersection).
fn segments_cross(p: [f64; 2], q: [f64; 2], wall: &Segment) -> bool {
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let d1 = cross(wall.a, wall.b, p);
    let d2 = cross(wall.a, wall.b, q);
    let d3 = cross(p, q, wall.a);
    let d4 = cross(p, q, wall.b);
    (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d2 != 0.0 && d3 != 0.0 && d4 != 0.0
}

/// The symmetric matrix with its negative eigenvalues set to zero.
fn positive_part(m: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = nalgebra::SymmetricEigen::new(*m);
    let d = eig.eigenvalues.map(|e| e.max(0.0));
    eig.eigenvectors * Matrix3::from_diagonal(&d) * eig.eigenvectors.transpose()
}

/// The `segment_loc` sm function.
pub struct SegmentLoc {
    filter: Localizer,
}

/// Creates `segment_loc` over the map's walls.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    Ok(Box::new(build(params, env)?))
}

fn build(params: &toml::Table, env: &mut FunctionEnv) -> Result<SegmentLoc> {
    let p: SegmentLocParams = parse_params(NAME, params)?;
    p.validate()?;
    if env.map.walls.is_empty() {
        return Err(Error::actor(NAME, "the map has no walls to localize against"));
    }
    Ok(SegmentLoc { filter: Localizer::new(p, &env.map.walls) })
}

impl SmFunction for SegmentLoc {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let now = io.now_ns();
        if let Some(odo) = io.latest::<OdoPose>() {
            self.filter.predict(&odo);
        }
        if !self.filter.is_initialized() {
            return Ok(());
        }
        match io.fresh::<LaserScan>() {
            Some(scan) => {
                self.filter.correct(&scan);
            }
            None => self.filter.age(now),
        }
        io.publish(self.filter.estimate(now));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::data::WheelEncoders;
    use crate::device::{Devices, RobotSpec};
    use crate::map::Map;
    use crate::rng::Rng;
    use crate::sm::odometry::{DeadReckoning, OdometryParams};
    use std::sync::Arc;

    const WHEEL_BASE: f64 = 0.5;

    fn rect(walls: &mut Vec<Segment>, x0: f64, y0: f64, x1: f64, y1: f64) {
        walls.push(Segment::new([x0, y0], [x1, y0]));
        walls.push(Segment::new([x1, y0], [x1, y1]));
        walls.push(Segment::new([x1, y1], [x0, y1]));
        walls.push(Segment::new([x0, y1], [x0, y0]));
    }

    /// Range along a ray to the nearest segment, if within `max`.
    fn ray(walls: &[Segment], o: [f64; 2], a: f64, max: f64) -> Option<f64> {
        let d = [a.cos(), a.sin()];
        let mut best: Option<f64> = None;
        for w in walls {
            let e = [w.b[0] - w.a[0], w.b[1] - w.a[1]];
            let den = d[0] * e[1] - d[1] * e[0];
            if den.abs() < 1e-12 {
                continue;
            }
            let (wx, wy) = (w.a[0] - o[0], w.a[1] - o[1]);
            let t = (wx * e[1] - wy * e[0]) / den;
            let u = (wx * d[1] - wy * d[0]) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) && t <= max && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        }
        best
    }

    /// A scan of `world` (map walls plus anything unmapped) from the true pose.
    fn scan(world: &[Segment], pose: Pose, stamp_ns: u64, rng: &mut Rng) -> LaserScan {
        let mut s = LaserScan { stamp_ns, ..Default::default() };
        let max = s.range_max_m as f64;
        let mut valid = 0;
        for i in 0..LASER_BEAMS {
            let a = pose.theta_rad + s.angle_rad(i);
            s.ranges_m[i] = match ray(world, [pose.x_m, pose.y_m], a, max) {
                Some(r) => {
                    valid += 1;
                    (r + rng.normal(0.01)) as f32
                }
                None => 2.0 * max as f32,
            };
        }
        s.valid_beams = valid;
        s
    }

    /// A robot driven along a path of (v, ω) segments; the odometry integrates
    /// wheel increments with scale errors and noise.
    struct Run {
        truth: Pose,
        wheels: (f64, f64),
        odo: DeadReckoning,
        rng: Rng,
        t_ns: u64,
    }

    impl Run {
        fn new(start: Pose) -> Self {
            let params =
                OdometryParams { initial_pose_m_rad: [start.x_m, start.y_m, start.theta_rad], ..Default::default() };
            let mut odo = DeadReckoning::new(params, WHEEL_BASE);
            odo.update(&WheelEncoders::default());
            Self { truth: start, wheels: (0.0, 0.0), odo, rng: Rng::new(9, 0), t_ns: 0 }
        }

        /// Advances 20 ms at (v, ω).
        fn tick(&mut self, v: f64, w: f64) {
            let dt = 0.02;
            let mid = self.truth.theta_rad + 0.5 * w * dt;
            self.truth.x_m += v * dt * mid.cos();
            self.truth.y_m += v * dt * mid.sin();
            self.truth.theta_rad = normalize_angle(self.truth.theta_rad + w * dt);
            let dl = (v - 0.5 * w * WHEEL_BASE) * dt;
            let dr = (v + 0.5 * w * WHEEL_BASE) * dt;
            // Drift: the left wheel reads 1.5 % long, the right 0.5 % short, plus noise.
            self.wheels.0 += dl * 1.015 + self.rng.normal(2e-4);
            self.wheels.1 += dr * 0.995 + self.rng.normal(2e-4);
            self.t_ns += 20_000_000;
            self.odo.update(&WheelEncoders { stamp_ns: self.t_ns, left_m: self.wheels.0, right_m: self.wheels.1 });
        }
    }

    fn localizer_for(walls: &[Segment]) -> Box<SegmentLoc> {
        let mut env = FunctionEnv {
            map: Arc::new(Map { walls: walls.to_vec(), ..Default::default() }),
            robot: RobotSpec::default(),
            devices: Devices::default(),
            seed: 0,
        };
        Box::new(build(&toml::Table::new(), &mut env).unwrap())
    }

    /// Drives `run` with `speeds(t)` for `seconds`, stepping the localizer at
    /// 10 Hz with odometry and a scan of `world(t)`; calls `check` after each step.
    fn drive(
        run: &mut Run,
        f: &mut SegmentLoc,
        io: &mut MemoryIo,
        seconds: f64,
        speeds: impl Fn(f64) -> (f64, f64),
        world: impl Fn(f64) -> Vec<Segment>,
        mut check: impl FnMut(&Run, &SegmentLoc, &PoseEstimate),
    ) {
        let ticks = (seconds / 0.02).round() as usize;
        for k in 0..ticks {
            let t = k as f64 * 0.02;
            let (v, w) = speeds(t);
            run.tick(v, w);
            if k % 5 == 4 {
                io.put(run.odo.odo_pose(run.t_ns));
                let s = scan(&world(t), run.truth, run.t_ns, &mut run.rng);
                io.put(s);
                io.step(f, run.t_ns).unwrap();
                let e = io.published::<PoseEstimate>().unwrap();
                check(run, f, &e);
            }
        }
    }

    fn room() -> Vec<Segment> {
        let mut walls = Vec::new();
        rect(&mut walls, 0.0, 0.0, 12.0, 8.0);
        rect(&mut walls, 5.0, 3.5, 6.0, 4.5); // a pillar
        walls.push(Segment::new([9.0, 8.0], [9.0, 6.5])); // a wall stub
        walls
    }

    #[test]
    fn tracks_within_a_few_cm_while_odometry_drifts_in_a_room() {
        let walls = room();
        let start = Pose::new(2.0, 1.5, 0.0);
        let mut run = Run::new(start);
        let mut f = localizer_for(&walls);
        let mut io = MemoryIo::new();
        io.put(run.odo.odo_pose(0));
        io.step(f.as_mut(), 0).unwrap();
        let (mut worst_pos, mut worst_th) = (0.0f64, 0.0f64);
        let mut confidences = Vec::new();
        // Two loops around the pillar at 0.5 m/s: 6 m and 3 m legs joined by quarter turns.
        let speeds = |t: f64| {
            let phase = t % 26.0;
            let turning = (12.0..16.0).contains(&phase) || phase >= 22.0;
            if turning {
                (0.3, std::f64::consts::FRAC_PI_2 / 4.0)
            } else {
                (0.5, 0.0)
            }
        };
        let walls_for_scan = walls.clone();
        drive(
            &mut run,
            &mut f,
            &mut io,
            104.0,
            speeds,
            |_| walls_for_scan.clone(),
            |run, _, e| {
                worst_pos = worst_pos.max(e.pose.distance_to(&run.truth));
                worst_th = worst_th.max(normalize_angle(e.pose.theta_rad - run.truth.theta_rad).abs());
                confidences.push(e.confidence);
            },
        );
        let odo_err = run.odo.pose().distance_to(&run.truth);
        let last = io.published::<PoseEstimate>().unwrap();
        eprintln!("room: worst {worst_pos:.3} m, {worst_th:.4} rad; odometry off by {odo_err:.2} m");
        assert!(odo_err > 0.5, "the odometry should drift, {odo_err}");
        assert!(worst_pos < 0.06, "{worst_pos}");
        assert!(worst_th < 0.03, "{worst_th}");
        assert!(last.position_sigma_m() < 0.05, "{}", last.position_sigma_m());
        let mean_conf = confidences.iter().sum::<f64>() / confidences.len() as f64;
        assert!(mean_conf > 0.7, "{mean_conf}");
    }

    #[test]
    fn in_a_long_corridor_the_along_axis_variance_grows() {
        // 2.4 m wide corridor, 100 m long: its ends are beyond the laser's 8 m.
        let walls = vec![Segment::new([-50.0, 0.0], [50.0, 0.0]), Segment::new([-50.0, 2.4], [50.0, 2.4])];
        let mut run = Run::new(Pose::new(0.0, 1.2, 0.0));
        let mut f = localizer_for(&walls);
        let mut io = MemoryIo::new();
        io.put(run.odo.odo_pose(0));
        io.step(f.as_mut(), 0).unwrap();
        let mut across = Vec::new();
        let walls_for_scan = walls.clone();
        drive(
            &mut run,
            &mut f,
            &mut io,
            40.0,
            |_| (0.6, 0.0),
            |_| walls_for_scan.clone(),
            |run, _, e| {
                across.push((e.pose.y_m - run.truth.y_m).abs());
            },
        );
        let e = io.published::<PoseEstimate>().unwrap();
        let (var_x, var_y, var_th) = (e.covariance[0], e.covariance[4], e.covariance[8]);
        eprintln!("corridor: var x {var_x:.2e}, var y {var_y:.2e}, var th {var_th:.2e}");
        // 24 m driven: the along variance has grown from 0.05² by the odometry's k_d · 24 m.
        assert!(var_x > 0.01, "{var_x}");
        assert!(var_x > 50.0 * var_y, "{var_x} vs {var_y}");
        assert!(var_y < 0.02f64.powi(2) && var_th < 0.01f64.powi(2));
        // The along error (the odometry's 0.5 % scale error) is consistent with its variance.
        let along = (e.pose.x_m - run.truth.x_m).abs();
        assert!(along < 3.0 * var_x.sqrt() && along > 0.03, "{along} vs σ {}", var_x.sqrt());
        assert!(across.iter().all(|&d| d < 0.05), "{:?}", across.iter().fold(0.0f64, |a, &b| a.max(b)));
        assert!(f.filter.last_report().matched >= 2);
    }

    #[test]
    fn occlusion_by_unmapped_obstacles_lowers_the_confidence() {
        let walls = room();
        let mut run = Run::new(Pose::new(2.0, 2.0, 0.0));
        let mut f = localizer_for(&walls);
        let mut io = MemoryIo::new();
        io.put(run.odo.odo_pose(0));
        io.step(f.as_mut(), 0).unwrap();
        let walls_for_scan = walls.clone();
        drive(&mut run, &mut f, &mut io, 4.0, |_| (0.3, 0.0), |_| walls_for_scan.clone(), |_, _, _| {});
        let clear = io.published::<PoseEstimate>().unwrap();
        // A crowd of unmapped small boxes around the robot (people, chairs) hides most of the walls.
        let mut clutter = walls.clone();
        let mut rng = Rng::new(5, 1);
        for k in 0..12 {
            let a = -1.45 + 2.9 * k as f64 / 11.0;
            let d = 0.9 + rng.range(0.0, 0.3);
            let (cx, cy) = (run.truth.x_m + d * a.cos(), run.truth.y_m + d * a.sin());
            rect(&mut clutter, cx - 0.1, cy - 0.1, cx + 0.1, cy + 0.1);
        }
        // The robot moves on among them (they move with it).
        let x0 = run.truth.x_m;
        drive(
            &mut run,
            &mut f,
            &mut io,
            4.0,
            |_| (0.3, 0.0),
            |t| {
                let dx = 0.3 * t;
                let moved = |p: [f64; 2]| if p[0] > x0 - 0.5 { [p[0] + dx, p[1]] } else { p };
                let (mapped, unmapped) = clutter.split_at(walls.len());
                mapped.iter().copied().chain(unmapped.iter().map(|s| Segment::new(moved(s.a), moved(s.b)))).collect()
            },
            |_, _, _| {},
        );
        let occluded = io.published::<PoseEstimate>().unwrap();
        let report = f.filter.last_report();
        eprintln!("clear {:.2}, occluded {:.2}, {report:?}", clear.confidence, occluded.confidence);
        assert!(clear.confidence > 0.8, "{}", clear.confidence);
        assert!(occluded.confidence < 0.5 && occluded.confidence < 0.6 * clear.confidence, "{}", occluded.confidence);
        assert!((report.matched_points as f64) < 0.5 * report.valid_points as f64, "{report:?}");
        let trace = |e: &PoseEstimate| e.covariance[0] + e.covariance[4] + e.covariance[8];
        assert!(trace(&occluded) > trace(&clear), "{} vs {}", trace(&occluded), trace(&clear));
    }

    #[test]
    fn without_matches_the_covariance_grows_and_without_scans_confidence_decays() {
        let walls = room();
        let mut f = localizer_for(&walls);
        let mut run = Run::new(Pose::new(2.0, 2.0, 0.0));
        let mut io = MemoryIo::new();
        io.put(run.odo.odo_pose(0));
        io.step(f.as_mut(), 0).unwrap();
        let walls_for_scan = walls.clone();
        drive(&mut run, &mut f, &mut io, 2.0, |_| (0.3, 0.0), |_| walls_for_scan.clone(), |_, _, _| {});
        let before = io.published::<PoseEstimate>().unwrap();
        // The laser goes silent: odometry only for 3 s.
        for k in 0..150 {
            run.tick(0.5, 0.0);
            if k % 5 == 4 {
                io.put(run.odo.odo_pose(run.t_ns));
                io.step(f.as_mut(), run.t_ns).unwrap();
            }
        }
        let after = io.published::<PoseEstimate>().unwrap();
        assert!(after.position_sigma_m() > 1.5 * before.position_sigma_m());
        assert!(after.confidence < 0.05 && before.confidence > 0.7, "{} {}", before.confidence, after.confidence);
    }

    #[test]
    fn nan_and_empty_scans_do_not_panic_or_corrupt_the_state() {
        let walls = room();
        let mut f = localizer_for(&walls);
        let mut io = MemoryIo::new();
        let run = Run::new(Pose::new(2.0, 2.0, 0.3));
        // Nothing published before the first odometry.
        io.put(LaserScan::default());
        io.step(f.as_mut(), 0).unwrap();
        assert!(io.published::<PoseEstimate>().is_none());
        io.put(run.odo.odo_pose(0));
        let mut s = LaserScan { stamp_ns: 1, ..Default::default() };
        s.ranges_m = [f32::NAN; LASER_BEAMS];
        s.ranges_m[100] = 3.0;
        io.put(s);
        io.step(f.as_mut(), 1).unwrap();
        let mut odo_nan = run.odo.odo_pose(2);
        odo_nan.estimate.pose.x_m = f64::NAN;
        io.put(odo_nan);
        io.put(LaserScan { stamp_ns: 2, ..Default::default() });
        io.step(f.as_mut(), 2).unwrap();
        let e = io.published::<PoseEstimate>().unwrap();
        assert!(e.pose.x_m == 2.0 && e.pose.theta_rad == 0.3);
        assert!(e.covariance.iter().all(|v| v.is_finite()) && e.confidence == 0.0);
    }

    #[test]
    fn the_observation_jacobian_matches_finite_differences_on_both_sides_of_a_line() {
        let loc = Localizer::new(SegmentLocParams::default(), &[Segment::new([-5.0, 3.0], [5.0, 1.0])]);
        let line = loc.lines[0];
        for pose in [Vector3::new(0.5, 0.5, 0.2), Vector3::new(1.0, 4.0, -0.4)] {
            let (z, h) = observe(&line, &pose);
            for col in 0..3 {
                let mut dp = pose;
                dp[col] += 1e-6;
                let (z2, _) = observe(&line, &dp);
                for row in 0..2 {
                    let num = normalize_angle(z2[row] - z[row]) / 1e-6;
                    assert!((num - h[row][col]).abs() < 1e-4, "row {row} col {col}: {num} vs {}", h[row][col]);
                }
            }
            // The predicted line, seen from the pose, is the wall: r̂ = distance to it.
            assert!((z[1] - line.segment.distance_to(pose[0], pose[1])).abs() < 1e-9);
        }
    }

    #[test]
    fn the_hidden_face_of_a_thick_wall_is_not_visible() {
        // A 10 cm thick wall: faces y = 3.95 (seen from below) and y = 4.05 (hidden).
        let mut walls = Vec::new();
        rect(&mut walls, 4.0, 3.95, 8.0, 4.05);
        let mut loc = Localizer::new(SegmentLocParams::default(), &walls);
        loc.x = Vector3::new(6.0, 2.0, std::f64::consts::FRAC_PI_2);
        let near: Vec<usize> = (0..loc.lines.len()).collect();
        let face = |y: f64| loc.lines.iter().position(|l| l.segment.a[1] == y && l.segment.b[1] == y).unwrap();
        let (e1, e2) = ([5.0, 3.95], [7.0, 3.95]);
        assert!(loc.visible(face(3.95), e1, e2, 0.3, &near));
        assert!(!loc.visible(face(4.05), [5.0, 4.05], [7.0, 4.05], 0.3, &near));
        // A segment beside the wall's extent does not overlap it.
        assert!(overlap_midpoint(&walls[face(3.95)], [9.0, 3.95], [11.0, 3.95], 0.3).is_none());
        assert!(overlap_midpoint(&walls[face(3.95)], [7.5, 3.95], [8.5, 3.95], 0.3).is_some());
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut env = FunctionEnv {
            map: Arc::new(Map { walls: room(), ..Default::default() }),
            robot: RobotSpec::default(),
            devices: Devices::default(),
            seed: 0,
        };
        let e = create(&toml::from_str("gate = 3.0").unwrap(), &mut env).err().unwrap().to_string();
        assert!(e.contains("segment_loc") && e.contains("gate"), "{e}");
        let e = create(&toml::from_str("[extraction]\nsplit = 0.1").unwrap(), &mut env).err().unwrap().to_string();
        assert!(e.contains("segment_loc") && e.contains("split"), "{e}");
        let e = create(&toml::from_str("confidence_smoothing = 0.0").unwrap(), &mut env).err().unwrap().to_string();
        assert!(e.contains("confidence_smoothing"), "{e}");
        env.map = Arc::new(Map::default());
        let e = create(&toml::Table::new(), &mut env).err().unwrap().to_string();
        assert!(e.contains("segment_loc") && e.contains("walls"), "{e}");
    }
}
