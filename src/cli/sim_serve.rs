//! `robel sim serve`: the simulator as a robot base in its own process,
//! serving the device services a real base's drivers would, on the real
//! clock, until SIGINT or SIGTERM (or `--seconds`). A robeld with
//! `robot.kind = "hardware"` drives it as it would drive a real robot.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use crate::bus::{instance_prefix, Bus};
use crate::data::Pose;
use crate::error::{Error, Result};
use crate::shipped::locate;
use crate::sim::base::{serve, BaseSettings};
use crate::sim::World;
use crate::supervisor::world_path;

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// World file, or the name of one in config/worlds/.
    #[arg(long, default_value = "open_hall")]
    pub world: String,
    /// The robot's instance: services robel/<instance>/device/..., prefix robel_<instance>_.
    #[arg(long, default_value = "robel")]
    pub instance: String,
    /// Seed of the simulation (sensor noise, people) and of the start pose when none is given.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Start pose x,y[,theta] (metres, radians); default: drawn from the seed as robeld draws it.
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub start: Option<Pose>,
    /// A wheel command older than this stops the base (the motor controller's watchdog), ms.
    #[arg(long, default_value_t = 500)]
    pub motor_timeout_ms: u64,
    /// Encoder readings per second.
    #[arg(long, default_value_t = 100.0)]
    pub encoders_hz: f64,
    /// Stop after this many seconds (default: until SIGINT or SIGTERM).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Print a JSON report at the end instead of text.
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value = "config")]
    pub config_dir: PathBuf,
}

/// Parses `x,y` or `x,y,theta`.
pub fn parse_pose(s: &str) -> std::result::Result<Pose, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("expected x,y or x,y,theta in metres and radians, found \"{s}\""))?;
    match v.as_slice() {
        [x, y] if x.is_finite() && y.is_finite() => Ok(Pose::new(*x, *y, 0.0)),
        [x, y, t] if x.is_finite() && y.is_finite() && t.is_finite() => Ok(Pose::new(*x, *y, *t)),
        _ => Err(format!("expected x,y or x,y,theta with finite numbers, found \"{s}\"")),
    }
}

pub fn run(args: ServeArgs) -> Result<i32> {
    let world = World::load(&world_path(&locate(&args.config_dir), &args.world))?;
    if !(args.encoders_hz.is_finite() && (1.0..=1000.0).contains(&args.encoders_hz)) {
        return Err(Error::invalid(format!("--encoders-hz: expected 1 to 1000, found {}", args.encoders_hz)));
    }
    let start = args.start.unwrap_or_else(|| world.seeded_start(args.seed));
    if !world.is_free([start.x_m, start.y_m], world.robot.radius_m) {
        return Err(Error::invalid(format!(
            "--start: ({:.2}, {:.2}) is not free space for the robot in {}",
            start.x_m, start.y_m, world.name
        )));
    }
    let settings = BaseSettings {
        encoders_hz: args.encoders_hz,
        motor_timeout: Duration::from_millis(args.motor_timeout_ms.max(1)),
        ..BaseSettings::new(start, args.seed)
    };
    let stop = crate::interrupt::stop_flag_after(args.seconds)?;
    let prefix = instance_prefix(&args.instance);
    let bus = Bus::open(&args.instance, &prefix)?;
    let name = world.name.clone();
    let instance = Arc::new(args.instance.clone());
    let report = serve(world, &settings, &bus, stop, || {
        eprintln!(
            "robel sim serve: {name} base at ({:.2}, {:.2}, {:.2}) serving robel/{instance}/device/{{laser,encoders,bumper}}, \
             following robel/{instance}/device/motors (seed {})",
            start.x_m, start.y_m, start.theta_rad, args.seed
        );
    })?;
    drop(bus);
    let _ = crate::bus::remove_unused_prefix(&prefix);
    if args.json {
        println!("{}", serde_json::to_string(&report).map_err(|e| Error::invalid(e.to_string()))?);
    } else {
        eprintln!(
            "robel sim serve: {:.1} s, {} scans, {} encoder readings, {} bumper states, {} wheel commands, {} watchdog stops; \
             base at ({:.2}, {:.2})",
            report.seconds,
            report.scans,
            report.encoder_readings,
            report.bumper_states,
            report.motor_commands,
            report.watchdog_stops,
            report.pose[0],
            report.pose[1]
        );
    }
    Ok(0)
}
