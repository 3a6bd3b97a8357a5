//! Σ of a robot in a fleet: its own persistent automaton (snapshot and
//! journal, as without a fleet) and the merged Σ the controller decides on,
//! its own statistics (counted `own_weight` times) plus every peer's entry
//! (counts add, mean costs weighted by count, as `robel automaton merge`).
//!
//! An own transition is written first to the own fleet log (durable), then
//! to the journal, then published: a kill between the two writes leaves it
//! in the fleet log only, and [`FleetSigma::open`] replays it into the
//! journal (the log entry carries the journal's sequence number). Peers'
//! entries, durable in their logs, wait in an inbox ([`FleetSigma::sink`],
//! filled by the fleet node's threads) until the owner of Σ merges them
//! ([`FleetSigma::sync`]: the controller before each decision, the daemon
//! on its ticks), so Σ is only ever changed by the one thread that owns it.

use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};

use super::entry::FleetEntry;
use super::intake::Sink;
use super::log::FleetLogs;
use crate::control::{Automaton, PersistentAutomaton, Successor};
use crate::{Error, Result};

/// The own and the merged Σ.
#[derive(Debug)]
pub struct FleetSigma {
    own: PersistentAutomaton,
    merged: Automaton,
    own_weight: u64,
    logs: Arc<Mutex<FleetLogs>>,
    /// Own entries to publish (the fleet node sends them).
    outbox: Sender<FleetEntry>,
    /// Peers' entries kept but not merged yet.
    inbox: Arc<Mutex<Vec<FleetEntry>>>,
    /// Peers' entries merged since the open.
    absorbed: u64,
}

impl FleetSigma {
    /// Reconciles the own log with the journal, then builds the merged Σ
    /// from the own Σ and every peer's log.
    pub fn open(
        mut own: PersistentAutomaton,
        logs: Arc<Mutex<FleetLogs>>,
        own_weight: u64,
        outbox: Sender<FleetEntry>,
    ) -> Result<FleetSigma> {
        let modalities = own.automaton().modalities().to_vec();
        let mut merged = Automaton::new(modalities.clone())?;
        {
            let held = logs.lock().expect("not poisoned");
            for e in held.own().entries()? {
                if e.local_seq.is_some_and(|l| l > own.last_seq()) {
                    let to = e.successor().map_err(Error::invalid)?;
                    own.record(&e.from, &e.modality, to, e.cost)?;
                    tracing::info!(seq = e.seq, "fleet: replayed an own transition the journal had not yet kept");
                }
            }
            for _ in 0..own_weight.max(1) {
                merged.merge(own.automaton())?;
            }
            for peer in held.peers() {
                let mut skipped = 0;
                for e in peer.entries()? {
                    if e.check(&modalities).is_err() || add(&mut merged, &e).is_err() {
                        skipped += 1;
                    }
                }
                if skipped > 0 {
                    tracing::warn!(robot = peer.robot(), skipped, "fleet: entries not merged (modalities changed?)");
                }
            }
        }
        let inbox = Arc::new(Mutex::new(Vec::new()));
        Ok(FleetSigma { own, merged, own_weight: own_weight.max(1), logs, outbox, inbox, absorbed: 0 })
    }

    /// The merged Σ: what the controller decides on.
    pub fn automaton(&self) -> &Automaton {
        &self.merged
    }

    /// This robot's own Σ.
    pub fn own(&self) -> &PersistentAutomaton {
        &self.own
    }

    /// Peers' entries merged since the open.
    pub fn absorbed(&self) -> u64 {
        self.absorbed
    }

    /// Records an own transition: in the fleet log, then the journal (both
    /// durable on return), then the merged Σ; then hands it to the node.
    pub fn record(&mut self, from: &str, modality: &str, to: Successor<&str>, cost: f64) -> Result<()> {
        self.own.automaton().check(from, modality, to, cost)?;
        let entry = {
            let mut logs = self.logs.lock().expect("not poisoned");
            let entry = FleetEntry {
                robot: logs.own_robot().to_string(),
                seq: logs.own().last_seq() + 1,
                from: from.to_string(),
                modality: modality.to_string(),
                to: to.state().map(str::to_string),
                arrived: to == Successor::Arrival,
                cost,
                local_seq: Some(self.own.last_seq() + 1),
            };
            logs.own_mut().append(std::slice::from_ref(&entry))?;
            if let Err(e) = self.own.record(from, modality, to, cost) {
                // the journal refused it: the fleet must not have it either
                if let Err(pop) = logs.own_mut().pop() {
                    tracing::error!("fleet: {pop}; the next restart replays the transition into the journal");
                }
                return Err(e);
            }
            entry
        };
        self.merged.add(from, modality, to, self.own_weight, cost)?;
        // the node may be gone (shutting down): the log keeps the entry for catch-up
        let _ = self.outbox.send(entry.shared());
        Ok(())
    }

