//! Fleet learning over zenoh, with real robeld processes connected on
//! 127.0.0.1 (TCP endpoints on free ports): after robot A navigates, B and C
//! hold A's transitions within 2 s; B killed with SIGKILL and restarted
//! catches up without counting anything twice; a robot started late ends
//! with the same merged counts as the others. And a peer that sends garbage,
//! an unknown modality or a sequence jump is counted, never merged, and the
//! daemon keeps running.

#[path = "common/daemon.rs"]
mod daemon;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use daemon::{client, free_point_near, root, start_robeld, wait_event, InstanceGuard, Process, TestConfig};
use robel::daemon::client::Client;
use serde_json::{json, Value};
use zenoh::Wait;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// One robot of the fleet: its directory, config and instance.
struct Robot {
    dir: PathBuf,
    name: String,
    port: u16,
    connect: Vec<u16>,
    _guard: InstanceGuard,
}

impl Robot {
    fn new(root_dir: &Path, fleet: &str, name: &str, connect: Vec<u16>) -> Robot {
        let dir = root_dir.join(name);
        std::fs::create_dir_all(dir.join("run")).unwrap();
        let instance = format!("fleet_{}_{name}", std::process::id());
        let robot =
            Robot { dir, name: name.to_string(), port: free_port(), connect, _guard: InstanceGuard::new(&instance) };
        let connect: Vec<String> = robot.connect.iter().map(|&p| endpoint(p)).collect();
        TestConfig {
            socket: robot.socket(),
            robot_keys: "seed = 5".into(),
            extra: format!(
                "[fleet]\nenabled = true\nname = \"{fleet}\"\nrobot_id = \"{name}\"\nlisten = [\"{l}\"]\nconnect = {c}\n\
                 catch_up_interval_s = 0.5\n",
                l = endpoint(robot.port),
                c = serde_json::to_string(&connect).unwrap(),
            ),
            ..TestConfig::new(&robot.dir, &instance)
        }
        .write();
        robot
    }

    fn socket(&self) -> PathBuf {
        self.dir.join("run/robeld.sock")
    }

    fn start(&self) -> Process {
        let _ = std::fs::remove_file(self.socket());
        start_robeld(&self.dir.join("robeld.toml"), &self.socket(), self.dir.join(format!("{}.log", self.name)))
    }
}

fn stats(c: &mut Client) -> Value {
    let reply = c.request(json!({"cmd": "automaton"})).unwrap();
    assert_eq!(reply["ok"], true, "{reply}");
    reply["automaton"].clone()
}

fn fleet(c: &mut Client) -> Value {
    let reply = c.request(json!({"cmd": "fleet"})).unwrap();
    assert_eq!(reply["ok"], true, "{reply}");
    reply["fleet"].clone()
}

