//! `effector`: turns the speed reference into a wheel command.
//!
//! Each step the target (v, ω) is the latest `speed_ref`, clamped to the
//! robot's speed limits ([`RobotSpec`](crate::device::RobotSpec)); the command
//! moves toward it by at most the acceleration limits times the time since
//! the previous step, goes to the motors and is published as `motion`.
//!
//! **Staleness.** When no `speed_ref` was ever received, when the latest is
//! older than `stale_after_s`, or when it holds a non-finite value, the target
//! is (0, 0): the robot decelerates to a stop at the acceleration limit and
//! `motion.stale` is 1. The default 0.25 s is two and a half periods of a
//! 10 Hz motion generator: one late sample is tolerated, two missed are not.
//!
//! On `stop` the motors are commanded to (0, 0) at once (the actor is going
//! away and cannot ramp down any more).

use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{Motion, SpeedRef};
use crate::device::{MotorDevice, RobotSpec};
use crate::error::{Error, Result};
use crate::sm::{parse_params, FunctionEnv};

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: super::wiring::Wiring =
    super::wiring::Wiring { reads: &[<SpeedRef as Datum>::NAME], writes: &[<Motion as Datum>::NAME] };

const NAME: &str = "effector";

/// Parameters of `effector` (`[parameters.effector]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EffectorParams {
    /// A speed reference older than this is stale, seconds.
    pub stale_after_s: f64,
    /// The nominal step period (the manifest's 50 Hz), seconds: the time step of the
    /// first step, and half the largest time step an acceleration is granted for.
    pub period_s: f64,
}

impl Default for EffectorParams {
    fn default() -> Self {
        Self { stale_after_s: 0.25, period_s: 0.02 }
    }
}

/// The limited command: speed and acceleration limits, and the current command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimiter {
    limits: RobotSpec,
    v_mps: f64,
    omega_radps: f64,
}

impl CommandLimiter {
    pub fn new(limits: RobotSpec) -> Self {
        Self { limits, v_mps: 0.0, omega_radps: 0.0 }
    }

    /// Moves the command toward the target (clamped to the speed limits) by at
    /// most the acceleration limits over `dt_s`; returns the new (v, ω).
    pub fn advance(&mut self, target_v: f64, target_omega: f64, dt_s: f64) -> (f64, f64) {
        let l = &self.limits;
        let tv = target_v.clamp(-l.max_v_mps, l.max_v_mps);
        let tw = target_omega.clamp(-l.max_omega_radps, l.max_omega_radps);
        let dv = l.max_accel_mps2 * dt_s;
        let dw = l.max_angular_accel_radps2 * dt_s;
        self.v_mps += (tv - self.v_mps).clamp(-dv, dv);
        self.omega_radps += (tw - self.omega_radps).clamp(-dw, dw);
        (self.v_mps, self.omega_radps)
    }

    /// Sets the command to (0, 0) at once.
    pub fn halt(&mut self) {
        self.v_mps = 0.0;
        self.omega_radps = 0.0;
    }
}

/// The target of a step: the speed reference, or (0, 0) and stale.
pub fn target(speed_ref: Option<SpeedRef>, now_ns: u64, stale_after_s: f64) -> (f64, f64, bool) {
    match speed_ref {
        Some(s)
            if s.v_mps.is_finite()
                && s.omega_radps.is_finite()
                && (now_ns.saturating_sub(s.stamp_ns) as f64) * 1e-9 <= stale_after_s =>
        {
            (s.v_mps, s.omega_radps, false)
        }
        _ => (0.0, 0.0, true),
    }
}

/// The `effector` sm function.
pub struct Effector {
    motors: Box<dyn MotorDevice>,
    params: EffectorParams,
    limiter: CommandLimiter,
    last_step_ns: Option<u64>,
}

/// Creates `effector`; takes the `motors` device.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let p: EffectorParams = parse_params(NAME, params)?;
    for (key, v) in [("stale_after_s", p.stale_after_s), ("period_s", p.period_s)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "parameters of \"{NAME}\": key '{key}': expected a positive number of seconds, found {v}"
            )));
        }
    }
    let r = env.robot;
    let limits = [r.max_v_mps, r.max_omega_radps, r.max_accel_mps2, r.max_angular_accel_radps2];
    if limits.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(Error::actor(
            NAME,
            format!("robot speed and acceleration limits must be non-negative: {limits:?}"),
        ));
    }
    let motors = env
        .devices
        .motors
        .take()
        .ok_or_else(|| Error::actor(NAME, "device \"motors\" is not available (absent or already claimed)"))?;
    Ok(Box::new(Effector { motors, params: p, limiter: CommandLimiter::new(r), last_step_ns: None }))
}

impl SmFunction for Effector {
    fn start(&mut self, _now_ns: u64) -> Result<()> {
        self.last_step_ns = None;
        Ok(())
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let now = io.now_ns();
        let dt = match self.last_step_ns {
            Some(t) => (now.saturating_sub(t) as f64 * 1e-9).min(2.0 * self.params.period_s),
            None => self.params.period_s,
        };
        self.last_step_ns = Some(now);
        let (tv, tw, stale) = target(io.latest::<SpeedRef>(), now, self.params.stale_after_s);
        let (v, w) = self.limiter.advance(tv, tw, dt);
        self.motors.command(now, v, w);
        io.publish(Motion { stamp_ns: now, v_mps: v, omega_radps: w, stale: stale as u32, _pad: 0 });
        Ok(())
    }

