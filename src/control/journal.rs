//! The persistent automaton: Σ survives restarts and crashes.
//!
//! A directory holds `automaton.json` (a snapshot in the exchange format,
//! with `journal_seq`, the last journal entry it contains) and `journal.jsonl`
//! (one JSON line per transition recorded since, each fsync'd — `fdatasync` —
//! before [`PersistentAutomaton::record`] returns). A kill -9 thus loses at
//! most the transition being written. Every `snapshot_every` transitions a
//! new snapshot is written atomically and the journal truncated; entries
//! already in the snapshot (a crash between the two) are skipped on replay.
//!
//! On open the snapshot is loaded and the journal replayed. A torn last line
//! (no final newline and not valid JSON) is dropped with a warning and cut
//! from the file; any other bad line is an error naming the file and line.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Automaton, AutomatonFile, Successor};
use crate::{Error, Result};

/// The snapshot's file name inside the directory.
pub const SNAPSHOT_FILE: &str = "automaton.json";
/// The journal's file name inside the directory.
pub const JOURNAL_FILE: &str = "journal.jsonl";

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JournalEntry {
    pub seq: u64,
    pub from: String,
    pub modality: String,
    /// s'; `null` for a failure or, with `arrived`, an arrival.
    #[serde(deserialize_with = "Option::deserialize")]
    pub to: Option<String>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub arrived: bool,
    pub cost: f64,
}

impl JournalEntry {
    /// Where the entry's transition ends.
    pub fn successor(&self) -> std::result::Result<Successor<&str>, &'static str> {
        Successor::from_parts(self.to.as_deref(), self.arrived)
    }
}

/// Σ backed by a snapshot and a journal.
#[derive(Debug)]
pub struct PersistentAutomaton {
    dir: PathBuf,
    sigma: Automaton,
    failure_cost: f64,
    journal: File,
    seq: u64,
    snapshot_seq: u64,
    snapshot_every: u64,
    warnings: Vec<String>,
}

impl PersistentAutomaton {
    /// Opens (or creates) the automaton in `dir` over `modalities`. An existing
    /// snapshot must have been created with the same modalities.
    pub fn open(dir: &Path, modalities: &[String], failure_cost: f64, snapshot_every: u64) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create directory: {e}")))?;
        let snapshot_path = dir.join(SNAPSHOT_FILE);
        let (mut sigma, snapshot_seq) = if snapshot_path.exists() {
            let file = AutomatonFile::read(&snapshot_path)?;
            if file.modalities != modalities {
                return Err(Error::file(
                    &snapshot_path,
                    format!(
                        "created with modalities [{}], opened with [{}]",
                        file.modalities.join(", "),
                        modalities.join(", ")
                    ),
                ));
            }
            (file.to_automaton(&snapshot_path)?, file.journal_seq.unwrap_or(0))
        } else {
            (Automaton::new(modalities.to_vec())?, 0)
        };
        let journal_path = dir.join(JOURNAL_FILE);
        let mut warnings = Vec::new();
        let seq = replay(&journal_path, &mut sigma, snapshot_seq, &mut warnings)?;
        let journal = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&journal_path)
            .map_err(|e| Error::file(&journal_path, format!("cannot open for appending: {e}")))?;
        for w in &warnings {
            tracing::warn!("{w}");
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            sigma,
            failure_cost,
            journal,
            seq,
            snapshot_seq,
            snapshot_every: snapshot_every.max(1),
            warnings,
        })
    }

    pub fn automaton(&self) -> &Automaton {
        &self.sigma
    }

    /// Warnings of the last open (a dropped torn line).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The sequence number of the last durable transition.
    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records a transition; when this returns `Ok`, it is on disk.
    pub fn record(&mut self, from: &str, modality: &str, to: Successor<&str>, cost: f64) -> Result<u64> {
        // validate first so that the journal never holds an entry replay would reject
        self.sigma.check(from, modality, to, cost)?;
        let entry = JournalEntry {
            seq: self.seq + 1,
            from: from.to_string(),
            modality: modality.to_string(),
            to: to.state().map(str::to_string),
            arrived: to == Successor::Arrival,
            cost,
        };
        let path = self.dir.join(JOURNAL_FILE);
        let mut line = serde_json::to_vec(&entry).map_err(|e| Error::file(&path, e.to_string()))?;
        line.push(b'\n');
        self.journal.write_all(&line).map_err(|e| Error::file(&path, format!("cannot append: {e}")))?;
        self.journal.sync_data().map_err(|e| Error::file(&path, format!("cannot sync: {e}")))?;
        self.seq = entry.seq;
        self.sigma.record(from, modality, to, cost)?;
        if self.seq - self.snapshot_seq >= self.snapshot_every {
            self.snapshot()?;
        }
        Ok(self.seq)
    }

    /// Writes a snapshot of Σ and empties the journal.
    pub fn snapshot(&mut self) -> Result<()> {
        let mut file = AutomatonFile::from_automaton(&self.sigma, &[], self.failure_cost);
        file.journal_seq = Some(self.seq);
        file.write(&self.dir.join(SNAPSHOT_FILE))?;
        let path = self.dir.join(JOURNAL_FILE);
        self.journal.set_len(0).map_err(|e| Error::file(&path, format!("cannot truncate: {e}")))?;
        self.journal.sync_all().map_err(|e| Error::file(&path, format!("cannot sync: {e}")))?;
        self.snapshot_seq = self.seq;
        Ok(())
    }

    /// Σ in the exchange format.
    pub fn export(&self, goals: &[String]) -> AutomatonFile {
        AutomatonFile::from_automaton(&self.sigma, goals, self.failure_cost)
    }
}