/// Waits until `pred` holds of `robot`'s merged observations, within `within`.
fn wait_observations(c: &mut Client, within: Duration, what: &str, pred: impl Fn(u64) -> bool) -> u64 {
    let begun = Instant::now();
    loop {
        let n = stats(c)["observations"].as_u64().unwrap();
        if pred(n) {
            return n;
        }
        assert!(begun.elapsed() < within, "{what}: {n} observations after {within:?}; fleet: {}", fleet(c));
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn wait_alive(c: &mut Client, peer: &str) {
    let begun = Instant::now();
    while fleet(c)["peers"][peer]["alive"] != true {
        assert!(begun.elapsed() < Duration::from_secs(20), "{peer} never seen alive: {}", fleet(c));
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Navigates about 3 m and waits for the task to end; returns the robot's own observations then.
fn navigate(c: &mut Client, events: &mut Client) -> u64 {
    let target = free_point_near(c, 3.0, 0.8);
    let reply = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(reply["ok"], true, "{reply}");
    wait_event(events, Duration::from_secs(120), |e| e["event"] == "task_ended");
    stats(c)["own_observations"].as_u64().unwrap()
}

fn subscribed(socket: &Path) -> Client {
    let mut events = client(socket);
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    events
}

#[test]
fn three_robots_share_transitions_catch_up_after_a_kill_and_a_late_start() {
    let tmp = tempfile::tempdir().unwrap();
    let fleet_name = format!("t{}", std::process::id());
    let a = Robot::new(tmp.path(), &fleet_name, "a", vec![]);
    let b = Robot::new(tmp.path(), &fleet_name, "b", vec![a.port]);
    let _a_proc = a.start();
    // subscribed before B starts, so that B's joining is an event A's subscriber sees
    let mut a_events = subscribed(&a.socket());
    let mut b_proc = b.start();
    let (mut ca, mut cb) = (client(&a.socket()), client(&b.socket()));
    wait_alive(&mut ca, "b");
    wait_alive(&mut cb, "a");
    wait_event(&mut a_events, Duration::from_secs(5), |e| e["event"] == "fleet_peer_joined" && e["robot"] == "b");

    // A learns; B holds every transition of A's within 2 s of the task's end
    let a_own = navigate(&mut ca, &mut a_events);
    assert!(a_own > 0, "a navigation records transitions");
    wait_observations(&mut cb, Duration::from_secs(2), "B after A's navigation", |n| n == a_own);
    assert_eq!(stats(&mut cb)["own_observations"], 0);
    assert_eq!(fleet(&mut cb)["peers"]["a"]["last_seq"], a_own);

    // B killed; A learns more; B restarted catches up, nothing counted twice
    b_proc.kill();
    wait_event(&mut a_events, Duration::from_secs(30), |e| e["event"] == "fleet_peer_lost" && e["robot"] == "b");
    let a_own = navigate(&mut ca, &mut a_events);
    let _b_proc = b.start();
    let mut cb = client(&b.socket());
    wait_observations(&mut cb, Duration::from_secs(10), "B restarted", |n| n == a_own);
    std::thread::sleep(Duration::from_millis(1500)); // more catch-up rounds: still not one more
    assert_eq!(stats(&mut cb)["observations"], a_own, "no double counting: {}", fleet(&mut cb));

    // B learns too; then C starts late and ends with the same merged counts
    let mut b_events = subscribed(&b.socket());
    let b_own = navigate(&mut cb, &mut b_events);
    let total = a_own + b_own;
    wait_observations(&mut ca, Duration::from_secs(2), "A after B's navigation", |n| n == total);
    let c = Robot::new(tmp.path(), &fleet_name, "c", vec![a.port, b.port]);
    let _c_proc = c.start();
    let mut cc = client(&c.socket());
    wait_observations(&mut cc, Duration::from_secs(10), "C started late", |n| n == total);
    for robot in [&mut ca, &mut cb, &mut cc] {
        let s = stats(robot);
        assert_eq!(s["observations"], total, "{s}");
    }
    // the merged Σ's are the same automaton, not only the same count
    let export = |c: &mut Client| {
        let mut v = c.request(json!({"cmd": "automaton", "export": true})).unwrap()["automaton"].clone();
        v["goals"] = Value::Null;
        v
    };
    let (ea, ec) = (export(&mut ca), export(&mut cc));
    assert_eq!(ea["states"], ec["states"]);
    let status = fleet(&mut cc);
    assert_eq!(status["peers"]["a"]["lag"], 0, "{status}");
    assert_eq!(status["peers"]["b"]["last_seq"], b_own, "{status}");
}

#[test]
fn a_peer_sending_garbage_is_counted_and_never_merged() {
    let tmp = tempfile::tempdir().unwrap();
    let fleet_name = format!("g{}", std::process::id());
    let a = Robot::new(tmp.path(), &fleet_name, "a", vec![]);
    let mut a_proc = a.start();
    let mut ca = client(&a.socket());

    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").unwrap();
    config.insert_json5("connect/endpoints", &serde_json::to_string(&[endpoint(a.port)]).unwrap()).unwrap();
    config.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let _token = session.liveliness().declare_token(format!("robel/fleet/{fleet_name}/alive/evil")).wait().unwrap();
    wait_alive(&mut ca, "evil");
    let put = |robot: &str, payload: String| {
        session.put(format!("robel/fleet/{fleet_name}/transitions/{robot}"), payload).wait().unwrap();
    };
    let entry = |robot: &str, seq: u64, modality: &str| {
        json!({"robot": robot, "seq": seq, "from": "s", "modality": modality, "to": "t", "cost": 2.0}).to_string()
    };
    put("evil", "not json at all".into());
    put("evil", entry("evil", 1, "M9"));
    put("evil", entry("other", 1, "M1"));
    put("jumpy", entry("jumpy", 5, "M1"));
    put("good", entry("good", 1, "M1"));
    put("good", entry("good", 1, "M1")); // a duplicate
    let begun = Instant::now();
    loop {
        let f = fleet(&mut ca);
        let p = &f["peers"];
        if p["good"]["merged"] == 1
            && p["evil"]["rejected"] == 3
            && p["jumpy"]["gaps"] == 1
            && p["good"]["duplicates"] == 1
        {
            break;
        }
        assert!(begun.elapsed() < Duration::from_secs(10), "not all counted: {f}");
        std::thread::sleep(Duration::from_millis(50));
    }
    let s = stats(&mut ca);
    assert_eq!(
        (s["observations"].as_u64(), s["own_observations"].as_u64()),
        (Some(1), Some(0)),
        "only good's entry: {s}"
    );
    assert!(a_proc.exited().is_none(), "robeld keeps running");
    assert!(fleet(&mut ca)["peers"]["evil"]["last_error"].as_str().unwrap().contains("other"), "{}", fleet(&mut ca));
    session.close().wait().unwrap();
}

#[test]
fn the_fleet_experiment_ends_with_every_robot_holding_the_merged_counts() {
    let out = tempfile::tempdir().unwrap();
    let run = std::process::Command::new(daemon::ROBEL)
        .current_dir(root())
        .args(["experiment", "fleet", "--robots", "2", "--navigations", "3", "--seed", "4", "--json", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let reports: Value = serde_json::from_slice(&run.stdout).unwrap();
    let r = &reports[0];
    assert_eq!(r["seed"], 4);
    assert_eq!(r["merged_equal"], true, "{r}");
    let robots = r["fleet"].as_array().unwrap();
    assert_eq!(robots.len(), 2);
    let own: u64 = robots.iter().map(|x| x["own_observations"].as_u64().unwrap()).sum();
    assert!(robots.iter().all(|x| x["observations"].as_u64() == Some(own) && x["navigations"] == 3), "{r}");
    assert!(robots.iter().all(|x| x["own_observations"].as_u64().unwrap() > 0), "each robot learned: {r}");
    assert_eq!(r["single"]["navigations"], 6, "the single robot makes as many navigations as the fleet");
    for f in [
        "seed4/fleet_m1_share.svg",
        "seed4/fleet/r1/navigations.jsonl",
        "seed4/fleet/r2/fleet/r1.jsonl",
        "seed4/single/navigations.jsonl",
    ] {
        assert!(out.path().join(f).exists(), "{f}");
    }
}
