//! The daemon's configuration file (`config/robeld.toml`,
//! `/etc/robel/robeld.toml`): what robot to run, where its files are, the
//! command socket and who may use it, the watchdog and the logs.
//!
//! ```toml
//! [robot]
//! kind = "simulation"                 # "simulation" | "hardware" (every device served by a base) | "none"
//! world = "config/worlds/open_hall.toml"
//! modalities_dir = "modalities/handwritten"
//! modalities = ["M1", "M2"]
//! instance = "robel"                  # iceoryx2 prefix: services robel/<instance>/...
//! state_dir = ""                      # learned data; "" = $STATE_DIRECTORY, else XDG state dir
//! start_pose = [2.0, 3.0, 0.0]        # where the robot starts (x m, y m, θ rad); absent: drawn from the seed
//! [robot.devices]                     # "sim" | "external"; absent: "sim", or "external" for kind = "hardware"
//! laser = "sim"                       # "external": scans from a driver on robel/<instance>/device/laser
//! encoders = "sim"                    # encoders, motors, bumper: "external" only with every device external
//! motors = "sim"
//! bumper = "sim"
//! external_timeout_s = 2.0            # an external device silent this long counts as missing
//! [socket]
//! path = ""                           # "" = $RUNTIME_DIRECTORY/robeld.sock, else $XDG_RUNTIME_DIR/robel/..., else /tmp/robel-$UID/...
//! max_line_bytes = 65536
//! max_clients = 128
//! reserved_clients = 4                # more connections, for root and the daemon's uid only
//! read_timeout_s = 10.0               # a started request line must end within this
//! idle_timeout_s = 300.0              # a silent connection is closed (0: never; subscribers exempt)
//! [access]
//! allowed_uids = [0, 1000]            # the control role; absent: root and the daemon's own uid
//! allowed_gids = []                   # primary or supplementary groups with the control role
//! read_only_uids = []                 # the read-only role (status, events, ...)
//! read_only_gids = []
//! [watchdog]
//! enabled = true                      # ping systemd at half of $WATCHDOG_USEC
//! [log]
//! format = "text"                     # "text" | "json" | "journald"
//! level = "info"
//! [control]                           # the learning controller: docs/control.md's keys
//! failure_cost = 200.0
//! [supervisor]                        # control_hz, tick_s, realtime_priority, step_workers
//! control_hz = 10.0
//! [supervisor.outcome]                # goal_tolerance_m, no_progress_s, timeout_s, ...
//! timeout_s = 240.0
//! [fleet]                             # share Σ over zenoh: docs/fleet.md (off by default)
//! enabled = false
//! ```
//!
//! Unknown keys and bad values are errors naming the file, the line and the
//! key. Relative paths are relative to the daemon's working directory; one
//! that does not exist there is looked for in the file's directory, then as
//! [`crate::shipped`] says (so the defaults work from any directory).
//! This module reads and checks; it opens no socket and loads no robot.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::device::{DeviceBinding, DeviceChoice};
use crate::error::{parse_toml, read_file, Error, Result};

/// The default configuration file, relative to the working directory.
pub const DEFAULT_CONFIG: &str = "config/robeld.toml";

/// The automaton's directory (snapshot and journal) inside the state directory.
pub const AUTOMATON_DIR: &str = "automaton";

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub robot: RobotConfig,
    #[serde(default)]
    pub socket: SocketConfig,
    #[serde(default)]
    pub access: AccessConfig,
    #[serde(default)]
    pub watchdog: WatchdogConfig,
    #[serde(default)]
    pub log: LogConfig,
    /// Restart policies, input staleness timeouts, injected faults (`[faults]`, see `actor::FaultConfig`).
    #[serde(default)]
    pub faults: crate::actor::FaultConfig,
    /// The learning controller (`[control]`: the keys of docs/control.md,
    /// the same as a `robel experiment --control` file).
    #[serde(default)]
    pub control: crate::control::ControlConfig,
    /// The supervisor: control rate, clock tick, outcome thresholds
    /// (`[supervisor]`, `[supervisor.outcome]`).
    #[serde(default)]
    pub supervisor: crate::supervisor::SupervisorConfig,
    /// Sharing Σ with a fleet over zenoh (`[fleet]`, off by default; docs/fleet.md).
    #[serde(default)]
    pub fleet: crate::fleet::FleetConfig,
    /// The live view in Foxglove (`[foxglove] listen = "127.0.0.1:8765"`, off by default; docs/recording.md).
    #[serde(default)]
    pub foxglove: crate::record::FoxgloveConfig,
}

