//! Sm functions as processes (`exec` in their manifests), through the real
//! `robel` binary as the program (`robel sm run NAME`): a modality all in
//! processes gives the same trajectory as in process on the virtual clock;
//! a killed or hung process actor is handled by the restart policy; bad
//! programs are clear errors naming the manifest; a killed executive leaves
//! no process actor behind, and no shared memory after the next start.
//! Each test has its own iceoryx2 prefix and bus instance.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use robel::actor::Catalogue;
use robel::bus::PrefixGuard;
use robel::clock::{RealClock, VirtualClock};
use robel::sim::World;
use robel::supervisor::{
    load_modalities, ClockMode, FailureReason, FixedModality, ModalityPolicy, NavLog, NavResult, Observation,
    RobotSetup, SimRobot,
};

const ROBEL: &str = env!("CARGO_BIN_EXE_robel");

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn prefix(test: &str) -> String {
    format!("robel_tp{}_{test}_", std::process::id())
}

/// Writes the shipped manifests into `dir`; those in `as_process` get
/// `exec = [robel, "sm", "run", NAME]` and `extra` (e.g. a `[process]` table).
fn catalogue_dir(dir: &Path, as_process: &[&str], extra: &str) {
    for entry in std::fs::read_dir(repo("sm_functions")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let mut text = std::fs::read_to_string(&path).unwrap();
        if as_process.contains(&name.as_str()) {
            // Top-level keys go before the first table.
            let at = text.find("\n[").map_or(text.len(), |i| i + 1);
            text.insert_str(at, &format!("exec = [\"{ROBEL}\", \"sm\", \"run\", \"{name}\"]\n"));
            text.push_str(extra);
        }
        std::fs::write(dir.join(format!("{name}.toml")), text).unwrap();
    }
}

const ALL: &[&str] = &["sick", "odometry", "segment_loc", "m2d", "elastic_band", "nd", "effector"];

/// One navigation of `modality` in the open hall with the catalogue in
/// `sm_dir`, while `during` runs beside it. On the real clock the goal is
/// 4 m ahead on the way to seed 3's goal, so the run takes seconds.
fn navigate(test: &str, sm_dir: &Path, modality: &str, clock: ClockMode, during: impl FnOnce() + Send) -> NavOutcome {
    navigate_with(test, sm_dir, &[modality], &mut FixedModality::new(modality), clock, during)
}

fn navigate_with(
    test: &str,
    sm_dir: &Path,
    modalities: &[&str],
    policy: &mut dyn ModalityPolicy,
    clock: ClockMode,
    during: impl FnOnce() + Send,
) -> NavOutcome {
    let p = prefix(test);
    let _cleanup = PrefixGuard(p.clone());
    let world = World::load(&repo("config/worlds/open_hall.toml")).unwrap();
    let catalogue = Catalogue::load_dir(sm_dir).unwrap();
    let names: Vec<String> = modalities.iter().map(|m| m.to_string()).collect();
    let set = load_modalities(&repo("modalities/handwritten"), &names).unwrap();
    let (start, mut goal) = robel::sim::draw::start_and_goal(&world, 3, None, None);
    if matches!(clock, ClockMode::Real(_)) {
        let (dx, dy) = (goal[0] - start.x_m, goal[1] - start.y_m);
        let d = dx.hypot(dy);
        goal = [start.x_m + 4.0 * dx / d, start.y_m + 4.0 * dy / d];
    }
    let setup = RobotSetup::navigation(&world, &catalogue, &set, start, 3, &format!("tp{test}"), &p);
    let mut robot = SimRobot::new(setup, clock).unwrap();
    let result = std::thread::scope(|s| {
        s.spawn(during);
        robot.navigate(goal, policy, &mut NavLog::new(), &AtomicBool::new(false))
    });
    let reports = robot.actor_reports();
    NavOutcome { result: result.unwrap(), reports }
}

struct NavOutcome {
    result: NavResult,
    reports: Vec<robel::actor::ActorReport>,
}

impl NavOutcome {
    fn actor(&self, name: &str) -> &robel::actor::ActorReport {
        self.reports.iter().find(|a| a.name == name).unwrap_or_else(|| panic!("no actor {name}: {:?}", self.reports))
    }
}

/// The pids of `parent`'s children running `robel sm run NAME` for bus
/// `instance` (tests run side by side in this process).
fn process_actors(name: &str, parent: u32, instance: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { continue };
        let ppid: u32 =
            stat.rsplit(')').next().and_then(|r| r.split_whitespace().nth(1)).and_then(|p| p.parse().ok()).unwrap_or(0);
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        let environ = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        let ours = environ.split(|&b| b == 0).any(|v| v == format!("ROBEL_INSTANCE={instance}").as_bytes());
        if ppid == parent && ours && cmdline.contains(&format!("sm run {name}")) {
            pids.push(pid);
        }
    }
    pids
}

