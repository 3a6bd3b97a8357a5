//! The robot outside robeld: `robel sim serve` as the base, robeld with
//! `robot.kind = "hardware"` driving it over the device services, both real
//! processes. robeld completes a navigation; the base killed with SIGKILL
//! mid-navigation makes the navigation fail with a cause naming a device
//! service while robeld keeps answering and reports the devices missing;
//! the base restarted where the robot stands, robeld carries on (device_back
//! events, a next navigation arrives) without a restart of its own.

#[path = "common/daemon.rs"]
mod daemon;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use daemon::{client, free_point_near, root, start_robeld, wait_event, InstanceGuard, Process, TestConfig, ROBEL};
use robel::daemon::client::Client;
use serde_json::{json, Value};

/// robeld driving a base served by other processes; its socket in `<dir>/run`.
fn write_config(dir: &Path, instance: &str) -> std::path::PathBuf {
    TestConfig {
        kind: "hardware".into(),
        socket: dir.join("run/robeld.sock"),
        robot_keys: "seed = 3\n[robot.devices]\nexternal_timeout_s = 1.0".into(),
        ..TestConfig::new(dir, instance)
    }
    .write()
}

/// `robel sim serve` for `instance`, from the seed's start or from `start`.
fn serve(dir: &Path, instance: &str, start: Option<String>, log: &str) -> Process {
    let mut command = Command::new(ROBEL);
    command.current_dir(root()).args(["sim", "serve", "--instance", instance, "--seed", "3"]).stdout(Stdio::null());
    if let Some(s) = start {
        command.arg(format!("--start={s}"));
    }
    Process::spawn(&mut command, dir.join(log))
}

fn robot_status(c: &mut Client) -> Value {
    let r = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    r["status"]["robot"].clone()
}

fn navigate(c: &mut Client, target: Value) -> u64 {
    let r = c.request(json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    r["task"].as_u64().unwrap()
}

fn task_ended(task: u64) -> impl Fn(&Value) -> bool {
    move |e| e["event"] == "task_ended" && e["task"] == task
}

#[test]
fn robeld_drives_a_simulated_base_in_another_process_and_survives_its_death() {
    let dir = tempfile::tempdir().unwrap();
    let instance = format!("dhw{}", std::process::id());
    let _guard = InstanceGuard::new(&instance);
    let mut base = serve(dir.path(), &instance, None, "base.log");
    let config = write_config(dir.path(), &instance);
    let robeld = start_robeld(&config, &dir.path().join("run/robeld.sock"), dir.path().join("robeld.log"));
    let socket = dir.path().join("run/robeld.sock");
    let mut events = client(&socket);
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = client(&socket);

    let status = robot_status(&mut c);
    assert_eq!(status["kind"], "hardware", "{status}");
    for device in ["laser", "encoders", "bumper"] {
        assert_eq!(status["devices"][device]["service"], format!("robel/{instance}/device/{device}"), "{status}");
    }

    // A navigation over the base's devices arrives.
    let task = {
        let target = free_point_near(&mut c, 4.0, 1.0);
        navigate(&mut c, target)
    };
    let ended = wait_event(&mut events, Duration::from_secs(90), task_ended(task));
    assert_eq!(ended["outcome"], "arrived", "{ended}\nrobeld:\n{}\nbase:\n{}", robeld.log(), base.log());
    let status = robot_status(&mut c);
    for device in ["laser", "encoders", "bumper"] {
        let d = &status["devices"][device];
        assert_eq!(d["state"], "present", "{status}");
        assert!(d["seam"]["taken"].as_u64().unwrap() > 10 && d["seam"]["refused"] == 0, "{status}");
    }

    // The base dies mid-navigation: the navigation fails naming a device's
    // service, the devices are reported missing, robeld answers.
    let task = {
        let target = free_point_near(&mut c, 6.0, 1.0);
        navigate(&mut c, target)
    };
    // Mid-navigation: once its first modality runs.
    wait_event(&mut events, Duration::from_secs(20), |e| e["event"] == "modality_switched");
    base.kill();
    let missing = wait_event(&mut events, Duration::from_secs(20), |e| e["event"] == "device_missing");
    assert!(missing["message"].as_str().unwrap().contains(&format!("robel/{instance}/device/")), "{missing}");
    let ended = wait_event(&mut events, Duration::from_secs(60), task_ended(task));
    assert_eq!(ended["outcome"], "failed", "{ended}");
    let message = ended["message"].as_str().unwrap();
    assert!(message.contains(&format!("robel/{instance}/device/")), "the cause names no device service: {message}");
    let status = robot_status(&mut c);
    assert_eq!(status["task"]["state"], "idle", "{status}");
    for device in ["laser", "encoders", "bumper"] {
        assert_eq!(status["devices"][device]["state"], "missing", "{status}");
    }

    // The base comes back where the robot stands: robeld carries on.
    let pose = &status["pose"];
    let start = format!("{},{},{}", pose["x_m"], pose["y_m"], pose["theta_rad"]);
    let _base = serve(dir.path(), &instance, Some(start), "base2.log");
    wait_event(&mut events, Duration::from_secs(20), |e| e["event"] == "device_back" && e["device"] == "laser");
    let task = {
        let target = free_point_near(&mut c, 3.0, 1.0);
        navigate(&mut c, target)
    };
    let ended = wait_event(&mut events, Duration::from_secs(90), task_ended(task));
    assert_eq!(ended["outcome"], "arrived", "{ended}\nrobeld:\n{}", robeld.log());
    assert_eq!(robot_status(&mut c)["navigations"], 3);
}
