//! robeld's learned data against its clients and an unlucky operator, on
//! the real daemon process: an export can never touch the daemon's own
//! files (not by naming them, not through a symbolic link swapped in while
//! it is written), a second daemon on the same state directory is refused
//! naming the first one's pid, a full disk is reported to clients
//! (`learning_error`, `status`, the CLI's exit code) and leaves a journal
//! the daemon restarts on.
//!
//! Every daemon has its own directory, socket and instance name (hence its
//! own iceoryx2 prefix, `robel_<instance>_`).

#[path = "common/daemon.rs"]
mod daemon;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use daemon::{client_within, robeld_command, wait_listening, Process, TestConfig, ROBEL};
use robel::daemon::client::Client;
use serde_json::{json, Value};

#[path = "common/tmpfs.rs"]
mod tmpfs;

fn repo(p: &str) -> PathBuf {
    daemon::root().join(p)
}

/// One robeld under test: `<dir>/<name>.toml`, its socket `<dir>/<name>.sock`,
/// its stderr in `<dir>/<name>.log`.
struct Robeld {
    process: Process,
    socket: PathBuf,
}

impl Robeld {
    /// Starts robeld of `kind` ("simulation" or "none") on the state directory `state`, without waiting.
    fn spawn(dir: &Path, name: &str, kind: &str, instance: &str, state: &Path) -> Robeld {
        let config = TestConfig {
            name: name.into(),
            kind: kind.into(),
            socket: dir.join(format!("{name}.sock")),
            state: state.to_path_buf(),
            ..TestConfig::new(dir, instance)
        };
        let process = Process::spawn(&mut robeld_command(&config.write()), dir.join(format!("{name}.log")));
        Robeld { process, socket: config.socket }
    }

    /// As [`Robeld::spawn`], and waits until it listens.
    fn start(dir: &Path, name: &str, kind: &str, instance: &str, state: &Path) -> Robeld {
        let mut d = Self::spawn(dir, name, kind, instance, state);
        wait_listening(&mut d.process, &d.socket);
        d
    }

    fn client(&self) -> Client {
        client_within(&self.socket, Duration::from_secs(120))
    }

    fn log_text(&self) -> String {
        self.process.log()
    }

    fn kill9(&mut self) {
        self.process.kill();
    }

    fn wait_exit(&mut self) -> Option<i32> {
        self.process.wait_exit(Duration::from_secs(30)).code()
    }
}

fn code(reply: &Value) -> &str {
    reply["error"]["code"].as_str().unwrap_or_else(|| panic!("not an error reply: {reply}"))
}

fn instance(tag: &str) -> String {
    format!("t{tag}{}", std::process::id())
}

#[test]
fn an_export_never_overwrites_the_daemons_journal_or_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let automaton = state.join("automaton");
    let mut d = Robeld::start(dir.path(), "a", "simulation", &instance("exp"), &state);
    let mut c = d.client();
    let before_journal = std::fs::read(automaton.join("journal.jsonl")).unwrap();
    for name in ["automaton/journal.jsonl", "automaton/automaton.json"] {
        let r = c.request(json!({"cmd": "automaton", "file": name})).unwrap();
        assert_eq!(r["ok"], true, "{r}");
        let written = PathBuf::from(r["file"].as_str().unwrap());
        assert!(written.starts_with(state.join("exports")), "{r}");
        assert!(std::fs::read_to_string(&written).unwrap().contains("modalities"), "the export is in {written:?}");
    }
    for bad in ["../automaton/journal.jsonl", "/tmp/x.json", "./automaton.json"] {
        assert_eq!(code(&c.request(json!({"cmd": "automaton", "file": bad})).unwrap()), "path_not_allowed", "{bad}");
    }
    assert_eq!(std::fs::read(automaton.join("journal.jsonl")).unwrap(), before_journal, "the journal is untouched");
    assert!(!automaton.join("automaton.json").exists(), "no snapshot was made up by an export");
    drop(c);
    d.kill9();
    let d2 = Robeld::start(dir.path(), "a", "simulation", &instance("exp"), &state);
    let r = d2.client().request(json!({"cmd": "automaton"})).unwrap();
    assert_eq!(r["ok"], true, "the daemon restarts on its own files: {r}");
}

#[test]
fn a_symbolic_link_swapped_in_never_lets_an_export_write_outside() {
    let dir = tempfile::tempdir().unwrap();
    let outside = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let d = Robeld::start(dir.path(), "a", "simulation", &instance("race"), &state);
    let exports = state.join("exports");
    std::fs::create_dir_all(&exports).unwrap();
    // The same traps in the state directory and in the exports folder.
    for base in [&state, &exports] {
        std::os::unix::fs::symlink(outside.path(), base.join("linkdir")).unwrap();
    }
    let mut c = d.client();
    let r = c.request(json!({"cmd": "automaton", "file": "linkdir/sub/deeper/x.json"})).unwrap();
    assert_eq!(code(&r), "path_not_allowed", "{r}");
    assert!(!outside.path().join("sub").exists(), "no directory was created outside the state directory");

    let victim = outside.path().join("victim");
    std::fs::write(&victim, "victim").unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let swapper = {
        let (stop, victim, state, exports) = (stop.clone(), victim.clone(), state.clone(), exports.clone());
        std::thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                for base in [&state, &exports] {
                    let p = base.join("race.json");
                    let tmp = base.join("race.swap");
                    let _ = std::fs::write(&tmp, "plain");
                    let _ = std::fs::rename(&tmp, &p);
                    let _ = std::fs::remove_file(&tmp);
                    let _ = std::os::unix::fs::symlink(&victim, &tmp);
                    let _ = std::fs::rename(&tmp, &p);
                }
            }
        })
    };
    for _ in 0..300 {
        let r = c.request(json!({"cmd": "automaton", "file": "race.json"})).unwrap();
        assert!(r["ok"] == true || code(&r) == "path_not_allowed", "{r}");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    swapper.join().unwrap();
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "victim", "a file outside was overwritten");
}

