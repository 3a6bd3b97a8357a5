//! The JSON exchange format of Σ, for export, import, merge and `robel mdp solve`:
//!
//! ```json
//! {"modalities": ["M1", "M2"], "states": ["..."], "goals": ["..."], "failure_cost": 1000.0,
//!  "transitions": [{"from": "s", "modality": "M1", "to": "s2", "count": 3, "cost": 12.5},
//!                  {"from": "s", "modality": "M2", "to": null, "count": 1, "cost": 4.0},
//!                  {"from": "s2", "modality": "M1", "to": null, "arrived": true, "count": 2, "cost": 6.0}]}
//! ```
//!
//! Statistics, not probabilities: `count` is n(s, a, s') and `cost` the mean
//! C(a, s, s'), so two files merge by adding counts and weighting costs.
//! `to` is required: `null` is a failure, or an arrival at the navigation's
//! goal when `"arrived": true` (optional, default false; written only when true). A file that is not valid JSON is an
//! error naming the file, line and column; an inconsistent one (unknown state
//! or modality, bad count or cost) names the file and the entry.

use std::borrow::Cow;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use super::{Automaton, StateId, Successor};
use crate::{Error, Result};

/// One (s, a, s') entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionEntry {
    pub from: String,
    pub modality: String,
    #[serde(deserialize_with = "Option::deserialize")]
    pub to: Option<String>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub arrived: bool,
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
                        to: o.to.state().map(key),
                        arrived: o.to == Successor::Arrival,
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
        import(
            origin,
            &self.modalities,
            &self.states,
            &self.goals,
            self.failure_cost,
            self.transitions
                .iter()
                .map(|t| (t.from.as_str(), t.modality.as_str(), t.to.as_deref(), t.arrived, t.count, t.cost)),
        )
        .map(|(sigma, _)| sigma)
    }

    /// Reads a file straight into Σ, its goals and F, the same as [`AutomatonFile::read`]
    /// then [`AutomatonFile::to_automaton`] (same errors) but without copying the file's
    /// strings: they are borrowed from the text while it is parsed.
    pub fn read_automaton(path: &Path) -> Result<(Automaton, Vec<StateId>, f64)> {
        Self::parse_automaton(path, &crate::error::read_file(path)?)
    }

    /// [`AutomatonFile::read_automaton`] of JSON text; errors name `path`.
    pub fn parse_automaton(path: &Path, text: &str) -> Result<(Automaton, Vec<StateId>, f64)> {
        let view: FileView<'_> = serde_json::from_str(text).map_err(|e| Error::file(path, json_error_message(&e)))?;
        let modalities: Vec<String> = view.modalities.iter().map(|m| m.0.to_string()).collect();
        let states: Vec<&str> = view.states.iter().map(|s| s.0.as_ref()).collect();
        let goals: Vec<&str> = view.goals.iter().map(|s| s.0.as_ref()).collect();
        let (sigma, goals) = import(
            path,
            &modalities,
            &states,
            &goals,
            view.failure_cost,
            view.transitions
                .iter()
                .map(|t| (t.from.as_ref(), t.modality.as_ref(), t.to.as_deref(), t.arrived, t.count, t.cost)),
        )?;
        Ok((sigma, goals, view.failure_cost))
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

/// Builds Σ from a file's parts (states and goals by key, transitions as
/// (from, modality, to, arrived, count, cost)); errors name `origin` and the entry.
fn import<'k>(
    origin: &Path,
    modalities: &[String],
    states: &[impl AsRef<str>],
    goals: &[impl AsRef<str>],
    failure_cost: f64,
    transitions: impl Iterator<Item = (&'k str, &'k str, Option<&'k str>, bool, u64, f64)>,
) -> Result<(Automaton, Vec<StateId>)> {
    let at = |what: String| Error::file(origin, what);
    if !(failure_cost.is_finite() && failure_cost > 0.0) {
        return Err(at(format!("failure_cost: expected a positive number, found {failure_cost}")));
    }
    let mut sigma = Automaton::new(modalities.to_vec()).map_err(|e| at(format!("modalities: {e}")))?;
    for (i, s) in states.iter().enumerate() {
        let s = s.as_ref();
        if sigma.state_id(s).is_some() {
            return Err(at(format!("states[{i}]: \"{s}\" listed twice")));
        }
        sigma.ensure_state(s).map_err(|e| at(format!("states[{i}]: {e}")))?;
    }
    let mut goal_ids = Vec::with_capacity(goals.len());
    for (i, g) in goals.iter().enumerate() {
        let g = g.as_ref();
        goal_ids.push(sigma.state_id(g).ok_or_else(|| at(format!("goals[{i}]: \"{g}\" is not in \"states\"")))?);
    }
    for (i, (from, modality, to, arrived, count, cost)) in transitions.enumerate() {
        let state = |k: &str| {
            sigma.state_id(k).ok_or_else(|| at(format!("transitions[{i}]: state \"{k}\" is not in \"states\"")))
        };
        let s = state(from)?;
        let to = Successor::from_parts(to, arrived).map_err(|e| at(format!("transitions[{i}]: {e}")))?;
        let t = to.try_map(state)?;
        let added = match sigma.modality_id(modality) {
            Some(a) => sigma.add_ids(s, a, t, count, cost),
            None => sigma.check(from, modality, to, cost),
        };
        added.map_err(|e| at(format!("transitions[{i}]: {e}")))?;
    }
    Ok((sigma, goal_ids))
}

/// The file as [`AutomatonFile::read_automaton`] parses it: strings borrowed from the text.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileView<'a> {
    #[serde(borrow)]
    modalities: Vec<Text<'a>>,
    #[serde(borrow)]
    states: Vec<Text<'a>>,
    #[serde(default, borrow)]
    goals: Vec<Text<'a>>,
    failure_cost: f64,
    #[serde(borrow)]
    transitions: Vec<EntryView<'a>>,
    #[serde(default, rename = "journal_seq")]
    _journal_seq: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryView<'a> {
    #[serde(borrow)]
    from: Text<'a>,
    #[serde(borrow)]
    modality: Text<'a>,
    #[serde(borrow, deserialize_with = "Option::deserialize")]
    to: Option<Text<'a>>,
    #[serde(default)]
    arrived: bool,
    count: u64,
    cost: f64,
}

