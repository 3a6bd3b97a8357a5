//! What comes in from peers, checked before anything keeps it: an entry is
//! kept only as the next of its robot's sequence (`seq = last + 1`), so
//! duplicates, replays and reordering never count twice; an entry past a
//! gap is dropped and a catch-up asked for; garbage, a wrong robot name or
//! an unknown modality are counted and never merged. Kept entries are made
//! durable in their robot's log, then handed to the merged Σ.
//!
//! Also the fleet's status: each source robot's last sequence number, what
//! it advertises, its lag and counters, and the peer events.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;

use super::entry::{check_name, FleetEntry};
use super::log::FleetLogs;

/// Where kept entries go (the controller's merged Σ).
pub type Sink = Box<dyn Fn(&[FleetEntry]) + Send + Sync>;

/// One source robot as this robot sees it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PeerStatus {
    /// Its liveliness token is seen (it runs and is reachable).
    pub alive: bool,
    /// Its last entry held here.
    pub last_seq: u64,
    /// The highest sequence number any robot advertised for it.
    pub head: u64,
    /// `head - last_seq`.
    pub lag: u64,
    /// Entries merged since this robot started.
    pub merged: u64,
    /// Entries already held, ignored (a replay, or a second holder's copy).
    pub duplicates: u64,
    /// Entries dropped because one before them was missing.
    pub gaps: u64,
    /// Entries refused: garbage, or not a valid transition here.
    pub rejected: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_error: Option<String>,
    /// Seconds since an entry or a token of it was last seen.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_heard_s: Option<f64>,
    #[serde(skip)]
    pub heard: Option<Instant>,
}

/// A change the daemon sends to subscribers.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetEvent {
    PeerJoined { robot: String },
    PeerLost { robot: String },
}

/// The fleet as this robot sees it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FleetStatus {
    pub peers: BTreeMap<String, PeerStatus>,
    /// Messages whose source could not even be named.
    pub garbage: u64,
    /// Entries of robots beyond `max_peers`, ignored.
    pub ignored: u64,
    pub catch_up_rounds: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_catch_up_error: Option<String>,
    #[serde(skip)]
    pub events: Vec<FleetEvent>,
}

/// Checks, keeps and merges what peers send.
pub struct Intake {
    own: String,
    modalities: Vec<String>,
    max_peers: usize,
    logs: Arc<Mutex<FleetLogs>>,
    status: Mutex<FleetStatus>,
    sink: Sink,
    /// Set when a gap was seen: the catch-up should run now.
    wanted: AtomicBool,
}

impl Intake {
    pub fn new(logs: Arc<Mutex<FleetLogs>>, modalities: Vec<String>, max_peers: usize, sink: Sink) -> Intake {
        let (own, status) = {
            let held = logs.lock().expect("not poisoned");
            let peers = held
                .peers()
                .map(|l| {
                    (
                        l.robot().to_string(),
                        PeerStatus { last_seq: l.last_seq(), head: l.last_seq(), ..Default::default() },
                    )
                })
                .collect();
            (held.own_robot().to_string(), FleetStatus { peers, ..Default::default() })
        };
        Intake { own, modalities, max_peers, logs, status: Mutex::new(status), sink, wanted: AtomicBool::new(false) }
    }

    pub fn own(&self) -> &str {
        &self.own
    }

    pub fn logs(&self) -> &Arc<Mutex<FleetLogs>> {
        &self.logs
    }

    /// Entries from `source` (the robot the key names): keeps and merges
    /// those that continue its sequence. Returns how many were kept.
    pub fn accept(&self, source: &str, entries: &[FleetEntry]) -> usize {
        if source == self.own {
            return 0; // our own, echoed back
        }
        let mut status = self.status.lock().expect("not poisoned");
        let Some(peer) = peer_mut(&mut status, source, self.max_peers) else { return 0 };
        let mut logs = self.logs.lock().expect("not poisoned");
        let mut last = logs.last_seq(source);
        let mut batch = Vec::new();
        for e in entries {
            if e.robot != source {
                peer.rejected += 1;
                peer.last_error = Some(format!("an entry of robot \"{}\" under the key of \"{source}\"", e.robot));
            } else if e.seq <= last {
                peer.duplicates += 1;
            } else if e.seq > last + 1 {
                peer.gaps += 1;
                peer.last_error = Some(format!("sequence jumps from {last} to {}", e.seq));
                self.wanted.store(true, Ordering::Relaxed);
            } else if let Err(why) = e.check(&self.modalities) {
                peer.rejected += 1;
                peer.last_error = Some(format!("entry {}: {why}", e.seq));
                tracing::warn!(robot = source, seq = e.seq, "fleet: entry refused: {why}");
                break; // nothing after it can be kept before it is
            } else {
                last = e.seq;
                batch.push(FleetEntry { local_seq: None, ..e.clone() });
            }
        }
        peer.heard = Some(Instant::now());
        if batch.is_empty() {
            return 0;
        }
        if let Err(e) = logs.log_mut(source).and_then(|l| l.append(&batch)) {
            tracing::error!(robot = source, "fleet: entries not kept: {e}");
            peer.last_error = Some(e.to_string());
            return 0;
        }
        drop(logs);
        peer.last_seq = last;
        peer.head = peer.head.max(last);
        peer.lag = peer.head - last;
        peer.merged += batch.len() as u64;
        drop(status);
        (self.sink)(&batch);
        batch.len()
    }