/// Waits (up to 20 s) until a child runs `robel sm run NAME` for test `test`; its pid.
fn wait_for_process_actor(name: &str, test: &str) -> u32 {
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until {
        if let Some(&pid) = process_actors(name, std::process::id(), &format!("tp{test}")).first() {
            return pid;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no process actor {name} appeared");
}

/// Waits (up to 20 s) until `count` speed references reached the bus of
/// test `test`: the modality, its process actor included, is driving.
fn wait_for_speed_refs(test: &str, count: usize) {
    let bus = robel::bus::Bus::open(&format!("tp{test}"), &prefix(test)).unwrap();
    let mut refs = bus.subscriber_on::<robel::data::SpeedRef>("speed_ref").unwrap();
    let (until, mut seen) = (Instant::now() + Duration::from_secs(20), 0);
    while seen < count {
        assert!(Instant::now() < until, "{seen} speed references within 20 s");
        seen += refs.drain(|_| ()).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: plain syscall.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0, "kill({pid}, {sig})");
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

#[test]
fn m1_all_in_processes_gives_the_same_trajectory_as_in_process() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), ALL, "");
    let inside = navigate("same_in", &repo("sm_functions"), "M1", ClockMode::Virtual(VirtualClock::new()), || {});
    let outside = navigate("same_out", dir.path(), "M1", ClockMode::Virtual(VirtualClock::new()), || {});
    assert!(inside.result.reached, "{:?}", inside.result);
    assert_eq!(outside.result.trajectory_hash, inside.result.trajectory_hash, "{:?}", outside.result);
    assert_eq!(outside.result.sim_time_s, inside.result.sim_time_s);
    for name in ["sick", "odometry", "segment_loc", "elastic_band", "effector"] {
        assert_eq!(outside.actor(name).ticks, inside.actor(name).ticks, "{name}");
    }
    assert!(outside.actor("m2d").ticks > 0, "the planner ran on request: {:?}", outside.actor("m2d"));
    assert!(
        process_actors("", std::process::id(), "tpsame_out").is_empty(),
        "every process actor ended with the navigation"
    );
}

/// M1 and M2 in turn, `period_s` each: a switch stops the planner and the
/// band and starts ND, and back.
struct Alternating {
    period_s: f64,
}

impl ModalityPolicy for Alternating {
    fn choose(&mut self, obs: &Observation<'_>) -> String {
        let turn = (obs.now_ns as f64 * 1e-9 / self.period_s) as u64;
        if turn.is_multiple_of(2) { "M1" } else { "M2" }.into()
    }
    fn recover(&mut self, _: &Observation<'_>, _: &FailureReason) -> Option<String> {
        None
    }
}

#[test]
fn switching_modalities_gives_the_same_trajectory_in_and_out_of_processes() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), ALL, "");
    let virtual_clock = || ClockMode::Virtual(VirtualClock::new());
    let mut policy = Alternating { period_s: 3.0 };
    let inside = navigate_with("switch_in", &repo("sm_functions"), &["M1", "M2"], &mut policy, virtual_clock(), || {});
    let outside = navigate_with("switch_out", dir.path(), &["M1", "M2"], &mut policy, virtual_clock(), || {});
    assert!(inside.result.switches >= 3, "{:?}", inside.result);
    assert_eq!(outside.result.trajectory_hash, inside.result.trajectory_hash, "{:?}", outside.result);
    assert_eq!(outside.actor("nd").ticks, inside.actor("nd").ticks);
}

#[test]
fn m2_mixing_process_and_in_process_actors_gives_the_same_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), &["nd", "odometry"], "");
    let inside = navigate("mix_in", &repo("sm_functions"), "M2", ClockMode::Virtual(VirtualClock::new()), || {});
    let mixed = navigate("mix_out", dir.path(), "M2", ClockMode::Virtual(VirtualClock::new()), || {});
    assert_eq!(mixed.result.trajectory_hash, inside.result.trajectory_hash, "{:?}", mixed.result);
}

#[test]
fn a_process_actor_killed_on_the_real_clock_is_restarted_and_the_navigation_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), &["nd"], "");
    let killed = std::sync::Mutex::new(None);
    let run = navigate("kill", dir.path(), "M2", ClockMode::Real(RealClock::new()), || {
        let pid = wait_for_process_actor("nd", "kill");
        wait_for_speed_refs("kill", 10);
        signal(pid, libc::SIGKILL);
        *killed.lock().unwrap() = Some(pid);
    });
    let pid = killed.lock().unwrap().expect("the process actor was killed");
    assert!(!alive(pid));
    let nd = run.actor("nd");
    assert!(nd.errors >= 1 && nd.restarts >= 1, "the restart policy acted: {nd:?}");
    assert!(
        run.result.failures.iter().all(|f| !f.contains("actor_error")),
        "a restart is not a modality failure: {:?}",
        run.result
    );
    assert!(run.result.reached, "{:?}", run.result);
}

