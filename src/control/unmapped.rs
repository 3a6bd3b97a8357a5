//! Unmapped obstacles: the share of the laser's nearby returns that the map
//! does not explain. Not one of the paper's variables: it tells a row of
//! chairs or a crowd (unmapped) from a wall at the same distance (mapped),
//! which the cluttering alone cannot. Off unless `unmapped` thresholds are
//! configured.
//!
//! Each valid return nearer than `unmapped_range_m` is cast as a ray from the
//! estimated pose into the map's walls and furniture; it is unmapped when the
//! map's range along that bearing is longer by more than
//! `unmapped_margin_m` (which absorbs the pose estimate's error). The
//! variable is the share of unmapped returns among them (0 with none).

use super::ControlConfig;
use crate::data::{LaserScan, Pose};
use crate::map::Map;

/// The share of nearby laser returns that the map does not explain, in [0, 1].
pub fn unmapped_share(scan: &LaserScan, pose: &Pose, map: &Map, config: &ControlConfig) -> f64 {
    let origin = [pose.x_m, pose.y_m];
    let (mut near, mut unmapped) = (0usize, 0usize);
    for i in 0..scan.ranges_m.len() {
        let r = scan.ranges_m[i] as f64;
        if !scan.has_return(i) || r > config.unmapped_range_m {
            continue;
        }
        near += 1;
        let bearing = pose.theta_rad + scan.angle_rad(i);
        let dir = [bearing.cos(), bearing.sin()];
        let mapped = map.walls.iter().filter_map(|w| w.ray_hit(origin, dir)).fold(f64::INFINITY, f64::min);
        if mapped > r + config.unmapped_margin_m {
            unmapped += 1;
        }
    }
    if near == 0 {
        0.0
    } else {
        unmapped as f64 / near as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Segment, Topology};

    fn wall_ahead_map() -> Map {
        Map {
            walls: vec![Segment::new([2.0, -5.0], [2.0, 5.0])],
            topology: Topology::default(),
            bounds_m: [-5.0, -5.0, 5.0, 5.0],
        }
    }

    /// A scan seeing `range(bearing)` (robot frame); ∞ = no return.
    fn scan(range: impl Fn(f64) -> f64) -> LaserScan {
        let mut s = LaserScan::default();
        for i in 0..s.ranges_m.len() {
            s.ranges_m[i] = range(s.angle_rad(i)) as f32;
        }
        s
    }

    #[test]
    fn the_mapped_wall_is_explained_and_a_box_before_it_is_not() {
        let config = ControlConfig::default();
        let map = wall_ahead_map();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let wall = |b: f64| if b.cos() > 0.1 { 2.0 / b.cos() } else { f64::INFINITY };
        assert_eq!(unmapped_share(&scan(wall), &pose, &map, &config), 0.0);
        // a box 1 m ahead hides the wall over ±0.2 rad
        let boxed = |b: f64| if b.abs() < 0.2 { 1.0 } else { wall(b) };
        let share = unmapped_share(&scan(boxed), &pose, &map, &config);
        let beams_near = scan(boxed).ranges_m.iter().filter(|r| (**r as f64) <= config.unmapped_range_m).count();
        let expected = scan(boxed).ranges_m.iter().filter(|r| **r == 1.0).count() as f64 / beams_near as f64;
        assert!((share - expected).abs() < 1e-9 && share > 0.0, "{share} vs {expected}");
        // the same scan from a pose 0.1 m off: within the margin
        let moved = Pose::new(0.1, 0.0, 0.0);
        assert_eq!(unmapped_share(&scan(wall), &moved, &map, &config), 0.0, "0.1 m of pose error is absorbed");
        assert_eq!(unmapped_share(&LaserScan::default(), &pose, &map, &config), 0.0, "no return, nothing unmapped");
    }
}
