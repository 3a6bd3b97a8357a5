//! The boundary between the daemon and the robot: the [`Executive`] trait the
//! daemon drives, the types its methods take and return, and [`attach`],
//! which builds the executive a configuration names.
//!
//! The daemon owns the executive on one dedicated thread (see
//! [`super::host`]); an executive need not be `Sync` and never sees two
//! calls at once. Methods are called in answer to socket requests, plus
//! [`Executive::tick`] every [`Executive::tick_period`] and
//! [`Executive::poll_events`] after every call. None of them may block
//! for long: every request waits for the one before it.
//!
//! This module does not implement a robot; [`super::idle::IdleExecutive`]
//! is the daemon with no robot attached.

use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::config::{RobotConfig, RobotKind};
use super::idle::IdleExecutive;
use super::protocol::CommandError;

/// What executive methods return: a value, or a refusal with a code the
/// client can act on (e.g. [`super::protocol::ErrorCode::NoRobot`]).
pub type ExecResult<T> = Result<T, CommandError>;

/// Where to navigate: a topological cell by name, or a point of the map.
/// On the wire, a cell is a string (`"corridor"`), a point an object
/// (`{"x_m": 1.0, "y_m": 2.0}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum NavTarget {
    Cell(String),
    Point { x_m: f64, y_m: f64 },
}

impl NavTarget {
    /// Rejects an empty cell name or a non-finite coordinate.
    pub fn check(&self) -> Result<(), String> {
        match self {
            NavTarget::Cell(c) if c.trim().is_empty() => Err("target: empty cell name".into()),
            NavTarget::Point { x_m, y_m } if !x_m.is_finite() || !y_m.is_finite() => {
                Err(format!("target: coordinates must be finite, found ({x_m}, {y_m})"))
            }
            _ => Ok(()),
        }
    }
}

impl std::fmt::Display for NavTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NavTarget::Cell(c) => write!(f, "cell {c}"),
            NavTarget::Point { x_m, y_m } => write!(f, "({x_m:.2}, {y_m:.2}) m"),
        }
    }
}

/// Which view of the control automaton Σ to return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutomatonView {
    /// Counts: states, transitions, navigations learned from, per-modality use.
    Stats,
    /// The whole automaton in its JSON export format (loadable again).
    Export,
}

/// How a task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Arrived,
    Failed,
    Cancelled,
}

/// Something that happened, streamed to subscribers as one line
/// `{"event": "<kind>", "seq": N, ...fields}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// A navigation task was accepted and started.
    TaskStarted { task: u64, target: NavTarget },
    /// A navigation task ended; `message` says why when it did not arrive.
    TaskEnded {
        task: u64,
        outcome: Outcome,
        #[serde(default)]
        message: String,
        #[serde(default)]
        duration_s: f64,
        #[serde(default)]
        distance_m: f64,
    },
    /// The discretized control state changed (clutter, angular variation,
    /// inaccuracy, confidence, cell colour, modality).
    ControlStateChanged { state: Value },
    /// The running modality changed; `reason` is "policy", "forced", "failure", "untried", ...
    ModalitySwitched {
        #[serde(default)]
        from: Option<String>,
        to: String,
        reason: String,
    },
    /// A modality or an actor failed.
    Failure {
        #[serde(default)]
        task: Option<u64>,
        #[serde(default)]
        modality: Option<String>,
        message: String,
    },
    /// An actor's step failed (`message` says whether it restarts or failed for good).
    ActorFault {
        #[serde(default)]
        task: Option<u64>,
        message: String,
    },
    /// A failed actor was re-created and started again (`restart`: its count since it was started).
    ActorRestarted {
        #[serde(default)]
        task: Option<u64>,
        actor: String,
        restart: u32,
    },
    /// An input of `actor` was not updated for `age_ms`; the modality fails.
    StaleInput {
        #[serde(default)]
        task: Option<u64>,
        actor: String,
        datum: String,
        age_ms: u64,
    },
    /// An external device stopped publishing for longer than
    /// `robot.devices.external_timeout_s` (a base's driver died or hangs).
    DeviceMissing { device: String, message: String },
    /// A missing external device publishes again.
    DeviceBack { device: String, message: String },
    /// Learning was turned on or off.
    LearningChanged { on: bool },
    /// Learned data could not be saved (a full disk, an I/O error): what is
    /// learned is not being made durable. Sent when saving starts failing;
    /// `status.robot.learning_error` carries the latest message meanwhile.
    LearningError { message: String },
    /// Saving learned data works again after a `learning_error`.
    LearningRecovered,
    /// The daemon reloaded its configuration (`generation` counts reloads).
    ConfigReloaded { generation: u64 },
    /// A configuration reload was rejected; the old configuration is kept.
    ConfigRejected { reason: String },
    /// A fleet peer's liveliness token appeared: it runs and is reachable.
    FleetPeerJoined { robot: String },
    /// A fleet peer's liveliness token went: it stopped, crashed or is cut off.
    FleetPeerLost { robot: String },
    /// The daemon is stopping.
    ShuttingDown,
}

