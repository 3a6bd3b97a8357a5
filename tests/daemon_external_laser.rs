//! robeld as a process with `[robot.devices] laser = "external"`, fed by a
//! `robel-laser-replay` process replaying scans `robel sim --record` wrote:
//! over the socket, the `sick` actor ticks on the external scans with no
//! laser fault while a navigation runs; once the driver is killed, the
//! navigation fails with events naming the laser's service instead of
//! hanging, and the daemon still answers. Each run has its own runtime
//! directory, state directory and instance (iceoryx2 prefix); processes and
//! the prefix's resources are removed even when the test fails.

#[path = "common/daemon.rs"]
mod daemon;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use daemon::{client, free_point_near, root, start_robeld, InstanceGuard, Process, TestConfig, ROBEL};
use robel::bus::{Bus, PrefixGuard};
use serde_json::{json, Value};

const DRIVER: &str = env!("CARGO_BIN_EXE_robel-laser-replay");

/// Records the laser scans of a simulated navigation from the daemon's start pose (seed 1).
fn record_scans(dir: &Path) -> PathBuf {
    let instance = format!("dxrec{}", std::process::id());
    let _guard = PrefixGuard(format!("robel_{instance}_"));
    let file = dir.join("scans.mcap");
    let out = Command::new(ROBEL)
        .current_dir(root())
        .args(["sim", "--seed", "1", "--record-topics", "laser_scan", "--instance", &instance, "--record"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success(), "robel sim --record: {}", String::from_utf8_lossy(&out.stderr));
    file
}

fn write_config(dir: &Path, instance: &str) -> PathBuf {
    TestConfig {
        socket: dir.join("run/robeld.sock"),
        robot_keys: "[robot.devices]\nlaser = \"external\"\nexternal_timeout_s = 1.0\n".into(),
        ..TestConfig::new(dir, instance)
    }
    .write()
}

fn actor<'a>(actors: &'a Value, name: &str) -> Option<&'a Value> {
    actors["actors"].as_array()?.iter().find(|a| a["name"] == name)
}

/// Files of the prefix in /dev/shm and iceoryx2's directory (/tmp/iceoryx2, its node directories included).
fn iceoryx2_files(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, depth: u32, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(e.path());
            } else if depth > 0 && e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), prefix, depth - 1, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), prefix, 0, &mut out);
    walk(Path::new("/tmp/iceoryx2"), prefix, 2, &mut out);
    out
}

