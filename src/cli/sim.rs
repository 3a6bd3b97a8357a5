//! `robel sim`: one navigation of the simulated robot with one modality.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::Args;

use crate::actor::{Catalogue, FaultConfig};
use crate::clock::{RealClock, VirtualClock};
use crate::error::{Error, Result};
use crate::record::{all_topics, parse_listen, LiveServer, McapOutput, Output, Recorder};
use crate::shipped::locate;
use crate::sim::draw::start_and_goal;
use crate::sim::World;
use crate::supervisor::{load_modalities, world_path, ClockMode, FixedModality, NavLog, RobotSetup, SimRobot};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SimArgs {
    #[command(subcommand)]
    pub serve: Option<SimCommand>,
    /// World file, or the name of one in config/worlds/.
    #[arg(long, default_value = "open_hall")]
    pub world: String,
    /// Modality name (a file in --modalities-dir).
    #[arg(long, default_value = "M1")]
    pub modality: String,
    /// Goal x,y in metres; default: a random free point (from the seed).
    #[arg(long, value_parser = parse_xy)]
    pub goal: Option<[f64; 2]>,
    /// Start x,y in metres; default: a random free point (from the seed).
    #[arg(long, value_parser = parse_xy)]
    pub start: Option<[f64; 2]>,
    /// Start heading in radians; default: random (from the seed).
    #[arg(long, allow_hyphen_values = true)]
    pub heading: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run on the real clock instead of the virtual one.
    #[arg(long)]
    pub realtime: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also print per-actor statistics (ticks, overruns, errors, restarts, stale inputs, step time, start jitter).
    #[arg(long)]
    pub actors: bool,
    /// Draw the world, trajectories, planned path and events (SVG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Record the run's bus traffic to this MCAP file (deterministic on the virtual clock).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Topics recorded with --record and served with --foxglove, comma-separated (default: every datum).
    #[arg(long, value_delimiter = ',')]
    pub record_topics: Vec<String>,
    /// Serve the run live to Foxglove on this address (HOST:PORT, e.g.
    /// 127.0.0.1:8765; port 0 picks a free one): open ws://HOST:PORT in
    /// Foxglove's "Foxglove WebSocket" connection. Needs --realtime.
    #[arg(long, value_name = "HOST:PORT", requires = "realtime")]
    pub foxglove: Option<String>,
    /// Bus instance name, prefix `robel_<instance>_`, so `robel record --instance` can attach
    /// (default: a private instance).
    #[arg(long)]
    pub instance: Option<String>,
    #[arg(long, default_value = "modalities/handwritten")]
    pub modalities_dir: PathBuf,
    #[arg(long, default_value = "sm_functions")]
    pub sm_dir: PathBuf,
    #[arg(long, default_value = "config")]
    pub config_dir: PathBuf,
    /// A TOML file with a `[faults]` section (restart policies, staleness
    /// timeouts, injected faults), as in robeld.toml; default: the defaults.
    #[arg(long)]
    pub faults: Option<PathBuf>,
}

#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Run the simulator as a robot base: serve its device services on the real clock
    /// for a robeld with robot.kind = "hardware" (docs/devices.md).
    Serve(Box<super::sim_serve::ServeArgs>),
}

/// Topic of the actors' statistics at the end of the run.
pub const ACTORS_TOPIC: &str = "/robel/actors";

