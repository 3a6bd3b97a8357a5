//! `odometry`: differential-drive dead reckoning from the wheel encoders.
//!
//! Each step reads the cumulative wheel travel, turns the increments into a
//! travelled distance Δd = (Δl + Δr)/2 and a rotation Δθ = (Δr − Δl)/b (b the
//! wheel base of [`RobotSpec`](crate::device::RobotSpec)), and integrates
//! them with the midpoint rule. The covariance over (x, y, θ) is propagated
//! with the motion Jacobian, P ← F P Fᵀ + G Q Gᵀ, where the increment noise Q
//! is proportional to the distance and the rotation:
//! var(Δd) = k_d·|Δd|, var(Δθ) = k_θ·|Δθ| + k_θd·|Δd|. Nothing ever
//! corrects it, so the covariance grows without bound.
//!
//! **Confidence.** Odometry has no way to observe its own error; its
//! confidence is a function of the distance travelled since start only:
//! `confidence = 1 / (1 + travelled_m / confidence_half_distance_m)`, i.e. 1 at
//! start, 0.5 after `confidence_half_distance_m`, decreasing without reaching 0.
//!
//! The pose starts at `initial_pose_m_rad` (the robot's known start pose,
//! set by the executive). Non-finite encoder readings are skipped.

use nalgebra::{Matrix2, Matrix3, Matrix3x2};

use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{OdoPose, Pose, PoseCovariance, PoseEstimate, WheelEncoders};
use crate::device::EncoderDevice;
use crate::error::{Error, Result};
use crate::map::normalize_angle;
use crate::sm::{parse_params, FunctionEnv};

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: super::wiring::Wiring = super::wiring::Wiring { reads: &[], writes: &[<OdoPose as Datum>::NAME] };

const NAME: &str = "odometry";

/// Parameters of `odometry` (`[parameters.odometry]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryParams {
    /// Start pose [x m, y m, θ rad] in the map frame.
    pub initial_pose_m_rad: [f64; 3],
    /// Variance of the travelled distance per metre travelled, m²/m.
    pub k_d: f64,
    /// Variance of the rotation per radian turned, rad²/rad.
    pub k_theta: f64,
    /// Variance of the rotation per metre travelled (heading drift while driving straight), rad²/m.
    pub k_theta_d: f64,
    /// Travelled distance at which the confidence has fallen to 0.5, metres.
    pub confidence_half_distance_m: f64,
}

impl Default for OdometryParams {
    fn default() -> Self {
        Self {
            initial_pose_m_rad: [0.0; 3],
            k_d: 5e-4,
            k_theta: 1e-3,
            k_theta_d: 2e-4,
            confidence_half_distance_m: 20.0,
        }
    }
}

impl OdometryParams {
    fn validate(&self) -> Result<()> {
        let bad = |key: &str, v: f64| {
            Error::invalid(format!("parameters of \"{NAME}\": key '{key}': expected a non-negative number, found {v}"))
        };
        for (key, v) in [("k_d", self.k_d), ("k_theta", self.k_theta), ("k_theta_d", self.k_theta_d)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(key, v));
            }
        }
        if !(self.confidence_half_distance_m.is_finite() && self.confidence_half_distance_m > 0.0) {
            return Err(bad("confidence_half_distance_m", self.confidence_half_distance_m));
        }
        if let Some(v) = self.initial_pose_m_rad.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "parameters of \"{NAME}\": key 'initial_pose_m_rad': expected finite numbers, found {v}"
            )));
        }
        Ok(())
    }
}

/// The dead-reckoning state: pose, covariance, distance travelled, and the
/// last encoder reading the increments are taken from.
#[derive(Debug, Clone)]
pub struct DeadReckoning {
    params: OdometryParams,
    wheel_base_m: f64,
    pose: Pose,
    covariance: Matrix3<f64>,
    travelled_m: f64,
    last: Option<(f64, f64)>,
    skipped_readings: u64,
}

impl DeadReckoning {
    pub fn new(params: OdometryParams, wheel_base_m: f64) -> Self {
        let [x, y, t] = params.initial_pose_m_rad;
        Self {
            params,
            wheel_base_m,
            pose: Pose::new(x, y, normalize_angle(t)),
            covariance: Matrix3::zeros(),
            travelled_m: 0.0,
            last: None,
            skipped_readings: 0,
        }
    }

    /// Integrates one encoder reading. The first reading only sets the
    /// reference; a non-finite reading is skipped (and counted).
    pub fn update(&mut self, enc: &WheelEncoders) {
        if !(enc.left_m.is_finite() && enc.right_m.is_finite()) {
            self.skipped_readings += 1;
            return;
        }
        let Some((l0, r0)) = self.last.replace((enc.left_m, enc.right_m)) else { return };
        self.integrate(enc.left_m - l0, enc.right_m - r0);
    }

