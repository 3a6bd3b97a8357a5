//! `robel replay`: publishes an MCAP recording through the bus at its
//! recorded pace (or as fast as possible), so actors consume it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Args;

use crate::bus::instance_prefix;
use crate::bus::Bus;
use crate::error::{Error, Result};
use crate::record::{replay, Recording, ReplayOptions};

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The MCAP file (written by `robel record` or `robel sim --record`).
    pub file: PathBuf,
    /// Publish on `robel/<instance>/...`; default: the instance recorded in the file, else "robel".
    #[arg(long)]
    pub instance: Option<String>,
    /// The iceoryx2 prefix; default `robel_<instance>_`.
    #[arg(long)]
    pub prefix: Option<String>,
    /// As fast as possible instead of at the recorded times.
    #[arg(long)]
    pub fast: bool,
    /// Only these topics, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Publish a topic under another name of the same type, FROM=TO (e.g. laser_scan=device/laser).
    #[arg(long, value_parser = parse_remap)]
    pub remap: Vec<(String, String)>,
    /// Replace each message's stamp_ns with the time since the replay started.
    #[arg(long)]
    pub restamp: bool,
    /// Play the recording this many times.
    #[arg(long, default_value_t = 1)]
    pub loops: u32,
    /// Start only once every replayed topic has a subscriber.
    #[arg(long)]
    pub wait_for_subscribers: bool,
    /// Only print what the file holds (topics, counts, times, metadata).
    #[arg(long)]
    pub info: bool,
}

fn parse_remap(s: &str) -> std::result::Result<(String, String), String> {
    match s.split_once('=') {
        Some((a, b)) if !a.is_empty() && !b.is_empty() => Ok((a.to_string(), b.to_string())),
        _ => Err(format!("expected FROM=TO, found \"{s}\"")),
    }
}

pub fn run(args: ReplayArgs) -> Result<i32> {
    let recording = Recording::open(&args.file)?;
    if args.info {
        let info = serde_json::json!({
            "file": args.file,
            "library": recording.library,
            "messages": recording.message_count,
            "start_ns": recording.log_range.map(|r| r.0),
            "end_ns": recording.log_range.map(|r| r.1),
            "topics": recording.topics(),
            "other_topics": recording.other_topics(),
            "run": recording.run_metadata(),
        });
        println!("{info}");
        return Ok(0);
    }
    let instance = args
        .instance
        .clone()
        .or_else(|| recording.run_metadata().and_then(|m| m.get("instance").cloned()))
        .unwrap_or_else(|| "robel".into());
    let prefix = args.prefix.clone().unwrap_or_else(|| instance_prefix(&instance));
    let bus = Bus::open(&instance, &prefix)?;
    let options = ReplayOptions {
        fast: args.fast,
        topics: args.topics.clone(),
        remap: args.remap.iter().cloned().collect::<BTreeMap<_, _>>(),
        restamp: args.restamp,
        loops: args.loops,
        wait_for_subscribers: args.wait_for_subscribers,
    };
    eprintln!(
        "robel replay: {} message(s) from {} onto instance \"{instance}\" (prefix {prefix}){}",
        recording.robel_messages(),
        args.file.display(),
        if args.fast { ", as fast as possible" } else { "" }
    );
    let summary = replay(&bus, &recording, &options, crate::interrupt::stop_flag())?;
    println!("{}", serde_json::to_string(&summary).map_err(|e| Error::invalid(e.to_string()))?);
    Ok(0)
}