/// Which executive the daemon drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RobotKind {
    /// The simulated robot in `world`.
    #[default]
    Simulation,
    /// A base whose drivers serve every device (a real robot, or `robel sim
    /// serve`); no simulator runs, `world` gives the map and the geometry.
    Hardware,
    /// No robot: the daemon serves status and modalities, and refuses tasks.
    None,
}

/// What the executive is built from (`[robot]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    pub kind: RobotKind,
    /// The simulator's world file.
    pub world: PathBuf,
    /// The directory of modality files.
    pub modalities_dir: PathBuf,
    /// The modalities the supervisor chooses among, in automaton order.
    pub modalities: Vec<String>,
    /// The directory of sm-function manifests.
    pub functions_dir: PathBuf,
    /// The instance name; the iceoryx2 prefix and the service names derive from it.
    pub instance: String,
    /// Where learned data (the automaton) is kept; empty: see [`RobotConfig::resolved_state_dir`].
    pub state_dir: PathBuf,
    /// Seed of every random choice the robot makes.
    pub seed: u64,
    /// Where the robot starts, `[x_m, y_m, theta_rad]` in the map frame;
    /// `None`: a free point drawn from `seed` (as `robel sim serve` draws it).
    pub start_pose: Option<[f64; 3]>,
    /// Which devices are simulated and which external (`[robot.devices]`).
    pub devices: DevicesConfig,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            kind: RobotKind::Simulation,
            world: PathBuf::from("config/worlds/open_hall.toml"),
            modalities_dir: PathBuf::from("modalities/handwritten"),
            modalities: vec!["M1".into(), "M2".into()],
            functions_dir: PathBuf::from("sm_functions"),
            instance: "robel".into(),
            state_dir: PathBuf::new(),
            seed: 1,
            start_pose: None,
            devices: DevicesConfig::default(),
        }
    }
}

impl RobotConfig {
    /// The state directory: `state_dir` if set, else `$STATE_DIRECTORY`
    /// (systemd's StateDirectory=), else `$XDG_STATE_HOME/robel/<instance>`,
    /// else `$HOME/.local/state/robel/<instance>`.
    /// Finds the world, modality and manifest paths that do not exist as
    /// given: in the configuration file's directory, then where
    /// [`crate::shipped`] looks (the user's and the machine's copies, the
    /// built-in one).
    pub fn locate_files(&mut self, config_dir: &Path) {
        for p in [&mut self.world, &mut self.modalities_dir, &mut self.functions_dir] {
            *p = crate::shipped::locate_after(p, &[config_dir]);
        }
    }

    pub fn resolved_state_dir(&self) -> PathBuf {
        if !self.state_dir.as_os_str().is_empty() {
            return self.state_dir.clone();
        }
        if let Some(d) = env_path("STATE_DIRECTORY") {
            // systemd passes a colon-separated list when several are configured.
            let first = d.to_string_lossy().split(':').next().unwrap_or_default().to_string();
            return PathBuf::from(first);
        }
        if let Some(d) = env_path("XDG_STATE_HOME") {
            return d.join("robel").join(&self.instance);
        }
        if let Some(h) = env_path("HOME") {
            return h.join(".local/state/robel").join(&self.instance);
        }
        PathBuf::from(format!("/tmp/robel-{}/state/{}", super::security::current_uid(), self.instance))
    }

    /// The iceoryx2 prefix for this instance (`robel_<instance>_`).
    pub fn bus_prefix(&self) -> String {
        crate::bus::instance_prefix(&self.instance)
    }
}

/// Where the robot's devices' data come from (`[robot.devices]`,
/// docs/devices.md). Absent: `sim`, or `external` when the robot is
/// `hardware`. With a simulator only the laser may be external; a
/// `hardware` robot has every device external.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DevicesConfig {
    /// `external`: a driver process publishes scans on `robel/<instance>/device/laser`.
    pub laser: Option<DeviceBinding>,
    pub encoders: Option<DeviceBinding>,
    pub motors: Option<DeviceBinding>,
    pub bumper: Option<DeviceBinding>,
    /// How long an external device may be silent, and how long the robot
    /// waits for its first message at start, seconds.
    pub external_timeout_s: f64,
}

impl Default for DevicesConfig {
    fn default() -> Self {
        DevicesConfig {
            laser: None,
            encoders: None,
            motors: None,
            bumper: None,
            external_timeout_s: DeviceChoice::default().external_timeout_s,
        }
    }
}