    /// A message from `source` that is not an entry (or several).
    pub fn garbage(&self, source: Option<&str>, why: &str) {
        let mut status = self.status.lock().expect("not poisoned");
        tracing::warn!(?source, "fleet: garbage refused: {why}");
        match source.filter(|s| check_name("robot", s).is_ok() && *s != self.own) {
            Some(s) => {
                if let Some(peer) = peer_mut(&mut status, s, self.max_peers) {
                    peer.rejected += 1;
                    peer.last_error = Some(why.to_string());
                }
            }
            None => status.garbage += 1,
        }
    }

    /// Sources advertised by a peer and their heads; returns the sources
    /// this robot lags behind on, with its last sequence number for each.
    pub fn advertised(&self, heads: &BTreeMap<String, u64>) -> Vec<(String, u64)> {
        let mut status = self.status.lock().expect("not poisoned");
        let logs = self.logs.lock().expect("not poisoned");
        let mut behind = Vec::new();
        for (source, &head) in heads {
            if *source == self.own || check_name("robot", source).is_err() {
                continue;
            }
            let Some(peer) = peer_mut(&mut status, source, self.max_peers) else { continue };
            let last = logs.last_seq(source);
            peer.head = peer.head.max(head);
            peer.lag = peer.head.saturating_sub(last);
            if head > last {
                behind.push((source.clone(), last));
            }
        }
        behind
    }

    /// A peer's liveliness token appeared or went.
    pub fn liveliness(&self, robot: &str, alive: bool) {
        if robot == self.own || check_name("robot", robot).is_err() {
            return;
        }
        let mut status = self.status.lock().expect("not poisoned");
        let Some(peer) = peer_mut(&mut status, robot, self.max_peers) else { return };
        if peer.alive == alive {
            return;
        }
        peer.alive = alive;
        peer.heard = Some(Instant::now());
        let event = if alive {
            self.wanted.store(true, Ordering::Relaxed);
            FleetEvent::PeerJoined { robot: robot.to_string() }
        } else {
            FleetEvent::PeerLost { robot: robot.to_string() }
        };
        tracing::info!(robot, alive, "fleet: peer {}", if alive { "joined" } else { "lost" });
        status.events.push(event);
    }

    /// Whether a catch-up was asked for since the last call.
    pub fn take_wanted(&self) -> bool {
        self.wanted.swap(false, Ordering::Relaxed)
    }

    /// Notes a catch-up round and its error, if any.
    pub fn caught_up(&self, error: Option<String>) {
        let mut status = self.status.lock().expect("not poisoned");
        status.catch_up_rounds += 1;
        status.last_catch_up_error = error;
    }

    /// The status now (`last_heard_s` filled in).
    pub fn status(&self) -> FleetStatus {
        let mut s = self.status.lock().expect("not poisoned").clone();
        s.events.clear();
        for p in s.peers.values_mut() {
            p.last_heard_s = p.heard.map(|t| (t.elapsed().as_secs_f64() * 1000.0).round() / 1000.0);
        }
        s
    }

    /// The events since the last call.
    pub fn take_events(&self) -> Vec<FleetEvent> {
        std::mem::take(&mut self.status.lock().expect("not poisoned").events)
    }
}

/// `source`'s status, created unless `max_peers` are held already.
fn peer_mut<'a>(status: &'a mut FleetStatus, source: &str, max_peers: usize) -> Option<&'a mut PeerStatus> {
    if !status.peers.contains_key(source) {
        if status.peers.len() >= max_peers {
            status.ignored += 1;
            return None;
        }
        status.peers.insert(source.to_string(), PeerStatus::default());
    }
    status.peers.get_mut(source)
}

