//! Σ's persistence and exchange: JSON round trip, merge, bad files named with
//! line and column, the journal (reopen, torn last line, corrupt middle
//! line, snapshots) and a crash test that SIGKILLs a child process while it
//! appends transitions, then finds every acknowledged one.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};

use robel::control::{Automaton, AutomatonFile, PersistentAutomaton, Successor, JOURNAL_FILE, SNAPSHOT_FILE};

fn modalities() -> Vec<String> {
    vec!["M1".into(), "M2".into()]
}

fn sample() -> Automaton {
    let mut s = Automaton::new(modalities()).unwrap();
    s.add("a,colour=open_area", "M1", Successor::State("b,colour=corridor"), 3, 12.5).unwrap();
    s.add("a,colour=open_area", "M2", Successor::Failure, 1, 4.0).unwrap();
    s.add("b,colour=corridor", "M2", Successor::State("a,colour=open_area"), 2, 0.25).unwrap();
    s
}

#[test]
fn json_round_trip_keeps_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sigma.json");
    let sigma = sample();
    AutomatonFile::from_automaton(&sigma, &["b,colour=corridor".into()], 500.0).write(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["modalities"], serde_json::json!(["M1", "M2"]));
    assert_eq!(json["failure_cost"], 500.0);
    assert_eq!(json["transitions"][1]["to"], serde_json::Value::Null, "failure is null");
    assert_eq!(json["transitions"][0]["count"], 3);
    let file = AutomatonFile::read(&path).unwrap();
    assert_eq!(file.goals, vec!["b,colour=corridor"]);
    assert_eq!(file.to_automaton(&path).unwrap(), sigma);
}

#[test]
fn merge_adds_counts_and_weights_costs_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a.json"), dir.path().join("b.json"), dir.path().join("c.json"));
    AutomatonFile::from_automaton(&sample(), &[], 500.0).write(&a).unwrap();
    let mut other = Automaton::new(vec!["M2".into(), "M3".into()]).unwrap();
    other.add("a,colour=open_area", "M2", Successor::Failure, 3, 8.0).unwrap();
    other.add("z,colour=corridor", "M3", Successor::State("a,colour=open_area"), 1, 1.0).unwrap();
    AutomatonFile::from_automaton(&other, &["z,colour=corridor".into()], 500.0).write(&b).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_robel"))
        .args(["automaton", "merge"])
        .arg(&a)
        .arg(&b)
        .arg("-o")
        .arg(&c)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let merged = AutomatonFile::read(&c).unwrap();
    let sigma = merged.to_automaton(&c).unwrap();
    assert_eq!(sigma.modalities(), &["M1", "M2", "M3"]);
    assert_eq!(merged.goals, vec!["z,colour=corridor"]);
    let s = sigma.state_id("a,colour=open_area").unwrap();
    let failure = &sigma.action(s, 1).unwrap().outcomes[0];
    assert_eq!(failure.count, 4);
    assert!((failure.mean_cost - 7.0).abs() < 1e-12, "(1·4 + 3·8) / 4 = 7");
    assert_eq!(sigma.transition_count(), 6 + 4);
}

#[test]
fn bad_json_is_named_with_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    std::fs::write(&path, "{\"modalities\": [\"M1\"],\n \"states\": [],\n \"failure_cost\": 10,,\n}").unwrap();
    let e = AutomatonFile::read(&path).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("line 3, column 21") && !e.contains("at line"), "{e}");
    let out = Command::new(env!("CARGO_BIN_EXE_robel")).args(["mdp", "solve"]).arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.json") && stderr.contains("line 3"), "{stderr}");
}

