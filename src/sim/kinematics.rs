//! Differential-drive kinematics: speeds that follow the motor command
//! within the robot's speed and acceleration limits, and exact integration
//! of the pose along the resulting arc.

use crate::data::Pose;
use crate::device::RobotSpec;

/// The base's motion state: its pose and current speeds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DiffDrive {
    pub pose: Pose,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// Wraps an angle into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let a = a - two_pi * (a / two_pi).round();
    if a <= -std::f64::consts::PI {
        a + two_pi
    } else {
        a
    }
}

/// Moves `current` towards `target` by at most `max_rate * dt_s`.
fn approach(current: f64, target: f64, max_rate: f64, dt_s: f64) -> f64 {
    let step = max_rate * dt_s;
    current + (target - current).clamp(-step, step)
}

impl DiffDrive {
    pub fn at(pose: Pose) -> DiffDrive {
        DiffDrive { pose, v_mps: 0.0, omega_radps: 0.0 }
    }

    /// The speeds after `dt_s` of tracking the command (v, ω), clamped to
    /// the robot's maximum speeds and limited by its accelerations.
    pub fn speeds_towards(&self, robot: &RobotSpec, cmd_v: f64, cmd_omega: f64, dt_s: f64) -> (f64, f64) {
        let v_target = cmd_v.clamp(-robot.max_v_mps, robot.max_v_mps);
        let w_target = cmd_omega.clamp(-robot.max_omega_radps, robot.max_omega_radps);
        (
            approach(self.v_mps, v_target, robot.max_accel_mps2, dt_s),
            approach(self.omega_radps, w_target, robot.max_angular_accel_radps2, dt_s),
        )
    }

    /// The pose reached after `dt_s` at constant (v, ω), integrated exactly along the arc.
    pub fn pose_after(&self, v: f64, omega: f64, dt_s: f64) -> Pose {
        let p = self.pose;
        let dtheta = omega * dt_s;
        let (dx, dy) = if dtheta.abs() < 1e-9 {
            let mid = p.theta_rad + 0.5 * dtheta;
            (v * dt_s * mid.cos(), v * dt_s * mid.sin())
        } else {
            let r = v / omega;
            (
                r * ((p.theta_rad + dtheta).sin() - p.theta_rad.sin()),
                -r * ((p.theta_rad + dtheta).cos() - p.theta_rad.cos()),
            )
        };
        Pose::new(p.x_m + dx, p.y_m + dy, wrap_angle(p.theta_rad + dtheta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acceleration_is_limited_and_speed_saturates() {
        let robot = RobotSpec::default();
        let mut d = DiffDrive::default();
        let mut t = 0.0;
        while t < 0.5 - 1e-9 {
            (d.v_mps, d.omega_radps) = d.speeds_towards(&robot, 5.0, -9.0, 0.01);
            t += 0.01;
        }
        assert!((d.v_mps - robot.max_accel_mps2 * 0.5).abs() < 1e-9);
        assert!((d.omega_radps + robot.max_angular_accel_radps2 * 0.5).abs() < 1e-9);
        for _ in 0..100 {
            (d.v_mps, d.omega_radps) = d.speeds_towards(&robot, 5.0, -9.0, 0.01);
        }
        assert!((d.omega_radps + robot.max_omega_radps).abs() < 1e-12);
        for _ in 0..300 {
            (d.v_mps, d.omega_radps) = d.speeds_towards(&robot, 5.0, 0.0, 0.01);
        }
        assert!((d.v_mps - robot.max_v_mps).abs() < 1e-12 && d.omega_radps.abs() < 1e-12);
    }

    #[test]
    fn a_full_circle_returns_to_the_start() {
        let mut d = DiffDrive::at(Pose::new(1.0, 2.0, 0.3));
        let omega = 0.5;
        let n = 1000;
        let dt = 2.0 * std::f64::consts::PI / omega / n as f64;
        for _ in 0..n {
            d.pose = d.pose_after(0.5, omega, dt);
        }
        assert!(d.pose.distance_to(&Pose::new(1.0, 2.0, 0.3)) < 1e-9);
        let straight = DiffDrive::at(Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)).pose_after(1.0, 0.0, 2.0);
        assert!(straight.x_m.abs() < 1e-12 && (straight.y_m - 2.0).abs() < 1e-12);
    }
}
