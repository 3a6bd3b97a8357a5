//! The robot's zenoh node: publishes its own transitions, takes in the
//! peers', answers catch-up queries from its logs, and asks the others for
//! what it missed. Keys, under `robel/fleet/<fleet>/`:
//!
//! | key | what |
//! |---|---|
//! | `transitions/<robot>` | each new transition of `<robot>`, one [`FleetEntry`] as JSON |
//! | `heads/<holder>` | queryable: `{"<source>": last seq, ...}` of every log `<holder>` holds |
//! | `log/<source>/<holder>` | queryable: `<source>`'s entries after `?after=N` (at most `limit`), as a JSON array |
//! | `alive/<robot>` | liveliness token: `<robot>` runs and is reachable |
//!
//! Every robot serves every log it holds, so a robot that starts late or
//! comes back after a crash or a partition catches up from whoever is
//! there, even when the source robot itself is gone. Two threads: `fleet`
//! (publish, take in, liveliness) and `fleet-catch-up` (a round every
//! `catch_up_interval_s`, and at once when a peer joins or a gap is seen).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use zenoh::handlers::{FifoChannel, RingChannel};
use zenoh::query::{ConsolidationMode, Query, QueryTarget};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use super::config::FleetConfig;
use super::entry::FleetEntry;
use super::intake::{FleetEvent, FleetStatus, Intake, Sink};
use super::log::FleetLogs;
use crate::{Error, Result};

/// The most entries one catch-up reply carries.
pub const CATCH_UP_LIMIT: usize = 1000;
/// The largest message taken in from a peer, bytes.
pub const MAX_MESSAGE_BYTES: usize = 4 << 20;
/// Live samples queued before the oldest are dropped (catch-up fetches them).
const LIVE_QUEUE: usize = 4096;
/// How long a catch-up query waits for replies.
const QUERY_TIMEOUT: Duration = Duration::from_secs(2);
/// How often the `fleet` thread looks for work.
const POLL: Duration = Duration::from_millis(10);

