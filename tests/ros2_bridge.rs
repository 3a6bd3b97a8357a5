//! robel drives a ROS 2 robot through `robel ros2 bridge`, against an
//! independent DDS implementation: `tools/ros2_diff_robot.py` (Eclipse
//! Cyclone DDS's Python binding, ROS 2's wire conventions) plays a small
//! differential robot in `config/worlds/ros2_room.toml` — it integrates
//! `/cmd_vel`, publishes `/odom`, a ray-cast `/scan` and a `/bumper` — and
//! a real robeld (`robot.kind = "hardware"`) drives it to a goal through
//! the bridge, while the robot also sends bad data (scans of a wrong
//! length, stamps going back, NaN poses, a jump of its odom frame) that the
//! bridge refuses and counts. Robeld killed with SIGKILL mid-navigation, the bridge's
//! watchdog publishes a zero Twist and the robot stops.
//!
//! Both DDS stacks discover over loopback only (Cyclone: `CYCLONEDDS_URI`
//! with a 127.0.0.1 peer and no multicast; the bridge: `ROS_LOCALHOST_ONLY=1`),
//! each test in a domain of its own so that tests run in parallel.
//!
//! Needs a Python with the `cyclonedds` package: `ROBEL_TEST_PYTHON_BIN`
//! names its bin folder (`.ci/run` makes a venv in `.venv` and sets it).
//! Without it the tests say so and pass without running, unless `CI` is
//! set; with it, a Python without `cyclonedds` fails them.

#[path = "common/daemon.rs"]
mod daemon;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use daemon::{client, root, start_robeld, wait_event, InstanceGuard, Process, TestConfig, ROBEL};
use serde_json::{json, Value};

const START: [f64; 3] = [1.5, 1.5, 0.0];

/// The Python bin folder with cyclonedds, or `None` (with a message) when the tests are skipped.
fn python_bin(test: &str) -> Option<PathBuf> {
    let Some(dir) = std::env::var_os("ROBEL_TEST_PYTHON_BIN").filter(|v| !v.is_empty()) else {
        assert!(
            std::env::var_os("CI").is_none(),
            "{test}: CI is set but ROBEL_TEST_PYTHON_BIN is not (the bin folder of a Python with `pip install \
             cyclonedds`; .ci/run sets it)"
        );
        eprintln!(
            "SKIPPED {test}: ROBEL_TEST_PYTHON_BIN is not set (the bin folder of a Python with `pip install \
             cyclonedds`; .ci/run sets it)"
        );
        return None;
    };
    let python = PathBuf::from(dir).join("python3");
    let out = Command::new(&python).args(["-c", "import cyclonedds"]).output();
    match out {
        Ok(o) if o.status.success() => Some(python),
        Ok(o) => panic!(
            "{test}: {} cannot import cyclonedds (pip install cyclonedds): {}",
            python.display(),
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => panic!("{test}: cannot run {}: {e}", python.display()),
    }
}

/// A DDS domain of this test alone: tests of this file run in parallel, and so may other runs.
fn domain(test: u32) -> u32 {
    100 + (std::process::id() % 40) * 3 + test
}

/// Cyclone DDS on loopback only: no multicast, the local machine as the one peer.
fn cyclone_config(dir: &Path) -> String {
    let path = dir.join("cyclonedds.xml");
    std::fs::write(
        &path,
        "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>\
         <AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>\
         <MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>\
         </Discovery></Domain></CycloneDDS>\n",
    )
    .unwrap();
    format!("file://{}", path.display())
}

fn world() -> PathBuf {
    root().join("config/worlds/ros2_room.toml")
}

/// The robot script, its JSON lines in `robot.out`.
fn start_robot(dir: &Path, python: &Path, domain: u32, faults: bool, goal: Option<[f64; 2]>) -> Process {
    let out = std::fs::File::create(dir.join("robot.out")).unwrap();
    let start = format!("{},{},{}", START[0], START[1], START[2]);
    let robot = Process::spawn(
        Command::new(python)
            .arg(root().join("tools/ros2_diff_robot.py"))
            .args(["--world", world().to_str().unwrap(), "--start", &start, "--domain", &domain.to_string()])
            .args(["--bumper", "/bumper"])
            .args(faults.then_some("--faults"))
            .args(goal.map(|[x, y]| format!("--goal={x},{y}")))
            .env("CYCLONEDDS_URI", cyclone_config(dir))
            .stdout(Stdio::from(out)),
        dir.join("robot.log"),
    );
    robot_wait(dir, &robot, Duration::from_secs(30), |e| e["event"] == "ready");
    robot
}

/// The robot's events so far.
fn robot_events(dir: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join("robot.out")).unwrap_or_default();
    text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}

