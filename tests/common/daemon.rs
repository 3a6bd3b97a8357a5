//! Helpers for the integration tests that run robeld and other long-lived
//! processes: children that are always stopped and reaped, an instance's
//! iceoryx2 leftovers removed after them, robeld started on a private
//! socket, and a client with a deadline on every reply.
#![allow(dead_code)]

use std::fs::File;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use robel::bus::Bus;
use robel::daemon::client::Client;
use serde_json::Value;

pub const ROBEL: &str = env!("CARGO_BIN_EXE_robel");
pub const ROBELD: &str = env!("CARGO_BIN_EXE_robeld");

pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Removes what the instance's processes left in iceoryx2 when dropped
/// (after them): a killed process's node is dead, and opening a bus of the
/// prefix removes dead nodes' resources; then the prefix's own segment.
pub struct InstanceGuard {
    pub instance: String,
    pub prefix: String,
}

impl InstanceGuard {
    pub fn new(instance: &str) -> InstanceGuard {
        InstanceGuard { instance: instance.to_string(), prefix: robel::bus::instance_prefix(instance) }
    }
}

impl Drop for InstanceGuard {
    fn drop(&mut self) {
        drop(Bus::open(&self.instance, &self.prefix));
        let _ = robel::bus::remove_unused_prefix(&self.prefix);
    }
}

/// A child process with its stderr in a log file, stopped and reaped when
/// dropped: SIGTERM, then SIGKILL if it still runs after 5 s.
pub struct Process {
    pub child: Child,
    pub log: PathBuf,
}

impl Process {
    pub fn spawn(command: &mut Command, log: PathBuf) -> Process {
        let child = command.stderr(Stdio::from(File::create(&log).unwrap())).spawn().unwrap();
        Process { child, log }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().unwrap()
    }