/// Writes the actors' statistics as robel's own JSON message, logged at the
/// end of the run (`now_ns`; the navigation's events went out as they
/// happened, on [`EVENTS_TOPIC`](crate::supervisor::EVENTS_TOPIC)). The
/// actors' step timings and overruns are wall-clock measures: left out on
/// the virtual clock (`timings` false), so that the file stays a function
/// of the seed.
fn write_actor_report(
    r: &crate::record::SharedRecorder,
    actors: &[crate::actor::ActorReport],
    now_ns: u64,
    timings: bool,
) -> Result<()> {
    use crate::record::scene::SceneMessage;
    use serde_json::json;
    let (num, text) = (json!({"type": "number"}), json!({"type": "string"}));
    let int = json!({"type": "integer", "minimum": 0});
    let actor_schema = json!({
        "title": "robel.ActorReports", "type": "object",
        "description": "Per-actor statistics at the end of the run (as robel sim --actors prints them).",
        "properties": {"actors": {"type": "array", "items": {"type": "object", "properties": {
            "name": text, "running": {"type": "boolean"}, "frequency_hz": {"type": ["number", "null"]},
            "ticks": int, "overruns": int, "errors": int, "restarts": int, "stale_inputs": int,
            "step_p50_us": num, "step_p99_us": num, "start_jitter_p99_us": num,
        }}}},
        "required": ["actors"],
    });
    let mut list = serde_json::to_value(actors).map_err(|e| Error::invalid(e.to_string()))?;
    if !timings {
        for a in list.as_array_mut().into_iter().flatten().filter_map(|a| a.as_object_mut()) {
            for k in ["step_p50_us", "step_p99_us", "start_jitter_p99_us", "overruns"] {
                a.remove(k);
            }
        }
    }
    let value = json!({"actors": list});
    r.write_message(&SceneMessage::json(ACTORS_TOPIC, "robel.ActorReports", &actor_schema, &value), now_ns)
}

pub fn parse_xy(s: &str) -> std::result::Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [x, y] => {
            let x: f64 = x.trim().parse().map_err(|_| format!("expected X,Y in metres, found \"{s}\""))?;
            let y: f64 = y.trim().parse().map_err(|_| format!("expected X,Y in metres, found \"{s}\""))?;
            if x.is_finite() && y.is_finite() {
                Ok([x, y])
            } else {
                Err(format!("expected finite X,Y, found \"{s}\""))
            }
        }
        _ => Err(format!("expected X,Y in metres, found \"{s}\"")),
    }
}

