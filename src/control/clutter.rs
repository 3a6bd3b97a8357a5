//! Cluttering: how close the obstacles seen by the laser are, weighted
//! towards the motion axis (paper section 3.2).
//!
//! Each beam contributes its *nearness* `max(0, 1 − r / clutter_range_m)`
//! (0 for no return or an obstacle beyond the range, 1 for contact). The
//! cluttering is the weighted mean of the nearness over the valid beams, with
//! weight `side + (1 − side)·exp(−θ²/(2w²))` at bearing θ (0 = the robot's
//! forward motion axis): high values mean a cluttered neighbourhood ahead.

use super::ControlConfig;
use crate::data::LaserScan;

/// The cluttering of a scan, in [0, 1], and the number of beams ignored as
/// invalid (NaN or negative ranges).
pub fn cluttering(scan: &LaserScan, config: &ControlConfig) -> (f64, usize) {
    let width2 = 2.0 * config.clutter_axis_width_rad * config.clutter_axis_width_rad;
    let side = config.clutter_side_weight;
    let (mut sum_w, mut sum_wn, mut invalid) = (0.0, 0.0, 0usize);
    for (i, &r) in scan.ranges_m.iter().enumerate() {
        if r.is_nan() || r < 0.0 {
            invalid += 1;
            continue;
        }
        let theta = scan.angle_rad(i);
        let w = side + (1.0 - side) * (-theta * theta / width2).exp();
        let nearness = if scan.has_return(i) { (1.0 - r as f64 / config.clutter_range_m).max(0.0) } else { 0.0 };
        sum_w += w;
        sum_wn += w * nearness;
    }
    (if sum_w > 0.0 { sum_wn / sum_w } else { 0.0 }, invalid)
}
