//! robel-laser-replay: an external laser driver that replays the scans of
//! an MCAP recording onto `robel/<instance>/device/laser` at their recorded
//! pace, for a robot configured with `[robot.devices] laser = "external"`.
//!
//! ```sh
//! robel sim --seed 3 --record run.mcap                # record scans from the simulator
//! robel-laser-replay run.mcap --instance robel --loops 0   # replay them until Ctrl-C
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Parser;
use robel::bus::instance_prefix;
use robel::bus::Bus;
use robel::external::DEVICE_LASER;
use robel::interrupt::stop_flag;
use robel::record::{replay, Recording, ReplayOptions};

#[derive(Debug, Parser)]
#[command(name = "robel-laser-replay", version, about = "Replay recorded laser scans as an external laser driver")]
struct Args {
    /// The MCAP recording (robel record / robel sim --record).
    file: PathBuf,
    /// The robot's instance: scans go to robel/<instance>/device/laser.
    #[arg(long, default_value = "robel")]
    instance: String,
    /// The iceoryx2 prefix; default `robel_<instance>_`, as robeld uses.
    #[arg(long)]
    prefix: Option<String>,
    /// The recorded topic holding the scans (default: laser_scan, else device/laser).
    #[arg(long)]
    topic: Option<String>,
    /// Play the scans this many times; 0 repeats until Ctrl-C or SIGTERM.
    #[arg(long, default_value_t = 1)]
    loops: u32,
    /// As fast as possible instead of at the recorded pace.
    #[arg(long)]
    fast: bool,
    /// Start replaying only when the robot subscribes to the laser service,
    /// so the replayed scans start with the robot's run.
    #[arg(long)]
    wait_for_robot: bool,
}

fn run(args: Args) -> robel::Result<()> {
    let recording = Recording::open(&args.file)?;
    let topics = recording.topics();
    let topic = match &args.topic {
        Some(t) => t.clone(),
        None => ["laser_scan", DEVICE_LASER]
            .into_iter()
            .find(|t| topics.get(*t).is_some_and(|&n| n > 0))
            .ok_or_else(|| {
                let names: Vec<&str> = topics.keys().map(String::as_str).collect();
                robel::Error::file(
                    &args.file,
                    format!(
                        "no laser scans recorded (no messages on laser_scan or {DEVICE_LASER}; topics: {})",
                        names.join(", ")
                    ),
                )
            })?
            .to_string(),
    };
    if topics.get(&topic).copied().unwrap_or(0) == 0 {
        return Err(robel::Error::file(&args.file, format!("no messages on topic \"{topic}\"")));
    }
    let prefix = args.prefix.clone().unwrap_or_else(|| instance_prefix(&args.instance));
    let bus = Bus::open(&args.instance, &prefix)?;
    let mut remap = BTreeMap::new();
    if topic != DEVICE_LASER {
        remap.insert(topic.clone(), DEVICE_LASER.to_string());
    }
    let options = ReplayOptions {
        fast: args.fast,
        topics: vec![topic.clone()],
        remap,
        restamp: false,
        loops: if args.loops == 0 { u32::MAX } else { args.loops },
        wait_for_subscribers: args.wait_for_robot,
    };
    eprintln!(
        "robel-laser-replay: {} scan(s) of \"{topic}\" from {} -> {}",
        topics[&topic],
        args.file.display(),
        bus.service_name(DEVICE_LASER)
    );
    let summary = replay(&bus, &recording, &options, stop_flag())?;
    eprintln!("robel-laser-replay: published {} scan(s) in {:.2} s", summary.messages, summary.wall_time_s);
    Ok(())
}

fn main() {
    match run(Args::parse()) {
        Ok(()) => {}
        Err(e) => {
            eprintln!("robel-laser-replay: {e}");
            std::process::exit(2);
        }
    }
}
