//! The JSON exchange format of Σ, for export, import, merge and `robel mdp solve`:
//!
//! ```json
//! {"modalities": ["M1", "M2"], "states": ["..."], "goals": ["..."], "failure_cost": 1000.0,
//!  "transitions": [{"from": "s", "modality": "M1", "to": "s2", "count": 3, "cost": 12.5},
//!                  {"from": "s", "modality": "M2", "to": null, "count": 1, "cost": 4.0}]}
//! ```
//!
//! Statistics, not probabilities: `count` is n(s, a, s') and `cost` the mean
//! C(a, s, s'), so two files merge by adding counts and weighting costs.
//! `to` is required (`null` = failure). A file that is not valid JSON is an
//! error naming the file, line and column; an inconsistent one (unknown state
//! or modality, bad count or cost) names the file and the entry.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::Automaton;
use crate::{Error, Result};

/// One (s, a, s') entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionEntry {
    pub from: String,
    pub modality: String,
    #[serde(deserialize_with = "Option::deserialize")]
    pub to: Option<String>,
    pub count: u64,
    pub cost: f64,
}

/// The file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutomatonFile {
    pub modalities: Vec<String>,
    pub states: Vec<String>,
    #[serde(default)]
    pub goals: Vec<String>,
    pub failure_cost: f64,
    pub transitions: Vec<TransitionEntry>,
    /// In a persistent automaton's snapshot: the last journal entry it contains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub journal_seq: Option<u64>,
}

impl AutomatonFile {
    /// The file describing `sigma`, with goals `goals` and failure cost F.
    pub fn from_automaton(sigma: &Automaton, goals: &[String], failure_cost: f64) -> Self {
        let key = |s: u32| sigma.state(s).key.clone();
        let mut transitions = Vec::with_capacity(sigma.edge_count());
        for s in sigma.states() {
            for a in &s.actions {
                for o in &a.outcomes {
                    transitions.push(TransitionEntry {
                        from: s.key.clone(),
                        modality: sigma.modality_name(a.modality).to_string(),
                        to: o.to.map(key),
                        count: o.count,
                        cost: o.mean_cost,
                    });
                }
            }
        }
        Self {
            modalities: sigma.modalities().to_vec(),
            states: sigma.states().iter().map(|s| s.key.clone()).collect(),
            goals: goals.to_vec(),
            failure_cost,
            transitions,
            journal_seq: None,
        }
    }

    /// Σ described by the file; `origin` names the file in errors.
    pub fn to_automaton(&self, origin: &Path) -> Result<Automaton> {
        let at = |what: String| Error::file(origin, what);
        if !(self.failure_cost.is_finite() && self.failure_cost > 0.0) {
            return Err(at(format!("failure_cost: expected a positive number, found {}", self.failure_cost)));
        }
        let mut sigma = Automaton::new(self.modalities.clone()).map_err(|e| at(format!("modalities: {e}")))?;
        for (i, s) in self.states.iter().enumerate() {
            if sigma.state_id(s).is_some() {
                return Err(at(format!("states[{i}]: \"{s}\" listed twice")));
            }
            sigma.ensure_state(s).map_err(|e| at(format!("states[{i}]: {e}")))?;
        }
        for (i, g) in self.goals.iter().enumerate() {
            if sigma.state_id(g).is_none() {
                return Err(at(format!("goals[{i}]: \"{g}\" is not in \"states\"")));
            }
        }
        for (i, t) in self.transitions.iter().enumerate() {
            for k in std::iter::once(&t.from).chain(t.to.as_ref()) {
                if sigma.state_id(k).is_none() {
                    return Err(at(format!("transitions[{i}]: state \"{k}\" is not in \"states\"")));
                }
            }
            sigma
                .add(&t.from, &t.modality, t.to.as_deref(), t.count, t.cost)
                .map_err(|e| at(format!("transitions[{i}]: {e}")))?;
        }
        Ok(sigma)
    }

    /// Reads and parses a file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::error::read_file(path)?;
        Self::parse(path, &text)
    }

    /// Parses JSON text; errors name `path`, the line and the column.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| Error::file(path, json_error_message(&e)))
    }

    /// Writes the file atomically (temporary file, fsync, rename, fsync of the directory).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_vec(self).map_err(|e| Error::file(path, format!("cannot serialize: {e}")))?;
        write_atomically(path, &text)
    }
}

/// `line L, column C: message` for a serde_json error (its own " at line L column C" suffix removed).
pub fn json_error_message(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let message = full.strip_suffix(&suffix).unwrap_or(&full);
    format!("line {}, column {}: {message}", e.line(), e.column())
}

/// Replaces `path` with `bytes` so that a crash leaves either the old or the new content.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::file(path, format!("cannot write: {e}"));
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| Error::file(path, "not a file name"))?;
    let tmp = dir.join(format!(".{}.tmp", name.to_string_lossy()));
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(bytes).map_err(io)?;
    f.sync_all().map_err(io)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io)?;
    if let Ok(d) = std::fs::File::open(dir) {
        d.sync_all().map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inconsistent_entries_are_named() {
        let p = Path::new("a.json");
        let text = r#"{"modalities": ["M1"], "states": ["s"], "failure_cost": 10,
            "transitions": [{"from": "s", "modality": "M2", "to": null, "count": 1, "cost": 1}]}"#;
        let e = AutomatonFile::parse(p, text).unwrap().to_automaton(p).unwrap_err().to_string();
        assert!(e.contains("a.json") && e.contains("transitions[0]") && e.contains("M2"), "{e}");
        let text = r#"{"modalities": ["M1"], "states": ["s"], "failure_cost": 10,
            "transitions": [{"from": "s", "modality": "M1", "count": 1, "cost": 1}]}"#;
        let e = AutomatonFile::parse(p, text).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("to"), "{e}");
        let text = r#"{"modalities": ["M1"], "states": ["s"], "failure_cost": 10,
            "transitions": [{"from": "s", "modality": "M1", "to": "t", "count": 1, "cost": 1}]}"#;
        let e = AutomatonFile::parse(p, text).unwrap().to_automaton(p).unwrap_err().to_string();
        assert!(e.contains("\"t\" is not in \"states\""), "{e}");
    }
}