/// A running fleet node.
pub struct FleetNode {
    intake: Arc<Intake>,
    session: zenoh::Session,
    fleet: String,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl FleetNode {
    /// Opens the zenoh session (an error names the key or the endpoint)
    /// and starts the node's threads.
    pub fn start(
        config: &FleetConfig,
        logs: Arc<Mutex<FleetLogs>>,
        modalities: Vec<String>,
        outbox: Receiver<FleetEntry>,
        sink: Sink,
    ) -> Result<FleetNode> {
        let zenoh_config = config.zenoh().map_err(Error::invalid)?;
        let session = zenoh::open(zenoh_config)
            .wait()
            .map_err(|e| Error::invalid(format!("section [fleet]: cannot open the zenoh session: {e}")))?;
        let intake = Arc::new(Intake::new(logs, modalities, config.max_peers, sink));
        let keys = Keys { fleet: config.name.clone(), own: intake.own().to_string() };
        let stop = Arc::new(AtomicBool::new(false));
        let zerr = |what: &str, e: zenoh::Error| Error::invalid(format!("fleet: cannot declare {what}: {e}"));

        let token = session
            .liveliness()
            .declare_token(keys.alive(&keys.own))
            .wait()
            .map_err(|e| zerr("the liveliness token", e))?;
        let alive = session
            .liveliness()
            .declare_subscriber(keys.alive("*"))
            .history(true)
            .with(FifoChannel::new(256))
            .wait()
            .map_err(|e| zerr("the liveliness subscriber", e))?;
        let live = session
            .declare_subscriber(keys.transitions("*"))
            .with(RingChannel::new(LIVE_QUEUE))
            .wait()
            .map_err(|e| zerr("the transitions subscriber", e))?;
        let publisher = session
            .declare_publisher(keys.transitions(&keys.own))
            .wait()
            .map_err(|e| zerr("the transitions publisher", e))?;
        let heads_queryable = {
            let (intake, keys) = (intake.clone(), keys.clone());
            session
                .declare_queryable(keys.heads(&keys.own))
                .callback(move |q| answer_heads(&intake, &keys, q))
                .wait()
                .map_err(|e| zerr("the heads queryable", e))?
        };
        let log_queryable = {
            let (intake, keys) = (intake.clone(), keys.clone());
            session
                .declare_queryable(keys.log("*", &keys.own))
                .callback(move |q| answer_log(&intake, &keys, q))
                .wait()
                .map_err(|e| zerr("the log queryable", e))?
        };

        let mut threads = Vec::new();
        {
            let (intake, keys, stop) = (intake.clone(), keys.clone(), stop.clone());
            threads.push(std::thread::Builder::new().name("fleet".into()).spawn(move || {
                let _declared = (token, heads_queryable, log_queryable);
                loop {
                    // one last pass after the stop publishes what the robot recorded last
                    let stopping = stop.load(Ordering::Relaxed);
                    let mut busy = false;
                    while let Ok(e) = outbox.try_recv() {
                        busy = true;
                        let json = serde_json::to_vec(&e).expect("entries serialize");
                        if let Err(err) = publisher.put(json).wait() {
                            tracing::warn!(seq = e.seq, "fleet: cannot publish (catch-up will serve it): {err}");
                        }
                    }
                    while let Ok(Some(sample)) = live.try_recv() {
                        busy = true;
                        let source = keys.robot_of(sample.key_expr().as_str());
                        let bytes = sample.payload().to_bytes();
                        take_in(&intake, source, &bytes, |b| serde_json::from_slice::<FleetEntry>(b).map(|e| vec![e]));
                    }
                    while let Ok(Some(sample)) = alive.try_recv() {
                        busy = true;
                        if let Some(robot) = keys.robot_of(sample.key_expr().as_str()) {
                            intake.liveliness(robot, sample.kind() == SampleKind::Put);
                        }
                    }
                    if stopping {
                        break;
                    }
                    if !busy {
                        std::thread::sleep(POLL);
                    }
                }
            })?);
        }
        {
            let (intake, keys, stop, session) = (intake.clone(), keys.clone(), stop.clone(), session.clone());
            let interval = Duration::from_secs_f64(config.catch_up_interval_s);
            threads.push(std::thread::Builder::new().name("fleet-catch-up".into()).spawn(move || {
                let mut next = Instant::now();
                while !stop.load(Ordering::Relaxed) {
                    if Instant::now() >= next || intake.take_wanted() {
                        let error = catch_up(&session, &intake, &keys).err();
                        if let Some(e) = &error {
                            tracing::debug!("fleet: catch-up: {e}");
                        }
                        intake.caught_up(error);
                        next = Instant::now() + interval;
                    }
                    std::thread::sleep(POLL * 5);
                }
            })?);
        }
        tracing::info!(fleet = config.name, robot = intake.own(), zid = %session.zid(), "fleet node started");
        Ok(FleetNode { intake, session, fleet: config.name.clone(), stop, threads })
    }

    /// The fleet as this robot sees it, for `robel fleet status`.
    pub fn status(&self) -> serde_json::Value {
        let status: FleetStatus = self.intake.status();
        let own_seq = self.intake.logs().lock().expect("not poisoned").own().last_seq();
        let connected = status.peers.values().any(|p| p.alive);
        let mut v = serde_json::to_value(&status).unwrap_or_default();
        if let serde_json::Value::Object(m) = &mut v {
            m.insert("enabled".into(), true.into());
            m.insert("fleet".into(), self.fleet.clone().into());
            m.insert("robot".into(), self.intake.own().into());
            m.insert("zenoh_id".into(), self.session.zid().to_string().into());
            m.insert("own_seq".into(), own_seq.into());
            m.insert("connected".into(), connected.into());
        }
        v
    }

    /// How many peers' liveliness tokens are seen.
    pub fn peers_alive(&self) -> usize {
        self.intake.status().peers.values().filter(|p| p.alive).count()
    }

    /// Peers joined and lost since the last call.
    pub fn take_events(&self) -> Vec<FleetEvent> {
        self.intake.take_events()
    }
}

impl Drop for FleetNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        let _ = self.session.close().wait();
    }
}

/// The fleet's key expressions.
#[derive(Clone)]
struct Keys {
    fleet: String,
    own: String,
}

impl Keys {
    fn transitions(&self, robot: &str) -> String {
        format!("robel/fleet/{}/transitions/{robot}", self.fleet)
    }
    fn heads(&self, holder: &str) -> String {
        format!("robel/fleet/{}/heads/{holder}", self.fleet)
    }
    fn log(&self, source: &str, holder: &str) -> String {
        format!("robel/fleet/{}/log/{source}/{holder}", self.fleet)
    }
    fn alive(&self, robot: &str) -> String {
        format!("robel/fleet/{}/alive/{robot}", self.fleet)
    }

    /// The robot a `transitions/<robot>` or `alive/<robot>` key names.
    fn robot_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        key.rsplit('/').next().filter(|r| !r.is_empty())
    }

    /// The source a `log/<source>/<holder>` key (or query) names.
    fn source_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        let rest = key.strip_prefix(&format!("robel/fleet/{}/log/", self.fleet))?;
        rest.split('/').next()
    }
}