    /// Waits for the process to exit by itself, failing after `within`.
    pub fn wait_exit(&mut self, within: Duration) -> std::process::ExitStatus {
        let begun = Instant::now();
        loop {
            if let Some(s) = self.exited() {
                return s;
            }
            assert!(begun.elapsed() < within, "no exit within {within:?}; log:\n{}", self.log());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends `signal` (`libc::SIGTERM`, `libc::SIGHUP`, ...).
    pub fn signal(&self, signal: i32) {
        // SAFETY: plain syscall on the child's pid, which has not been reaped yet.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, signal) }, 0, "kill({signal})");
    }

    /// SIGKILL, and reaped.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if self.exited().is_some() {
            return;
        }
        // SAFETY: plain syscall on the child's pid, which has not been reaped yet.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let begun = Instant::now();
        while self.child.try_wait().ok().flatten().is_none() {
            if begun.elapsed() > Duration::from_secs(5) {
                self.kill();
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// A robeld configuration for a test: the robot of `kind` in `world` (the
/// open hall) with the shipped manifests and handwritten modalities, the
/// instance's own iceoryx2 prefix. `top` holds dotted keys written before
/// any table (`socket.max_clients = 2`, `access.allowed_uids = [1]`; the
/// socket's path is one of them), `robot_keys` are added to `[robot]`
/// (sub-tables such as `[robot.devices]` last), and `extra` sections come
/// last.
pub struct TestConfig {
    pub dir: PathBuf,
    /// The file is `<dir>/<name>.toml`.
    pub name: String,
    pub instance: String,
    pub kind: String,
    pub world: PathBuf,
    pub modalities_dir: PathBuf,
    /// `robot.modalities`.
    pub modalities: Vec<String>,
    pub socket: PathBuf,
    pub state: PathBuf,
    pub top: String,
    pub robot_keys: String,
    pub extra: String,
}

impl TestConfig {
    /// The simulated robot, socket `<dir>/robeld.sock`, state `<dir>/state`.
    pub fn new(dir: &Path, instance: &str) -> TestConfig {
        TestConfig {
            dir: dir.to_path_buf(),
            name: "robeld".into(),
            instance: instance.into(),
            kind: "simulation".into(),
            world: root().join("config/worlds/open_hall.toml"),
            modalities_dir: root().join("modalities/handwritten"),
            modalities: vec!["M1".into(), "M2".into()],
            socket: dir.join("robeld.sock"),
            state: dir.join("state"),
            top: String::new(),
            robot_keys: String::new(),
            extra: String::new(),
        }
    }

    /// The file's text.
    pub fn text(&self) -> String {
        format!(
            "{top}\nsocket.path = \"{socket}\"\n\
             [robot]\nkind = \"{kind}\"\nworld = \"{w}\"\nmodalities_dir = \"{m}\"\nmodalities = {modalities}\n\
             functions_dir = \"{f}\"\ninstance = \"{instance}\"\nstate_dir = \"{s}\"\n{keys}\n{extra}",
            top = self.top,
            socket = self.socket.display(),
            kind = self.kind,
            w = self.world.display(),
            m = self.modalities_dir.display(),
            modalities = serde_json::to_string(&self.modalities).unwrap(),
            f = root().join("sm_functions").display(),
            instance = self.instance,
            s = self.state.display(),
            keys = self.robot_keys,
            extra = self.extra,
        )
    }

    /// `<dir>/<name>.toml`.
    pub fn path(&self) -> PathBuf {
        self.dir.join(format!("{}.toml", self.name))
    }

    /// Writes the file and returns its path.
    pub fn write(&self) -> PathBuf {
        if let Some(parent) = self.socket.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(self.path(), self.text()).unwrap();
        self.path()
    }
}

/// robeld on `config`, with no systemd or log settings inherited from the test's environment.
pub fn robeld_command(config: &Path) -> Command {
    let mut command = Command::new(ROBELD);
    command
        .arg("--config")
        .arg(config)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("RUST_LOG")
        .stdout(Stdio::null());
    command
}

/// Waits until a robeld process listens on `socket`; fails with its log if it exits first or takes over 60 s.
pub fn wait_listening(robeld: &mut Process, socket: &Path) {
    let begun = Instant::now();
    while UnixStream::connect(socket).is_err() {
        if let Some(s) = robeld.exited() {
            panic!("robeld exited ({s}) before listening:\n{}", robeld.log());
        }
        assert!(begun.elapsed() < Duration::from_secs(60), "robeld did not listen:\n{}", robeld.log());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts robeld on `config` (whose socket is `socket`) and waits until it listens.
pub fn start_robeld(config: &Path, socket: &Path, log: PathBuf) -> Process {
    let mut robeld = Process::spawn(&mut robeld_command(config), log);
    wait_listening(&mut robeld, socket);
    robeld
}

/// A client of `socket` whose replies must come within 30 s.
pub fn client(socket: &Path) -> Client {
    client_within(socket, Duration::from_secs(30))
}

/// A client of `socket` whose replies must come within `within`.
pub fn client_within(socket: &Path, within: Duration) -> Client {
    let c = Client::connect(socket).unwrap();
    c.set_timeout(Some(within)).unwrap();
    c
}

/// A point of the open hall free with `clearance_m`, about `distance` m
/// from the robot's pose in the daemon's status (closer when nothing is free that far).
pub fn free_point_near(c: &mut Client, distance: f64, clearance_m: f64) -> Value {
    let status = c.request(serde_json::json!({"cmd": "status"})).unwrap();
    let pose = &status["status"]["robot"]["pose"];
    let (x, y) = (pose["x_m"].as_f64().unwrap(), pose["y_m"].as_f64().unwrap());
    let world = robel::sim::World::load(&root().join("config/worlds/open_hall.toml")).unwrap();
    for d in [distance, distance * 0.75, distance * 0.5] {
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::PI / 8.0;
            let g = [x + d * a.cos(), y + d * a.sin()];
            if world.is_free(g, clearance_m) {
                return serde_json::json!({"x_m": g[0], "y_m": g[1]});
            }
        }
    }
    panic!("no free point near ({x}, {y})");
}

/// Reads events until one satisfies `wanted` (returned), failing after `within`.
pub fn wait_event(events: &mut Client, within: Duration, wanted: impl Fn(&Value) -> bool) -> Value {
    events.set_timeout(Some(Duration::from_millis(500))).unwrap();
    let begun = Instant::now();
    let mut seen = Vec::new();
    while begun.elapsed() < within {
        match events.read_line() {
            Ok(Some(e)) if wanted(&e) => return e,
            Ok(Some(e)) => seen.push(e),
            Ok(None) => panic!("the event stream closed; seen: {seen:?}"),
            Err(_) => {}
        }
    }
    panic!("no such event within {within:?}; seen: {seen:?}")
}
