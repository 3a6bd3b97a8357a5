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
//! from the file; any other bad line is an error naming the file and line
//! (`robel automaton check` and `repair`, [`super::journal_repair`], are
//! the operator's tools for those).
//!
//! Every line on disk is whole: an append that fails (a full disk, an I/O
//! error) is cut back to the journal's last whole length before the error
//! is returned, so the next append never extends a partial line. If even
//! the cut fails, nothing more is recorded (each later record retries the
//! cut first and fails while it does).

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
    /// The journal's length up to its last whole entry.
    journal_len: u64,
    /// An append failed and could not be cut back: the file may end in a
    /// partial line, and nothing is recorded until it is cut.
    torn: bool,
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
        let (mut sigma, snapshot_seq) = load_snapshot(dir, modalities)?;
        let journal_path = dir.join(JOURNAL_FILE);
        let mut warnings = Vec::new();
        let seq = replay(&journal_path, &mut sigma, snapshot_seq, &mut warnings)?;
        let journal = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&journal_path)
            .map_err(|e| Error::file(&journal_path, format!("cannot open for appending: {e}")))?;
        let journal_len = journal.metadata().map_err(|e| Error::file(&journal_path, e.to_string()))?.len();
        for w in &warnings {
            tracing::warn!("{w}");
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            sigma,
            failure_cost,
            journal,
            journal_len,
            torn: false,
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
        self.cut_partial_line()?;
        if let Err(e) = self.journal.write_all(&line).and_then(|()| self.journal.sync_data()) {
            let after = match self.cut_partial_line_now() {
                Ok(()) => "cut back to its last whole entry".to_string(),
                Err(cut) => format!("{cut}; nothing more is recorded until it can be cut"),
            };
            return Err(Error::file(&path, format!("cannot append entry {}: {e}; the journal was {after}", entry.seq)));
        }
        self.journal_len += line.len() as u64;
        self.seq = entry.seq;
        self.sigma.record(from, modality, to, cost)?;
        if self.seq - self.snapshot_seq >= self.snapshot_every {
            self.snapshot()?;
        }
        Ok(self.seq)
    }

    /// Whether an append failed and the partial line it left could not be cut yet.
    pub fn is_torn(&self) -> bool {
        self.torn
    }

    /// After a failed cut, retries it; errors while the journal is not whole.
    fn cut_partial_line(&mut self) -> Result<()> {
        if !self.torn {
            return Ok(());
        }
        self.cut_partial_line_now().map_err(|e| Error::file(self.dir.join(JOURNAL_FILE), e))
    }

    /// Truncates the journal to its last whole entry.
    fn cut_partial_line_now(&mut self) -> std::result::Result<(), String> {
        self.torn = true;
        self.journal
            .set_len(self.journal_len)
            .and_then(|()| self.journal.sync_data())
            .map_err(|e| format!("cannot cut a partial entry back to {} bytes: {e}", self.journal_len))?;
        self.torn = false;
        Ok(())
    }

    /// Writes a snapshot of Σ and empties the journal.
    pub fn snapshot(&mut self) -> Result<()> {
        let mut file = AutomatonFile::from_automaton(&self.sigma, &[], self.failure_cost);
        file.journal_seq = Some(self.seq);
        file.write(&self.dir.join(SNAPSHOT_FILE))?;
        let path = self.dir.join(JOURNAL_FILE);
        self.journal.set_len(0).map_err(|e| Error::file(&path, format!("cannot truncate: {e}")))?;
        self.journal_len = 0;
        self.torn = false;
        self.journal.sync_all().map_err(|e| Error::file(&path, format!("cannot sync: {e}")))?;
        self.snapshot_seq = self.seq;
        Ok(())
    }

    /// Σ in the exchange format.
    pub fn export(&self, goals: &[String]) -> AutomatonFile {
        AutomatonFile::from_automaton(&self.sigma, goals, self.failure_cost)
    }
}

/// Σ and its `journal_seq` from the snapshot in `dir`, or an empty Σ over
/// `modalities` when there is none. An existing snapshot must have been
/// created with the same modalities.
pub fn load_snapshot(dir: &Path, modalities: &[String]) -> Result<(Automaton, u64)> {
    let snapshot_path = dir.join(SNAPSHOT_FILE);
    if !snapshot_path.exists() {
        return Ok((Automaton::new(modalities.to_vec())?, 0));
    }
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
    Ok((file.to_automaton(&snapshot_path)?, file.journal_seq.unwrap_or(0)))
}

