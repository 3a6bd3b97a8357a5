//! `/odom` → robel's wheel encoders: the base's odometry poses turned into
//! the cumulative wheel travel robel's `odometry` integrates
//! (`device/encoders`, [`WheelEncoders`](crate::data::WheelEncoders)).
//!
//! Why wheel travel and not a device that carries the base's pose: robeld's
//! `odometry` function, its encoder seam (refusals, re-bases, silence) and
//! every modality stay as they are, so a ROS base is driven exactly like the
//! simulated base or any other. The conversion loses nothing robel uses:
//! between two poses the base moved `Δs` along its mean heading and turned
//! `Δθ`; the wheels travelled `Δs ∓ Δθ·b/2` (`b` the wheel base of the
//! robel world's `[robot]`), and robel's midpoint integration of those
//! increments gives back the same `Δs` and `Δθ`, so robel's odometry follows
//! the base's (IMU-fused or not) pose increment by increment, expressed from
//! robel's start pose. A sideways component (slip; impossible for a
//! differential base) is dropped. The base's covariance is not carried:
//! robel grows its own from the travel.
//!
//! Bad input: a non-finite position or orientation (or a zero quaternion) is
//! refused; a pose that moved further than the base can in the time between
//! the two stamps (a reset of the base's odometry, a teleport) is a jump:
//! counted, not taken as motion (the reference is re-based, the wheel travel
//! stays where it was).

use super::msgs::Odometry;

/// What one `/odom` message gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Travel {
    /// The cumulative travel of the left and right wheels, metres.
    Wheels { left_m: f64, right_m: f64 },
    /// A jump: the reference was re-based, the travel did not change.
    Jump { left_m: f64, right_m: f64, moved_m: f64, turned_rad: f64, dt_s: f64 },
}

/// Distance and turn a pose may show between two messages beyond what the
/// top speeds allow (jitter of stamps, a wheel slip), metres and radians.
const JUMP_MARGIN_M: f64 = 0.05;
const JUMP_MARGIN_RAD: f64 = 0.1;

/// Turns successive odometry poses into cumulative wheel travel.
#[derive(Debug, Clone)]
pub struct WheelTravel {
    wheel_base_m: f64,
    /// Top speeds of the base with a margin (the bound on plausible motion).
    max_v_mps: f64,
    max_omega_radps: f64,
    /// The last pose taken: x, y, yaw, stamp (ns).
    last: Option<(f64, f64, f64, i128)>,
    left_m: f64,
    right_m: f64,
}

fn wrap(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    t - std::f64::consts::PI
}

impl WheelTravel {
    /// `wheel_base_m`: the distance between the wheels (robel's world
    /// `robot.wheel_base_m`); the top speeds bound a plausible motion.
    pub fn new(wheel_base_m: f64, max_v_mps: f64, max_omega_radps: f64) -> WheelTravel {
        WheelTravel {
            wheel_base_m,
            max_v_mps: 2.0 * max_v_mps.max(0.1),
            max_omega_radps: 2.0 * max_omega_radps.max(0.1),
            last: None,
            left_m: 0.0,
            right_m: 0.0,
        }
    }

    /// Takes one message (its stamp already checked to be increasing).
    pub fn take(&mut self, odom: &Odometry) -> Result<Travel, String> {
        let p = odom.pose.pose.position;
        let q = odom.pose.pose.orientation;
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(format!("field 'pose.pose.position': expected finite x, y, found {}, {}", p.x, p.y));
        }
        let Some(yaw) = q.yaw_rad() else {
            return Err(format!(
                "field 'pose.pose.orientation': expected a finite non-zero quaternion, found ({}, {}, {}, {})",
                q.x, q.y, q.z, q.w
            ));
        };
        let t = odom.header.stamp.as_ns();
        let Some((x0, y0, yaw0, t0)) = self.last.replace((p.x, p.y, yaw, t)) else {
            return Ok(Travel::Wheels { left_m: self.left_m, right_m: self.right_m });
        };
        let dt_s = ((t - t0) as f64 * 1e-9).max(0.0);
        let dth = wrap(yaw - yaw0);
        let mid = yaw0 + 0.5 * dth;
        let (dx, dy) = (p.x - x0, p.y - y0);
        let ds = dx * mid.cos() + dy * mid.sin();
        let moved = dx.hypot(dy);
        if moved > self.max_v_mps * dt_s + JUMP_MARGIN_M || dth.abs() > self.max_omega_radps * dt_s + JUMP_MARGIN_RAD {
            return Ok(Travel::Jump {
                left_m: self.left_m,
                right_m: self.right_m,
                moved_m: moved,
                turned_rad: dth,
                dt_s,
            });
        }
        let half = 0.5 * dth * self.wheel_base_m;
        self.left_m += ds - half;
        self.right_m += ds + half;
        Ok(Travel::Wheels { left_m: self.left_m, right_m: self.right_m })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::WheelEncoders;
    use crate::ros2::msgs::{Quaternion, Time};
    use crate::sm::odometry::{DeadReckoning, OdometryParams};

