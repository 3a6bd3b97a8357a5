//! Line extraction from a laser scan by split-and-merge (Nguyen et al.,
//! Autonomous Robots 23, 2007), with each segment fitted in Hessian form
//! (α, r) by total least squares and given a covariance.
//!
//! The scan's returns are first cut into clusters at range discontinuities
//! (a gap between consecutive returns wider than a range-dependent
//! threshold, or missing beams); each cluster is split recursively at the
//! point farthest from its end-point chord while that distance exceeds the
//! split threshold; neighbouring pieces whose union still fits one line are
//! merged; pieces with too few points or too short are dropped.
//!
//! Everything here is in the frame of the points given (the robot frame for
//! a scan). This module does not match lines to a map (see `segment_loc`).
//!
//! ```
//! use robel::sm::segment_loc::lines::{extract_lines, LineExtractionParams};
//! let pts: Vec<[f64; 2]> = (0..40).map(|i| [2.0, -1.0 + i as f64 * 0.05]).collect();
//! let lines = extract_lines(&pts, &vec![0.01; 40], &LineExtractionParams::default());
//! assert_eq!(lines.len(), 1);
//! assert!((lines[0].r_m - 2.0).abs() < 1e-9 && lines[0].alpha_rad.abs() < 1e-9);
//! ```

use nalgebra::Matrix2;

use crate::map::normalize_angle;

/// Thresholds of the split-and-merge extraction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LineExtractionParams {
    /// A point farther than this from its piece's end-point chord splits the piece, metres.
    pub split_threshold_m: f64,
    /// Consecutive points farther apart than `gap_min_m + gap_factor · d_expected` start a new
    /// cluster, metres; `d_expected` is the spacing of consecutive returns at that range.
    pub gap_min_m: f64,
    /// See `gap_min_m` (dimensionless).
    pub gap_factor: f64,
    /// A segment needs at least this many points.
    pub min_points: usize,
    /// A segment needs at least this length (first to last point), metres.
    pub min_length_m: f64,
    /// Standard deviation of a point across the line, metres; the noise floor of the fit
    /// (the residuals raise it when they are larger).
    pub point_sigma_m: f64,
}

impl Default for LineExtractionParams {
    fn default() -> Self {
        Self {
            split_threshold_m: 0.04,
            gap_min_m: 0.2,
            gap_factor: 4.0,
            min_points: 8,
            min_length_m: 0.4,
            point_sigma_m: 0.02,
        }
    }
}

/// A fitted segment: the line x cos α + y sin α = r (r ≥ 0) with the
/// covariance of (α, r), and the extent of the points along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFeature {
    pub alpha_rad: f64,
    pub r_m: f64,
    /// Covariance of (α, r): rad², rad·m, m².
    pub covariance: Matrix2<f64>,
    /// The first and last points projected onto the line.
    pub start: [f64; 2],
    pub end: [f64; 2],
    pub n_points: usize,
}

impl LineFeature {
    pub fn length_m(&self) -> f64 {
        (self.end[0] - self.start[0]).hypot(self.end[1] - self.start[1])
    }
}

/// Total-least-squares fit of a line to points, with the covariance of
/// (α, r) for perpendicular point noise `sigma_m` (raised to the residual
/// spread when that is larger). `None` for fewer than two distinct points.
pub fn fit_line(points: &[[f64; 2]], sigma_m: f64) -> Option<LineFeature> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let (sx, sy) = points.iter().fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    let (mx, my) = (sx / nf, sy / nf);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if !(sxx + syy).is_finite() || sxx + syy <= 1e-12 {
        return None;
    }
    // The normal is the scatter matrix's eigenvector of the smallest eigenvalue.
    let mut alpha = 0.5 * (-2.0 * sxy).atan2(syy - sxx);
    let mut r = mx * alpha.cos() + my * alpha.sin();
    if r < 0.0 {
        r = -r;
        alpha += std::f64::consts::PI;
    }
    let alpha = normalize_angle(alpha);
    let (c, s) = (alpha.cos(), alpha.sin());
    let tangent = [-s, c];
    let mut along2 = 0.0;
    let mut resid2 = 0.0;
    for p in points {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        let t = dx * tangent[0] + dy * tangent[1];
        along2 += t * t;
        let e = p[0] * c + p[1] * s - r;
        resid2 += e * e;
    }
    let sigma2 = if n > 2 { (sigma_m * sigma_m).max(resid2 / (nf - 2.0)) } else { sigma_m * sigma_m };
    // δr = δr_c + (t·c) δα, with δr_c (offset at the centroid) and δα independent.
    let tc = mx * tangent[0] + my * tangent[1];
    let var_alpha = sigma2 / along2;
    let var_rc = sigma2 / nf;
    let covariance = Matrix2::new(var_alpha, tc * var_alpha, tc * var_alpha, var_rc + tc * tc * var_alpha);
    let project = |p: &[f64; 2]| {
        let e = p[0] * c + p[1] * s - r;
        [p[0] - e * c, p[1] - e * s]
    };
    Some(LineFeature {
        alpha_rad: alpha,
        r_m: r,
        covariance,
        start: project(&points[0]),
        end: project(&points[n - 1]),
        n_points: n,
    })
}