/// Parses a message from `source` and hands its entries to the intake.
fn take_in<E: std::fmt::Display>(
    intake: &Intake,
    source: Option<&str>,
    bytes: &[u8],
    parse: impl Fn(&[u8]) -> std::result::Result<Vec<FleetEntry>, E>,
) -> usize {
    let Some(source) = source else {
        intake.garbage(None, "a message whose key names no robot");
        return 0;
    };
    if bytes.len() > MAX_MESSAGE_BYTES {
        intake.garbage(Some(source), &format!("a message of {} bytes (at most {MAX_MESSAGE_BYTES})", bytes.len()));
        return 0;
    }
    match parse(bytes) {
        Ok(entries) => intake.accept(source, &entries),
        Err(e) => {
            intake.garbage(Some(source), &format!("not an entry: {e}"));
            0
        }
    }
}

fn answer_heads(intake: &Intake, keys: &Keys, query: Query) {
    let heads = intake.logs().lock().expect("not poisoned").heads();
    let json = serde_json::to_vec(&heads).expect("heads serialize");
    if let Err(e) = query.reply(keys.heads(&keys.own), json).wait() {
        tracing::debug!("fleet: cannot answer a heads query: {e}");
    }
}

fn answer_log(intake: &Intake, keys: &Keys, query: Query) {
    let Some(source) = keys.source_of(query.key_expr().as_str()).filter(|s| !s.contains('*')) else { return };
    let params = query.parameters();
    let after = params.get("after").and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let limit = params.get("limit").and_then(|v| v.parse::<usize>().ok()).unwrap_or(CATCH_UP_LIMIT).min(CATCH_UP_LIMIT);
    let entries = {
        let logs = intake.logs().lock().expect("not poisoned");
        match logs.get(source) {
            Some(log) => log.entries_after(after, limit),
            None => return,
        }
    };
    match entries {
        Ok(entries) if !entries.is_empty() => {
            let shared: Vec<FleetEntry> = entries.iter().map(FleetEntry::shared).collect();
            let json = serde_json::to_vec(&shared).expect("entries serialize");
            if let Err(e) = query.reply(keys.log(source, &keys.own), json).wait() {
                tracing::debug!("fleet: cannot answer a log query: {e}");
            }
        }
        Ok(_) => {}
        Err(e) => tracing::warn!("fleet: cannot read {source}'s log for a peer: {e}"),
    }
}

/// Asks every queryable of `selector` (every holder, not only the nearest),
/// keeping every reply (several holders answer under different keys).
fn query(
    session: &zenoh::Session,
    selector: String,
) -> zenoh::Result<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>> {
    session.get(selector).target(QueryTarget::All).consolidation(ConsolidationMode::None).timeout(QUERY_TIMEOUT).wait()
}

/// One catch-up round: every holder's heads, then every source this robot
/// lags behind on, until no reply brings anything new.
fn catch_up(session: &zenoh::Session, intake: &Intake, keys: &Keys) -> std::result::Result<(), String> {
    let mut heads: BTreeMap<String, u64> = BTreeMap::new();
    let replies = query(session, keys.heads("*")).map_err(|e| format!("heads query: {e}"))?;
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let holder = keys.robot_of(sample.key_expr().as_str());
        match serde_json::from_slice::<BTreeMap<String, u64>>(&sample.payload().to_bytes()) {
            Ok(h) => {
                for (source, seq) in h {
                    let head = heads.entry(source).or_default();
                    *head = (*head).max(seq);
                }
            }
            Err(e) => intake.garbage(holder, &format!("heads: {e}")),
        }
    }
    for _ in 0..1000 {
        let behind = intake.advertised(&heads);
        if behind.is_empty() {
            return Ok(());
        }
        let mut progress = 0;
        for (source, after) in behind {
            let selector = format!("{}?after={after};limit={CATCH_UP_LIMIT}", keys.log(&source, "*"));
            let replies = query(session, selector).map_err(|e| format!("log query for {source}: {e}"))?;
            while let Ok(reply) = replies.recv() {
                let Ok(sample) = reply.result() else { continue };
                let from = keys.source_of(sample.key_expr().as_str());
                if from != Some(source.as_str()) {
                    intake.garbage(Some(&source), "a log reply under another source's key");
                    continue;
                }
                progress += take_in(intake, from, &sample.payload().to_bytes(), |b| {
                    serde_json::from_slice::<Vec<FleetEntry>>(b)
                });
            }
        }
        if progress == 0 {
            return Err("a holder advertises entries nobody serves".into());
        }
    }
    Ok(())
}
