//! The operator's tools for a persistent automaton that will not open
//! (`robel automaton check DIR`, `robel automaton repair DIR`): what is
//! wrong and where, and a repair that keeps every whole entry before the
//! first bad line and moves the rest of the journal aside into a dated file
//! beside it (`journal.jsonl.bad-<UTC time>`), never deleting anything.
//!
//! ```text
//! $ robel automaton check /var/lib/robel/automaton
//! /var/lib/robel/automaton/journal.jsonl: line 61: column 43: expected `,` or `}`
//!   60 whole entries before it (sequence 1 to 60), 3 lines (412 bytes) from it on
//! $ robel automaton repair /var/lib/robel/automaton
//! kept 60 entries; dropped 3 lines (412 bytes) into .../journal.jsonl.bad-20261217T172500Z
//! ```
//!
//! The daemon itself still refuses to start on a bad line (no silent
//! repair); only a torn *last* line, a crash mid-append, is dropped there
//! automatically. This module reads and rewrites files; it takes no lock
//! (the CLI holds the daemon's state lock while it repairs).

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use super::exchange::write_atomically;
use super::journal::{load_snapshot, scan, BadLine, JournalEntry, Scan, JOURNAL_FILE, SNAPSHOT_FILE};
use super::AutomatonFile;
use crate::{Error, Result};

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnosis {
    pub journal: PathBuf,
    /// The snapshot's `journal_seq` (0 without a snapshot).
    pub snapshot_seq: u64,
    pub scan: Scan,
    /// Lines from the bad (or torn) line to the end, and their bytes.
    pub tail_lines: usize,
    pub tail_bytes: usize,
}

impl Diagnosis {
    /// The journal replays (a torn last line counts: the daemon drops it itself).
    pub fn opens(&self) -> bool {
        self.scan.bad.is_none()
    }

    /// A report for people, one finding a line.
    pub fn report(&self) -> String {
        let j = self.journal.display();
        let s = &self.scan;
        let mut out = format!(
            "{j}: {} whole entries (snapshot at sequence {}, journal up to {})\n",
            s.entries, self.snapshot_seq, s.seq
        );
        if let Some(BadLine { line, offset, message }) = &s.bad {
            out.push_str(&format!(
                "{j}: line {line} (byte {offset}): {message}\n  the daemon will not start on this; \
                 `robel automaton repair` keeps the {} entries before it and moves {} lines ({} bytes) aside\n",
                s.entries, self.tail_lines, self.tail_bytes
            ));
        } else if let Some((line, len)) = s.torn_last {
            out.push_str(&format!(
                "{j}: line {line}: torn last entry ({len} bytes), a crash mid-append; the daemon drops it when it starts\n"
            ));
        } else {
            out.push_str(&format!("{j}: ok\n"));
        }
        out
    }
}

/// Reads the automaton in `dir` (snapshot and journal) and says what is
/// wrong and where, without changing anything. An unreadable snapshot is an
/// error naming it: no repair of the journal can help then.
pub fn check(dir: &Path) -> Result<Diagnosis> {
    let journal = dir.join(JOURNAL_FILE);
    let bytes = match std::fs::read(&journal) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(Error::file(&journal, format!("cannot read: {e}"))),
    };
    if !dir.is_dir() {
        return Err(Error::file(dir, "not a directory"));
    }
    let modalities = modalities_of(dir, &bytes)?;
    let (mut sigma, snapshot_seq) = load_snapshot(dir, &modalities)?;
    let found = scan(&bytes, &mut sigma, snapshot_seq);
    let tail = &bytes[found.whole_end..];
    let tail_lines = tail.split(|&b| b == b'\n').filter(|l| !l.is_empty()).count();
    Ok(Diagnosis { journal, snapshot_seq, scan: found, tail_lines, tail_bytes: tail.len() })
}

/// What [`repair`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Repair {
    /// Whole entries kept in the journal.
    pub kept: usize,
    /// Lines moved aside, and their bytes.
    pub dropped_lines: usize,
    pub dropped_bytes: usize,
    /// Where they went; `None` when there was nothing to move.
    pub moved_to: Option<PathBuf>,
}

