//! `/scan` → robel's laser device: a `sensor_msgs/LaserScan` of any fan
//! resampled onto robel's layout ([`LASER_BEAMS`] beams, −90° to +90° at
//! 0.5°, `crates/robel-sm/src/data/laser.rs`).
//!
//! Each of robel's beams takes the range of the ROS beam nearest in angle
//! (nearest neighbour, not interpolation: interpolating across an edge would
//! invent points between a wall and what lies behind it). A robel beam more
//! than half a ROS step outside the ROS fan has no return. Per beam, NaN,
//! ±∞, negative, below `range_min` or above `range_max` is "no return"
//! (`+∞` in robel's scan; `sick` counts it as such).
//!
//! A scan is refused, with the reason, when its geometry is not a fan: a
//! non-finite or zero `angle_increment`, a `ranges` length that does not match
//! `(angle_max − angle_min) / angle_increment + 1` (±1, drivers differ in
//! rounding), a fan wider than one turn, a non-finite or non-positive
//! `range_max`, or a fan that misses robel's field of view altogether.
//! A stamp not after the previous scan's is refused by the caller
//! ([`StampOrder`](super::stamps::StampOrder)).

use crate::data::{LaserScan as RobelScan, LASER_BEAMS};

use super::msgs::LaserScan;

/// How the base's laser is mounted: its bearing offset in the robot frame
/// (a scanner mounted backwards has π), in radians.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Mounting {
    pub yaw_rad: f64,
}

