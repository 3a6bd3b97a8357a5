//! The daemon with no robot attached (`robot.kind = "none"`): it reports the
//! configured modalities, records the learning switch and a forced modality,
//! and refuses everything that needs a robot with `no_robot`. A legitimate
//! mode of the product (a daemon up for inspection, a robot being serviced),
//! and what the daemon's own tests run against.

use std::time::Duration;

use serde_json::{json, Value};

use super::config::{RobotConfig, RobotKind};
use super::executive::{AutomatonView, Event, ExecResult, Executive, NavTarget};
use super::protocol::{CommandError, ErrorCode};
use crate::modality::ModalitySet;

/// The `modalities` reply: each modality with its functions, whether it
/// runs now and whether it is forced.
pub fn modality_list(modalities: &ModalitySet, running: Option<&str>, forced: Option<&str>) -> Value {
    Value::Array(
        modalities
            .modalities
            .iter()
            .map(|m| {
                json!({
                    "name": m.name,
                    "task": m.task,
                    "description": m.description,
                    "functions": m.functions(),
                    "producers": m.producers,
                    "running": running == Some(m.name.as_str()),
                    "forced": forced == Some(m.name.as_str()),
                })
            })
            .collect(),
    )
}

/// Refuses a modality name that is not configured (`unknown_modality`).
pub fn known_modality(modalities: &ModalitySet, name: &str) -> ExecResult<()> {
    match modalities.get(name) {
        Some(_) => Ok(()),
        None => Err(CommandError::new(
            ErrorCode::UnknownModality,
            format!("no modality \"{name}\"; configured: {}", modalities.names().join(", ")),
        )),
    }
}

/// An executive with no robot.
#[derive(Debug)]
pub struct IdleExecutive {
    config: RobotConfig,
    modalities: ModalitySet,
    forced: Option<String>,
    learning: bool,
    events: Vec<Event>,
}

fn no_robot(what: &str) -> CommandError {
    CommandError::new(ErrorCode::NoRobot, format!("{what}: no robot attached (robot.kind = \"none\")"))
}

impl IdleExecutive {
    /// Loads the configured modalities; a missing or invalid file is an error naming it.
    pub fn new(config: &RobotConfig) -> crate::Result<IdleExecutive> {
        let modalities = ModalitySet::load(&config.modalities_dir, &config.modalities)?;
        Ok(IdleExecutive { config: config.clone(), modalities, forced: None, learning: true, events: Vec::new() })
    }
}

impl Executive for IdleExecutive {
    fn status(&mut self) -> Value {
        json!({
            "attached": false,
            "kind": "none",
            "instance": self.config.instance,
            "modalities": self.modalities.names(),
            "modality": Value::Null,
            "forced_modality": self.forced,
            "task": {"state": "idle"},
            "learning": self.learning,
        })
    }

    fn navigate(&mut self, target: NavTarget) -> ExecResult<u64> {
        Err(no_robot(&format!("cannot navigate to {target}")))
    }

    fn cancel(&mut self) -> ExecResult<()> {
        Ok(())
    }

    fn modalities(&mut self) -> Value {
        modality_list(&self.modalities, None, self.forced.as_deref())
    }

    fn force_modality(&mut self, name: Option<String>) -> ExecResult<()> {
        if let Some(n) = &name {
            known_modality(&self.modalities, n)?;
        }
        self.forced = name;
        Ok(())
    }

    fn set_learning(&mut self, on: bool) -> ExecResult<()> {
        if self.learning != on {
            self.learning = on;
            self.events.push(Event::LearningChanged { on });
        }
        Ok(())
    }

    fn automaton(&mut self, _view: AutomatonView) -> ExecResult<Value> {
        Err(no_robot("no control automaton"))
    }

    fn explain(&mut self) -> ExecResult<Value> {
        Err(no_robot("nothing to explain"))
    }

    fn actors(&mut self) -> Value {
        Value::Array(Vec::new())
    }

    fn poll_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn tick_period(&self) -> Option<Duration> {
        None
    }

    fn reconfigure(&mut self, robot: &RobotConfig) -> ExecResult<()> {
        if robot.kind != RobotKind::None {
            return Err(CommandError::new(
                ErrorCode::ConfigRejected,
                "key 'robot.kind': changing the robot needs a restart",
            ));
        }
        let modalities = ModalitySet::load(&robot.modalities_dir, &robot.modalities)
            .map_err(|e| CommandError::new(ErrorCode::ConfigRejected, e.to_string()))?;
        if self.forced.as_ref().is_some_and(|f| modalities.get(f).is_none()) {
            self.forced = None;
        }
        self.modalities = modalities;
        self.config = robot.clone();
        Ok(())
    }

    fn flush(&mut self) -> ExecResult<()> {
        Ok(())
    }

    fn stop_robot(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (tempfile::TempDir, RobotConfig) {
        let dir = tempfile::tempdir().unwrap();
        for name in ["M1", "M2"] {
            let text = format!("name = \"{name}\"\n[producers]\nmotion = \"effector\"\nspeed_ref = \"nd\"\n");
            std::fs::write(dir.path().join(format!("{name}.toml")), text).unwrap();
        }
        let config =
            RobotConfig { kind: RobotKind::None, modalities_dir: dir.path().to_path_buf(), ..RobotConfig::default() };
        (dir, config)
    }

    #[test]
    fn reports_modalities_and_refuses_tasks() {
        let (_dir, config) = setup();
        let mut e = IdleExecutive::new(&config).unwrap();
        assert_eq!(e.modalities().as_array().unwrap().len(), 2);
        let err = e.navigate(NavTarget::Cell("hall".into())).unwrap_err();
        assert_eq!(err.code, ErrorCode::NoRobot);
        assert!(err.message.contains("cell hall"), "{}", err.message);
        assert_eq!(e.force_modality(Some("M3".into())).unwrap_err().code, ErrorCode::UnknownModality);
        e.force_modality(Some("M2".into())).unwrap();
        assert_eq!(e.status()["forced_modality"], "M2");
    }

    #[test]
    fn learning_switch_is_an_event() {
        let (_dir, config) = setup();
        let mut e = IdleExecutive::new(&config).unwrap();
        e.set_learning(false).unwrap();
        e.set_learning(false).unwrap();
        assert_eq!(e.poll_events(), vec![Event::LearningChanged { on: false }]);
        assert!(e.poll_events().is_empty());
    }

    #[test]
    fn reconfigure_keeps_the_old_set_on_error() {
        let (dir, config) = setup();
        let mut e = IdleExecutive::new(&config).unwrap();
        let bad = RobotConfig { modalities: vec!["M1".into(), "nope".into()], ..config.clone() };
        let err = e.reconfigure(&bad).unwrap_err();
        assert!(err.message.contains("nope.toml"), "{}", err.message);
        assert_eq!(e.status()["modalities"], serde_json::json!(["M1", "M2"]));
        let fewer = RobotConfig { modalities: vec!["M1".into()], ..config };
        e.reconfigure(&fewer).unwrap();
        assert_eq!(e.status()["modalities"], serde_json::json!(["M1"]));
        drop(dir);
    }
}
