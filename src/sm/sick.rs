//! `sick`: the laser range finder driver (SICK LMS-like, 180° at 0.5°).
//!
//! Each step takes the device's newest scan, validates it and publishes it
//! as `laser_scan`. Validation:
//! - the angle fields must describe a fan of [`LASER_BEAMS`] beams within
//!   one turn: `angle_min_rad` finite in [−π, π], `angle_increment_rad`
//!   finite and positive, the whole fan at most 2π wide, and `range_max_m`
//!   finite and positive; otherwise the scan is rejected with an error
//!   naming the field (and nothing is published);
//! - a range that is NaN, infinite, negative, below `range_min_m` or beyond
//!   the range limit becomes "no return", stored as [`no_return_m`]
//!   (2 × range_max, finite, so that a consumer doing arithmetic on it never
//!   meets NaN or infinity);
//! - `valid_beams` is recounted.
//!
//! A device that reports a fault (an external driver gone silent) makes the
//! step fail with the device's reason.
//!
//! The range limit is the scan's own `range_max_m`, lowered to the robot's
//! `laser_range_max_m` or to the `range_max_m` parameter when those are smaller.

use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::LaserScan;
use crate::device::LaserDevice;
use crate::error::{Error, Result};
use crate::sm::{parse_params, FunctionEnv};

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: super::wiring::Wiring = super::wiring::Wiring { reads: &[], writes: &[<LaserScan as Datum>::NAME] };

const NAME: &str = "sick";

/// Parameters of `sick` (`[parameters.sick]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SickParams {
    /// Returns closer than this are treated as no return (the sensor's blind zone), metres.
    pub range_min_m: f64,
    /// Upper range limit, metres; `None` uses the robot's `laser_range_max_m`.
    pub range_max_m: Option<f64>,
}

impl Default for SickParams {
    fn default() -> Self {
        Self { range_min_m: 0.05, range_max_m: None }
    }
}

/// The value a beam without return holds: twice the range limit.
pub fn no_return_m(range_max_m: f32) -> f32 {
    2.0 * range_max_m
}

/// Checks a scan's angle and range fields and normalizes its ranges (see the
/// module doc). The error names the offending field.
pub fn validate_scan(
    mut scan: LaserScan,
    range_min_m: f64,
    range_limit_m: f64,
) -> std::result::Result<LaserScan, String> {
    if let Some(why) = scan.geometry_error() {
        return Err(why);
    }
    let limit = (scan.range_max_m as f64).min(range_limit_m) as f32;
    scan.range_max_m = limit;
    let none = no_return_m(limit);
    let mut valid = 0;
    for r in scan.ranges_m.iter_mut() {
        if r.is_finite() && *r as f64 >= range_min_m && *r <= limit {
            valid += 1;
        } else {
            *r = none;
        }
    }
    scan.valid_beams = valid;
    Ok(scan)
}

/// The `sick` sm function.
pub struct Sick {
    laser: Box<dyn LaserDevice>,
    range_min_m: f64,
    range_limit_m: f64,
    rejected_scans: u64,
}

impl Sick {
    /// Scans rejected so far for inconsistent fields.
    pub fn rejected_scans(&self) -> u64 {
        self.rejected_scans
    }
}

/// Creates `sick`; takes the `laser` device.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    Ok(Box::new(build(params, env)?))
}

fn build(params: &toml::Table, env: &mut FunctionEnv) -> Result<Sick> {
    let p: SickParams = parse_params(NAME, params)?;
    if !(p.range_min_m.is_finite() && p.range_min_m >= 0.0) {
        return Err(Error::invalid(format!(
            "parameters of \"{NAME}\": key 'range_min_m': expected a non-negative number, found {}",
            p.range_min_m
        )));
    }
    let limit = p.range_max_m.unwrap_or(env.robot.laser_range_max_m);
    if !(limit.is_finite() && limit > p.range_min_m) {
        return Err(Error::invalid(format!(
            "parameters of \"{NAME}\": key 'range_max_m': expected a finite range above range_min_m, found {limit}"
        )));
    }
    let laser = env
        .devices
        .laser
        .take()
        .ok_or_else(|| Error::actor(NAME, "device \"laser\" is not available (absent or already claimed)"))?;
    Ok(Sick { laser, range_min_m: p.range_min_m, range_limit_m: limit, rejected_scans: 0 })
}