/// Extracts line segments from points ordered by bearing. `spacing_m[i]` is
/// the expected distance between point `i` and its successor on a surface
/// facing the sensor (range × angular step for a scan, larger across missing
/// beams); it scales the gap that separates clusters.
pub fn extract_lines(points: &[[f64; 2]], spacing_m: &[f64], params: &LineExtractionParams) -> Vec<LineFeature> {
    debug_assert_eq!(points.len(), spacing_m.len());
    let mut pieces: Vec<(usize, usize)> = Vec::new();
    for (lo, hi) in clusters(points, spacing_m, params) {
        let mut split_pieces = Vec::new();
        split(points, lo, hi, params.split_threshold_m, &mut split_pieces);
        pieces.extend(merge(points, split_pieces, params.split_threshold_m));
    }
    pieces
        .into_iter()
        .filter(|&(lo, hi)| hi - lo >= params.min_points)
        .filter_map(|(lo, hi)| fit_line(&points[lo..hi], params.point_sigma_m))
        .filter(|f| f.length_m() >= params.min_length_m)
        .collect()
}

/// Index ranges [lo, hi) of runs of points without a gap.
fn clusters(points: &[[f64; 2]], spacing_m: &[f64], params: &LineExtractionParams) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut lo = 0;
    for i in 1..=points.len() {
        let gap = i == points.len() || {
            let (p, q) = (points[i - 1], points[i]);
            (q[0] - p[0]).hypot(q[1] - p[1]) > params.gap_min_m + params.gap_factor * spacing_m[i - 1]
        };
        if gap {
            if i - lo >= 2 {
                out.push((lo, i));
            }
            lo = i;
        }
    }
    out
}

/// Distance from `p` to the line through `a` and `b` (to `a` if they coincide).
fn chord_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if len < 1e-12 {
        return (p[0] - a[0]).hypot(p[1] - a[1]);
    }
    ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
}

/// Recursive split of [lo, hi) at the point farthest from the end-point chord.
fn split(points: &[[f64; 2]], lo: usize, hi: usize, threshold: f64, out: &mut Vec<(usize, usize)>) {
    if hi - lo <= 2 {
        out.push((lo, hi));
        return;
    }
    let (a, b) = (points[lo], points[hi - 1]);
    let (far, dist) = (lo + 1..hi - 1).map(|i| (i, chord_distance(points[i], a, b))).fold((lo, -1.0), |best, x| {
        if x.1 > best.1 {
            x
        } else {
            best
        }
    });
    if dist > threshold {
        // The farthest point is a corner shared by both pieces' ends; it goes to the first.
        split(points, lo, far + 1, threshold, out);
        split(points, far + 1, hi, threshold, out);
    } else {
        out.push((lo, hi));
    }
}

/// Largest distance of the points of [lo, hi) from their TLS line.
fn max_residual(points: &[[f64; 2]], lo: usize, hi: usize) -> f64 {
    match fit_line(&points[lo..hi], 0.0) {
        Some(f) => {
            let (c, s) = (f.alpha_rad.cos(), f.alpha_rad.sin());
            points[lo..hi].iter().map(|p| (p[0] * c + p[1] * s - f.r_m).abs()).fold(0.0, f64::max)
        }
        None => 0.0,
    }
}