impl DevicesConfig {
    /// Checks what serde cannot for a robot of `kind`; the error names the key.
    pub fn check(&self, kind: RobotKind) -> std::result::Result<(), String> {
        let t = self.external_timeout_s;
        if !(t.is_finite() && t > 0.0 && t <= 3600.0) {
            return Err(format!("key 'robot.devices.external_timeout_s': expected 0 < seconds <= 3600, found {t}"));
        }
        let choice = self.choice(kind);
        for (key, binding) in choice.bindings() {
            if kind == RobotKind::Hardware && binding == DeviceBinding::Sim {
                return Err(format!(
                    "key 'robot.devices.{key}': \"sim\" with robot.kind = \"hardware\": a hardware robot runs no \
                     simulator, every device is served by the base's drivers"
                ));
            }
            if kind != RobotKind::Hardware && key != "laser" && binding == DeviceBinding::External {
                return Err(format!(
                    "key 'robot.devices.{key}': \"external\" is not supported in a simulation: the simulated \
                     encoders, motors and bumper are the simulated base itself (only the laser can be external; \
                     for a base served from outside, e.g. by `robel sim serve`, set robot.kind = \"hardware\")"
                ));
            }
        }
        Ok(())
    }

    /// The choice handed to a robot of `kind`.
    pub fn choice(&self, kind: RobotKind) -> DeviceChoice {
        let absent = if kind == RobotKind::Hardware { DeviceBinding::External } else { DeviceBinding::Sim };
        DeviceChoice {
            laser: self.laser.unwrap_or(absent),
            encoders: self.encoders.unwrap_or(absent),
            motors: self.motors.unwrap_or(absent),
            bumper: self.bumper.unwrap_or(absent),
            external_timeout_s: self.external_timeout_s,
        }
    }
}

/// The command socket (`[socket]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SocketConfig {
    /// The socket's path; empty: see [`default_socket_path`].
    pub path: PathBuf,
    /// A group (name or number) the socket file is given, so its members can connect.
    pub group: String,
    /// The longest request line accepted, newline excluded.
    pub max_line_bytes: usize,
    /// How many clients may be connected at once.
    pub max_clients: usize,
    /// Connections beyond `max_clients` accepted only from root and the
    /// daemon's own uid, so that they can always get in.
    pub reserved_clients: usize,
    /// Seconds a request line may take from its first byte to its newline.
    pub read_timeout_s: f64,
    /// Seconds a connection may stay without sending a request before it is
    /// closed; 0: never. Subscribed connections are exempt.
    pub idle_timeout_s: f64,
}

impl Default for SocketConfig {
    fn default() -> Self {
        SocketConfig {
            path: PathBuf::new(),
            group: String::new(),
            max_line_bytes: 64 * 1024,
            max_clients: 128,
            reserved_clients: 4,
            read_timeout_s: 10.0,
            idle_timeout_s: 300.0,
        }
    }
}

impl SocketConfig {
    /// `read_timeout_s` as a duration.
    pub fn read_timeout(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(self.read_timeout_s)
    }

    /// `idle_timeout_s` as a duration; `None` for 0 (never).
    pub fn idle_timeout(&self) -> Option<std::time::Duration> {
        (self.idle_timeout_s > 0.0).then(|| std::time::Duration::from_secs_f64(self.idle_timeout_s))
    }

    /// The path the daemon listens on.
    pub fn resolved_path(&self) -> PathBuf {
        if self.path.as_os_str().is_empty() {
            default_socket_path()
        } else {
            self.path.clone()
        }
    }
}

/// Who may use the socket (`[access]`), and for what: a peer whose uid is
/// in `allowed_uids` or one of whose groups (primary or supplementary) is
/// in `allowed_gids` has the control role (every command); one listed in
/// `read_only_uids` / `read_only_gids` the read-only role (status,
/// version, modalities, explain, actors, automaton statistics, subscribe).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AccessConfig {
    /// The control role; absent: root and the daemon's own uid.
    pub allowed_uids: Option<Vec<u32>>,
    pub allowed_gids: Vec<u32>,
    /// The read-only role; empty by default.
    pub read_only_uids: Vec<u32>,
    pub read_only_gids: Vec<u32>,
}

/// The systemd watchdog (`[watchdog]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// Ping at half of `$WATCHDOG_USEC` when systemd asks for it.
    pub enabled: bool,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        WatchdogConfig { enabled: true }
    }
}

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    /// Human-readable lines (without timestamps under journald).
    #[default]
    Text,
    /// One JSON object per line.
    Json,
    /// Straight to the systemd journal (its native protocol): levels as
    /// priorities, so `journalctl -p warning -u robeld` shows warnings and
    /// errors; fields as journal fields.
    Journald,
}