/// Resamples `scan` onto robel's layout, stamped `stamp_ns`; `Err` names
/// the field that makes it no fan.
pub fn resample(scan: &LaserScan, mounting: Mounting, stamp_ns: u64) -> Result<RobelScan, String> {
    let (min, max, inc) = (scan.angle_min as f64, scan.angle_max as f64, scan.angle_increment as f64);
    if !(min.is_finite() && max.is_finite()) {
        return Err(format!("fields 'angle_min', 'angle_max': expected finite angles, found {min}, {max}"));
    }
    if !(inc.is_finite() && inc.abs() > 1e-9) {
        return Err(format!("field 'angle_increment': expected a finite non-zero step, found {inc}"));
    }
    let n = scan.ranges.len();
    if n < 2 {
        return Err(format!("field 'ranges': expected at least 2 beams, found {n}"));
    }
    let expected = (max - min) / inc + 1.0;
    if !(expected.is_finite() && (expected - n as f64).abs() <= 1.5) {
        return Err(format!(
            "field 'ranges': {n} beams, but angle_min {min:.4}, angle_max {max:.4} and angle_increment {inc:.6} \
             describe {expected:.1}"
        ));
    }
    if (inc * (n - 1) as f64).abs() > std::f64::consts::TAU + 1e-3 {
        return Err(format!("field 'angle_increment': a fan of {n} beams at {inc:.6} rad is wider than one turn"));
    }
    let range_max = scan.range_max as f64;
    if !(range_max.is_finite() && range_max > 0.0) {
        return Err(format!("field 'range_max': expected a finite positive range, found {range_max}"));
    }
    let range_min = if scan.range_min.is_finite() { scan.range_min.max(0.0) } else { 0.0 };
    let step = inc.abs();
    let turn = std::f64::consts::TAU / step;
    let mut out = RobelScan { stamp_ns, range_max_m: scan.range_max, ..RobelScan::default() };
    let mut covered = 0;
    for i in 0..LASER_BEAMS {
        // How many ROS steps past the first ROS beam robel's bearing lies, in [−½, turn − ½).
        let rel = (out.angle_rad(i) - mounting.yaw_rad - min) * inc.signum();
        let mut steps = rel.rem_euclid(std::f64::consts::TAU) / step;
        if steps >= turn - 0.5 {
            steps -= turn;
        }
        let k = steps.round().max(0.0) as usize;
        let k = if k == n && n as f64 >= turn - 1.0 { 0 } else { k };
        if k >= n {
            out.ranges_m[i] = f32::INFINITY;
            continue;
        }
        covered += 1;
        let v = scan.ranges[k];
        out.ranges_m[i] = if v.is_finite() && v >= range_min && v <= scan.range_max { v } else { f32::INFINITY };
    }
    if covered == 0 {
        return Err(format!(
            "fields 'angle_min', 'angle_max': the fan [{min:.3}, {max:.3}] rad (mounted at {:.3} rad) misses robel's \
             field of view [-1.571, 1.571] rad",
            mounting.yaw_rad
        ));
    }
    out.valid_beams = (0..LASER_BEAMS).filter(|&i| out.has_return(i)).count() as u32;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    fn scan(min: f32, inc: f32, n: usize, range: impl Fn(usize) -> f32) -> LaserScan {
        LaserScan {
            angle_min: min,
            angle_max: min + inc * (n - 1) as f32,
            angle_increment: inc,
            range_min: 0.1,
            range_max: 10.0,
            ranges: (0..n).map(range).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn a_scan_of_robels_own_layout_passes_unchanged() {
        let s = scan(-PI / 2.0, PI / 360.0, 361, |i| 1.0 + i as f32 * 0.01);
        let r = resample(&s, Mounting::default(), 42).unwrap();
        assert_eq!(r.stamp_ns, 42);
        assert!(r.geometry_error().is_none());
        for i in 0..LASER_BEAMS {
            assert!((r.ranges_m[i] - s.ranges[i]).abs() < 1e-6, "beam {i}");
        }
        assert_eq!(r.valid_beams, 361);
    }

    #[test]
    fn a_360_degree_scan_at_one_degree_fills_the_front_half() {
        // TurtleBot-like: 0 to 2π counter-clockwise, 1° steps, beam k at k°.
        let inc = 2.0 * PI / 360.0;
        let s = scan(0.0, inc, 360, |k| if k == 90 { f32::INFINITY } else { 1.0 + k as f32 * 0.001 });
        let r = resample(&s, Mounting::default(), 1).unwrap();
        // robel beam 180 is straight ahead (0°): ROS beam 0.
        assert!((r.ranges_m[180] - 1.0).abs() < 1e-6);
        // robel beam 360 is +90°: ROS beam 90, no return.
        assert!(r.ranges_m[360].is_infinite());
        // robel beam 0 is -90° = 270°: ROS beam 270.
        assert!((r.ranges_m[0] - 1.27).abs() < 1e-5);
        // robel beam 2 is -89°: ROS beam 271.
        assert!((r.ranges_m[2] - 1.271).abs() < 1e-5);
        assert_eq!(r.valid_beams, 360);
    }

    #[test]
    fn bad_beams_become_no_return() {
        let s = scan(-PI / 2.0, PI / 360.0, 361, |i| match i % 5 {
            0 => f32::NAN,
            1 => -1.0,
            2 => 0.05, // below range_min
            3 => 11.0, // beyond range_max
            _ => 2.0,
        });
        let r = resample(&s, Mounting::default(), 1).unwrap();
        for i in 0..LASER_BEAMS {
            if i % 5 == 4 {
                assert_eq!(r.ranges_m[i], 2.0);
            } else {
                assert!(r.ranges_m[i].is_infinite(), "beam {i}: {}", r.ranges_m[i]);
            }
        }
        assert_eq!(r.valid_beams as usize, (0..361).filter(|i| i % 5 == 4).count());
    }

    #[test]
    fn a_narrow_scan_leaves_the_sides_without_return() {
        // ±45° at 0.25°, clockwise (negative step).
        let s = scan(PI / 4.0, -PI / 720.0, 361, |_| 3.0);
        let r = resample(&s, Mounting::default(), 1).unwrap();
        assert!(r.ranges_m[0].is_infinite() && r.ranges_m[360].is_infinite());
        assert_eq!(r.ranges_m[180], 3.0);
        assert_eq!(r.valid_beams, 181);
    }

    #[test]
    fn a_scanner_mounted_backwards_sees_behind() {
        let inc = 2.0 * PI / 360.0;
        let s = scan(0.0, inc, 360, |k| if k == 180 { 5.0 } else { 1.0 });
        let r = resample(&s, Mounting { yaw_rad: std::f64::consts::PI }, 1).unwrap();
        assert_eq!(r.ranges_m[180], 5.0);
    }

    #[test]
    fn scans_that_are_no_fan_are_refused_naming_the_field() {
        let good = scan(-PI / 2.0, PI / 360.0, 361, |_| 1.0);
        let cases: Vec<(LaserScan, &str)> = vec![
            (LaserScan { ranges: vec![1.0; 200], ..good.clone() }, "'ranges'"),
            (LaserScan { angle_increment: 0.0, ..good.clone() }, "'angle_increment'"),
            (LaserScan { angle_increment: f32::NAN, ..good.clone() }, "'angle_increment'"),
            (LaserScan { angle_min: f32::INFINITY, ..good.clone() }, "'angle_min'"),
            (LaserScan { range_max: -1.0, ..good.clone() }, "'range_max'"),
            (LaserScan { range_max: f32::NAN, ..good.clone() }, "'range_max'"),
            (scan(0.0, 0.1, 800, |_| 1.0), "'angle_increment'"),
            (scan(2.0, 0.01, 50, |_| 1.0), "misses"),
            (LaserScan { ranges: vec![], ..good.clone() }, "'ranges'"),
        ];
        for (s, field) in cases {
            let e = resample(&s, Mounting::default(), 1).unwrap_err();
            assert!(e.contains(field), "{field}: {e}");
        }
    }
}