/// Keeps every whole entry before the first bad (or torn last) line and
/// moves the rest into `journal.jsonl.bad-<now>` beside the journal (the
/// tail first, synced, then the journal rewritten by a temporary file and a
/// rename). A journal that replays whole is left as it is.
pub fn repair(dir: &Path, now: SystemTime) -> Result<Repair> {
    let d = check(dir)?;
    if d.tail_bytes == 0 {
        return Ok(Repair { kept: d.scan.entries, dropped_lines: 0, dropped_bytes: 0, moved_to: None });
    }
    let bytes = std::fs::read(&d.journal).map_err(|e| Error::file(&d.journal, format!("cannot read: {e}")))?;
    let end = d.scan.whole_end;
    let aside = free_name(dir, &format!("{JOURNAL_FILE}.bad-{}", utc_stamp(now)));
    write_atomically(&aside, &bytes[end..])?;
    write_atomically(&d.journal, &bytes[..end])?;
    Ok(Repair { kept: d.scan.entries, dropped_lines: d.tail_lines, dropped_bytes: d.tail_bytes, moved_to: Some(aside) })
}

/// The modalities: the snapshot's, or (no snapshot) those the journal's
/// readable entries name, in order of first use.
fn modalities_of(dir: &Path, journal: &[u8]) -> Result<Vec<String>> {
    let snapshot = dir.join(SNAPSHOT_FILE);
    if snapshot.exists() {
        return Ok(AutomatonFile::read(&snapshot)?.modalities);
    }
    let mut names: Vec<String> = Vec::new();
    for line in journal.split(|&b| b == b'\n') {
        if let Ok(e) = serde_json::from_slice::<JournalEntry>(line) {
            if !names.contains(&e.modality) {
                names.push(e.modality);
            }
        }
    }
    if names.is_empty() {
        names.push("M1".into());
    }
    Ok(names)
}

/// `name`, or `name-2`, `name-3`, ... whichever does not exist in `dir`.
fn free_name(dir: &Path, name: &str) -> PathBuf {
    let mut path = dir.join(name);
    let mut n = 2;
    while path.symlink_metadata().is_ok() {
        path = dir.join(format!("{name}-{n}"));
        n += 1;
    }
    path
}

/// `YYYYMMDDTHHMMSSZ` for a time (UTC).
pub fn utc_stamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{PersistentAutomaton, Successor};

    fn learned(dir: &Path, n: usize) {
        let mods = vec!["M1".to_string(), "M2".to_string()];
        let mut p = PersistentAutomaton::open(dir, &mods, 1000.0, u64::MAX).unwrap();
        for i in 0..n {
            p.record(&format!("s{i}"), "M1", Successor::State(&format!("s{}", i + 1)), 1.0).unwrap();
        }
    }

    #[test]
    fn stamps_are_utc() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101T000000Z");
        assert_eq!(utc_stamp(UNIX_EPOCH + std::time::Duration::from_secs(1_797_528_000)), "20261217T172000Z");
    }

    #[test]
    fn a_bad_middle_line_is_found_and_repaired_keeping_what_precedes_it() {
        let dir = tempfile::tempdir().unwrap();
        learned(dir.path(), 5);
        let journal = dir.path().join(JOURNAL_FILE);
        let text = std::fs::read_to_string(&journal).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let broken = format!("{}\n{}\n{}x{}\n{}\n", lines[0], lines[1], &lines[2][..20], lines[3], lines[4]);
        std::fs::write(&journal, &broken).unwrap();
        let d = check(dir.path()).unwrap();
        assert!(!d.opens());
        assert_eq!((d.scan.entries, d.scan.bad.as_ref().unwrap().line, d.tail_lines), (2, 3, 2));
        assert!(d.report().contains("line 3"), "{}", d.report());
        let r = repair(dir.path(), UNIX_EPOCH).unwrap();
        assert_eq!((r.kept, r.dropped_lines), (2, 2));
        let aside = r.moved_to.unwrap();
        assert!(aside.ends_with("journal.jsonl.bad-19700101T000000Z"));
        assert_eq!(std::fs::read_to_string(&aside).unwrap(), broken[lines[0].len() + lines[1].len() + 2..]);
        let mods = vec!["M1".to_string(), "M2".to_string()];
        let p = PersistentAutomaton::open(dir.path(), &mods, 1000.0, u64::MAX).unwrap();
        assert_eq!(p.last_seq(), 2);
        assert!(check(dir.path()).unwrap().opens());
        let again = repair(dir.path(), UNIX_EPOCH).unwrap();
        assert_eq!((again.kept, again.moved_to), (2, None), "a whole journal is left alone");
    }
}