/// The robot as the daemon sees it. Every method is documented with what
/// the daemon expects of it; the JSON values are free-form objects that the
/// CLI prints as they come (`docs/protocol.md` lists the keys clients rely on).
pub trait Executive: Send {
    /// A snapshot for `status`: pose, current modality, task state, learning
    /// on/off, simulated time, ... Called after every other call and every
    /// tick; the daemon serves `status` from the latest snapshot, so this
    /// must be cheap.
    fn status(&mut self) -> Value;

    /// Starts navigating to `target`; returns the new task's id. Refuses
    /// (`invalid_target`, `busy`, `no_robot`) rather than queueing.
    fn navigate(&mut self, target: NavTarget) -> ExecResult<u64>;

    /// Cancels the current task (the robot stops). No task running is not an error.
    fn cancel(&mut self) -> ExecResult<()>;

    /// The configured modalities: name, task, functions, which is running.
    fn modalities(&mut self) -> Value;

    /// Forces one modality (`Some(name)`), or gives the choice back to the
    /// policy (`None`). Unknown name: `unknown_modality`.
    fn force_modality(&mut self, name: Option<String>) -> ExecResult<()>;

    /// Turns learning of Σ on or off.
    fn set_learning(&mut self, on: bool) -> ExecResult<()>;

    /// The control automaton: statistics, or its full JSON export.
    fn automaton(&mut self, view: AutomatonView) -> ExecResult<Value>;

    /// The fleet as this robot sees it (`robel fleet status`): peers, their
    /// last sequence numbers and lag, counts of what was refused.
    fn fleet(&mut self) -> Value {
        serde_json::json!({"enabled": false})
    }

    /// Why the current modality was chosen: control state, candidate
    /// modalities with their expected costs, the route.
    fn explain(&mut self) -> ExecResult<Value>;

    /// Per-actor statistics: rate, ticks, overruns, step p50/p99, jitter p99.
    fn actors(&mut self) -> Value;

    /// The events since the last call, oldest first.
    fn poll_events(&mut self) -> Vec<Event>;

    /// How often the daemon calls [`Executive::tick`]; `None`: never.
    fn tick_period(&self) -> Option<Duration> {
        Some(Duration::from_millis(100))
    }

    /// Periodic work the executive needs done on its own thread (stepping a
    /// lock-step simulation, checking for failures). An error is logged and
    /// sent to subscribers as a failure; the daemon keeps running.
    fn tick(&mut self) -> ExecResult<()> {
        Ok(())
    }

    /// Applies a reloaded robot configuration, or refuses it (the reason is
    /// logged and shown in `status`; the old configuration stays in force).
    fn reconfigure(&mut self, robot: &RobotConfig) -> ExecResult<()>;

    /// Makes learned data durable (on SIGTERM, `shutdown`, and after each task).
    fn flush(&mut self) -> ExecResult<()>;

    /// Stops the robot now (motion to zero, actors stopped). Must not fail.
    fn stop_robot(&mut self);
}

/// Loads everything the configuration's robot is built from (world,
/// manifests, modalities) without starting it: `robeld --check-config`.
pub fn check_robot_files(config: &super::config::Config) -> crate::Result<()> {
    let r = &config.robot;
    if r.kind == RobotKind::None {
        return Ok(());
    }
    crate::sim::World::load(&r.world)?;
    crate::actor::Catalogue::load_dir(&r.functions_dir)?;
    crate::modality::ModalitySet::load(&r.modalities_dir, &r.modalities)?;
    Ok(())
}

/// Builds the executive the configuration names.
pub fn attach(config: &super::config::Config) -> crate::Result<Box<dyn Executive>> {
    match config.robot.kind {
        RobotKind::None => Ok(Box::new(IdleExecutive::new(&config.robot)?)),
        RobotKind::Simulation | RobotKind::Hardware => Ok(Box::new(super::sim_executive::SimExecutive::new(config)?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn targets_serialize_as_strings_or_points() {
        assert_eq!(serde_json::to_value(NavTarget::Cell("hall".into())).unwrap(), json!("hall"));
        let p: NavTarget = serde_json::from_value(json!({"x_m": 1, "y_m": 2.5})).unwrap();
        assert_eq!(p, NavTarget::Point { x_m: 1.0, y_m: 2.5 });
        assert!(NavTarget::Point { x_m: f64::NAN, y_m: 0.0 }.check().is_err());
        assert!(NavTarget::Cell(" ".into()).check().is_err());
    }

    #[test]
    fn events_are_tagged_lines() {
        let e = Event::TaskEnded {
            task: 3,
            outcome: Outcome::Arrived,
            message: String::new(),
            duration_s: 4.0,
            distance_m: 2.0,
        };
        let v = serde_json::to_value(&e).unwrap();
        assert_eq!(v["event"], "task_ended");
        assert_eq!(v["outcome"], "arrived");
        assert_eq!(serde_json::from_value::<Event>(v).unwrap(), e);
    }
}