impl SmFunction for Sick {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let now = io.now_ns();
        let Some(raw) = self.laser.read_scan(now) else {
            return match self.laser.fault() {
                Some(why) => Err(Error::actor(NAME, format!("laser device: {why}"))),
                None => Ok(()),
            };
        };
        match validate_scan(raw, self.range_min_m, self.range_limit_m) {
            Ok(mut scan) => {
                scan.stamp_ns = now;
                io.publish(scan);
                Ok(())
            }
            Err(why) => {
                self.rejected_scans += 1;
                Err(Error::actor(NAME, format!("scan at {now} ns rejected: {why}")))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::data::LASER_BEAMS;
    use crate::device::{Devices, RobotSpec};
    use crate::map::Map;
    use std::collections::VecDeque;
    use std::sync::Arc;

    struct Queue(VecDeque<LaserScan>);
    impl LaserDevice for Queue {
        fn read_scan(&mut self, _now_ns: u64) -> Option<LaserScan> {
            self.0.pop_front()
        }
    }

    fn scan_with(f: impl Fn(usize) -> f32) -> LaserScan {
        let mut s = LaserScan::default();
        for i in 0..LASER_BEAMS {
            s.ranges_m[i] = f(i);
        }
        s
    }

    fn env_with(laser: Option<Box<dyn LaserDevice>>) -> FunctionEnv {
        FunctionEnv {
            map: Arc::new(Map::default()),
            robot: RobotSpec::default(),
            devices: Devices { laser, ..Default::default() },
            seed: 0,
        }
    }

    #[test]
    fn a_good_scan_passes_and_is_counted() {
        let s = validate_scan(scan_with(|i| 1.0 + i as f32 * 0.01), 0.05, 8.0).unwrap();
        assert_eq!(s.valid_beams, LASER_BEAMS as u32);
        assert_eq!(s.ranges_m[10], 1.1);
    }

    #[test]
    fn nan_negative_infinite_and_far_ranges_become_no_return() {
        let bad = [f32::NAN, -1.0, f32::INFINITY, f32::NEG_INFINITY, 0.01, 9.0];
        let s = validate_scan(scan_with(|i| if i < bad.len() { bad[i] } else { 3.0 }), 0.05, 8.0).unwrap();
        assert_eq!(s.valid_beams, (LASER_BEAMS - bad.len()) as u32);
        for i in 0..bad.len() {
            assert!(!s.has_return(i) && s.ranges_m[i] == 16.0, "beam {i}: {}", s.ranges_m[i]);
        }
        assert!(s.ranges_m.iter().all(|r| r.is_finite()));
        assert_eq!(s.points().count(), LASER_BEAMS - bad.len());
    }

    #[test]
    fn the_range_limit_is_the_smaller_of_scan_and_robot() {
        let s = validate_scan(scan_with(|_| 6.0), 0.05, 5.0).unwrap();
        assert_eq!((s.range_max_m, s.valid_beams), (5.0, 0));
    }

    #[test]
    fn inconsistent_angles_are_rejected_naming_the_field() {
        let mut s = LaserScan { angle_increment_rad: f32::NAN, ..Default::default() };
        assert!(validate_scan(s, 0.05, 8.0).unwrap_err().contains("angle_increment_rad"));
        s.angle_increment_rad = 0.1;
        assert!(validate_scan(s, 0.05, 8.0).unwrap_err().contains("wider than one turn"));
        let s = LaserScan { angle_min_rad: 4.0, ..Default::default() };
        assert!(validate_scan(s, 0.05, 8.0).unwrap_err().contains("angle_min_rad"));
        let s = LaserScan { range_max_m: 0.0, ..Default::default() };
        assert!(validate_scan(s, 0.05, 8.0).unwrap_err().contains("range_max_m"));
    }

    #[test]
    fn the_function_publishes_stamped_scans_and_reports_bad_ones() {
        let mut bad = scan_with(|_| 2.0);
        bad.angle_increment_rad = -0.01;
        let q = Queue(VecDeque::from([scan_with(|i| if i % 2 == 0 { f32::NAN } else { 2.0 }), bad]));
        let mut env = env_with(Some(Box::new(q)));
        let mut f = build(&toml::Table::new(), &mut env).unwrap();
        let mut io = MemoryIo::new();
        io.step(&mut f, 7).unwrap();
        let s = io.published::<LaserScan>().unwrap();
        assert_eq!((s.stamp_ns, s.valid_beams), (7, 180));
        let e = io.step(&mut f, 8).unwrap_err().to_string();
        assert!(e.contains("sick") && e.contains("angle_increment_rad"), "{e}");
        assert_eq!((f.rejected_scans(), io.all_published::<LaserScan>().len()), (1, 1));
        // No new scan: nothing published, no error.
        io.step(&mut f, 9).unwrap();
        assert_eq!(io.all_published::<LaserScan>().len(), 1);
    }

    #[test]
    fn bad_parameters_and_a_missing_device_are_named() {
        let params: toml::Table = toml::from_str("range_maximum = 3.0").unwrap();
        let e = create(&params, &mut env_with(Some(Box::new(Queue(VecDeque::new()))))).err().unwrap().to_string();
        assert!(e.contains("sick") && e.contains("range_maximum"), "{e}");
        let params: toml::Table = toml::from_str("range_max_m = -3.0").unwrap();
        let e = create(&params, &mut env_with(Some(Box::new(Queue(VecDeque::new()))))).err().unwrap().to_string();
        assert!(e.contains("range_max_m"), "{e}");
        let e = create(&toml::Table::new(), &mut env_with(None)).err().unwrap().to_string();
        assert!(e.contains("sick") && e.contains("laser"), "{e}");
    }
}
