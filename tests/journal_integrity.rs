//! The journal's lines stay whole when the disk fills (a small tmpfs,
//! mounted when the test runs as root, skipped with a message otherwise),
//! and the operator's tools for a journal that will not open, through the
//! `robel` binary: `robel automaton check DIR` says what is wrong and where,
//! `robel automaton repair DIR` keeps every whole entry before the bad line
//! and moves the rest into a dated file, and refuses while a daemon holds
//! the state directory.

use std::path::Path;
use std::process::Command;

use robel::control::{PersistentAutomaton, Successor, JOURNAL_FILE};
use robel::daemon::state_lock::StateLock;

#[path = "common/tmpfs.rs"]
mod tmpfs;

const ROBEL: &str = env!("CARGO_BIN_EXE_robel");

fn modalities() -> Vec<String> {
    vec!["M1".into(), "M2".into()]
}

fn record(p: &mut PersistentAutomaton, i: u64) -> robel::Result<u64> {
    p.record(&format!("state-{i:04},colour=open_area"), "M1", Successor::State("next,colour=corridor"), 1.5)
}

fn robel(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(ROBEL).args(args).arg(dir).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_failed_append_on_a_full_disk_leaves_only_whole_lines() {
    let Some(fs) = tmpfs::Tmpfs::mount("256k") else { return };
    let dir = fs.path().join("automaton");
    let mut p = PersistentAutomaton::open(&dir, &modalities(), 1000.0, u64::MAX).unwrap();
    let mut acknowledged = 0;
    for i in 0..3 {
        acknowledged = record(&mut p, i).unwrap();
    }
    let filler = fs.fill();
    // The journal's last page still has room: appends succeed until one
    // straddles the page's end, is written in part, and fails.
    let mut failure = None;
    for i in 3..10_000 {
        match record(&mut p, i) {
            Ok(seq) => acknowledged = seq,
            Err(e) => {
                failure = Some(e.to_string());
                break;
            }
        }
    }
    let failure = failure.expect("a full disk makes an append fail");
    assert!(failure.contains("journal.jsonl") && failure.contains("cut back"), "{failure}");
    let text = std::fs::read_to_string(dir.join(JOURNAL_FILE)).unwrap();
    assert!(text.ends_with('\n'), "no partial line is left: ...{:?}", &text[text.len().saturating_sub(80)..]);
    assert_eq!(text.lines().count() as u64, acknowledged, "every line on disk is an acknowledged entry");

    fs.unfill(&filler);
    for i in 0..3 {
        acknowledged = record(&mut p, 20_000 + i).unwrap();
    }
    drop(p);
    let p = PersistentAutomaton::open(&dir, &modalities(), 1000.0, u64::MAX)
        .unwrap_or_else(|e| panic!("the journal reopens after the disk was full: {e}"));
    assert_eq!(p.last_seq(), acknowledged);
    assert!(p.warnings().is_empty(), "{:?}", p.warnings());
}

/// A state directory `<tmp>/state` whose automaton has five entries and a
/// corrupt third line.
fn broken_state_dir() -> (tempfile::TempDir, std::path::PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("state/automaton");
    let mut p = PersistentAutomaton::open(&dir, &modalities(), 1000.0, u64::MAX).unwrap();
    for i in 0..5 {
        record(&mut p, i).unwrap();
    }
    drop(p);
    let journal = dir.join(JOURNAL_FILE);
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[2] = format!("{}{}", &lines[2][..30], lines[3]);
    std::fs::write(&journal, lines.join("\n") + "\n").unwrap();
    (tmp, dir)
}

#[test]
fn check_says_where_the_journal_is_bad_and_repair_keeps_what_precedes_it() {
    let (tmp, dir) = broken_state_dir();
    let opened = PersistentAutomaton::open(&dir, &modalities(), 1000.0, u64::MAX).unwrap_err().to_string();
    assert!(opened.contains("line 3") && opened.contains("robel automaton repair"), "{opened}");

    let (rc, out, err) = robel(&["automaton", "check"], &dir);
    assert_eq!(rc, 1, "{out}{err}");
    assert!(out.contains("journal.jsonl: line 3") && out.contains("2 whole entries"), "{out}");
    let (rc, out, err) = robel(&["automaton", "check"], &tmp.path().join("state"));
    assert_eq!(rc, 1, "a state directory is accepted too: {out}{err}");

    let (rc, out, err) = robel(&["automaton", "repair"], &dir);
    assert_eq!(rc, 0, "{out}{err}");
    assert!(out.contains("kept 2 entries") && out.contains("dropped 3 lines"), "{out}");
    let aside: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("journal.jsonl.bad-"))
        .collect();
    assert_eq!(aside.len(), 1, "the bad tail is kept in one dated file");
    assert_eq!(std::fs::read_to_string(aside[0].path()).unwrap().lines().count(), 3);
    let p = PersistentAutomaton::open(&dir, &modalities(), 1000.0, u64::MAX).unwrap();
    assert_eq!(p.last_seq(), 2, "every whole entry before the bad line is kept");
    drop(p);
    let (rc, out, _) = robel(&["automaton", "check"], &dir);
    assert_eq!(rc, 0, "{out}");
}

#[test]
fn a_torn_last_line_is_only_reported_and_repair_waits_for_the_daemon() {
    let (tmp, dir) = broken_state_dir();
    let journal = dir.join(JOURNAL_FILE);
    let text = std::fs::read_to_string(&journal).unwrap();
    let first_two: String = text.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(&journal, format!("{first_two}{{\"seq\":3,\"fr")).unwrap();
    let (rc, out, _) = robel(&["automaton", "check"], &dir);
    assert_eq!(rc, 0, "the daemon drops a torn last line itself: {out}");
    assert!(out.contains("torn last entry"), "{out}");

    let held = StateLock::acquire(&tmp.path().join("state")).unwrap();
    let (rc, out, err) = robel(&["automaton", "repair"], &dir);
    assert_ne!(rc, 0, "{out}");
    assert!(err.contains(&format!("pid {}", std::process::id())), "names the daemon holding the directory: {err}");
    drop(held);
    let (rc, out, err) = robel(&["automaton", "repair"], &dir);
    assert_eq!(rc, 0, "{out}{err}");
    assert!(out.contains("kept 2 entries") && out.contains("dropped 1 line ("), "{out}");
}
