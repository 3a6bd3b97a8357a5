//! `robel record`: writes the bus traffic of a running instance (robeld, or
//! `robel sim --realtime --instance NAME`) to an MCAP file.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use clap::Args;

use crate::bus::{instance_prefix, Bus};
use crate::error::{Error, Result};
use crate::record::{all_topics, Recorder};

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The instance whose services are recorded (`robel/<instance>/...`).
    #[arg(long, default_value = "robel")]
    pub instance: String,
    /// The iceoryx2 prefix; default `robel_<instance>_`, as robeld uses.
    #[arg(long)]
    pub prefix: Option<String>,
    /// The MCAP file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C or SIGTERM).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Topics to record, comma-separated (default: every datum); `device/laser` records an external laser driver.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// How often the bus is drained, milliseconds (a topic keeps 2 samples between drains).
    #[arg(long, default_value_t = 2.0)]
    pub poll_ms: f64,
}

pub fn run(args: RecordArgs) -> Result<i32> {
    if let Some(s) = args.seconds {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::invalid(format!("--seconds: expected a positive number, found {s}")));
        }
    }
    if !(args.poll_ms.is_finite() && args.poll_ms > 0.0 && args.poll_ms <= 1000.0) {
        return Err(Error::invalid(format!("--poll-ms: expected 0 < ms <= 1000, found {}", args.poll_ms)));
    }
    let stop = crate::interrupt::stop_flag();
    let prefix = args.prefix.clone().unwrap_or_else(|| instance_prefix(&args.instance));
    let bus = Bus::open(&args.instance, &prefix)?;
    let topics = if args.topics.is_empty() { all_topics() } else { args.topics.clone() };
    let meta = BTreeMap::from([("recorder".to_string(), "robel record".to_string())]);
    let mut recorder = Recorder::create(&args.out, &bus, &topics, &meta)?;
    eprintln!(
        "robel record: {} topic(s) of instance \"{}\" (prefix {prefix}) -> {}; Ctrl-C ends",
        topics.len(),
        args.instance,
        args.out.display()
    );
    let started = Instant::now();
    let period = Duration::from_secs_f64(args.poll_ms * 1e-3);
    while !stop.load(Ordering::Relaxed) && args.seconds.is_none_or(|s| started.elapsed().as_secs_f64() < s) {
        recorder.poll(started.elapsed().as_nanos() as u64)?;
        std::thread::sleep(period);
    }
    recorder.poll(started.elapsed().as_nanos() as u64)?;
    let summary = recorder.finish()?;
    println!("{}", serde_json::to_string(&summary).map_err(|e| Error::invalid(e.to_string()))?);
    if summary.messages == 0 {
        eprintln!(
            "robel record: nothing was published: is instance \"{}\" running with prefix {prefix}?",
            args.instance
        );
        return Ok(1);
    }
    Ok(0)
}