impl std::str::FromStr for LogFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "text" => Ok(LogFormat::Text),
            "json" => Ok(LogFormat::Json),
            "journald" => Ok(LogFormat::Journald),
            _ => Err(format!("expected \"text\", \"json\" or \"journald\", found \"{s}\"")),
        }
    }
}

/// Logging (`[log]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    pub format: LogFormat,
    /// A tracing filter: a level (`info`) or directives (`robel=debug,info`).
    pub level: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig { format: LogFormat::Text, level: "info".into() }
    }
}

impl Config {
    /// Reads and checks a configuration file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Config> {
        let text = read_file(path)?;
        let mut config: Config = parse_toml(path, &text)?;
        config.robot.locate_files(path.parent().unwrap_or(Path::new(".")));
        config.check().map_err(|m| Error::file(path, m))?;
        Ok(config)
    }

    /// Checks values serde cannot: names, bounds, files the robot needs.
    pub fn check(&self) -> std::result::Result<(), String> {
        let r = &self.robot;
        if r.instance.is_empty()
            || r.instance.len() > 64
            || !r.instance.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(format!(
                "key 'robot.instance': expected 1 to 64 letters, digits, '_' or '-', found \"{}\"",
                r.instance
            ));
        }
        if let Some(bad) = r.modalities.iter().find(|m| m.is_empty() || m.contains(['/', '\\']) || m.starts_with('.')) {
            return Err(format!("key 'robot.modalities': \"{bad}\" is not a modality name"));
        }
        r.devices.check(r.kind)?;
        if let Some(p) = r.start_pose {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(format!("key 'robot.start_pose': expected three finite numbers, found {p:?}"));
            }
        }
        if r.kind != RobotKind::None && !r.world.is_file() {
            return Err(format!("key 'robot.world': no world file at {}", r.world.display()));
        }
        let s = &self.socket;
        if !(256..=16 * 1024 * 1024).contains(&s.max_line_bytes) {
            return Err(format!("key 'socket.max_line_bytes': expected 256 to 16777216, found {}", s.max_line_bytes));
        }
        if !(1..=4096).contains(&s.max_clients) {
            return Err(format!("key 'socket.max_clients': expected 1 to 4096, found {}", s.max_clients));
        }
        if s.reserved_clients > 64 {
            return Err(format!("key 'socket.reserved_clients': expected 0 to 64, found {}", s.reserved_clients));
        }
        if !(s.read_timeout_s.is_finite() && (0.1..=3600.0).contains(&s.read_timeout_s)) {
            return Err(format!(
                "key 'socket.read_timeout_s': expected 0.1 to 3600 seconds, found {}",
                s.read_timeout_s
            ));
        }
        let idle = s.idle_timeout_s;
        if !(idle.is_finite() && (idle == 0.0 || (0.1..=86_400.0).contains(&idle))) {
            return Err(format!(
                "key 'socket.idle_timeout_s': expected 0 (never) or 0.1 to 86400 seconds, found {idle}"
            ));
        }
        if !s.group.is_empty() {
            super::security::resolve_group(&s.group).map_err(|e| format!("key 'socket.group': {e}"))?;
        }
        if let Err(e) = tracing_subscriber::EnvFilter::try_new(&self.log.level) {
            return Err(format!("key 'log.level': {e}"));
        }
        let functions = crate::actor::Catalogue::load_dir(&r.functions_dir).ok();
        self.faults.check(functions.as_ref())?;
        self.control.validate().map_err(|e| format!("section [control]: {e}"))?;
        self.fleet.check()?;
        self.foxglove.check()?;
        check_supervisor(&self.supervisor)
    }

    /// The keys that differ from `old` but only take effect at restart.
    pub fn restart_only_changes(&self, old: &Config) -> Vec<&'static str> {
        let mut keys = Vec::new();
        if self.socket.path != old.socket.path {
            keys.push("socket.path");
        }
        if self.socket.group != old.socket.group {
            keys.push("socket.group");
        }
        if self.log != old.log {
            keys.push("log");
        }
        if self.watchdog != old.watchdog {
            keys.push("watchdog");
        }
        if self.faults != old.faults {
            keys.push("faults");
        }
        // the controller and the supervisor are built with the robot
        if self.control != old.control {
            keys.push("control");
        }
        if self.supervisor != old.supervisor {
            keys.push("supervisor");
        }
        if self.fleet != old.fleet {
            keys.push("fleet");
        }
        if self.foxglove != old.foxglove {
            keys.push("foxglove");
        }
        keys
    }
}

