//! Task files (`modalities/tasks/<task>.toml`): what the task gives, what a
//! modality must produce, and its budgets.
//!
//! ```toml
//! name = "navigate"
//! available = ["goal"]     # data the task gives (produced by no function)
//! targets = ["motion"]     # data the modality must produce
//! cpu_budget = 2.0         # cores; optional (no limit)
//! min_rate_hz = 5.0        # optional: every target at least this fast, or
//! # [min_rate_hz]          # per datum: speed_ref = 5.0
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::actor::Catalogue;
use crate::error::{parse_toml, read_file, Error, Result};

/// A required rate: one for every target, or one per named datum.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum RateRequirement {
    Targets(f64),
    PerDatum(BTreeMap<String, f64>),
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    pub name: String,
    #[serde(default)]
    pub available: Vec<String>,
    pub targets: Vec<String>,
    #[serde(default)]
    pub cpu_budget: Option<f64>,
    #[serde(default)]
    pub min_rate_hz: Option<RateRequirement>,
}

impl Task {
    pub fn load(path: &Path) -> Result<Task> {
        let text = read_file(path)?;
        Task::parse(path, &text)
    }

    pub fn parse(path: &Path, text: &str) -> Result<Task> {
        let t: Task = parse_toml(path, text)?;
        let bad = |key: &str, what: String| Err(Error::file(path, format!("key '{key}': {what}")));
        if t.name.is_empty() {
            return bad("name", "expected a non-empty task name".into());
        }
        if t.targets.is_empty() {
            return bad("targets", "expected at least one datum".into());
        }
        if let Some(b) = t.cpu_budget {
            if !(b.is_finite() && b >= 0.0) {
                return bad("cpu_budget", format!("expected a non-negative number of cores, found {b}"));
            }
        }
        for (d, r) in t.rate_requirements() {
            if !(r.is_finite() && r > 0.0) {
                return bad("min_rate_hz", format!("datum \"{d}\": expected a positive rate, found {r}"));
            }
        }
        Ok(t)
    }

    /// The required minimum rate of each datum that has one.
    pub fn rate_requirements(&self) -> BTreeMap<String, f64> {
        match &self.min_rate_hz {
            None => BTreeMap::new(),
            Some(RateRequirement::Targets(r)) => self.targets.iter().map(|d| (d.clone(), *r)).collect(),
            Some(RateRequirement::PerDatum(m)) => m.clone(),
        }
    }

    /// Checks the task against a catalogue: every datum needed is produced or
    /// available, every target and every rate-constrained datum is produced.
    pub fn check(&self, catalogue: &Catalogue) -> Result<()> {
        catalogue.check_produced(&self.available)?;
        for d in &self.targets {
            if !self.available.contains(d) && catalogue.producers_of(d).next().is_none() {
                return Err(Error::invalid(format!(
                    "task \"{}\": target \"{d}\" is produced by no function and not available",
                    self.name
                )));
            }
        }
        for d in self.rate_requirements().keys() {
            if catalogue.producers_of(d).next().is_none() {
                return Err(Error::invalid(format!(
                    "task \"{}\": min_rate_hz names \"{d}\", which no function produces",
                    self.name
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_task_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("modalities/tasks/navigate.toml");
        let t = Task::load(&path).unwrap();
        assert_eq!(t.targets, vec!["motion"]);
        assert_eq!(t.cpu_budget, Some(2.0));
        assert!(t.rate_requirements().is_empty());
    }

    #[test]
    fn rates_apply_to_targets_or_named_data() {
        let t = Task::parse(Path::new("t.toml"), "name='n'\ntargets=['a','b']\nmin_rate_hz=5.0").unwrap();
        assert_eq!(t.rate_requirements().len(), 2);
        let t = Task::parse(Path::new("t.toml"), "name='n'\ntargets=['a']\n[min_rate_hz]\nx=2.0").unwrap();
        assert_eq!(t.rate_requirements().get("x"), Some(&2.0));
        let e = Task::parse(Path::new("t.toml"), "name='n'\ntargets=['a']\nmin_rate_hz=-1.0").unwrap_err();
        assert!(e.to_string().contains("min_rate_hz"), "{e}");
        let e = Task::parse(Path::new("t.toml"), "name='n'\ntargets=['a']\nspeed=1").unwrap_err();
        assert!(e.to_string().contains("speed"), "{e}");
    }
}