    /// Integrates wheel increments (metres) with the midpoint rule.
    pub fn integrate(&mut self, dl: f64, dr: f64) {
        let d = 0.5 * (dl + dr);
        let dth = (dr - dl) / self.wheel_base_m;
        let mid = self.pose.theta_rad + 0.5 * dth;
        let (c, s) = (mid.cos(), mid.sin());
        // Jacobians of the midpoint motion with respect to the state and to (Δd, Δθ).
        let f = Matrix3::new(1.0, 0.0, -d * s, 0.0, 1.0, d * c, 0.0, 0.0, 1.0);
        let g = Matrix3x2::new(c, -0.5 * d * s, s, 0.5 * d * c, 0.0, 1.0);
        let p = &self.params;
        let q = Matrix2::new(p.k_d * d.abs(), 0.0, 0.0, p.k_theta * dth.abs() + p.k_theta_d * d.abs());
        self.covariance = f * self.covariance * f.transpose() + g * q * g.transpose();
        self.pose.x_m += d * c;
        self.pose.y_m += d * s;
        self.pose.theta_rad = normalize_angle(self.pose.theta_rad + dth);
        self.travelled_m += d.abs();
    }

    pub fn pose(&self) -> Pose {
        self.pose
    }

    pub fn covariance(&self) -> Matrix3<f64> {
        self.covariance
    }

    pub fn travelled_m(&self) -> f64 {
        self.travelled_m
    }

    /// Readings skipped because they were not finite.
    pub fn skipped_readings(&self) -> u64 {
        self.skipped_readings
    }

    /// The confidence after the distance travelled so far (see the module doc).
    pub fn confidence(&self) -> f64 {
        1.0 / (1.0 + self.travelled_m / self.params.confidence_half_distance_m)
    }

    /// The estimate as the `odo_pose` datum.
    pub fn odo_pose(&self, stamp_ns: u64) -> OdoPose {
        let mut estimate =
            PoseEstimate { stamp_ns, pose: self.pose, confidence: self.confidence(), ..Default::default() };
        estimate.set_covariance(&self.covariance);
        OdoPose { stamp_ns, estimate, travelled_m: self.travelled_m }
    }
}

/// The `odometry` sm function: reads its encoder device each step and
/// publishes `odo_pose`.
pub struct Odometry {
    encoders: Box<dyn EncoderDevice>,
    state: DeadReckoning,
}

/// Creates `odometry`; takes the `wheel_encoders` device.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let p: OdometryParams = parse_params(NAME, params)?;
    p.validate()?;
    if !(env.robot.wheel_base_m.is_finite() && env.robot.wheel_base_m > 0.0) {
        return Err(Error::actor(
            NAME,
            format!("robot wheel_base_m must be positive, found {}", env.robot.wheel_base_m),
        ));
    }
    let encoders =
        env.devices.encoders.take().ok_or_else(|| {
            Error::actor(NAME, "device \"wheel_encoders\" is not available (absent or already claimed)")
        })?;
    Ok(Box::new(Odometry { encoders, state: DeadReckoning::new(p, env.robot.wheel_base_m) }))
}

impl SmFunction for Odometry {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let now = io.now_ns();
        let reading = self.encoders.read(now);
        if let Some(why) = self.encoders.fault() {
            return Err(Error::actor(NAME, format!("wheel_encoders device: {why}")));
        }
        self.state.update(&reading);
        io.publish(self.state.odo_pose(now));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::device::{Devices, RobotSpec};
    use crate::map::Map;
    use std::sync::{Arc, Mutex};

    fn params() -> OdometryParams {
        OdometryParams::default()
    }