/// Bounds of `[supervisor]` serde cannot check.
fn check_supervisor(s: &crate::supervisor::SupervisorConfig) -> std::result::Result<(), String> {
    let within = |key: &str, v: f64, lo: f64, hi: f64| {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(format!("key 'supervisor.{key}': expected {lo} to {hi}, found {v}"))
        }
    };
    within("control_hz", s.control_hz, 0.1, 1000.0)?;
    within("tick_s", s.tick_s, 1e-4, 1.0)?;
    if s.tick_s > 1.0 / s.control_hz {
        return Err(format!(
            "key 'supervisor.tick_s': a tick of {} s is longer than a control period of {} s",
            s.tick_s,
            1.0 / s.control_hz
        ));
    }
    if let Some(p) = s.realtime_priority {
        if !(1..=99).contains(&p) {
            return Err(format!("key 'supervisor.realtime_priority': expected 1 to 99, found {p}"));
        }
    }
    let o = &s.outcome;
    for (key, v) in [
        ("goal_tolerance_m", o.goal_tolerance_m),
        ("no_progress_s", o.no_progress_s),
        ("progress_m", o.progress_m),
        ("lost_s", o.lost_s),
        ("max_inaccuracy_m", o.max_inaccuracy_m),
        ("timeout_s", o.timeout_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("key 'supervisor.outcome.{key}': expected a positive number, found {v}"));
        }
    }
    within("outcome.min_confidence", o.min_confidence, 0.0, 1.0)
}

/// The socket path when none is configured: `$RUNTIME_DIRECTORY/robeld.sock`
/// (systemd's RuntimeDirectory=), else `$XDG_RUNTIME_DIR/robel/robeld.sock`,
/// else `/tmp/robel-$UID/robeld.sock`. The CLI uses the same default.
pub fn default_socket_path() -> PathBuf {
    if let Some(d) = env_path("RUNTIME_DIRECTORY") {
        let first = d.to_string_lossy().split(':').next().unwrap_or_default().to_string();
        return PathBuf::from(first).join("robeld.sock");
    }
    if let Some(d) = env_path("XDG_RUNTIME_DIR") {
        return d.join("robel").join("robeld.sock");
    }
    PathBuf::from(format!("/tmp/robel-{}", super::security::current_uid())).join("robeld.sock")
}

