//! The simulator as a robot base (`robel sim serve`): a [`Simulation`] on
//! the real clock serving exactly the device services a real base's
//! drivers would (docs/devices.md). It publishes laser scans at the
//! laser's rate, the cumulative wheel travel and the bumper's contact
//! state, all stamped with `CLOCK_MONOTONIC`, and follows the wheel
//! commands published on `device/motors`. Like a real motor controller it
//! has a watchdog: a command older than the motor timeout stops the base,
//! so a robot whose executive died or hangs does not drive on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::Serialize;

use crate::bus::{devices, Bus, Publisher, Subscriber};
use crate::data::{Bumper, LaserScan, Pose, SpeedRef, WheelEncoders};
use crate::error::Result;

use super::{Simulation, World};

/// How a simulated base serves its devices.
#[derive(Debug, Clone)]
pub struct BaseSettings {
    pub start: Pose,
    pub seed: u64,
    /// Encoder readings per second.
    pub encoders_hz: f64,
    /// Bumper states per second (a change is published at once).
    pub bumper_hz: f64,
    /// A wheel command older than this stops the base.
    pub motor_timeout: Duration,
}

impl BaseSettings {
    pub fn new(start: Pose, seed: u64) -> BaseSettings {
        BaseSettings { start, seed, encoders_hz: 100.0, bumper_hz: 20.0, motor_timeout: Duration::from_millis(500) }
    }
}

/// What a base did while it served.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BaseReport {
    pub seconds: f64,
    pub scans: u64,
    pub encoder_readings: u64,
    pub bumper_states: u64,
    pub motor_commands: u64,
    /// Times the watchdog stopped the base for want of a fresh command.
    pub watchdog_stops: u64,
    /// The true pose at the end, [x m, y m, θ rad].
    pub pose: [f64; 3],
}

/// The base's ports on the bus.
struct Ports {
    laser: Publisher<LaserScan>,
    encoders: Publisher<WheelEncoders>,
    bumper: Publisher<Bumper>,
    motors: Subscriber<SpeedRef>,
}

/// The period of the base's loop: the resolution of its device timing.
const TICK: Duration = Duration::from_millis(2);

/// Serves the devices of a simulated robot in `world` on `bus` until `stop`
/// is set. `on_ready` runs once every service is open.
pub fn serve(
    world: World,
    settings: &BaseSettings,
    bus: &Bus,
    stop: &AtomicBool,
    on_ready: impl FnOnce(),
) -> Result<BaseReport> {
    let mut ports = Ports {
        laser: bus.publisher_on(devices::LASER)?,
        encoders: bus.publisher_on(devices::ENCODERS)?,
        bumper: bus.publisher_on(devices::BUMPER)?,
        motors: bus.subscriber_on(devices::MOTORS)?,
    };
    // A command left in the service's history by an earlier executive is not ours to follow.
    ports.motors.drain(|_| {})?;
    let sim = Simulation::new(world, settings.start, settings.seed);
    let mut d = sim.devices();
    let (mut laser, mut encoders, mut motors) = (
        d.laser.take().expect("simulated"),
        d.encoders.take().expect("simulated"),
        d.motors.take().expect("simulated"),
    );
    let origin = devices::monotonic_ns();
    let encoder_period = (1e9 / settings.encoders_hz.max(1.0)) as u64;
    let bumper_period = (1e9 / settings.bumper_hz.max(1.0)) as u64;
    let motor_timeout = settings.motor_timeout.as_nanos() as u64;
    let (mut next_encoders, mut next_bumper) = (0u64, 0u64);
    let mut last_command_ns: Option<u64> = None;
    let mut moving = false;
    let mut last_bumper = sim.bumper();
    let mut report = BaseReport::default();
    on_ready();
    while !stop.load(Ordering::Relaxed) {
        let mono = devices::monotonic_ns();
        let t = mono - origin;
        let mut commands = Vec::new();
        ports.motors.drain(|c| commands.push(*c))?;
        for c in commands {
            report.motor_commands += 1;
            motors.command(t, c.v_mps, c.omega_radps);
            last_command_ns = Some(t);
            moving = c.v_mps != 0.0 || c.omega_radps != 0.0;
        }
        if moving && last_command_ns.is_some_and(|c| t - c > motor_timeout) {
            tracing::warn!("motor watchdog: no wheel command for {:?}, stopping the base", settings.motor_timeout);
            motors.command(t, 0.0, 0.0);
            moving = false;
            report.watchdog_stops += 1;
        }
        sim.step(t);
        if let Some(scan) = laser.read_scan(t) {
            ports.laser.publish(&LaserScan { stamp_ns: mono, ..scan })?;
            report.scans += 1;
        }
        if t >= next_encoders {
            ports.encoders.publish(&WheelEncoders { stamp_ns: mono, ..encoders.read(t) })?;
            report.encoder_readings += 1;
            next_encoders = t + encoder_period;
        }
        let bumper = sim.bumper();
        if t >= next_bumper || bumper.contacts != last_bumper.contacts || bumper.contact != last_bumper.contact {
            ports.bumper.publish(&Bumper { stamp_ns: mono, ..bumper })?;
            report.bumper_states += 1;
            next_bumper = t + bumper_period;
            last_bumper = bumper;
        }
        std::thread::sleep(TICK);
    }
    report.seconds = (devices::monotonic_ns() - origin) as f64 * 1e-9;
    let p = sim.ground_truth().pose;
    report.pose = [p.x_m, p.y_m, p.theta_rad];
    Ok(report)
}
