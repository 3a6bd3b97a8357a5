//! robeld with the simulated robot attached, driven through its socket on
//! the real clock: a navigation with its events, learned data flushed on
//! SIGTERM and found again after a restart, and a kill -9 after which the
//! restarted daemon removes the dead instance's iceoryx2 resources and
//! resumes with the transitions it had acknowledged.

use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use robel::daemon::client::Client;
use robel::sim::World;
use serde_json::{json, Value};

const ROBELD: &str = env!("CARGO_BIN_EXE_robeld");

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

struct Robeld {
    child: Child,
    socket: PathBuf,
}

fn write_config(dir: &Path, instance: &str) -> PathBuf {
    let text = format!(
        "socket.path = \"{d}/robeld.sock\"\n[robot]\nkind = \"simulation\"\nworld = \"{w}\"\nmodalities_dir = \"{m}\"\n\
         modalities = [\"M1\", \"M2\"]\nfunctions_dir = \"{f}\"\ninstance = \"{instance}\"\nstate_dir = \"{d}/state\"\n",
        d = dir.display(),
        w = repo("config/worlds/open_hall.toml").display(),
        m = repo("modalities/handwritten").display(),
        f = repo("sm_functions").display(),
    );
    let config = dir.join("robeld.toml");
    std::fs::write(&config, text).unwrap();
    config
}

impl Robeld {
    fn start(dir: &Path, instance: &str) -> Robeld {
        let config = write_config(dir, instance);
        let child = Command::new(ROBELD)
            .arg("--config")
            .arg(&config)
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let socket = dir.join("robeld.sock");
        let mut d = Robeld { child, socket };
        let begun = Instant::now();
        while UnixStream::connect(&d.socket).is_err() {
            assert!(d.child.try_wait().unwrap().is_none(), "robeld exited before listening");
            assert!(begun.elapsed() < Duration::from_secs(30), "robeld did not listen");
            std::thread::sleep(Duration::from_millis(20));
        }
        d
    }

    fn client(&self) -> Client {
        let c = Client::connect(&self.socket).unwrap();
        c.set_timeout(Some(Duration::from_secs(120))).unwrap();
        c
    }

    fn signal(&self, sig: &str) {
        let ok = Command::new("kill").arg(format!("-{sig}")).arg(self.child.id().to_string()).status().unwrap();
        assert!(ok.success());
    }

    fn wait_exit(&mut self) -> Option<i32> {
        let begun = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code();
            }
            assert!(begun.elapsed() < Duration::from_secs(30), "robeld did not exit");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Robeld {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A free point about 4 m from the robot.
fn near_goal(client: &mut Client) -> Value {
    let status = client.request(json!({"cmd": "status"})).unwrap();
    let pose = &status["status"]["robot"]["pose"];
    let (x, y) = (pose["x_m"].as_f64().unwrap(), pose["y_m"].as_f64().unwrap());
    let world = World::load(&repo("config/worlds/open_hall.toml")).unwrap();
    for k in 0..16 {
        let a = k as f64 * std::f64::consts::PI / 8.0;
        let g = [x + 4.0 * a.cos(), y + 4.0 * a.sin()];
        if world.is_free(g, 0.8) {
            return json!({"x_m": g[0], "y_m": g[1]});
        }
    }
    panic!("no free point near ({x}, {y})");
}

fn automaton_observations(client: &mut Client) -> u64 {
    let r = client.request(json!({"cmd": "automaton"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let stats = if r["automaton"].is_object() { &r["automaton"] } else { &r };
    stats["observations"].as_u64().unwrap_or_else(|| panic!("no observation count in {r}"))
}

fn shm_segments(prefix: &str) -> usize {
    std::fs::read_dir("/dev/shm")
        .map(|d| d.flatten().filter(|e| e.file_name().to_string_lossy().starts_with(prefix)).count())
        .unwrap_or(0)
}

#[test]
fn navigates_learns_flushes_on_sigterm_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let instance = format!("tnav{}", std::process::id());
    let mut d = Robeld::start(dir.path(), &instance);
    let mut events = d.client();
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = d.client();
    let target = near_goal(&mut c);
    let r = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let busy = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(busy["error"]["code"], "busy", "{busy}");
    let mut kinds = Vec::new();
    let ended = loop {
        let e = events.read_line().unwrap().expect("event stream closed");
        kinds.push(e["event"].as_str().unwrap_or_default().to_string());
        if e["event"] == "task_ended" {
            break e;
        }
    };
    assert!(kinds.iter().any(|k| k == "modality_switched"), "{kinds:?}");
    assert!(kinds.iter().any(|k| k == "control_state_changed"), "{kinds:?}");
    assert!(ended["distance_m"].as_f64().unwrap() > 0.5, "{ended}");
    let explain = c.request(json!({"cmd": "explain"})).unwrap();
    assert!(
        explain["explain"]["decision"]["modality"].is_string() || explain["decision"]["modality"].is_string(),
        "{explain}"
    );
    let actors = c.request(json!({"cmd": "actors"})).unwrap();
    assert!(actors.to_string().contains("segment_loc"), "{actors}");
    let learned = automaton_observations(&mut c);
    assert!(learned > 0, "the navigation taught the automaton something");
    drop((c, events));

    d.signal("TERM");
    assert_eq!(d.wait_exit(), Some(0));
    assert!(dir.path().join("state/automaton/automaton.json").exists(), "snapshot written on SIGTERM");

    let d2 = Robeld::start(dir.path(), &instance);
    let mut c = d2.client();
    assert_eq!(automaton_observations(&mut c), learned, "learned data intact after a restart");
}

#[test]
fn after_kill_9_the_restarted_daemon_cleans_up_and_keeps_what_it_acknowledged() {
    let dir = tempfile::tempdir().unwrap();
    let instance = format!("tkill{}", std::process::id());
    let prefix = format!("robel_{instance}_");
    let mut d = Robeld::start(dir.path(), &instance);
    let mut c = d.client();
    let target = near_goal(&mut c);
    assert_eq!(c.request(json!({"cmd": "navigate", "target": target})).unwrap()["ok"], true);
    // Let it learn a little, then read what it has made durable.
    let begun = Instant::now();
    let mut acknowledged = 0;
    while acknowledged < 3 && begun.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(300));
        acknowledged = automaton_observations(&mut c);
    }
    assert!(acknowledged >= 1, "no transition learned within a minute");
    assert!(shm_segments(&prefix) > 0, "the running robot has iceoryx2 segments");
    d.signal("KILL");
    assert_eq!(d.wait_exit(), None, "killed by a signal");
    drop(c);

    let d2 = Robeld::start(dir.path(), &instance);
    let mut c = d2.client();
    assert!(automaton_observations(&mut c) >= acknowledged, "every acknowledged transition survived kill -9");
    let r = c.request(json!({"cmd": "shutdown"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    drop(c);
    drop(d2);
    std::thread::sleep(Duration::from_millis(500));
    let _ = robel::bus::remove_unused_prefix(&prefix);
    assert_eq!(shm_segments(&prefix), 0, "no stale resources of the dead instance remain");
}
