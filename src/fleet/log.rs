//! The fleet's entries on disk: one append-only JSON-lines file per source
//! robot, `<state>/fleet/<robot>.jsonl`, line n holding that robot's entry
//! `seq = n`. This robot's own file is its write-ahead log for the fleet;
//! the others are what peers sent, kept apart so that a robot's own
//! experience stays separable from the fleet's. Appends are fsync'd
//! (`fdatasync`) before they return, so what was merged is on disk.
//!
//! On open, a torn last line (a kill -9 mid-append) is cut with a warning.
//! A bad line in a peer's file is cut with the rest of the file, which is
//! kept beside it as `<robot>.jsonl.rejected` (catch-up fetches the entries
//! again); in the own file it is an error naming the file and the line.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::entry::{check_name, FleetEntry};
use crate::{Error, Result};

/// One robot's entries, 1..=last_seq, in a file.
#[derive(Debug)]
pub struct SourceLog {
    robot: String,
    path: PathBuf,
    file: File,
    /// Byte offset of each entry's line: `offsets[n - 1]` for `seq = n`.
    offsets: Vec<u64>,
    /// The file's length up to its last whole entry.
    len: u64,
}

impl SourceLog {
    /// Opens (or creates) `robot`'s log at `path`. `own`: a bad line is an
    /// error rather than cut.
    pub fn open(path: &Path, robot: &str, own: bool, warnings: &mut Vec<String>) -> Result<SourceLog> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(Error::file(path, format!("cannot read: {e}"))),
        };
        let (offsets, whole_end, bad) = scan(&bytes, robot);
        if let Some((line, message, complete)) = bad {
            // a last line without its newline is an append a kill cut short
            let torn = !complete;
            if own && !torn {
                return Err(Error::file(path, format!("line {line}: {message}")));
            }
            if torn {
                warnings.push(format!("{}: line {line}: torn last entry dropped", path.display()));
            } else {
                let rejected = path.with_extension("jsonl.rejected");
                std::fs::write(&rejected, &bytes[whole_end..])
                    .map_err(|e| Error::file(&rejected, format!("cannot keep the rejected lines: {e}")))?;
                warnings.push(format!(
                    "{}: line {line}: {message}; this line and the rest are moved to {} and will be fetched again",
                    path.display(),
                    rejected.display()
                ));
            }
        }
        let file = OpenOptions::new()
            .create(true)
            .read(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::file(path, format!("cannot open for appending: {e}")))?;
        if (whole_end as u64) < bytes.len() as u64 {
            file.set_len(whole_end as u64)
                .and_then(|()| file.sync_all())
                .map_err(|e| Error::file(path, format!("cannot cut to its last whole entry: {e}")))?;
        }
        Ok(SourceLog { robot: robot.to_string(), path: path.to_path_buf(), file, offsets, len: whole_end as u64 })
    }

    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The last entry's sequence number (0: none yet).
    pub fn last_seq(&self) -> u64 {
        self.offsets.len() as u64
    }

    /// Appends entries `last_seq + 1, ...` (the caller checked them) and
    /// syncs. On an error the file is cut back to its last whole entry.
    pub fn append(&mut self, entries: &[FleetEntry]) -> Result<()> {
        let mut bytes = Vec::new();
        let mut offsets = Vec::with_capacity(entries.len());
        for (i, e) in entries.iter().enumerate() {
            debug_assert_eq!(e.seq, self.last_seq() + 1 + i as u64);
            offsets.push(self.len + bytes.len() as u64);
            serde_json::to_writer(&mut bytes, e).map_err(|err| Error::file(&self.path, err.to_string()))?;
            bytes.push(b'\n');
        }
        if let Err(e) = self.file.write_all(&bytes).and_then(|()| self.file.sync_data()) {
            let _ = self.file.set_len(self.len).and_then(|()| self.file.sync_data());
            return Err(Error::file(&self.path, format!("cannot append {} entries: {e}", entries.len())));
        }
        self.len += bytes.len() as u64;
        self.offsets.extend(offsets);
        Ok(())
    }

    /// Removes the last entry (an own transition the journal then refused).
    pub fn pop(&mut self) -> Result<()> {
        let Some(start) = self.offsets.pop() else { return Ok(()) };
        self.file
            .set_len(start)
            .and_then(|()| self.file.sync_data())
            .map_err(|e| Error::file(&self.path, format!("cannot remove the last entry: {e}")))?;
        self.len = start;
        Ok(())
    }

    /// Up to `limit` entries after `after`, in order.
    pub fn entries_after(&self, after: u64, limit: usize) -> Result<Vec<FleetEntry>> {
        let first = after as usize;
        if first >= self.offsets.len() || limit == 0 {
            return Ok(Vec::new());
        }
        let last = first.saturating_add(limit).min(self.offsets.len());
        let start = self.offsets[first];
        let end = self.offsets.get(last).copied().unwrap_or(self.len);
        let mut buf = vec![0u8; (end - start) as usize];
        let mut f = &self.file;
        f.seek(SeekFrom::Start(start))
            .and_then(|_| f.read_exact(&mut buf))
            .map_err(|e| Error::file(&self.path, format!("cannot read entries after {after}: {e}")))?;
        buf.split(|&b| b == b'\n')
            .filter(|l| !l.is_empty())
            .map(|l| serde_json::from_slice(l).map_err(|e| Error::file(&self.path, e.to_string())))
            .collect()
    }

    /// Every entry, in order.
    pub fn entries(&self) -> Result<Vec<FleetEntry>> {
        self.entries_after(0, usize::MAX)
    }
}

