//! Hardware in the loop: the simulated laser replaced by an external driver
//! process (`robel-laser-replay`) that replays scans recorded from the
//! simulator onto `robel/<instance>/device/laser`. The robot's `sick`
//! function reads them through `ExternalLaser`, `segment_loc` localizes on
//! them; what reaches `laser_scan` must be the replayed scans, in order.
//! A missing or dying driver is reported naming the service.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use robel::actor::Catalogue;
use robel::bus::PrefixGuard;
use robel::clock::{RealClock, VirtualClock};
use robel::data::{LaserScan, PoseEstimate};
use robel::device::{DeviceBinding, DeviceChoice};
use robel::record::{decode, Recording};
use robel::sim::World;
use robel::supervisor::{load_modalities, ClockMode, FixedModality, NavLog, RobotSetup, SimRobot};

const DRIVER: &str = env!("CARGO_BIN_EXE_robel-laser-replay");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn unique_prefix(tag: &str) -> String {
    use std::sync::atomic::AtomicU32;
    static N: AtomicU32 = AtomicU32::new(0);
    format!("robel_hil_{tag}_{}_{}_", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

fn setup(instance: &str, prefix: &str, devices: DeviceChoice) -> (RobotSetup, [f64; 2]) {
    let world = World::load(&root().join("config/worlds/open_hall.toml")).unwrap();
    let catalogue = Catalogue::load_dir(&root().join("sm_functions")).unwrap();
    let modalities = load_modalities(&root().join("modalities/handwritten"), &["M1".to_string()]).unwrap();
    let (start, goal) = robel::sim::draw::start_and_goal(&world, 3, None, None);
    let mut s = RobotSetup::navigation(&world, &catalogue, &modalities, start, 3, instance, prefix);
    s.devices = devices;
    (s, goal)
}

fn external(timeout_s: f64) -> DeviceChoice {
    DeviceChoice { laser: DeviceBinding::External, external_timeout_s: timeout_s, ..Default::default() }
}

/// Records the laser scans of a simulated navigation (virtual clock).
fn record_sim_scans(dir: &Path) -> PathBuf {
    let prefix = unique_prefix("rec");
    let _guard = PrefixGuard(prefix.clone());
    let (setup, goal) = setup("simrec", &prefix, DeviceChoice::default());
    let path = dir.join("sim.mcap");
    let mut robot = SimRobot::new(setup, ClockMode::Virtual(VirtualClock::new())).unwrap();
    let rec = robot.record(&path, &["laser_scan".to_string()], &Default::default()).unwrap();
    let r = robot.navigate(goal, &mut FixedModality::new("M1"), &mut NavLog::new(), &AtomicBool::new(false)).unwrap();
    assert!(r.reached, "{r:?}");
    assert!(rec.finish().unwrap().messages > 100);
    path
}

fn scans(rec: &Recording, topic: &str) -> Vec<LaserScan> {
    rec.messages_on(topic).unwrap().iter().map(|m| decode::<LaserScan>(&m.data, None).unwrap()).collect()
}

struct Driver(Child);

impl Driver {
    fn start(file: &Path, instance: &str, prefix: &str) -> Driver {
        let child = Command::new(DRIVER)
            .args([file.to_str().unwrap(), "--instance", instance, "--prefix", prefix, "--wait-for-robot"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Driver(child)
    }
}

impl Drop for Driver {
    /// SIGTERM: the driver stops at its next message and removes its ports and services.
    fn drop(&mut self) {
        // SAFETY: plain syscall on the child's pid, which has not been reaped yet.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

/// Runs a navigation on the real clock for at most `seconds`, recording `topics`.
fn run_hil(setup: RobotSetup, goal: [f64; 2], seconds: f64, out: &Path) -> (robel::supervisor::NavResult, Recording) {
    let mut robot = SimRobot::new(setup, ClockMode::Real(RealClock::new())).unwrap();
    let topics: Vec<String> = ["laser_scan", "device/laser", "pose"].iter().map(|s| s.to_string()).collect();
    let rec = robot.record(out, &topics, &Default::default()).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let timer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let until = std::time::Instant::now() + Duration::from_secs_f64(seconds);
            while !stop.load(Ordering::SeqCst) && std::time::Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            stop.store(true, Ordering::SeqCst);
        })
    };
    let r = robot.navigate(goal, &mut FixedModality::new("M1"), &mut NavLog::new(), &stop).unwrap();
    stop.store(true, Ordering::SeqCst);
    timer.join().unwrap();
    rec.finish().unwrap();
    (r, Recording::open(out).unwrap())
}

#[test]
fn the_robot_consumes_the_scans_the_driver_replays() {
    let dir = tempfile::tempdir().unwrap();
    let recorded = Recording::open(&record_sim_scans(dir.path())).unwrap();
    let replayed = scans(&recorded, "laser_scan");

    let prefix = unique_prefix("run");
    let _guard = PrefixGuard(prefix.clone());
    let _driver = Driver::start(&recorded.path, "hil", &prefix);
    let (setup, goal) = setup("hil", &prefix, external(5.0));
    let (_result, seen) = run_hil(setup, goal, 3.0, &dir.path().join("hil.mcap"));

    // The device service carries the recorded scans unchanged, stamps included, in order (the
    // recorder keeps the 2 newest samples per topic between its drains, so a stalled executor
    // loses some: a subsequence, not necessarily every one).
    let raw = scans(&seen, "device/laser");
    assert!(raw.len() >= 15, "{} raw scans in 3 s at 10 Hz", raw.len());
    let mut last = None;
    for s in &raw {
        let k =
            replayed.iter().position(|r| r == s).unwrap_or_else(|| panic!("raw scan {} is not recorded", s.stamp_ns));
        assert!(last.is_none_or(|l| k > l), "raw scan {k} after {last:?}");
        last = Some(k);
    }
    // sick republishes them as laser_scan (stamped on the robot's clock), in the recorded order.
    let published = scans(&seen, "laser_scan");
    assert!(published.len() >= 10, "{} laser_scan in 3 s", published.len());
    let mut last = None;
    for s in &published {
        let k = replayed.iter().position(|r| r.ranges_m == s.ranges_m && r.valid_beams == s.valid_beams);
        let k = k.unwrap_or_else(|| panic!("a published scan (stamp {}) is none of the replayed ones", s.stamp_ns));
        assert!(last.is_none_or(|l| k > l), "scan {k} after {last:?}: out of order or repeated");
        last = Some(k);
    }
    // segment_loc ran on them. The replay is open loop (the scans show the recorded robot's
    // motion, not this one's, and the replay runs some 0.7 s ahead of this robot), so how well
    // they match the map depends on timing: only that poses were estimated is asserted.
    let poses: Vec<PoseEstimate> =
        seen.messages_on("pose").unwrap().iter().map(|m| decode::<PoseEstimate>(&m.data, None).unwrap()).collect();
    assert!(poses.len() >= 10, "{} poses", poses.len());
    assert!(poses.iter().all(|p| p.pose.x_m.is_finite() && p.pose.y_m.is_finite()), "{:?}", poses.last());
}

#[test]
fn a_missing_driver_is_named_instead_of_waited_for() {
    let prefix = unique_prefix("missing");
    let _guard = PrefixGuard(prefix.clone());
    let (setup, _) = setup("nodriver", &prefix, external(0.3));
    let e = SimRobot::new(setup, ClockMode::Real(RealClock::new())).err().expect("no driver").to_string();
    assert!(e.contains("robel/nodriver/device/laser") && e.contains("no laser driver") && e.contains("0.3 s"), "{e}");
}

#[test]
fn an_external_laser_needs_the_real_clock() {
    let prefix = unique_prefix("virtual");
    let _guard = PrefixGuard(prefix.clone());
    let (setup, _) = setup("virt", &prefix, external(0.3));
    let e = SimRobot::new(setup, ClockMode::Virtual(VirtualClock::new())).err().expect("refused").to_string();
    assert!(e.contains("real clock"), "{e}");
}

#[test]
fn a_driver_that_dies_fails_the_navigation_naming_the_service() {
    let dir = tempfile::tempdir().unwrap();
    let recorded = record_sim_scans(dir.path());
    let prefix = unique_prefix("dies");
    let _guard = PrefixGuard(prefix.clone());
    let mut driver = Driver::start(&recorded, "dying", &prefix);
    // The robot waits 0.5 s for the driver's first scan: make sure the driver publishes before
    // (a loaded machine can take longer than that to start it).
    let watcher = robel::bus::Bus::open("dying", &prefix).unwrap();
    robel::external::wait_for_laser_driver(&watcher, Duration::from_secs(30)).unwrap();
    let (setup, goal) = setup("dying", &prefix, external(0.5));
    // The driver dies once the robot runs on its scans (sick republishes them on laser_scan),
    // not at a fixed time that, under load, may come before the robot has started.
    let killer = std::thread::spawn(move || {
        let mut scans = watcher.subscriber_on::<LaserScan>("laser_scan").unwrap();
        // five scans taken in by the robot: it has been driving on them for a while
        let (begun, mut taken) = (std::time::Instant::now(), 0);
        while taken < 5 && begun.elapsed() < Duration::from_secs(30) {
            taken += scans.drain(|_| ()).unwrap();
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = driver.0.kill();
        let _ = driver.0.wait();
        std::mem::forget(driver);
    });
    // The navigation ends at the failure; the bound only guards against a hang.
    let (result, _) = run_hil(setup, goal, 30.0, &dir.path().join("dying.mcap"));
    killer.join().unwrap();
    // The killed driver left its services behind; opening the bus removes a dead node's resources.
    drop(robel::bus::Bus::open("dying", &prefix).unwrap());
    let all: Vec<&String> = result.failures.iter().chain(result.failure.iter()).collect();
    assert!(
        all.iter().any(|f| f.contains("no scan on \"robel/dying/device/laser\"")),
        "the failure names the silent service: {all:?}"
    );
}

#[test]
fn the_driver_refuses_a_bad_file_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"\x89MCAP0\r\n\x01\xff\xff").unwrap();
    let out = Command::new(DRIVER).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.mcap") && err.contains("offset") && err.contains("truncated"), "{err}");
    let out = Command::new(DRIVER).arg(dir.path().join("absent.mcap")).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}