#[test]
fn robeld_runs_on_a_driver_process_and_names_the_laser_when_it_dies() {
    let dir = tempfile::tempdir().unwrap();
    let scans = record_scans(dir.path());
    let instance = format!("dxl{}", std::process::id());
    let prefix = format!("robel_{instance}_");
    let service = format!("robel/{instance}/device/laser");
    // Dropped last: after both processes are gone, their leftovers are removed, failed or not.
    let _guard = InstanceGuard::new(&instance);

    let mut driver = Process::spawn(
        Command::new(DRIVER).arg(&scans).args(["--instance", &instance, "--loops", "0", "--wait-for-robot"]),
        dir.path().join("driver.log"),
    );
    std::fs::create_dir(dir.path().join("run")).unwrap();
    let config = write_config(dir.path(), &instance);
    let socket = dir.path().join("run/robeld.sock");
    let mut robeld = start_robeld(&config, &socket, dir.path().join("robeld.log"));

    let mut events = client(&socket);
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = client(&socket);
    let status = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(status["status"]["robot"]["kind"], "simulation", "{status}");
    let target = free_point_near(&mut c, 8.0, 0.8);
    let r = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let task = r["task"].as_u64().unwrap();

    // The sick actor ticks on the driver's scans, with no fault.
    let begun = Instant::now();
    let sick = loop {
        let actors = c.request(json!({"cmd": "actors"})).unwrap();
        assert_eq!(actors["ok"], true, "{actors}");
        if let Some(sick) = actor(&actors, "sick").filter(|s| s["ticks"].as_u64().unwrap_or(0) >= 20) {
            let segment_loc = actor(&actors, "segment_loc").expect("segment_loc runs");
            assert!(segment_loc["ticks"].as_u64().unwrap() > 0, "{actors}");
            break sick.clone();
        }
        assert!(begun.elapsed() < Duration::from_secs(30), "sick did not tick within 30 s: {actors}");
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!(sick["running"], true, "{sick}");
    assert_eq!((sick["errors"].as_u64(), sick["restarts"].as_u64()), (Some(0), Some(0)), "{sick}");
    let status = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(status["status"]["robot"]["task"]["state"], "navigating", "{status}");
    assert!(status["status"]["robot"]["error"].is_null(), "{status}");
    assert_eq!(driver.exited(), None, "the driver still replays:\n{}", driver.log());

    // Everything said so far: nothing about the laser.
    events.set_timeout(Some(Duration::from_millis(100))).unwrap();
    let mut seen: Vec<Value> = Vec::new();
    while let Ok(Some(e)) = events.read_line() {
        seen.push(e);
    }
    assert!(seen.iter().all(|e| !e.to_string().contains(&service)), "a laser fault while the driver runs: {seen:?}");
    assert!(
        !seen.iter().any(|e| e["event"] == "task_ended" && e["task"] == task),
        "the navigation ended before the driver was killed: {seen:?}"
    );

    // The driver dies: the navigation fails, naming the service, and ends.
    driver.child.kill().unwrap();
    driver.child.wait().unwrap();
    events.set_timeout(Some(Duration::from_secs(5))).unwrap();
    let killed = Instant::now();
    let mut named = None;
    let ended = loop {
        let e = match events.read_line() {
            Ok(Some(e)) => e,
            Ok(None) => panic!("the event stream closed:\n{}", robeld.log()),
            Err(e) => {
                assert!(
                    killed.elapsed() < Duration::from_secs(90),
                    "no task_ended within 90 s of the driver's death ({e}); events: {seen:?}"
                );
                continue;
            }
        };
        if named.is_none() && e.to_string().contains(&service) && e["event"] != "device_missing" {
            named = Some((e.clone(), killed.elapsed()));
        }
        seen.push(e.clone());
        if e["event"] == "task_ended" && e["task"] == task {
            break e;
        }
        assert!(killed.elapsed() < Duration::from_secs(90), "no task_ended within 90 s; events: {seen:?}");
    };
    let (first, after) = named.unwrap_or_else(|| panic!("no event names {service}: {seen:?}"));
    assert!(
        seen.iter().any(|e| e["event"] == "device_missing" && e["device"] == "laser"),
        "the silent laser is reported as a missing device: {seen:?}"
    );
    assert!(
        ["failure", "actor_fault"].contains(&first["event"].as_str().unwrap_or_default()),
        "the laser is named by a failure: {first}"
    );
    assert!(first["message"].as_str().unwrap().contains("no scan on"), "{first}");
    eprintln!("driver killed; after {after:?}: {first}\nended: {ended}");
    assert_eq!(ended["outcome"], "failed", "{ended}");
    assert!(ended["message"].as_str().unwrap().contains(&service), "task_ended gives the cause: {ended}");

    // The daemon still answers, idle, and shows the laser's faults.
    let status = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(status["ok"], true, "{status}");
    assert_eq!(status["status"]["robot"]["task"]["state"], "idle", "{status}");
    let last = &status["status"]["robot"]["last_task"];
    assert_eq!((&last["id"], &last["outcome"]), (&json!(task), &json!("failed")), "{status}");
    assert!(last["message"].as_str().unwrap().contains(&service), "{status}");
    let actors = c.request(json!({"cmd": "actors"})).unwrap();
    let sick = actor(&actors, "sick").unwrap_or_else(|| panic!("{actors}"));
    assert!(sick["errors"].as_u64().unwrap() + sick["restarts"].as_u64().unwrap() > 0, "{sick}");
    assert_eq!(c.request(json!({"cmd": "version"})).unwrap()["ok"], true);

    assert_eq!(c.request(json!({"cmd": "shutdown"})).unwrap()["ok"], true);
    drop((c, events));
    let exit = robeld.wait_exit(Duration::from_secs(30));
    assert_eq!(exit.code(), Some(0), "{}", robeld.log());
    assert!(!socket.exists(), "the socket file is removed");
    // The killed driver's node is dead: opening the instance's bus removes its resources.
    drop(Bus::open(&instance, &prefix).unwrap());
    let _ = robel::bus::remove_unused_prefix(&prefix);
    let left = iceoryx2_files(&prefix);
    assert!(left.is_empty(), "iceoryx2 resources of the instance remain: {left:?}");
}
