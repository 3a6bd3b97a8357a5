//! Angular variation of the laser profile: the number of discontinuities
//! (jumps between neighbouring beams) in the range profile (paper section 3.2).
//!
//! Along a wall the profile is smooth (few jumps, whatever the cluttering);
//! among pillars and furniture each obstacle's edges make jumps. Ranges
//! without return count as the laser's maximum range, so two beams without
//! return make no jump; a jump is counted between neighbours `r1`, `r2` when
//! `|r1 − r2| > max(jump_min_m, jump_ratio · min(r1, r2))`. Invalid beams
//! (NaN, negative) are skipped: their neighbours are compared directly.

use super::ControlConfig;
use crate::data::LaserScan;

/// The number of discontinuities of the scan's range profile.
pub fn angular_variation(scan: &LaserScan, config: &ControlConfig) -> f64 {
    let max = scan.range_max_m as f64;
    let mut previous: Option<f64> = None;
    let mut jumps = 0usize;
    for (i, &r) in scan.ranges_m.iter().enumerate() {
        if r.is_nan() || r < 0.0 {
            continue;
        }
        let r = if scan.has_return(i) { r as f64 } else { max };
        if let Some(p) = previous {
            if (r - p).abs() > config.jump_min_m.max(config.jump_ratio * r.min(p)) {
                jumps += 1;
            }
        }
        previous = Some(r);
    }
    jumps as f64
}