/// Line offsets of the whole entries, where they end, and the first bad
/// line: (line number, why, whether it ended in a newline).
fn scan(bytes: &[u8], robot: &str) -> (Vec<u64>, usize, Option<(usize, String, bool)>) {
    let mut offsets = Vec::new();
    let mut offset = 0usize;
    while offset < bytes.len() {
        let (line, complete, next) = match bytes[offset..].iter().position(|&b| b == b'\n') {
            Some(i) => (&bytes[offset..offset + i], true, offset + i + 1),
            None => (&bytes[offset..], false, bytes.len()),
        };
        let wanted = offsets.len() as u64 + 1;
        let why = match serde_json::from_slice::<FleetEntry>(line) {
            Err(e) => Some(format!("not an entry: {e}")),
            Ok(e) if e.robot != robot => Some(format!("an entry of robot \"{}\" in the log of \"{robot}\"", e.robot)),
            Ok(e) if e.seq != wanted => Some(format!("sequence {} where {wanted} was expected", e.seq)),
            Ok(_) if !complete => Some("no final newline".into()),
            Ok(_) => None,
        };
        if let Some(why) = why {
            let line = offsets.len() + 1;
            return (offsets, offset, Some((line, why, complete)));
        }
        offsets.push(offset as u64);
        offset = next;
    }
    (offsets, offset, None)
}

/// Every source's log in the fleet directory, this robot's own among them.
#[derive(Debug)]
pub struct FleetLogs {
    dir: PathBuf,
    own: String,
    logs: BTreeMap<String, SourceLog>,
    warnings: Vec<String>,
}

impl FleetLogs {
    /// Opens `dir` (created if missing) and every `<robot>.jsonl` in it.
    pub fn open(dir: &Path, own: &str) -> Result<FleetLogs> {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create directory: {e}")))?;
        let mut warnings = Vec::new();
        let mut logs = BTreeMap::new();
        let listing = std::fs::read_dir(dir).map_err(|e| Error::file(dir, format!("cannot list: {e}")))?;
        for item in listing {
            let path = item.map_err(|e| Error::file(dir, e.to_string()))?.path();
            let Some(robot) = path.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_suffix(".jsonl")) else {
                continue;
            };
            if check_name("robot", robot).is_err() {
                warnings.push(format!("{}: not a robot's log, ignored", path.display()));
                continue;
            }
            let log = SourceLog::open(&path, robot, robot == own, &mut warnings)?;
            logs.insert(robot.to_string(), log);
        }
        if !logs.contains_key(own) {
            let log = SourceLog::open(&dir.join(format!("{own}.jsonl")), own, true, &mut warnings)?;
            logs.insert(own.to_string(), log);
        }
        for w in &warnings {
            tracing::warn!("{w}");
        }
        Ok(FleetLogs { dir: dir.to_path_buf(), own: own.to_string(), logs, warnings })
    }

    pub fn own_robot(&self) -> &str {
        &self.own
    }

    pub fn own(&self) -> &SourceLog {
        &self.logs[&self.own]
    }

    pub fn own_mut(&mut self) -> &mut SourceLog {
        self.logs.get_mut(&self.own).expect("the own log is always open")
    }

    /// Warnings of the open (cut lines).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The last sequence number held for `robot` (0: none).
    pub fn last_seq(&self, robot: &str) -> u64 {
        self.logs.get(robot).map_or(0, SourceLog::last_seq)
    }

    /// The last sequence number of every source held.
    pub fn heads(&self) -> BTreeMap<String, u64> {
        self.logs.iter().map(|(r, l)| (r.clone(), l.last_seq())).collect()
    }

    pub fn get(&self, robot: &str) -> Option<&SourceLog> {
        self.logs.get(robot)
    }

    /// The peers' logs (every source but this robot).
    pub fn peers(&self) -> impl Iterator<Item = &SourceLog> {
        self.logs.values().filter(|l| l.robot != self.own)
    }

    /// `robot`'s log, created on first use.
    pub fn log_mut(&mut self, robot: &str) -> Result<&mut SourceLog> {
        if !self.logs.contains_key(robot) {
            let path = self.dir.join(format!("{robot}.jsonl"));
            let log = SourceLog::open(&path, robot, robot == self.own, &mut self.warnings)?;
            self.logs.insert(robot.to_string(), log);
        }
        Ok(self.logs.get_mut(robot).expect("just inserted"))
    }
}

