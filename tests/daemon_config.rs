//! robeld runs the controller and the supervisor its configuration file
//! gives (`[control]`, `[supervisor]`, `[supervisor.outcome]`), and
//! `robeld --check-config` names what is wrong in a file without starting.
//!
//! The daemon has its own directory, socket and instance name (hence its
//! own iceoryx2 prefix).

#[path = "common/daemon.rs"]
mod daemon;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use daemon::{client, free_point_near, start_robeld, wait_event, InstanceGuard, TestConfig, ROBELD};
use serde_json::json;

/// The simulated robot (seed 4) with `extra` sections.
fn write_config(dir: &Path, instance: &str, extra: &str) -> PathBuf {
    TestConfig { robot_keys: "seed = 4".into(), extra: extra.into(), ..TestConfig::new(dir, instance) }.write()
}

fn check_config(path: &Path) -> (bool, String) {
    let out = Command::new(ROBELD).arg("--check-config").arg(path).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout))
}

#[test]
fn check_config_names_the_file_the_line_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let good =
        write_config(dir.path(), "cfgcheck", "[control]\nfailure_cost = 300.0\n[supervisor]\ncontrol_hz = 5.0\n");
    let (ok, text) = check_config(&good);
    assert!(ok, "{text}");
    assert!(text.contains("ok"), "{text}");

    let unknown = write_config(dir.path(), "cfgcheck", "[control]\nfailure_cost = 300.0\nfailure_cots = 1\n");
    let (ok, text) = check_config(&unknown);
    assert!(!ok);
    let written = std::fs::read_to_string(&unknown).unwrap();
    let line = 1 + written.lines().position(|l| l.starts_with("failure_cots")).unwrap();
    assert!(
        text.contains("robeld.toml") && text.contains(&format!("line {line}")) && text.contains("failure_cots"),
        "{text}"
    );

    let negative = write_config(dir.path(), "cfgcheck", "[control]\nfailure_cost = -1.0\n");
    let (ok, text) = check_config(&negative);
    assert!(!ok);
    assert!(text.contains("failure_cost") && text.contains("-1"), "{text}");

    let live = write_config(dir.path(), "cfgcheck", "[foxglove]\nlisten = \"127.0.0.1:8765\"\n");
    let (ok, text) = check_config(&live);
    assert!(ok, "{text}");
    let live = write_config(dir.path(), "cfgcheck", "[foxglove]\nlisten = \"localhost\"\n");
    let (ok, text) = check_config(&live);
    assert!(!ok);
    assert!(text.contains("robeld.toml") && text.contains("foxglove.listen") && text.contains("localhost"), "{text}");

    let outcome = write_config(dir.path(), "cfgcheck", "[supervisor.outcome]\ntimeout_s = 0.0\n");
    let (ok, text) = check_config(&outcome);
    assert!(!ok);
    assert!(text.contains("supervisor.outcome.timeout_s"), "{text}");

    let missing = write_config(dir.path(), "cfgcheck", "").to_string_lossy().replace("robeld.toml", "absent.toml");
    let (ok, text) = check_config(Path::new(&missing));
    assert!(!ok);
    assert!(text.contains("absent.toml"), "{text}");
}

#[test]
fn robeld_runs_the_controller_and_supervisor_its_file_gives() {
    let instance = "t_daemon_config";
    let _guard = InstanceGuard::new(instance);
    let dir = tempfile::tempdir().unwrap();
    // a navigation may last 1.5 s: one across the hall must time out
    let config = write_config(
        dir.path(),
        instance,
        "[control]\nfailure_cost = 321.0\nmin_samples = 7\n[supervisor]\ncontrol_hz = 8.0\n\
         [supervisor.outcome]\ntimeout_s = 1.5\n",
    );
    let socket = dir.path().join("robeld.sock");
    let _robeld = start_robeld(&config, &socket, dir.path().join("robeld.log"));
    let mut c = client(&socket);
    let status = c.request(json!({"cmd": "status"})).unwrap();
    let robot = &status["status"]["robot"];
    assert_eq!(robot["control"]["failure_cost"], 321.0, "{robot}");
    assert_eq!(robot["control"]["min_samples"], 7, "{robot}");
    assert_eq!(robot["supervisor"]["control_hz"], 8.0, "{robot}");
    assert_eq!(robot["supervisor"]["outcome"]["timeout_s"], 1.5, "{robot}");

    let mut events = client(&socket);
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let target = free_point_near(&mut c, 12.0, 0.6);
    let r = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let ended = wait_event(&mut events, Duration::from_secs(60), |e| e["event"] == "task_ended");
    assert_eq!(ended["outcome"], "failed", "{ended}");
    assert!(ended["message"].as_str().unwrap_or_default().contains("timeout"), "{ended}");
    assert!(ended["duration_s"].as_f64().unwrap() < 30.0, "{ended}");
}

#[test]
fn journald_logging_without_a_journal_falls_back_to_stderr_and_says_so() {
    if Path::new("/run/systemd/journal/socket").exists() {
        return; // a journal is there: this machine would log to it
    }
    let instance = "t_daemon_journald";
    let _guard = InstanceGuard::new(instance);
    let dir = tempfile::tempdir().unwrap();
    let config = write_config(dir.path(), instance, "[log]\nformat = \"journald\"\n");
    let socket = dir.path().join("robeld.sock");
    let robeld = start_robeld(&config, &socket, dir.path().join("robeld.log"));
    let status = client(&socket).request(json!({"cmd": "status"})).unwrap();
    assert_eq!(status["ok"], true);
    let log = robeld.log();
    assert!(log.contains("no journal") && log.contains("ready on"), "{log}");
}