    fn odom(t_s: f64, x: f64, y: f64, yaw: f64) -> Odometry {
        let mut o = Odometry::default();
        o.header.stamp = Time::from_ns((t_s * 1e9) as u64);
        o.pose.pose.position.x = x;
        o.pose.pose.position.y = y;
        o.pose.pose.orientation = Quaternion::from_yaw(yaw);
        o
    }

    fn wheels(t: Travel) -> (f64, f64) {
        match t {
            Travel::Wheels { left_m, right_m } => (left_m, right_m),
            Travel::Jump { .. } => panic!("a jump: {t:?}"),
        }
    }

    #[test]
    fn robels_odometry_integrates_the_travel_back_into_the_bases_poses() {
        // A base driving an arc then turning on the spot, from (1, 2, 0.3).
        let mut w = WheelTravel::new(0.5, 1.0, 1.5);
        let params = OdometryParams { initial_pose_m_rad: [1.0, 2.0, 0.3], ..Default::default() };
        let mut dr = DeadReckoning::new(params, 0.5);
        let (mut x, mut y, mut yaw) = (1.0, 2.0, 0.3);
        for k in 0..=200 {
            let dt = 0.02;
            let (l, r) = wheels(w.take(&odom(k as f64 * dt, x, y, yaw)).unwrap());
            dr.update(&WheelEncoders { stamp_ns: k, left_m: l, right_m: r });
            if k == 200 {
                break;
            }
            let (v, om) = if k < 120 { (0.5, 0.4) } else { (0.0, -1.0) };
            let mid = yaw + 0.5 * om * dt;
            x += v * dt * mid.cos();
            y += v * dt * mid.sin();
            yaw += om * dt;
        }
        let p = dr.pose();
        assert!((p.x_m - x).abs() < 1e-9 && (p.y_m - y).abs() < 1e-9, "{p:?} vs ({x}, {y})");
        assert!((wrap(p.theta_rad - yaw)).abs() < 1e-9);
    }

    #[test]
    fn a_bad_pose_is_refused_and_a_jump_is_not_motion() {
        let mut w = WheelTravel::new(0.5, 1.0, 1.5);
        assert_eq!(wheels(w.take(&odom(0.0, 0.0, 0.0, 0.0)).unwrap()), (0.0, 0.0));
        assert!(w.take(&odom(0.1, f64::NAN, 0.0, 0.0)).unwrap_err().contains("position"));
        let mut zero_q = odom(0.1, 0.0, 0.0, 0.0);
        zero_q.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert!(w.take(&zero_q).unwrap_err().contains("orientation"));
        let (l, r) = wheels(w.take(&odom(0.1, 0.05, 0.0, 0.0)).unwrap());
        assert!((l - 0.05).abs() < 1e-12 && (r - 0.05).abs() < 1e-12);
        // 5 m in 0.1 s: a jump; the travel stays, and the next step counts from the new pose.
        assert!(matches!(w.take(&odom(0.2, 5.0, 0.0, 0.0)).unwrap(), Travel::Jump { .. }));
        let (l, _) = wheels(w.take(&odom(0.3, 5.05, 0.0, 0.0)).unwrap());
        assert!((l - 0.10).abs() < 1e-12, "{l}");
        // A turn of 3 rad in 0.1 s is a jump too.
        assert!(matches!(w.take(&odom(0.4, 5.05, 0.0, 3.0)).unwrap(), Travel::Jump { .. }));
    }
}