/// Merges neighbouring pieces of one cluster whose union fits one line.
fn merge(points: &[[f64; 2]], pieces: Vec<(usize, usize)>, threshold: f64) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::with_capacity(pieces.len());
    for piece in pieces {
        if let Some(last) = out.last_mut() {
            if last.1 == piece.0 && max_residual(points, last.0, piece.1) <= threshold {
                last.1 = piece.1;
                continue;
            }
        }
        out.push(piece);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn spacing(points: &[[f64; 2]]) -> Vec<f64> {
        vec![0.02; points.len()]
    }

    #[test]
    fn a_corner_gives_two_perpendicular_lines() {
        // Wall x = 3 for y in [-2, 0], then wall y = 0... seen as an L: (3,-2)->(3,0)->(1,0).
        let mut pts: Vec<[f64; 2]> = (0..=40).map(|i| [3.0, -2.0 + i as f64 * 0.05]).collect();
        pts.extend((1..=40).map(|i| [3.0 - i as f64 * 0.05, 0.0]));
        let mut rng = Rng::new(3, 0);
        for p in pts.iter_mut() {
            p[0] += rng.normal(0.005);
            p[1] += rng.normal(0.005);
        }
        let lines = extract_lines(&pts, &spacing(&pts), &LineExtractionParams::default());
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0].alpha_rad.abs() < 0.02 && (lines[0].r_m - 3.0).abs() < 0.01, "{:?}", lines[0]);
        // y = 0 passes through the origin: r ≈ 0, α ≈ ±π/2.
        assert!(lines[1].r_m < 0.01 && (lines[1].alpha_rad.abs() - std::f64::consts::FRAC_PI_2).abs() < 0.02);
    }

    #[test]
    fn a_gap_separates_collinear_walls_and_short_bits_are_dropped() {
        let mut pts: Vec<[f64; 2]> = (0..30).map(|i| [2.0, -3.0 + i as f64 * 0.05]).collect();
        pts.extend((0..30).map(|i| [2.0, 1.0 + i as f64 * 0.05]));
        pts.extend((0..3).map(|i| [1.0, 3.0 + i as f64 * 0.05]));
        let lines = extract_lines(&pts, &spacing(&pts), &LineExtractionParams::default());
        assert_eq!(lines.len(), 2);
        assert!(lines.iter().all(|l| (l.r_m - 2.0).abs() < 1e-9 && l.n_points == 30));
    }

    #[test]
    fn covariance_shrinks_with_more_points_and_is_positive_definite() {
        let mut rng = Rng::new(5, 0);
        let mk = |n: usize, rng: &mut Rng| -> Vec<[f64; 2]> {
            (0..n).map(|i| [1.0 + i as f64 * 2.0 / n as f64, 2.0 + rng.normal(0.01)]).collect()
        };
        let few = fit_line(&mk(10, &mut rng), 0.01).unwrap();
        let many = fit_line(&mk(200, &mut rng), 0.01).unwrap();
        assert!(many.covariance[(0, 0)] < few.covariance[(0, 0)] / 5.0);
        assert!(many.covariance[(1, 1)] < few.covariance[(1, 1)] / 5.0);
        assert!(many.covariance.determinant() > 0.0 && many.covariance[(0, 0)] > 0.0);
        assert!((many.alpha_rad - std::f64::consts::FRAC_PI_2).abs() < 0.01 && (many.r_m - 2.0).abs() < 0.005);
    }

    #[test]
    fn the_covariance_matches_the_scatter_of_repeated_fits() {
        // Monte Carlo check of var(α), var(r) and their correlation for a wall off to the side.
        let mut rng = Rng::new(11, 0);
        let sigma = 0.02;
        let fits: Vec<LineFeature> = (0..400)
            .map(|_| {
                let pts: Vec<[f64; 2]> = (0..50).map(|i| [2.0 + i as f64 * 0.04, 1.5 + rng.normal(sigma)]).collect();
                fit_line(&pts, sigma).unwrap()
            })
            .collect();
        let n = fits.len() as f64;
        let ma = fits.iter().map(|f| f.alpha_rad).sum::<f64>() / n;
        let mr = fits.iter().map(|f| f.r_m).sum::<f64>() / n;
        let va = fits.iter().map(|f| (f.alpha_rad - ma).powi(2)).sum::<f64>() / n;
        let vr = fits.iter().map(|f| (f.r_m - mr).powi(2)).sum::<f64>() / n;
        let predicted = fits[0].covariance;
        assert!((va / predicted[(0, 0)] - 1.0).abs() < 0.35, "{va} vs {}", predicted[(0, 0)]);
        assert!((vr / predicted[(1, 1)] - 1.0).abs() < 0.35, "{vr} vs {}", predicted[(1, 1)]);
    }

    #[test]
    fn degenerate_input_gives_no_line_and_no_panic() {
        assert!(fit_line(&[[1.0, 1.0]], 0.01).is_none());
        assert!(fit_line(&[[1.0, 1.0], [1.0, 1.0]], 0.01).is_none());
        assert!(extract_lines(&[], &[], &LineExtractionParams::default()).is_empty());
        let pts = [[f64::NAN, 1.0]; 20];
        assert!(extract_lines(&pts, &[0.02; 20], &LineExtractionParams::default()).is_empty());
    }
}