/// Waits for a robot event satisfying `wanted`, failing after `within`.
fn robot_wait(dir: &Path, robot: &Process, within: Duration, wanted: impl Fn(&Value) -> bool) -> Value {
    let begun = Instant::now();
    loop {
        if let Some(e) = robot_events(dir).into_iter().find(&wanted) {
            return e;
        }
        assert!(begun.elapsed() < within, "no such robot event within {within:?}; robot log:\n{}", robot.log());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The bridge for `instance` in `domain`, once it forwards /scan and /odom; its JSON report on stdout.
fn start_bridge(dir: &Path, instance: &str, domain: u32, watchdog_ms: u64) -> Process {
    let config = dir.join("bridge.toml");
    std::fs::write(
        &config,
        format!(
            "[ros2]\nworld = \"{}\"\nbumper_topic = \"/bumper\"\ncmd_vel_watchdog_ms = {watchdog_ms}\n\
             publish_odom_tf = true\n",
            world().display()
        ),
    )
    .unwrap();
    let out = std::fs::File::create(dir.join("bridge.json")).unwrap();
    let bridge = Process::spawn(
        Command::new(ROBEL)
            .current_dir(root())
            .args(["ros2", "bridge", "--instance", instance, "--json", "--config"])
            .arg(&config)
            .arg("--socket")
            .arg(dir.join("run/robeld.sock"))
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_LOCALHOST_ONLY", "1")
            .env_remove("RUST_LOG")
            .stdout(Stdio::from(out)),
        dir.join("bridge.log"),
    );
    let begun = Instant::now();
    while !bridge.log().contains("receiving /scan and /odom") {
        assert!(begun.elapsed() < Duration::from_secs(30), "the bridge found no robot:\n{}", bridge.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    bridge
}

/// Stops the bridge with SIGTERM and returns its report.
fn bridge_report(dir: &Path, mut bridge: Process) -> Value {
    // SAFETY: plain syscall on the child's pid, which has not been reaped yet.
    unsafe { libc::kill(bridge.child.id() as i32, libc::SIGTERM) };
    let status = bridge.wait_exit(Duration::from_secs(10));
    assert!(status.success(), "bridge: {status}\n{}", bridge.log());
    let text = std::fs::read_to_string(dir.join("bridge.json")).unwrap();
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("bridge report {text:?}: {e}"))
}

fn write_robeld_config(dir: &Path, instance: &str) -> PathBuf {
    TestConfig {
        kind: "hardware".into(),
        world: world(),
        socket: dir.join("run/robeld.sock"),
        robot_keys: format!(
            "seed = 3\nstart_pose = [{x}, {y}, {t}]\n[robot.devices]\nexternal_timeout_s = 2.0\n",
            x = START[0],
            y = START[1],
            t = START[2]
        ),
        ..TestConfig::new(dir, instance)
    }
    .write()
}

fn navigate(c: &mut robel::daemon::client::Client, x: f64, y: f64) -> u64 {
    let r = c.request(json!({"cmd": "navigate", "target": {"x_m": x, "y_m": y}})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    r["task"].as_u64().unwrap()
}

#[test]
fn robeld_drives_a_cyclone_dds_robot_to_a_goal_through_the_bridge() {
    let Some(python) = python_bin("robeld_drives_a_cyclone_dds_robot_to_a_goal_through_the_bridge") else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let instance = format!("r2a{}", std::process::id());
    let _guard = InstanceGuard::new(&instance);
    let domain = domain(0);
    let robot = start_robot(d, &python, domain, true, None);
    let bridge = start_bridge(d, &instance, domain, 500);
    let socket = d.join("run/robeld.sock");
    let robeld = start_robeld(&write_robeld_config(d, &instance), &socket, d.join("robeld.log"));
    let mut events = client(&socket);
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);
    let mut c = client(&socket);

    let goal = [6.0, 4.2];
    let task = navigate(&mut c, goal[0], goal[1]);
    let ended = wait_event(&mut events, Duration::from_secs(120), |e| e["event"] == "task_ended" && e["task"] == task);
    let logs = || format!("robeld:\n{}\nbridge:\n{}\nrobot:\n{}", robeld.log(), bridge.log(), robot.log());
    assert_eq!(ended["outcome"], "arrived", "{ended}\n{}", logs());

    // The robot itself (its own integration of /cmd_vel, not robel's estimate) is at the goal.
    let arrived_s = robel::bus::devices::monotonic_ns() as f64 * 1e-9;
    let pose = robot_wait(d, &robot, Duration::from_secs(10), |e| {
        e["event"] == "pose" && e["t"].as_f64().unwrap_or(0.0) > arrived_s
    });
    let (x, y) = (pose["x"].as_f64().unwrap(), pose["y"].as_f64().unwrap());
    assert!(
        (x - goal[0]).hypot(y - goal[1]) < 0.8,
        "the robot is at ({x:.2}, {y:.2}), the goal ({}, {})",
        goal[0],
        goal[1]
    );

    // robel as a ROS 2 citizen: its pose estimate reached the robot, at the
    // goal, and map -> odom puts the odom frame (the start pose, shifted by
    // the jump of the robot's odometry by 2 m along its x) where it is.
    let robel_pose = pose["robel_pose"].as_array().unwrap_or_else(|| panic!("no /robel/pose: {pose}"));
    let (rx, ry) = (robel_pose[0].as_f64().unwrap(), robel_pose[1].as_f64().unwrap());
    assert!((rx - x).hypot(ry - y) < 0.5, "/robel/pose ({rx:.2}, {ry:.2}), the robot at ({x:.2}, {y:.2})");
    let map_odom = pose["map_odom"].as_array().unwrap_or_else(|| panic!("no map -> odom on /tf: {pose}"));
    let (ox, oy) = (map_odom[0].as_f64().unwrap(), map_odom[1].as_f64().unwrap());
    assert!((ox - (START[0] - 2.0)).hypot(oy - START[1]) < 0.5, "map -> odom ({ox:.2}, {oy:.2})");
    // odom -> base_link (from /odom) composed with map -> odom is where robel puts the robot
    let odom_base = pose["odom_base"].as_array().unwrap_or_else(|| panic!("no odom -> base_link on /tf: {pose}"));
    let (bx, by) = (odom_base[0].as_f64().unwrap(), odom_base[1].as_f64().unwrap());
    let ot = map_odom[2].as_f64().unwrap();
    let (mx, my) = (ox + ot.cos() * bx - ot.sin() * by, oy + ot.sin() * bx + ot.cos() * by);
    assert!(
        (mx - rx).hypot(my - ry) < 0.3,
        "map -> odom -> base_link ({mx:.2}, {my:.2}), /robel/pose ({rx:.2}, {ry:.2})"
    );
    // and what it ran: the modality and the control state, from robeld's events
    let modality = pose["robel_modality"].as_str().unwrap_or_else(|| panic!("no /robel/modality: {pose}"));
    assert!(["M1", "M2"].contains(&modality), "/robel/modality {modality:?}");
    let state = pose["robel_state"].as_str().unwrap_or_else(|| panic!("no /robel/control_state: {pose}"));
    assert!(state.contains("clutter=") && state.contains("modality="), "/robel/control_state {state:?}");

    let status = c.request(json!({"cmd": "status"})).unwrap();
    for device in ["laser", "encoders", "bumper"] {
        let s = &status["status"]["robot"]["devices"][device];
        assert_eq!(s["state"], "present", "{status}");
        assert!(s["seam"]["taken"].as_u64().unwrap() > 10 && s["seam"]["refused"] == 0, "{device}: {status}");
    }
    drop(robeld);
    let report = bridge_report(d, bridge);
    for topic in ["scan", "odom", "bumper"] {
        assert!(report[topic]["forwarded"].as_u64().unwrap() > 10, "{report}");
    }
    // The robot's bad data were refused by the bridge, naming why; the
    // jump of its odom frame was not taken as motion; robeld's seams
    // (above) refused nothing: no garbage crossed.
    let scan = &report["scan"];
    assert!(scan["refused"].as_u64().unwrap() >= 2, "{report}");
    let reason = scan["last_refusal"].as_str().unwrap();
    assert!(reason.contains("'ranges'") || reason.contains("header.stamp"), "{report}");
    assert!(report["odom"]["refused"].as_u64().unwrap() >= 2, "{report}");
    assert!(report["odom"]["last_refusal"].as_str().unwrap().contains("position"), "{report}");
    assert_eq!(report["odom_jumps"], 1, "{report}");
    assert_eq!(report["bumper"]["refused"], 0, "{report}");
    assert!(report["cmd_vel"]["commands"].as_u64().unwrap() > 50, "{report}");
    assert!(
        report["robel"]["poses"].as_u64().unwrap() > 10 && report["robel"]["plans"].as_u64().unwrap() >= 1,
        "{report}"
    );
    let robel = &report["robel"];
    assert!(robel["modalities"].as_u64().unwrap() >= 1 && robel["control_states"].as_u64().unwrap() >= 1, "{report}");
}

#[test]
fn the_bridge_stops_the_robot_when_robeld_is_killed() {
    let Some(python) = python_bin("the_bridge_stops_the_robot_when_robeld_is_killed") else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let instance = format!("r2b{}", std::process::id());
    let _guard = InstanceGuard::new(&instance);
    let domain = domain(1);
    let watchdog_ms = 300;
    let robot = start_robot(d, &python, domain, false, Some([6.5, 4.5]));
    let bridge = start_bridge(d, &instance, domain, watchdog_ms);
    let socket = d.join("run/robeld.sock");
    let mut robeld = start_robeld(&write_robeld_config(d, &instance), &socket, d.join("robeld.log"));

    // The robot sends a goal on /goal_pose, as RViz2 does: robel drives it
    // there; then robeld dies without a word.
    robot_wait(d, &robot, Duration::from_secs(30), |e| e["event"] == "move");
    robot_wait(d, &robot, Duration::from_secs(30), |e| {
        e["event"] == "pose" && (e["v"].as_f64().unwrap_or(0.0) != 0.0 || e["w"].as_f64().unwrap_or(0.0) != 0.0)
    });
    let killed_s = robel::bus::devices::monotonic_ns() as f64 * 1e-9;
    robeld.kill();

    // The bridge's watchdog publishes a zero Twist: the robot stops.
    let stop =
        robot_wait(d, &robot, Duration::from_secs(10), |e| e["event"] == "stop" && e["t"].as_f64().unwrap() > killed_s);
    let after_s = stop["t"].as_f64().unwrap() - killed_s;
    // The watchdog's time plus a bound on the slack of two processes and DDS on a loaded machine.
    assert!(after_s < watchdog_ms as f64 * 1e-3 + 1.5, "the robot stopped {after_s:.3} s after robeld died");
    let report = bridge_report(d, bridge);
    assert!(report["cmd_vel"]["watchdog_stops"].as_u64().unwrap() >= 1, "{report}");
    assert!(report["goals"]["forwarded"].as_u64().unwrap() >= 1, "{report}");
    eprintln!("stopped {:.0} ms after SIGKILL (watchdog {watchdog_ms} ms)", after_s * 1e3);
}

#[test]
fn a_bridge_without_a_robot_says_which_topics_it_waits_for() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bridge.toml");
    std::fs::write(&config, format!("[ros2]\nworld = \"{}\"\ndiscovery_timeout_s = 1.0\n", world().display())).unwrap();
    let instance = format!("r2c{}", std::process::id());
    let _guard = InstanceGuard::new(&instance);
    let out = Command::new(ROBEL)
        .current_dir(root())
        .args(["ros2", "bridge", "--instance", &instance, "--seconds", "2.5", "--config"])
        .arg(&config)
        .env("ROS_DOMAIN_ID", domain(2).to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let line = stderr.lines().find(|l| l.contains("no ROS 2 robot found")).unwrap_or_else(|| panic!("{stderr}"));
    for what in
        ["/scan (DDS rt/scan, sensor_msgs/msg/LaserScan, best effort)", "/odom (DDS rt/odom", "domain", "localhost"]
    {
        assert!(line.contains(what), "{what}: {line}");
    }
}