#[test]
fn journal_survives_reopen_torn_tail_and_names_a_corrupt_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("sigma");
    {
        let mut store = PersistentAutomaton::open(&d, &modalities(), 100.0, 1000).unwrap();
        for i in 0..5 {
            store.record(&format!("s{i}"), "M1", Successor::State(&format!("s{}", i + 1)), 1.0 + i as f64).unwrap();
        }
        assert!(store.record("s0", "M9", Successor::Failure, 1.0).is_err(), "an invalid transition is not journaled");
    }
    // a torn write: half a line at the end
    let journal = d.join(JOURNAL_FILE);
    std::fs::OpenOptions::new()
        .append(true)
        .open(&journal)
        .unwrap()
        .write_all(b"{\"seq\":6,\"from\":\"s5\",\"mo")
        .unwrap();
    {
        let mut store = PersistentAutomaton::open(&d, &modalities(), 100.0, 1000).unwrap();
        assert_eq!(store.automaton().transition_count(), 5);
        assert_eq!(store.warnings().len(), 1, "{:?}", store.warnings());
        assert!(store.warnings()[0].contains("line 6"), "{:?}", store.warnings());
        assert_eq!(store.record("s5", "M2", Successor::Failure, 2.0).unwrap(), 6);
    }
    let store = PersistentAutomaton::open(&d, &modalities(), 100.0, 1000).unwrap();
    assert!(store.warnings().is_empty());
    assert_eq!(store.automaton().transition_count(), 6);
    let s5 = store.automaton().state_id("s5").unwrap();
    assert_eq!(store.automaton().action(s5, 1).unwrap().failure_probability(), 1.0);
    drop(store);
    // a corrupt line in the middle is an error naming the file and line
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{\"seq\": 3, \"from\": oops}";
    std::fs::write(&journal, lines.join("\n") + "\n").unwrap();
    let e = PersistentAutomaton::open(&d, &modalities(), 100.0, 1000).unwrap_err().to_string();
    assert!(e.contains(JOURNAL_FILE) && e.contains("line 3"), "{e}");
}

#[test]
fn snapshots_truncate_the_journal_and_keep_everything() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    {
        let mut store = PersistentAutomaton::open(d, &modalities(), 100.0, 3).unwrap();
        for i in 0..7 {
            store.record(&format!("s{i}"), "M2", Successor::State("t"), 2.0).unwrap();
        }
    }
    let journal_lines = std::fs::read_to_string(d.join(JOURNAL_FILE)).unwrap().lines().count();
    assert_eq!(journal_lines, 1, "7 = 2 snapshots of 3 + 1 journaled");
    let snapshot = AutomatonFile::read(&d.join(SNAPSHOT_FILE)).unwrap();
    assert_eq!(snapshot.journal_seq, Some(6));
    let store = PersistentAutomaton::open(d, &modalities(), 100.0, 3).unwrap();
    assert_eq!((store.automaton().transition_count(), store.last_seq()), (7, 7));
    drop(store);
    let e = PersistentAutomaton::open(d, &["M1".to_string()], 100.0, 3).unwrap_err().to_string();
    assert!(e.contains("created with modalities [M1, M2]"), "{e}");
}

const CHILD_DIR: &str = "ROBEL_CONTROL_CRASH_CHILD_DIR";

/// The child's side of the crash test: append transitions forever, printing
/// `ack <i>` once transition `i` is durable.
fn crash_child(dir: &Path) -> ! {
    let mut store = PersistentAutomaton::open(dir, &modalities(), 100.0, 50).unwrap();
    let stdout = std::io::stdout();
    for i in 0u64.. {
        store
            .record(
                &format!("s{i}"),
                if i % 2 == 0 { "M1" } else { "M2" },
                Successor::State(&format!("s{}", i + 1)),
                1.0,
            )
            .unwrap();
        let mut out = stdout.lock();
        writeln!(out, "ack {i}").unwrap();
        out.flush().unwrap();
    }
    unreachable!()
}

#[test]
fn sigkill_loses_no_acknowledged_transition() {
    if let Ok(dir) = std::env::var(CHILD_DIR) {
        crash_child(Path::new(&dir));
    }
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["sigkill_loses_no_acknowledged_transition", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_DIR, dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut reader = BufReader::new(child.stdout.take().unwrap());
    let mut acked: Option<u64> = None;
    let mut line = String::new();
    while acked.is_none_or(|a| a < 300) {
        line.clear();
        assert!(reader.read_line(&mut line).unwrap() > 0, "child ended early");
        if let Some(n) = line.trim().strip_prefix("ack ") {
            acked = Some(n.parse().unwrap());
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // acknowledgements already in the pipe were durable too
    for l in reader.lines() {
        if let Some(n) = l.unwrap().trim().strip_prefix("ack ") {
            acked = Some(n.parse().unwrap());
        }
    }
    let last = acked.unwrap();
    let store = PersistentAutomaton::open(dir.path(), &modalities(), 100.0, 50).unwrap();
    let sigma = store.automaton();
    for i in 0..=last {
        let s = sigma.state_id(&format!("s{i}")).unwrap_or_else(|| panic!("acknowledged transition {i} lost"));
        assert_eq!(sigma.samples(s, (i % 2) as u16), 1, "transition {i}");
    }
    let recorded = sigma.transition_count();
    assert!(recorded == last + 1 || recorded == last + 2, "{recorded} recorded, {} acknowledged", last + 1);
}