/// A line of the journal that cannot be replayed.
#[derive(Debug, Clone, PartialEq)]
pub struct BadLine {
    /// 1-based line number.
    pub line: usize,
    /// Byte offset of the line's start: everything before it is whole entries.
    pub offset: usize,
    pub message: String,
}

/// What a pass over the journal's bytes found.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// The last sequence number applied.
    pub seq: u64,
    /// Whole entries read (applied, or skipped as already in the snapshot).
    pub entries: usize,
    /// A torn last line (no newline, not an entry): its line number and length.
    pub torn_last: Option<(usize, usize)>,
    /// The first line that is not a valid next entry (replay stops there).
    pub bad: Option<BadLine>,
    /// Where the whole entries end (the torn or bad line's offset, else the length).
    pub whole_end: usize,
    /// The last entry is whole but lost its newline.
    pub unterminated: bool,
}

/// Applies the journal's entries after `snapshot_seq` to `sigma`, stopping
/// at the first bad line. Reads nothing but `bytes`, writes nothing.
pub fn scan(bytes: &[u8], sigma: &mut Automaton, snapshot_seq: u64) -> Scan {
    let mut scan =
        Scan { seq: snapshot_seq, entries: 0, torn_last: None, bad: None, whole_end: 0, unterminated: false };
    let mut offset = 0usize;
    let mut line_no = 0usize;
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
        let applied = match parsed {
            Err(_) if !complete => {
                scan.torn_last = Some((line_no, line.len()));
                break;
            }
            Err(e) => Err(e),
            Ok(entry) if entry.seq <= snapshot_seq => Ok(None), // already in the snapshot
            Ok(entry) if entry.seq != scan.seq + 1 => Err(format!("sequence {} after {}", entry.seq, scan.seq)),
            Ok(entry) => entry
                .successor()
                .map_err(Error::invalid)
                .and_then(|to| sigma.record(&entry.from, &entry.modality, to, entry.cost))
                .map(|()| Some(entry.seq))
                .map_err(|e| e.to_string()),
        };
        match applied {
            Ok(seq) => {
                scan.seq = seq.unwrap_or(scan.seq);
                scan.entries += 1;
                scan.unterminated = !complete;
                offset = next;
            }
            Err(message) => {
                scan.bad = Some(BadLine { line: line_no, offset, message });
                break;
            }
        }
    }
    scan.whole_end = offset;
    scan
}

/// Applies the journal's entries after `snapshot_seq`; returns the last
/// sequence number. Cuts a torn last line and terminates an unterminated one.
fn replay(path: &Path, sigma: &mut Automaton, snapshot_seq: u64, warnings: &mut Vec<String>) -> Result<u64> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(snapshot_seq),
        Err(e) => return Err(Error::file(path, format!("cannot read: {e}"))),
    };
    let found = scan(&bytes, sigma, snapshot_seq);
    if let Some(bad) = &found.bad {
        return Err(Error::file(
            path,
            format!(
                "line {}: {} (`robel automaton check {dir}` says more; `robel automaton repair {dir}` keeps the {} entries before it)",
                bad.line,
                bad.message,
                found.entries,
                dir = path.parent().unwrap_or(Path::new(".")).display()
            ),
        ));
    }
    if let Some((line_no, len)) = found.torn_last {
        warnings.push(format!("{}: line {line_no}: torn last entry ({len} bytes) dropped", path.display()));
        let f = OpenOptions::new().write(true).open(path).map_err(|e| Error::file(path, e.to_string()))?;
        f.set_len(found.whole_end as u64).map_err(|e| Error::file(path, format!("cannot cut the torn entry: {e}")))?;
        f.sync_all().map_err(|e| Error::file(path, e.to_string()))?;
    } else if found.unterminated {
        // a whole entry whose newline was lost: terminate it so the next append starts a new line
        let mut f = OpenOptions::new().append(true).open(path).map_err(|e| Error::file(path, e.to_string()))?;
        f.write_all(b"\n").and_then(|_| f.sync_data()).map_err(|e| Error::file(path, e.to_string()))?;
    }
    Ok(found.seq)
}