pub fn run(args: SimArgs) -> Result<i32> {
    if let Some(SimCommand::Serve(serve)) = args.serve {
        return super::sim_serve::run(*serve);
    }
    let world = World::load(&world_path(&locate(&args.config_dir), &args.world))?;
    let catalogue = Catalogue::load_dir(&locate(&args.sm_dir))?;
    let faults = match &args.faults {
        Some(path) => FaultConfig::load(path, Some(&catalogue))?,
        None => FaultConfig::default(),
    };
    let modalities = load_modalities(&locate(&args.modalities_dir), std::slice::from_ref(&args.modality))?;
    let (mut start, goal) = start_and_goal(&world, args.seed, args.start, args.goal);
    if let Some(h) = args.heading {
        if !h.is_finite() {
            return Err(Error::invalid(format!("--heading: expected radians, found {h}")));
        }
        start.theta_rad = h;
    }
    let clock = if args.realtime { ClockMode::Real(RealClock::new()) } else { ClockMode::Virtual(VirtualClock::new()) };
    let prefix = match &args.instance {
        Some(name) => crate::bus::instance_prefix(name),
        None => crate::bus::unique_prefix("sim"),
    };
    let _cleanup = crate::bus::PrefixGuard(prefix.clone());
    let instance = args.instance.clone().unwrap_or_else(|| "sim".into());
    let setup = RobotSetup {
        faults,
        ..RobotSetup::navigation(&world, &catalogue, &modalities, start, args.seed, &instance, &prefix)
    };
    if !args.json {
        eprintln!(
            "robel sim: {} with {}, start ({:.1}, {:.1}) -> goal ({:.1}, {:.1}), seed {}, {} clock",
            world.name,
            args.modality,
            start.x_m,
            start.y_m,
            goal[0],
            goal[1],
            args.seed,
            if args.realtime { "real" } else { "virtual" }
        );
    }
    let mut log = NavLog::new();
    let (result, actors, recorded) = {
        let mut robot = SimRobot::new(setup, clock)?;
        let live = match &args.foxglove {
            Some(addr) => Some(std::sync::Arc::new(LiveServer::start(parse_listen("--foxglove", addr)?)?)),
            None => None,
        };
        let mut outputs: Vec<Box<dyn Output>> = Vec::new();
        if let Some(path) = &args.record {
            let meta = BTreeMap::from([
                ("instance".to_string(), robot.bus().instance().to_string()),
                ("world".to_string(), world.name.clone()),
                ("modality".to_string(), args.modality.clone()),
                ("seed".to_string(), args.seed.to_string()),
                ("clock".to_string(), if args.realtime { "real" } else { "virtual" }.to_string()),
                ("start".to_string(), format!("{},{},{}", start.x_m, start.y_m, start.theta_rad)),
                ("goal".to_string(), format!("{},{}", goal[0], goal[1])),
            ]);
            outputs.push(Box::new(McapOutput::create(path, &meta)?));
        }
        if let Some(server) = &live {
            outputs.push(Box::new(server.output()));
        }
        let recorder = if outputs.is_empty() {
            None
        } else {
            let topics = if args.record_topics.is_empty() { all_topics() } else { args.record_topics.clone() };
            let mut recorder = Recorder::new(robot.bus(), &topics, outputs)?;
            if let Some(path) = &args.record {
                recorder.set_path(path);
            }
            Some(robot.add_recorder(recorder)?)
        };
        // Only now, with every channel declared (see `Recorder::new`), is a client told where to connect.
        if let Some(server) = &live {
            eprintln!(
                "robel sim: Foxglove live view on {} (Foxglove: Open connection, Foxglove WebSocket)",
                server.url()
            );
        }
        let mut policy = FixedModality::new(&args.modality);
        let result = robot.navigate(goal, &mut policy, &mut log, &AtomicBool::new(false))?;
        let actors = robot.actor_reports();
        if let Some(r) = &recorder {
            write_actor_report(r, &actors, robot.now_ns(), args.realtime)?;
        }
        let recorded = recorder.map(|r| r.finish()).transpose()?;
        (result, actors, recorded)
    };
    if let (Some(r), Some(_)) = (&recorded, &args.record) {
        eprintln!("robel sim: recorded {} message(s) to {}", r.messages, r.path.display());
    }
    if let Some(path) = &args.plot {
        crate::sim::plot::write_svg(
            &world,
            &log.plot_data(format!("{} — {} — seed {}", world.name, args.modality, args.seed), start, goal),
            path,
        )?;
    }
    if args.json {
        let mut value = serde_json::to_value(&result).map_err(|e| Error::invalid(e.to_string()))?;
        if args.actors {
            value["actors"] = serde_json::to_value(&actors).map_err(|e| Error::invalid(e.to_string()))?;
        }
        println!("{value}");
    } else {
        let verdict = match &result.failure {
            None => "reached the goal".to_string(),
            Some(f) => format!("FAILED ({f})"),
        };
        println!(
            "{verdict} in {:.1} s of robot time ({:.2} s wall, {:.0}x), {:.1} m travelled, {} failure(s) on the way, final error {:.2} m, trajectory {}",
            result.sim_time_s,
            result.wall_time_s,
            result.sim_time_s / result.wall_time_s.max(1e-9),
            result.distance_m,
            result.failures.len(),
            result.final_error_m,
            result.trajectory_hash
        );
        if let Some(p) = &args.plot {
            println!("plot: {}", p.display());
        }
        if args.actors {
            for a in &actors {
                println!(
                    "  {:<14} ticks {:>6}  overruns {:>3}  errors {:>2}  restarts {:>2}  stale {:>2}  step p50 {:>8.1} us p99 {:>8.1} us",
                    a.name, a.ticks, a.overruns, a.errors, a.restarts, a.stale_inputs, a.step_p50_us, a.step_p99_us
                );
            }
        }
    }
    Ok(if result.reached { 0 } else { 1 })
}
