//! `robel sm run NAME`: a built-in sm function as a process actor. The
//! executive spawns it (a manifest's `exec = ["robel", "sm", "run", NAME]`)
//! and tells it, through the environment, its bus, its data, its parameters
//! and the world file whose map and robot it uses; it then serves the
//! executive's step protocol ([`robel_sm::process`]). A driver (`sick`,
//! `odometry`, `effector`) reads and drives its device over the device
//! services.

use std::sync::Arc;
use std::time::Duration;

use clap::{Args, Subcommand};
use robel_sm::process::{self, ProcessEnv};

use crate::actor::{Manifest, SmFunction};
use crate::bus::Bus;
use crate::device::{Devices, RobotSpec};
use crate::error::{Error, Result};
use crate::external::seam::SeamStats;
use crate::external::{ExternalEncoders, ExternalLaser, ExternalMotors};
use crate::map::Map;
use crate::sim::World;
use crate::sm::{self, FunctionEnv};

#[derive(Debug, Args)]
pub struct SmArgs {
    #[command(subcommand)]
    pub command: SmCommand,
}

#[derive(Debug, Subcommand)]
pub enum SmCommand {
    /// Run a built-in sm function as a process actor (started by the executive).
    Run {
        /// The function: sick, odometry, segment_loc, m2d, nd, elastic_band, effector.
        name: String,
    },
}

/// How long a process driver's device may stay silent before its function fails.
const DEVICE_TIMEOUT: Duration = Duration::from_secs(2);

pub fn run(args: SmArgs) -> Result<i32> {
    let SmCommand::Run { name } = args.command;
    let _ = tracing_subscriber::fmt().with_writer(std::io::stderr).with_env_filter("warn").try_init();
    let outcome = process::run(|env, bus| {
        if env.function != name {
            return Err(Error::invalid(format!(
                "robel sm run {name}: the executive started it as \"{}\" (ROBEL_FUNCTION)",
                env.function
            )));
        }
        build(env, bus)
    });
    Ok(if outcome.is_ok() { 0 } else { 1 })
}

/// Builds the function the environment names, with its devices on their services.
fn build(env: &ProcessEnv, bus: &Bus) -> Result<Box<dyn SmFunction>> {
    let params: toml::Table = toml::from_str(&env.parameters)
        .map_err(|e| Error::invalid(format!("ROBEL_PARAMETERS of \"{}\": {}", env.function, e.message())))?;
    let (map, robot) = match &env.world {
        Some(path) => {
            let world = World::load(path)?;
            (world.map, world.robot)
        }
        None => (Map::default(), RobotSpec::default()),
    };
    let manifest = manifest_of(env)?;
    let claims = |d: &str| env.devices.iter().any(|c| c == d);
    let mut devices = Devices::default();
    if claims("laser") {
        devices.laser = Some(Box::new(ExternalLaser::open(bus, DEVICE_TIMEOUT, SeamStats::shared())?));
    }
    if claims("wheel_encoders") {
        let top_speed_mps = robot.max_wheel_speed_mps();
        devices.encoders =
            Some(Box::new(ExternalEncoders::open(bus, DEVICE_TIMEOUT, top_speed_mps, SeamStats::shared())?));
    }
    if claims("motors") {
        devices.motors = Some(Box::new(ExternalMotors::open(bus)?));
    }
    let mut fenv = FunctionEnv { map: Arc::new(map), robot, devices, seed: env.seed };
    sm::create(&manifest, &params, &mut fenv)
}

/// The manifest the executive described (name and data; the mode and rate are its business).
fn manifest_of(env: &ProcessEnv) -> Result<Manifest> {
    let quote = |v: &[String]| v.iter().map(|d| format!("\"{d}\"")).collect::<Vec<_>>().join(", ");
    let text = format!(
        "name = \"{}\"\nneeds = [{}]\nproduces = [{}]\nmode = \"on_request\"\n",
        env.function,
        quote(&env.needs),
        quote(&env.produces)
    );
    Manifest::parse(std::path::Path::new(&format!("{}.toml", env.function)), &text)
}