/// A JSON string, borrowed from the text unless it has escapes.
struct Text<'a>(Cow<'a, str>);

impl std::ops::Deref for Text<'_> {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl<'de: 'a, 'a> Deserialize<'de> for Text<'a> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Text<'de>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a string")
            }
            fn visit_borrowed_str<E: serde::de::Error>(self, v: &'de str) -> std::result::Result<Self::Value, E> {
                Ok(Text(Cow::Borrowed(v)))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Self::Value, E> {
                Ok(Text(Cow::Owned(v.to_string())))
            }
            fn visit_string<E: serde::de::Error>(self, v: String) -> std::result::Result<Self::Value, E> {
                Ok(Text(Cow::Owned(v)))
            }
        }
        d.deserialize_str(Visitor)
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

    #[test]
    fn the_borrowing_parse_gives_the_same_automaton_and_errors() {
        let p = Path::new("b.json");
        let text = r#"{"modalities": ["M1", "M2"], "states": ["s", "t\"q", "g"], "goals": ["g"], "failure_cost": 10,
            "transitions": [{"from": "s", "modality": "M1", "to": "t\"q", "count": 2, "cost": 1.5},
                            {"from": "t\"q", "modality": "M2", "to": "g", "count": 1, "cost": 3},
                            {"from": "s", "modality": "M2", "to": null, "count": 1, "cost": 2}]}"#;
        let owned = AutomatonFile::parse(p, text).unwrap().to_automaton(p).unwrap();
        let (borrowed, goals, f) = AutomatonFile::parse_automaton(p, text).unwrap();
        assert_eq!(borrowed, owned);
        assert_eq!(borrowed.state_id("t\"q"), Some(1), "an escaped key is unescaped");
        assert_eq!((goals, f), (vec![2], 10.0));
        for bad in [
            text.replace(r#""modality": "M2", "to": null"#, r#""modality": "M3", "to": null"#),
            text.replace(r#""to": "g""#, r#""to": "h""#),
            text.replace(r#""count": 1, "cost": 2"#, r#""count": 0, "cost": 2"#),
            text.replace(r#""to": null, "#, ""),
        ] {
            let expected = AutomatonFile::parse(p, &bad).and_then(|f| f.to_automaton(p)).unwrap_err().to_string();
            let got = AutomatonFile::parse_automaton(p, &bad).unwrap_err().to_string();
            assert_eq!(got, expected);
        }
    }

    #[test]
    fn arrivals_round_trip_and_need_a_null_successor() {
        let p = Path::new("c.json");
        let text = r#"{"modalities": ["M1"], "states": ["s"], "failure_cost": 10,
            "transitions": [{"from": "s", "modality": "M1", "to": null, "arrived": true, "count": 2, "cost": 3},
                            {"from": "s", "modality": "M1", "to": null, "count": 1, "cost": 1}]}"#;
        let (sigma, _, _) = AutomatonFile::parse_automaton(p, text).unwrap();
        let action = sigma.action(0, 0).unwrap();
        assert_eq!(action.outcomes[0].to, Successor::Arrival);
        assert_eq!(action.outcomes[1].to, Successor::Failure);
        assert!((action.failure_probability() - 1.0 / 3.0).abs() < 1e-12);
        let file = AutomatonFile::from_automaton(&sigma, &[], 10.0);
        let written = serde_json::to_string(&file).unwrap();
        assert_eq!(written.matches("\"arrived\":true").count(), 1, "written only when true: {written}");
        assert_eq!(AutomatonFile::parse(p, &written).unwrap().to_automaton(p).unwrap(), sigma);
        let bad = text.replace(r#""to": null, "arrived""#, r#""to": "s", "arrived""#);
        let e = AutomatonFile::parse_automaton(p, &bad).unwrap_err().to_string();
        assert!(e.contains("transitions[0]") && e.contains("arrival"), "{e}");
    }
}