#[test]
fn a_hung_process_actor_fails_its_step_and_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), &["nd"], "[process]\nreply_timeout_ms = 300\n");
    let stopped = std::sync::Mutex::new(None);
    let run = navigate("hang", dir.path(), "M2", ClockMode::Real(RealClock::new()), || {
        let pid = wait_for_process_actor("nd", "hang");
        wait_for_speed_refs("hang", 10);
        signal(pid, libc::SIGSTOP);
        *stopped.lock().unwrap() = Some(pid);
    });
    let pid = stopped.lock().unwrap().expect("the process actor was stopped");
    assert!(!alive(pid), "the hung process was killed");
    let nd = run.actor("nd");
    assert!(nd.errors >= 1 && nd.restarts >= 1, "{nd:?}");
}

/// Builds a catalogue whose `nd` runs `exec` (TOML array text) and starts
/// M2 with it: the navigation cannot start; its error.
fn start_with_nd_exec(test: &str, exec: &str, extra: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), &[], "");
    let nd = std::fs::read_to_string(dir.path().join("nd.toml")).unwrap();
    let at = nd.find("\n[").unwrap() + 1;
    let nd = format!("{}exec = {exec}\n{}{extra}", &nd[..at], &nd[at..]);
    std::fs::write(dir.path().join("nd.toml"), nd).unwrap();
    let p = prefix(test);
    let _cleanup = PrefixGuard(p.clone());
    let world = World::load(&repo("config/worlds/open_hall.toml")).unwrap();
    let catalogue = Catalogue::load_dir(dir.path()).unwrap();
    let set = load_modalities(&repo("modalities/handwritten"), &["M2".to_string()]).unwrap();
    let (start, goal) = robel::sim::draw::start_and_goal(&world, 3, None, None);
    let setup = RobotSetup::navigation(&world, &catalogue, &set, start, 3, &format!("tp{test}"), &p);
    let mut robot = SimRobot::new(setup, ClockMode::Virtual(VirtualClock::new())).unwrap();
    let r = robot.navigate(goal, &mut FixedModality::new("M2"), &mut NavLog::new(), &AtomicBool::new(false));
    let why = r.expect_err("a process actor that cannot start fails the navigation's start").to_string();
    assert!(process_actors("", std::process::id(), &format!("tp{test}")).is_empty(), "nothing left running");
    why
}

#[test]
fn a_missing_program_is_an_error_naming_the_manifest() {
    let why = start_with_nd_exec("missing", r#"["./no_such_program"]"#, "");
    assert!(why.contains("nd.toml") && why.contains("key 'exec'") && why.contains("no_such_program"), "{why}");
}

#[test]
fn a_program_that_exits_at_once_is_an_error_with_its_stderr() {
    let why = start_with_nd_exec("exits", r#"["sh", "-c", "echo cannot open the sensor >&2; exit 3"]"#, "");
    assert!(why.contains("exited with status 3") && why.contains("cannot open the sensor"), "{why}");
}

#[test]
fn a_program_that_never_becomes_ready_times_out() {
    let why = start_with_nd_exec(
        "never",
        r#"["sh", "-c", "echo starting >&2; exec sleep 30"]"#,
        "[process]\nready_timeout_ms = 400\n",
    );
    assert!(why.contains("did not become ready") && why.contains("within 400 ms") && why.contains("starting"), "{why}");
}

#[test]
fn a_killed_executive_leaves_no_process_actor_and_no_shared_memory_after_the_next_start() {
    let dir = tempfile::tempdir().unwrap();
    catalogue_dir(dir.path(), ALL, "");
    let instance = format!("tporphan{}", std::process::id());
    let sim = |realtime: bool| {
        let mut c = Command::new(ROBEL);
        c.args(["sim", "--modality", "M1", "--seed", "3", "--instance", &instance, "--json", "--sm-dir"])
            .arg(dir.path())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        if realtime {
            c.arg("--realtime");
        }
        c
    };
    let mut executive = sim(true).spawn().unwrap();
    let executive_pid = executive.id();
    let until = Instant::now() + Duration::from_secs(20);
    let children = loop {
        let c = process_actors("", executive_pid, &instance);
        if c.len() == ALL.len() - 1 || Instant::now() > until {
            break c;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(children.len(), ALL.len() - 1, "M1's six functions run as processes: {children:?}");
    executive.kill().unwrap();
    executive.wait().unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    while children.iter().any(|&p| alive(p)) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(children.iter().all(|&p| !alive(p)), "process actors died with the executive");
    let status = sim(false).status().unwrap();
    assert!(status.success());
    let prefix = format!("robel_{instance}_");
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "shared memory left after the next run: {left:?}");
}