#[cfg(test)]
mod tests {
    use super::super::entry::entry;
    use super::*;

    fn intake(dir: &std::path::Path, max_peers: usize) -> (Intake, Arc<Mutex<Vec<FleetEntry>>>) {
        let logs = Arc::new(Mutex::new(FleetLogs::open(dir, "me").unwrap()));
        let merged = Arc::new(Mutex::new(Vec::new()));
        let m = merged.clone();
        let sink: Sink = Box::new(move |b| m.lock().unwrap().extend_from_slice(b));
        (Intake::new(logs, vec!["M1".into(), "M2".into()], max_peers, sink), merged)
    }

    fn run(robot: &str, seqs: impl IntoIterator<Item = u64>) -> Vec<FleetEntry> {
        seqs.into_iter().map(|s| entry(robot, s, "s", "M1", Some("t"), 1.0)).collect()
    }

    #[test]
    fn duplicates_replays_and_reordering_never_count_twice() {
        let dir = tempfile::tempdir().unwrap();
        let (intake, merged) = intake(dir.path(), 8);
        assert_eq!(intake.accept("r2", &run("r2", [1, 2])), 2);
        assert_eq!(intake.accept("r2", &run("r2", [2, 1, 2])), 0, "replayed");
        assert_eq!(intake.accept("r2", &run("r2", [4, 3])), 1, "4 before 3: 4 is past a gap, 3 is next");
        assert!(intake.take_wanted(), "a gap asks for a catch-up");
        assert_eq!(intake.accept("r2", &run("r2", [3, 4, 5])), 2, "3 again, then 4 and 5");
        assert_eq!(merged.lock().unwrap().iter().map(|e| e.seq).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5]);
        let s = intake.status();
        let p = &s.peers["r2"];
        assert_eq!((p.last_seq, p.merged, p.duplicates, p.gaps), (5, 5, 4, 1));
        assert_eq!(intake.logs().lock().unwrap().last_seq("r2"), 5, "kept on disk");
        assert_eq!(intake.accept("me", &run("me", [1])), 0, "own entries echoed back are ignored");
    }

    #[test]
    fn garbage_and_unknown_modalities_are_counted_and_never_merged() {
        let dir = tempfile::tempdir().unwrap();
        let (intake, merged) = intake(dir.path(), 8);
        let mut bad = run("r2", [1, 2]);
        bad[0].modality = "M9".into();
        assert_eq!(intake.accept("r2", &bad), 0);
        assert_eq!(intake.accept("r3", &run("r2", [1])), 0, "under another robot's key");
        intake.garbage(Some("r2"), "not JSON");
        intake.garbage(None, "no robot in the key");
        let s = intake.status();
        assert_eq!(s.peers["r2"].rejected, 2);
        assert_eq!(s.peers["r3"].rejected, 1);
        assert_eq!(s.garbage, 1);
        assert!(merged.lock().unwrap().is_empty());
        assert_eq!(intake.logs().lock().unwrap().last_seq("r2"), 0);
    }

    #[test]
    fn robots_beyond_max_peers_are_ignored_and_counted() {
        let dir = tempfile::tempdir().unwrap();
        let (intake, merged) = intake(dir.path(), 2);
        for r in ["a", "b", "c", "d"] {
            intake.accept(r, &run(r, [1]));
        }
        let s = intake.status();
        assert_eq!(s.peers.len(), 2);
        assert_eq!(s.ignored, 2);
        assert_eq!(merged.lock().unwrap().len(), 2);
    }

    #[test]
    fn advertised_heads_give_the_lag_and_what_to_fetch() {
        let dir = tempfile::tempdir().unwrap();
        let (intake, _) = intake(dir.path(), 8);
        intake.accept("r2", &run("r2", [1, 2]));
        let behind = intake.advertised(&BTreeMap::from([("r2".into(), 5), ("r3".into(), 1), ("me".into(), 9)]));
        assert_eq!(behind, vec![("r2".to_string(), 2), ("r3".to_string(), 0)]);
        assert_eq!(intake.status().peers["r2"].lag, 3);
        intake.liveliness("r2", true);
        intake.liveliness("r2", true);
        intake.liveliness("r2", false);
        assert_eq!(
            intake.take_events(),
            vec![FleetEvent::PeerJoined { robot: "r2".into() }, FleetEvent::PeerLost { robot: "r2".into() }]
        );
    }
}