    /// Where the fleet node hands peers' entries (checked, and durable in
    /// their logs) for the next [`FleetSigma::sync`].
    pub fn sink(&self) -> Sink {
        let inbox = self.inbox.clone();
        Box::new(move |entries| inbox.lock().expect("not poisoned").extend_from_slice(entries))
    }

    /// Merges the entries waiting in the inbox; returns how many.
    pub fn sync(&mut self) -> usize {
        let waiting = std::mem::take(&mut *self.inbox.lock().expect("not poisoned"));
        self.absorb(&waiting);
        waiting.len()
    }

    /// Merges peers' entries (checked, and durable in their logs).
    pub fn absorb(&mut self, entries: &[FleetEntry]) {
        for e in entries {
            match add(&mut self.merged, e) {
                Ok(()) => self.absorbed += 1,
                Err(err) => tracing::warn!(robot = e.robot, seq = e.seq, "fleet: entry not merged: {err}"),
            }
        }
    }

    /// Writes a snapshot of the own Σ.
    pub fn snapshot(&mut self) -> Result<()> {
        self.own.snapshot()
    }
}

fn add(merged: &mut Automaton, e: &FleetEntry) -> Result<()> {
    let to = e.successor().map_err(Error::invalid)?;
    merged.add(&e.from, &e.modality, to, 1, e.cost)
}

#[cfg(test)]
mod tests {
    use super::super::entry::entry;
    use super::*;

    fn modalities() -> Vec<String> {
        vec!["M1".into(), "M2".into()]
    }

    fn open(dir: &std::path::Path, weight: u64) -> (FleetSigma, std::sync::mpsc::Receiver<FleetEntry>) {
        let own = PersistentAutomaton::open(&dir.join("automaton"), &modalities(), 200.0, 100).unwrap();
        let logs = Arc::new(Mutex::new(FleetLogs::open(&dir.join("fleet"), "me").unwrap()));
        let (tx, rx) = std::sync::mpsc::channel();
        (FleetSigma::open(own, logs, weight, tx).unwrap(), rx)
    }

    #[test]
    fn own_and_peer_entries_merge_and_survive_a_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let (mut sigma, outbox) = open(dir.path(), 2);
        sigma.record("s", "M1", Successor::State("t"), 10.0).unwrap();
        let sent = outbox.try_recv().unwrap();
        assert_eq!((sent.robot.as_str(), sent.seq, sent.local_seq), ("me", 1, None));
        let peer = vec![entry("r2", 1, "s", "M1", Some("t"), 4.0), entry("r2", 2, "s", "M2", None, 1.0)];
        sigma.logs.lock().unwrap().log_mut("r2").unwrap().append(&peer).unwrap();
        (sigma.sink())(&peer);
        assert_eq!(sigma.automaton().transition_count(), 2, "not merged before the sync");
        assert_eq!(sigma.sync(), 2);
        let s = sigma.automaton().state_id("s").unwrap();
        let m1 = sigma.automaton().action(s, 0).unwrap();
        assert_eq!((m1.count, m1.outcomes[0].mean_cost), (3, 8.0), "own twice at 10 s, the peer's once at 4 s");
        assert_eq!(sigma.own().automaton().transition_count(), 1);
        let before = sigma.automaton().transition_count();
        drop(sigma);
        let (sigma, _) = open(dir.path(), 2);
        assert_eq!(sigma.automaton().transition_count(), before);
        assert_eq!(sigma.own().automaton().transition_count(), 1);
    }

    #[test]
    fn a_transition_logged_for_the_fleet_but_not_journalled_is_replayed_on_open() {
        let dir = tempfile::tempdir().unwrap();
        let (mut sigma, _) = open(dir.path(), 1);
        sigma.record("s", "M1", Successor::State("t"), 10.0).unwrap();
        // as if killed between the fleet log and the journal
        let mut lost = entry("me", 2, "t", "M2", None, 3.0);
        lost.local_seq = Some(2);
        sigma.logs.lock().unwrap().own_mut().append(&[lost]).unwrap();
        drop(sigma);
        let (sigma, _) = open(dir.path(), 1);
        assert_eq!(sigma.own().last_seq(), 2);
        assert_eq!(sigma.own().automaton().transition_count(), 2);
        assert_eq!(sigma.automaton().transition_count(), 2);
        drop(sigma);
        let (sigma, _) = open(dir.path(), 1);
        assert_eq!(sigma.own().automaton().transition_count(), 2, "replayed once only");
    }

    #[test]
    fn a_transition_the_journal_refuses_is_not_in_the_fleet_log() {
        let dir = tempfile::tempdir().unwrap();
        let (mut sigma, outbox) = open(dir.path(), 1);
        assert!(sigma.record("s", "M9", Successor::Failure, 1.0).is_err());
        assert_eq!(sigma.logs.lock().unwrap().own().last_seq(), 0);
        assert!(outbox.try_recv().is_err());
    }
}