#[cfg(test)]
mod tests {
    use super::super::entry::entry;
    use super::*;

    fn entries(robot: &str, n: u64) -> Vec<FleetEntry> {
        (1..=n).map(|s| entry(robot, s, "s", "M1", Some("t"), s as f64)).collect()
    }

    #[test]
    fn appended_entries_are_read_back_after_any_point_and_after_a_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let mut logs = FleetLogs::open(dir.path(), "me").unwrap();
        logs.log_mut("r2").unwrap().append(&entries("r2", 5)).unwrap();
        assert_eq!(logs.last_seq("r2"), 5);
        let after = logs.get("r2").unwrap().entries_after(2, 2).unwrap();
        assert_eq!(after.iter().map(|e| e.seq).collect::<Vec<_>>(), vec![3, 4]);
        drop(logs);
        let logs = FleetLogs::open(dir.path(), "me").unwrap();
        assert_eq!(logs.heads(), BTreeMap::from([("me".to_string(), 0), ("r2".to_string(), 5)]));
        assert_eq!(logs.get("r2").unwrap().entries().unwrap(), entries("r2", 5));
        assert!(logs.warnings().is_empty());
    }

    #[test]
    fn a_torn_last_line_is_cut_and_a_bad_peer_line_moved_aside() {
        let dir = tempfile::tempdir().unwrap();
        let mut logs = FleetLogs::open(dir.path(), "me").unwrap();
        logs.log_mut("r2").unwrap().append(&entries("r2", 3)).unwrap();
        logs.own_mut().append(&entries("me", 2)).unwrap();
        drop(logs);
        let torn = dir.path().join("me.jsonl");
        let mut f = OpenOptions::new().append(true).open(&torn).unwrap();
        f.write_all(br#"{"robot":"me","seq":3,"fr"#).unwrap();
        let peer = dir.path().join("r2.jsonl");
        let mut lines = std::fs::read_to_string(&peer).unwrap();
        lines = lines.replacen("\"seq\":2", "\"seq\":7", 1);
        std::fs::write(&peer, lines).unwrap();
        let logs = FleetLogs::open(dir.path(), "me").unwrap();
        assert_eq!(logs.last_seq("me"), 2);
        assert_eq!(logs.last_seq("r2"), 1);
        assert_eq!(logs.warnings().len(), 2, "{:?}", logs.warnings());
        assert!(dir.path().join("r2.jsonl.rejected").exists());
        let mut logs = logs;
        logs.log_mut("r2").unwrap().append(&entries("r2", 2)[1..]).unwrap();
        assert_eq!(logs.get("r2").unwrap().entries().unwrap(), entries("r2", 2));
    }

    #[test]
    fn a_bad_line_in_the_own_log_is_an_error_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut logs = FleetLogs::open(dir.path(), "me").unwrap();
        logs.own_mut().append(&entries("me", 2)).unwrap();
        drop(logs);
        let path = dir.path().join("me.jsonl");
        let text = std::fs::read_to_string(&path).unwrap().replacen("\"seq\":1", "\"seq\":9", 1);
        std::fs::write(&path, text).unwrap();
        let e = FleetLogs::open(dir.path(), "me").unwrap_err().to_string();
        assert!(e.contains("me.jsonl") && e.contains("line 1"), "{e}");
    }

    #[test]
    fn pop_removes_the_last_entry() {
        let dir = tempfile::tempdir().unwrap();
        let mut logs = FleetLogs::open(dir.path(), "me").unwrap();
        logs.own_mut().append(&entries("me", 3)).unwrap();
        logs.own_mut().pop().unwrap();
        assert_eq!(logs.own().entries().unwrap(), entries("me", 2));
        logs.own_mut().append(&entries("me", 3)[2..]).unwrap();
        assert_eq!(logs.own().last_seq(), 3);
    }
}