    #[test]
    fn straight_line_and_quarter_turn() {
        let mut o = DeadReckoning::new(OdometryParams { initial_pose_m_rad: [1.0, 2.0, 0.0], ..params() }, 0.5);
        for _ in 0..100 {
            o.integrate(0.01, 0.01);
        }
        assert!((o.pose().x_m - 2.0).abs() < 1e-9 && (o.pose().y_m - 2.0).abs() < 1e-9);
        // Turn on the spot by π/2: each wheel travels b/2 · π/2.
        let arc = 0.25 * std::f64::consts::FRAC_PI_2;
        for _ in 0..50 {
            o.integrate(-arc / 50.0, arc / 50.0);
        }
        assert!((o.pose().theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!((o.travelled_m() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_circle_closes_with_midpoint_integration() {
        // Radius 2 m circle: left wheel on radius 1.75, right on 2.25, in 400 steps.
        let mut o = DeadReckoning::new(params(), 0.5);
        let n = 400;
        let dphi = 2.0 * std::f64::consts::PI / n as f64;
        for _ in 0..n {
            o.integrate(1.75 * dphi, 2.25 * dphi);
        }
        assert!(o.pose().x_m.abs() < 1e-6 && o.pose().y_m.abs() < 1e-6, "{:?}", o.pose());
        assert!((o.travelled_m() - 4.0 * std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn covariance_grows_without_bound_and_confidence_falls() {
        let mut o = DeadReckoning::new(params(), 0.5);
        let mut last_trace = 0.0;
        let mut traces = Vec::new();
        for k in 0..5 {
            for _ in 0..1000 {
                o.integrate(0.01, 0.01);
            }
            let tr = o.covariance().trace();
            assert!(tr > last_trace, "step {k}: {tr} <= {last_trace}");
            last_trace = tr;
            traces.push(tr);
        }
        // Heading noise makes the lateral variance grow faster than linearly.
        assert!(traces[4] - traces[3] > traces[1] - traces[0]);
        // Along x: var = k_d · 50 m.
        assert!((o.covariance()[(0, 0)] - 5e-4 * 50.0).abs() < 1e-9);
        assert!(o.covariance()[(1, 1)] > 1e-2);
        assert!((o.confidence() - 1.0 / (1.0 + 50.0 / 20.0)).abs() < 1e-12);
        assert!(o.covariance().symmetric_eigenvalues().iter().all(|&e| e >= -1e-15));
    }

    #[test]
    fn standing_still_adds_no_uncertainty_and_nan_readings_are_skipped() {
        let mut o = DeadReckoning::new(params(), 0.5);
        let enc = |l: f64, r: f64| WheelEncoders { stamp_ns: 0, left_m: l, right_m: r };
        o.update(&enc(10.0, 10.0));
        o.update(&enc(10.0, 10.0));
        assert_eq!(o.covariance(), Matrix3::zeros());
        o.update(&enc(f64::NAN, 10.5));
        o.update(&enc(10.0, f64::INFINITY));
        assert_eq!(o.skipped_readings(), 2);
        assert_eq!(o.pose(), Pose::default());
        o.update(&enc(10.5, 10.5));
        assert!((o.pose().x_m - 0.5).abs() < 1e-12 && o.pose().x_m.is_finite());
    }

    struct Scripted(Arc<Mutex<(f64, f64)>>);
    impl EncoderDevice for Scripted {
        fn read(&mut self, now_ns: u64) -> WheelEncoders {
            let (l, r) = *self.0.lock().unwrap();
            WheelEncoders { stamp_ns: now_ns, left_m: l, right_m: r }
        }
    }

    fn env_with(encoders: Option<Box<dyn EncoderDevice>>) -> FunctionEnv {
        FunctionEnv {
            map: Arc::new(Map::default()),
            robot: RobotSpec::default(),
            devices: Devices { encoders, ..Default::default() },
            seed: 0,
        }
    }

    #[test]
    fn the_function_publishes_from_its_start_pose() {
        let wheels = Arc::new(Mutex::new((3.0, 3.0)));
        let mut env = env_with(Some(Box::new(Scripted(wheels.clone()))));
        let params: toml::Table = toml::from_str("initial_pose_m_rad = [2.0, 1.0, 1.5707963267948966]").unwrap();
        let mut f = create(&params, &mut env).unwrap();
        assert!(env.devices.encoders.is_none());
        let mut io = MemoryIo::new();
        io.step(f.as_mut(), 1_000).unwrap();
        let first = io.published::<OdoPose>().unwrap();
        assert_eq!((first.stamp_ns, first.estimate.pose.x_m, first.estimate.pose.y_m), (1_000, 2.0, 1.0));
        *wheels.lock().unwrap() = (4.0, 4.0);
        io.step(f.as_mut(), 21_000_000).unwrap();
        let p = io.published::<OdoPose>().unwrap();
        assert!((p.estimate.pose.y_m - 2.0).abs() < 1e-9 && (p.estimate.pose.x_m - 2.0).abs() < 1e-9);
        assert!((p.travelled_m - 1.0).abs() < 1e-12 && p.estimate.covariance[4] > 0.0);
        assert!(p.estimate.confidence < 1.0);
    }

    #[test]
    fn bad_parameters_and_a_missing_device_are_named() {
        let params: toml::Table = toml::from_str("k_dd = 1.0").unwrap();
        let e = create(&params, &mut env_with(Some(Box::new(Scripted(Default::default()))))).err().unwrap();
        assert!(e.to_string().contains("odometry") && e.to_string().contains("k_dd"), "{e}");
        let params: toml::Table = toml::from_str("k_d = -1.0").unwrap();
        let e = create(&params, &mut env_with(Some(Box::new(Scripted(Default::default()))))).err().unwrap();
        assert!(e.to_string().contains("k_d"), "{e}");
        let e = create(&toml::Table::new(), &mut env_with(None)).err().unwrap();
        assert!(e.to_string().contains("odometry") && e.to_string().contains("wheel_encoders"), "{e}");
    }
}
