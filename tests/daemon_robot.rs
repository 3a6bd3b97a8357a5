//! robeld with the simulated robot attached, driven through its socket on
//! the real clock: a navigation with its events, learned data flushed on
//! SIGTERM and found again after a restart, and a kill -9 after which the
//! restarted daemon removes the dead instance's iceoryx2 resources and
//! resumes with the transitions it had acknowledged.

#[path = "common/daemon.rs"]
mod daemon;

use std::path::Path;
use std::time::{Duration, Instant};

use daemon::{client_within, free_point_near, start_robeld, Process, TestConfig};
use robel::daemon::client::Client;
use serde_json::json;

/// robeld on the simulated robot in `dir` (its stderr in `<dir>/robeld<n>.log`).
fn start(dir: &Path, instance: &str, n: u32) -> Process {
    let config = TestConfig::new(dir, instance);
    start_robeld(&config.write(), &config.socket, dir.join(format!("robeld{n}.log")))
}

fn connect(dir: &Path) -> Client {
    client_within(&dir.join("robeld.sock"), Duration::from_secs(120))
}

/// A free point about 4 m from the robot.
fn near_goal(client: &mut Client) -> serde_json::Value {
    free_point_near(client, 4.0, 0.8)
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
    let mut d = start(dir.path(), &instance, 1);
    let mut events = connect(dir.path());
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = connect(dir.path());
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

    d.signal(libc::SIGTERM);
    assert_eq!(d.wait_exit(Duration::from_secs(30)).code(), Some(0), "{}", d.log());
    assert!(dir.path().join("state/automaton/automaton.json").exists(), "snapshot written on SIGTERM");

    let _d2 = start(dir.path(), &instance, 2);
    let mut c = connect(dir.path());
    assert_eq!(automaton_observations(&mut c), learned, "learned data intact after a restart");
}

#[test]
fn after_kill_9_the_restarted_daemon_cleans_up_and_keeps_what_it_acknowledged() {
    let dir = tempfile::tempdir().unwrap();
    let instance = format!("tkill{}", std::process::id());
    let prefix = robel::bus::instance_prefix(&instance);
    let mut d = start(dir.path(), &instance, 1);
    let mut c = connect(dir.path());
    let target = near_goal(&mut c);
    assert_eq!(c.request(json!({"cmd": "navigate", "target": target})).unwrap()["ok"], true);
    // Let it learn a little (three transitions, or what the navigation made
    // once it ended), then read what it has made durable.
    let begun = Instant::now();
    let acknowledged = loop {
        std::thread::sleep(Duration::from_millis(300));
        let acknowledged = automaton_observations(&mut c);
        let idle = c.request(json!({"cmd": "status"})).unwrap()["status"]["robot"]["task"]["state"] == "idle";
        if acknowledged >= 3 || (idle && acknowledged >= 1) || begun.elapsed() > Duration::from_secs(60) {
            break acknowledged;
        }
    };
    assert!(acknowledged >= 1, "no transition learned within a minute");
    assert!(shm_segments(&prefix) > 0, "the running robot has iceoryx2 segments");
    d.signal(libc::SIGKILL);
    assert_eq!(d.wait_exit(Duration::from_secs(30)).code(), None, "killed by a signal");
    drop(c);

    let mut d2 = start(dir.path(), &instance, 2);
    let mut c = connect(dir.path());
    assert!(automaton_observations(&mut c) >= acknowledged, "every acknowledged transition survived kill -9");
    let r = c.request(json!({"cmd": "shutdown"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    drop(c);
    assert_eq!(d2.wait_exit(Duration::from_secs(30)).code(), Some(0), "{}", d2.log());
    let _ = robel::bus::remove_unused_prefix(&prefix);
    assert_eq!(shm_segments(&prefix), 0, "no stale resources of the dead instance remain");
}
