//! `robel ros2 bridge`: the bridge between a ROS 2 robot's topics and
//! robel's device services ([`crate::ros2`]), in its own process, until
//! SIGINT or SIGTERM (or `--seconds`). docs/ros2.md says how to run it.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::bus::{instance_prefix, Bus};
use crate::error::{Error, Result};
use crate::ros2::participant::range_name;
use crate::ros2::{serve, BridgeSettings, RobotGeometry, Ros2Config};
use crate::shipped::locate;
use crate::sim::World;
use crate::supervisor::world_path;

#[derive(Debug, Args)]
pub struct Ros2Args {
    #[command(subcommand)]
    pub command: Ros2Command,
}

#[derive(Debug, Subcommand)]
pub enum Ros2Command {
    /// Serve robel's device services from a ROS 2 robot's /scan and /odom, and robel's motor commands on /cmd_vel.
    Bridge(BridgeArgs),
}

#[derive(Debug, Args)]
pub struct BridgeArgs {
    /// The robot's instance: services robel/<instance>/device/..., prefix robel_<instance>_.
    #[arg(long, default_value = "robel")]
    pub instance: String,
    /// A TOML file with a [ros2] table (docs/ros2.md); absent: ROS 2's defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The world robeld drives (its [robot]: wheel base, top speeds); overrides ros2.world.
    #[arg(long)]
    pub world: Option<String>,
    /// robeld's command socket, for goals from /goal_pose (default: robeld's default path).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Stop after this many seconds (default: until SIGINT or SIGTERM).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Print the counts as one JSON object at the end instead of text.
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value = "config")]
    pub config_dir: PathBuf,
}

pub fn run(args: Ros2Args) -> Result<i32> {
    match args.command {
        Ros2Command::Bridge(a) => bridge(a),
    }
}

fn bridge(args: BridgeArgs) -> Result<i32> {
    // The bridge's refusals and discovery errors are its log: shown unless RUST_LOG says otherwise.
    if std::env::var_os("RUST_LOG").is_none() {
        let _ = tracing_subscriber::fmt()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .with_env_filter(tracing_subscriber::EnvFilter::new("robel=info"))
            .try_init();
    }
    let mut config = match &args.config {
        Some(path) => Ros2Config::load(path)?,
        None => Ros2Config::default(),
    };
    if let Some(w) = &args.world {
        config.world = w.clone();
    }
    if config.world.is_empty() {
        return Err(Error::invalid(
            "ros2 bridge: no world: give --world W or ros2.world, the world robeld drives (the bridge turns /odom \
             into wheel travel with its robot.wheel_base_m, which must be the one robeld's odometry uses)",
        ));
    }
    let world = World::load(&world_path(&locate(&args.config_dir), &config.world))?;
    let env = |k: &str| std::env::var(k).ok();
    let settings = BridgeSettings {
        domain: config.domain(&env)?,
        range: config.range(&env),
        robot: RobotGeometry {
            wheel_base_m: world.robot.wheel_base_m,
            max_v_mps: world.robot.max_v_mps,
            max_omega_radps: world.robot.max_omega_radps,
        },
        config,
        socket: args.socket.clone().unwrap_or_else(crate::daemon::config::default_socket_path),
    };
    let stop = crate::interrupt::stop_flag_after(args.seconds)?;
    let prefix = instance_prefix(&args.instance);
    let bus = Bus::open(&args.instance, &prefix)?;
    let c = &settings.config;
    eprintln!(
        "robel ros2 bridge: domain {} (discovery {}), waiting for {} and {}{} for robel/{}/device/{{laser,encoders{}}}, \
         robel/{}/device/motors to {} (watchdog {} ms)",
        settings.domain,
        range_name(settings.range),
        c.scan_topic,
        c.odom_topic,
        if c.bumper_topic.is_empty() { String::new() } else { format!(" and {}", c.bumper_topic) },
        args.instance,
        if c.bumper_topic.is_empty() { "" } else { ",bumper" },
        args.instance,
        c.cmd_vel_topic,
        c.cmd_vel_watchdog_ms
    );
    let report = serve(&settings, &bus, stop, || {
        eprintln!("robel ros2 bridge: receiving {} and {}: serving robel's devices", c.scan_topic, c.odom_topic);
    })?;
    drop(bus);
    let _ = crate::bus::remove_unused_prefix(&prefix);
    if args.json {
        println!("{}", serde_json::to_string(&report).map_err(|e| Error::invalid(e.to_string()))?);
    } else {
        eprintln!(
            "robel ros2 bridge: {:.1} s; {}: {} received, {} forwarded, {} refused; {}: {} received, {} forwarded, \
             {} refused, {} jumps; {}: {} commands, {} watchdog stops",
            report.seconds,
            report.scan.topic,
            report.scan.received,
            report.scan.forwarded,
            report.scan.refused,
            report.odom.topic,
            report.odom.received,
            report.odom.forwarded,
            report.odom.refused,
            report.odom_jumps,
            report.cmd_vel.topic,
            report.cmd_vel.commands,
            report.cmd_vel.watchdog_stops
        );
    }
    Ok(0)
}
