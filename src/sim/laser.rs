//! The SICK-like laser model: 361 beams over 180° at 0.5°, ray-cast from
//! the robot's true pose against the static scene (parry2d), the people and
//! the walls' free ends (analytic discs, see [`WALL_END_RADIUS_M`]), with Gaussian range noise, random drop-outs and a
//! maximum range. A beam with no return reads `range_max_m + NO_RETURN_MARGIN_M`.

use crate::data::{LaserScan, Pose, LASER_BEAMS};
use crate::rng::Rng;

use super::scene::{Scene, WALL_END_RADIUS_M};

/// How far beyond `range_max_m` a beam without a return reads, metres.
pub const NO_RETURN_MARGIN_M: f64 = 1.0;

/// The laser's imperfections and rate, as the world file's `[laser]` table gives them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserSpec {
    /// Standard deviation of the Gaussian range noise, metres.
    pub range_sigma_m: f64,
    /// Probability that a beam which hits something reports no return.
    pub dropout_probability: f64,
    /// Scans per second the device produces.
    pub scan_rate_hz: f64,
}

impl Default for LaserSpec {
    fn default() -> Self {
        Self { range_sigma_m: 0.01, dropout_probability: 0.0, scan_rate_hz: 37.5 }
    }
}

/// A disc the laser sees besides the static scene (a person).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    pub centre: [f64; 2],
    pub radius_m: f64,
}

/// Distance along a unit ray to a disc, if it is hit in front of the origin.
pub fn ray_disc(origin: [f64; 2], dir: [f64; 2], disc: &Disc) -> Option<f64> {
    let (ox, oy) = (origin[0] - disc.centre[0], origin[1] - disc.centre[1]);
    let b = ox * dir[0] + oy * dir[1];
    let c = ox * ox + oy * oy - disc.radius_m * disc.radius_m;
    let disc2 = b * b - c;
    if disc2 < 0.0 {
        return None;
    }
    let s = disc2.sqrt();
    let t = if -b - s >= 0.0 { -b - s } else { -b + s };
    (t >= 0.0).then_some(t)
}

/// One scan from `pose`: true distances to the nearest surface, then noise and drop-outs from `rng`.
pub fn scan(
    scene: &Scene,
    discs: &[Disc],
    pose: &Pose,
    range_max_m: f64,
    spec: &LaserSpec,
    rng: &mut Rng,
    stamp_ns: u64,
) -> LaserScan {
    let mut out = LaserScan { stamp_ns, range_max_m: range_max_m as f32, ..LaserScan::default() };
    let origin = [pose.x_m, pose.y_m];
    let no_return = (range_max_m + NO_RETURN_MARGIN_M) as f32;
    let mut valid = 0;
    let wall_ends: Vec<Disc> =
        scene.free_ends_near(origin, range_max_m).map(|centre| Disc { centre, radius_m: WALL_END_RADIUS_M }).collect();
    for i in 0..LASER_BEAMS {
        let a = pose.theta_rad + out.angle_rad(i);
        let dir = [a.cos(), a.sin()];
        let mut hit = scene.cast_ray(origin, dir, range_max_m);
        for d in discs.iter().chain(&wall_ends) {
            if let Some(t) = ray_disc(origin, dir, d).filter(|&t| t <= range_max_m) {
                hit = Some(hit.map_or(t, |h| h.min(t)));
            }
        }
        let noise = rng.normal(spec.range_sigma_m);
        let dropped = spec.dropout_probability > 0.0 && rng.uniform() < spec.dropout_probability;
        out.ranges_m[i] = match hit {
            Some(r) if !dropped => {
                valid += 1;
                (r + noise).clamp(0.0, range_max_m) as f32
            }
            _ => no_return,
        };
    }
    out.valid_beams = valid;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_disc_from_outside_and_inside() {
        let d = Disc { centre: [5.0, 0.0], radius_m: 1.0 };
        assert!((ray_disc([0.0, 0.0], [1.0, 0.0], &d).unwrap() - 4.0).abs() < 1e-12);
        assert!(ray_disc([0.0, 0.0], [-1.0, 0.0], &d).is_none());
        assert!(ray_disc([0.0, 0.0], [0.0, 1.0], &d).is_none());
        assert!((ray_disc([5.0, 0.0], [1.0, 0.0], &d).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_wall_seen_edge_on_from_a_doorway_shows_its_end() {
        use crate::sim::shape::Shape;
        // A thin wall from (4, 10) eastward; the robot stands in the doorway
        // west of it, 5 mm below the wall's line, facing along it.
        let scene = Scene::new(&[Shape::Polyline(vec![[4.0, 10.0], [10.0, 10.0]])]);
        let spec = LaserSpec { range_sigma_m: 0.0, ..LaserSpec::default() };
        let s = scan(&scene, &[], &Pose::new(3.7, 9.995, 0.0), 8.0, &spec, &mut Rng::new(1, 0), 0);
        let nearest = s.returns().map(|(_, r)| r).fold(f64::INFINITY, f64::min);
        assert!((nearest - (0.3 - WALL_END_RADIUS_M)).abs() < 0.01, "the end 0.3 m ahead reads {nearest}");
    }
}