#[test]
fn a_second_daemon_on_the_same_state_directory_is_refused_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let first = Robeld::start(dir.path(), "a", "simulation", &instance("lock1"), &state);
    let mut second = Robeld::spawn(dir.path(), "b", "simulation", &instance("lock2"), &state);
    assert_eq!(second.wait_exit(), Some(1), "the second daemon refuses to start");
    let log = second.log_text();
    assert!(log.contains(&format!("pid {}", first.process.child.id())), "names the holder: {log}");
    assert!(log.contains(&state.display().to_string()), "names the directory: {log}");
    assert!(!second.socket.exists(), "the second daemon never listened");
    let r = first.client().request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["ok"], true, "the first daemon keeps serving: {r}");
}

/// `robel status --socket S`: (exit code, stderr).
fn robel_status(socket: &Path) -> (i32, String) {
    let out = Command::new(ROBEL).args(["status", "--socket"]).arg(socket).stdin(Stdio::null()).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A free point about 4 m from the robot.
fn near_goal(client: &mut Client) -> Value {
    let status = client.request(json!({"cmd": "status"})).unwrap();
    let pose = &status["status"]["robot"]["pose"];
    let (x, y) = (pose["x_m"].as_f64().unwrap(), pose["y_m"].as_f64().unwrap());
    let world = robel::sim::World::load(&repo("config/worlds/open_hall.toml")).unwrap();
    for k in 0..16 {
        let a = k as f64 * std::f64::consts::PI / 8.0;
        let g = [x + 4.0 * a.cos(), y + 4.0 * a.sin()];
        if world.is_free(g, 0.8) {
            return json!({"x_m": g[0], "y_m": g[1]});
        }
    }
    panic!("no free point near ({x}, {y})");
}

/// Navigates near the robot and returns the kinds of the events seen until the task ended.
fn navigate_and_wait(c: &mut Client, events: &mut Client) -> Vec<String> {
    let target = near_goal(c);
    let r = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let mut kinds = Vec::new();
    loop {
        let e = events.read_line().unwrap().expect("event stream closed");
        let kind = e["event"].as_str().unwrap_or_default().to_string();
        kinds.push(kind.clone());
        if kind == "learning_error" {
            assert!(e["message"].as_str().is_some_and(|m| !m.is_empty()), "{e}");
        }
        if kind == "task_ended" {
            return kinds;
        }
    }
}

#[test]
fn a_full_disk_is_reported_to_clients_and_the_daemon_restarts_on_its_journal() {
    let Some(fs) = tmpfs::Tmpfs::mount("1m") else { return };
    let dir = tempfile::tempdir().unwrap();
    let state = fs.path().join("state");
    let mut d = Robeld::start(dir.path(), "a", "simulation", &instance("full"), &state);
    let mut events = d.client();
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = d.client();
    assert_eq!(robel_status(&d.socket).0, 0, "saving works at first");

    let filler = fs.fill();
    let kinds = navigate_and_wait(&mut c, &mut events);
    assert!(kinds.iter().any(|k| k == "learning_error"), "a learning_error event: {kinds:?}");
    let status = c.request(json!({"cmd": "status"})).unwrap();
    let why = &status["status"]["robot"]["learning_error"];
    assert!(why.as_str().is_some_and(|m| m.contains("No space left")), "status says why: {status}");
    let (rc, err) = robel_status(&d.socket);
    assert_eq!(rc, 3, "robel status fails while learned data is not saved: {err}");
    assert!(err.contains("not being saved"), "{err}");

    fs.unfill(&filler);
    let kinds = navigate_and_wait(&mut c, &mut events);
    assert!(kinds.iter().any(|k| k == "learning_recovered"), "saving works again: {kinds:?}");
    let status = c.request(json!({"cmd": "status"})).unwrap();
    assert!(status["status"]["robot"]["learning_error"].is_null(), "{status}");
    assert_eq!(robel_status(&d.socket).0, 0);
    let learned = c.request(json!({"cmd": "automaton"})).unwrap()["automaton"]["observations"].as_u64().unwrap();
    drop((c, events));
    d.kill9();
    let d2 = Robeld::start(dir.path(), "a", "simulation", &instance("full"), &state);
    let r = d2.client().request(json!({"cmd": "automaton"})).unwrap();
    assert!(r["automaton"]["observations"].as_u64().unwrap() >= learned, "restarts on its learned data: {r}");
}