    fn stop(&mut self, now_ns: u64) {
        self.limiter.halt();
        self.motors.command(now_ns, 0.0, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::device::Devices;
    use crate::map::Map;
    use std::sync::{Arc, Mutex};

    const MS: u64 = 1_000_000;

    #[derive(Clone, Default)]
    struct Recorder(Arc<Mutex<Vec<(u64, f64, f64)>>>);
    impl MotorDevice for Recorder {
        fn command(&mut self, now_ns: u64, v: f64, w: f64) {
            self.0.lock().unwrap().push((now_ns, v, w));
        }
    }

    fn make(params: &str) -> (Box<dyn SmFunction>, Recorder) {
        let rec = Recorder::default();
        let mut env = FunctionEnv {
            map: Arc::new(Map::default()),
            robot: RobotSpec::default(),
            devices: Devices { motors: Some(Box::new(rec.clone())), ..Default::default() },
            seed: 0,
        };
        (create(&toml::from_str(params).unwrap(), &mut env).unwrap(), rec)
    }

    #[test]
    fn ramps_up_at_the_acceleration_limit_and_clamps_speed() {
        let (mut f, rec) = make("");
        let mut io = MemoryIo::new();
        for k in 0..100u64 {
            // A fresh reference far beyond the limits, every 100 ms.
            if k % 5 == 0 {
                io.put(SpeedRef { stamp_ns: k * 20 * MS, v_mps: 5.0, omega_radps: -9.0 });
            }
            io.step(f.as_mut(), k * 20 * MS).unwrap();
        }
        let m = io.all_published::<Motion>();
        // RobotSpec default: 0.8 m/s², 2.5 rad/s²; 0.02 s steps.
        assert!((m[0].v_mps - 0.016).abs() < 1e-12 && (m[0].omega_radps + 0.05).abs() < 1e-12);
        assert!((m[9].v_mps - 0.16).abs() < 1e-9);
        let last = m.last().unwrap();
        assert_eq!((last.v_mps, last.omega_radps, last.stale), (1.0, -1.5, 0));
        let cmds = rec.0.lock().unwrap();
        assert_eq!(cmds.len(), 100);
        assert_eq!(cmds[99], (99 * 20 * MS, 1.0, -1.5));
    }

    #[test]
    fn a_stale_reference_decelerates_to_zero_and_is_flagged() {
        let (mut f, _rec) = make("stale_after_s = 0.25");
        let mut io = MemoryIo::new();
        io.put(SpeedRef { stamp_ns: 0, v_mps: 0.5, omega_radps: 0.0 });
        for k in 0..40u64 {
            io.step(f.as_mut(), k * 20 * MS).unwrap();
        }
        let m = io.all_published::<Motion>();
        // 0.25 s after the reference (step 12) it is still trusted; after that it is stale.
        assert_eq!(m[12].stale, 0);
        assert_eq!(m[13].stale, 1);
        assert!((m[12].v_mps - 13.0 * 0.016).abs() < 1e-9);
        assert!((m[12].v_mps - m[13].v_mps - 0.016).abs() < 1e-12);
        assert_eq!(m[39].v_mps, 0.0);
    }

    #[test]
    fn never_received_and_non_finite_references_stop_the_robot() {
        let (mut f, rec) = make("");
        let mut io = MemoryIo::new();
        io.step(f.as_mut(), 0).unwrap();
        assert_eq!(io.published::<Motion>().unwrap().stale, 1);
        io.put(SpeedRef { stamp_ns: 20 * MS, v_mps: f64::NAN, omega_radps: 0.3 });
        io.step(f.as_mut(), 20 * MS).unwrap();
        let m = io.published::<Motion>().unwrap();
        assert_eq!((m.v_mps, m.omega_radps, m.stale), (0.0, 0.0, 1));
        f.stop(40 * MS);
        assert_eq!(*rec.0.lock().unwrap().last().unwrap(), (40 * MS, 0.0, 0.0));
    }

    #[test]
    fn a_late_step_does_not_grant_a_large_jump() {
        let (mut f, _rec) = make("");
        let mut io = MemoryIo::new();
        io.put(SpeedRef { stamp_ns: 0, v_mps: 1.0, omega_radps: 0.0 });
        io.step(f.as_mut(), 0).unwrap();
        io.put(SpeedRef { stamp_ns: 1000 * MS, v_mps: 1.0, omega_radps: 0.0 });
        io.step(f.as_mut(), 1000 * MS).unwrap();
        assert!((io.published::<Motion>().unwrap().v_mps - 0.016 * 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_and_a_missing_device_are_named() {
        let mut env = FunctionEnv {
            map: Arc::new(Map::default()),
            robot: RobotSpec::default(),
            devices: Devices { motors: Some(Box::new(Recorder::default())), ..Default::default() },
            seed: 0,
        };
        let e = create(&toml::from_str("stale_s = 1.0").unwrap(), &mut env).err().unwrap().to_string();
        assert!(e.contains("effector") && e.contains("stale_s"), "{e}");
        let e = create(&toml::from_str("stale_after_s = 0.0").unwrap(), &mut env).err().unwrap().to_string();
        assert!(e.contains("stale_after_s"), "{e}");
        env.devices.motors = None;
        let e = create(&toml::Table::new(), &mut env).err().unwrap().to_string();
        assert!(e.contains("effector") && e.contains("motors"), "{e}");
    }
}