/// Applies the journal's entries after `snapshot_seq`; returns the last sequence number.
fn replay(path: &Path, sigma: &mut Automaton, snapshot_seq: u64, warnings: &mut Vec<String>) -> Result<u64> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(snapshot_seq),
        Err(e) => return Err(Error::file(path, format!("cannot read: {e}"))),
    };
    let mut seq = snapshot_seq;
    let mut offset = 0usize;
    let mut line_no = 0usize;
    let mut unterminated = false;
    while offset < bytes.len() {
        line_no += 1;
        let (line, complete, next) = match bytes[offset..].iter().position(|&b| b == b'\n') {
            Some(i) => (&bytes[offset..offset + i], true, offset + i + 1),
            None => (&bytes[offset..], false, bytes.len()),
        };
        let parsed = std::str::from_utf8(line).map_err(|e| e.to_string()).and_then(|s| {
            serde_json::from_str::<JournalEntry>(s).map_err(|e| {
                let full = e.to_string();
                let suffix = format!(" at line {} column {}", e.line(), e.column());
                format!("column {}: {}", e.column(), full.strip_suffix(&suffix).unwrap_or(&full))
            })
        });
        let entry = match parsed {
            Ok(entry) => entry,
            Err(_) if !complete => {
                warnings.push(format!(
                    "{}: line {line_no}: torn last entry ({} bytes) dropped",
                    path.display(),
                    line.len()
                ));
                let f = OpenOptions::new().write(true).open(path).map_err(|e| Error::file(path, e.to_string()))?;
                f.set_len(offset as u64).map_err(|e| Error::file(path, format!("cannot cut the torn entry: {e}")))?;
                f.sync_all().map_err(|e| Error::file(path, e.to_string()))?;
                break;
            }
            Err(e) => return Err(Error::file(path, format!("line {line_no}: {e}"))),
        };
        if entry.seq <= snapshot_seq {
            // already in the snapshot
        } else if entry.seq != seq + 1 {
            return Err(Error::file(path, format!("line {line_no}: sequence {} after {seq}", entry.seq)));
        } else {
            entry
                .successor()
                .map_err(Error::invalid)
                .and_then(|to| sigma.record(&entry.from, &entry.modality, to, entry.cost))
                .map_err(|e| Error::file(path, format!("line {line_no}: {e}")))?;
            seq = entry.seq;
        }
        unterminated = !complete;
        offset = next;
    }
    if unterminated {
        // a whole entry whose newline was lost: terminate it so the next append starts a new line
        let mut f = OpenOptions::new().append(true).open(path).map_err(|e| Error::file(path, e.to_string()))?;
        f.write_all(b"\n").and_then(|_| f.sync_data()).map_err(|e| Error::file(path, e.to_string()))?;
    }
    Ok(seq)
}