fn env_path(name: &str) -> Option<PathBuf> {
    std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("robeld.toml");
        std::fs::write(&path, text).unwrap();
        Config::load(&path)
    }

    #[test]
    fn defaults_fill_what_is_absent() {
        let c = parse("[robot]\nkind = \"none\"\n").unwrap();
        assert_eq!(c.robot.modalities, ["M1", "M2"]);
        assert_eq!(c.socket.max_line_bytes, 65536);
        assert_eq!(c.access.allowed_uids, None);
        assert!(c.watchdog.enabled);
        assert_eq!(c.log.format, LogFormat::Text);
        assert_eq!(c.robot.bus_prefix(), "robel_robel_");
    }

    #[test]
    fn control_and_supervisor_sections_are_read_checked_and_restart_only() {
        let base = "[robot]\nkind = \"none\"\n";
        let c = parse(&format!(
            "{base}[control]\nfailure_cost = 250.0\nstrategy = \"normal\"\n[supervisor]\ncontrol_hz = 20.0\n\
             [supervisor.outcome]\nno_progress_s = 9.0\n"
        ))
        .unwrap();
        assert_eq!(c.control.failure_cost, 250.0);
        assert_eq!(c.supervisor.control_hz, 20.0);
        assert_eq!(c.supervisor.outcome.no_progress_s, 9.0);
        assert_eq!(c.supervisor.outcome.timeout_s, crate::supervisor::OutcomeConfig::default().timeout_s);
        let old = parse(base).unwrap();
        assert_eq!(c.restart_only_changes(&old), vec!["control", "supervisor"]);

        let e = parse(&format!("{base}[control]\ndiscount = 1.5\n")).unwrap_err().to_string();
        assert!(e.contains("robeld.toml") && e.contains("discount"), "{e}");
        let e = parse(&format!("{base}[supervisor.outcome]\nlost = 3\n")).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("lost"), "{e}");
        let e = parse(&format!("{base}[supervisor]\ncontrol_hz = 10.0\ntick_s = 0.5\n")).unwrap_err().to_string();
        assert!(e.contains("supervisor.tick_s"), "{e}");
        let e = parse(&format!("{base}[supervisor]\nrealtime_priority = 120\n")).unwrap_err().to_string();
        assert!(e.contains("supervisor.realtime_priority"), "{e}");
    }

    #[test]
    fn unknown_keys_name_line_and_key() {
        let e = parse("[robot]\nkind = \"none\"\n[socket]\nmax_line = 5\n").unwrap_err().to_string();
        assert!(e.contains("robeld.toml") && e.contains("line 4") && e.contains("max_line"), "{e}");
    }

    #[test]
    fn bad_values_are_rejected_with_the_key() {
        let cases = [
            ("[robot]\nkind = \"none\"\ninstance = \"a/b\"\n", "robot.instance"),
            ("[robot]\nkind = \"none\"\nmodalities = [\"../x\"]\n", "robot.modalities"),
            ("[robot]\nkind = \"none\"\n[socket]\nmax_clients = 0\n", "socket.max_clients"),
            ("[robot]\nkind = \"none\"\n[socket]\nmax_line_bytes = 10\n", "socket.max_line_bytes"),
            ("[robot]\nkind = \"none\"\n[socket]\nread_timeout_s = 0\n", "socket.read_timeout_s"),
            ("[robot]\nkind = \"none\"\n[socket]\nidle_timeout_s = -1\n", "socket.idle_timeout_s"),
            ("[robot]\nkind = \"none\"\n[socket]\nreserved_clients = 65\n", "socket.reserved_clients"),
            ("[robot]\nkind = \"simulation\"\nworld = \"/nonexistent/w.toml\"\n", "robot.world"),
            ("[robot]\nkind = \"none\"\n[log]\nlevel = \"=>?\"\n", "log.level"),
            ("[robot]\nkind = \"robotic\"\n", "line 2"),
            ("[robot]\nkind = \"none\"\n[faults]\nrestart = \"always\"\n", "line 4"),
            ("[robot]\nkind = \"none\"\n[faults.actors.ndd]\nrestart = \"never\"\n", "faults.actors.ndd"),
            ("[robot]\nkind = \"none\"\n[robot.devices]\nmotors = \"external\"\n", "robot.devices.motors"),
            ("[robot]\nkind = \"none\"\n[robot.devices]\nexternal_timeout_s = 0\n", "robot.devices.external_timeout_s"),
            ("[robot]\nkind = \"none\"\n[robot.devices]\nlaser = \"usb\"\n", "line 4"),
            ("[robot]\nkind = \"hardware\"\n[robot.devices]\nlaser = \"sim\"\n", "robot.devices.laser"),
            ("[robot]\nkind = \"none\"\nstart_pose = [1, 2]\n", "line 3"),
        ];
        for (text, key) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text:?}: {e}");
        }
    }

    #[test]
    fn an_external_laser_is_configured_in_its_own_table() {
        let c = parse("[robot]\nkind = \"none\"\n[robot.devices]\nlaser = \"external\"\nexternal_timeout_s = 0.5\n")
            .unwrap();
        let choice = c.robot.devices.choice(c.robot.kind);
        assert_eq!(
            choice,
            DeviceChoice { laser: DeviceBinding::External, external_timeout_s: 0.5, ..Default::default() }
        );
        assert!(choice.any_external() && !choice.all_external());
        assert_eq!(parse("[robot]\nkind = \"none\"\n").unwrap().robot.devices, DevicesConfig::default());
    }

    #[test]
    fn a_hardware_robot_has_every_device_external() {
        let dir = tempfile::tempdir().unwrap();
        let world = dir.path().join("w.toml");
        std::fs::write(&world, "").unwrap();
        let text = format!("[robot]\nkind = \"hardware\"\nworld = {:?}\nstart_pose = [1.0, 2.0, 0.5]\n", world);
        let c = parse(&text).unwrap();
        assert!(c.robot.devices.choice(c.robot.kind).all_external());
        assert_eq!(c.robot.start_pose, Some([1.0, 2.0, 0.5]));
    }

    #[test]
    fn restart_only_keys_are_listed() {
        let a = Config::default();
        let mut b = a.clone();
        b.socket.path = "/run/x.sock".into();
        b.socket.max_clients = 3;
        assert_eq!(b.restart_only_changes(&a), ["socket.path"]);
    }
}
