//! A planar laser range scan (SICK LMS-like: 180°, 0.5° steps).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// Number of beams of a scan: 180° at 0.5° resolution, both ends included.
pub const LASER_BEAMS: usize = 361;

/// One laser scan in the sensor frame (which coincides with the robot frame).
/// Beam `i` points at `angle_min_rad + i * angle_increment_rad`. A beam with
/// no return holds a range greater than `range_max_m`; `valid_beams` counts
/// the beams with a return. Datum `laser_scan`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::LaserScan")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.LaserScan")]
pub struct LaserScan {
    pub stamp_ns: u64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub angle_min_rad: f32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub angle_increment_rad: f32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub range_max_m: f32,
    pub valid_beams: u32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    #[schemars(schema_with = "json_float::schema::<[f32; LASER_BEAMS]>")]
    pub ranges_m: [f32; LASER_BEAMS],
}

impl Default for LaserScan {
    fn default() -> Self {
        Self {
            stamp_ns: 0,
            angle_min_rad: -std::f32::consts::FRAC_PI_2,
            angle_increment_rad: std::f32::consts::PI / (LASER_BEAMS as f32 - 1.0),
            range_max_m: 8.0,
            valid_beams: 0,
            ranges_m: [f32::INFINITY; LASER_BEAMS],
        }
    }
}

impl LaserScan {
    /// Why the angle and range fields do not describe a fan of
    /// [`LASER_BEAMS`] beams within one turn, naming the field; `None` when
    /// they do: `angle_min_rad` finite in [−π, π], `angle_increment_rad`
    /// finite and positive with the whole fan at most 2π wide, `range_max_m`
    /// finite and positive.
    pub fn geometry_error(&self) -> Option<String> {
        use std::f32::consts::PI;
        let field = |name: &str, what: &str, v: f32| Some(format!("field '{name}': {what}, found {v}"));
        if !(self.angle_min_rad.is_finite() && (-PI - 1e-4..=PI + 1e-4).contains(&self.angle_min_rad)) {
            return field("angle_min_rad", "expected a finite angle in [-pi, pi]", self.angle_min_rad);
        }
        if !(self.angle_increment_rad.is_finite() && self.angle_increment_rad > 0.0) {
            return field("angle_increment_rad", "expected a finite positive step", self.angle_increment_rad);
        }
        let span = self.angle_increment_rad as f64 * (LASER_BEAMS - 1) as f64;
        if span > 2.0 * std::f64::consts::PI + 1e-4 {
            return field(
                "angle_increment_rad",
                "the fan of 361 beams is wider than one turn",
                self.angle_increment_rad,
            );
        }
        if !(self.range_max_m.is_finite() && self.range_max_m > 0.0) {
            return field("range_max_m", "expected a finite positive range", self.range_max_m);
        }
        None
    }

    /// The bearing of beam `i` in the robot frame, in radians.
    pub fn angle_rad(&self, i: usize) -> f64 {
        self.angle_min_rad as f64 + i as f64 * self.angle_increment_rad as f64
    }

    /// The bearings of the first and last beams, lowest first, rad.
    pub fn field_of_view_rad(&self) -> (f64, f64) {
        let (a, b) = (self.angle_rad(0), self.angle_rad(LASER_BEAMS - 1));
        (a.min(b), a.max(b))
    }

    /// Whether beam `i` saw an obstacle within range.
    pub fn has_return(&self, i: usize) -> bool {
        let r = self.ranges_m[i];
        r.is_finite() && r > 0.0 && r <= self.range_max_m
    }

    /// The beams with a return, as (bearing rad, range m), robot frame.
    pub fn returns(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..LASER_BEAMS).filter(|&i| self.has_return(i)).map(|i| (self.angle_rad(i), self.ranges_m[i] as f64))
    }

    /// The beams with a return as points in the robot frame (x forward, y left).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.returns().map(|(a, r)| (r * a.cos(), r * a.sin()))
    }
}
