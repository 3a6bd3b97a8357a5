//! Sm-function manifests (`sm_functions/<name>.toml`): the single
//! declaration of each function's data, mode, rate and resources.
//!
//! Unknown keys, a missing `name`, a name that differs from the file name,
//! a bad `mode` or `sync`, a non-positive rate, an `[inputs.<datum>]` table
//! for a datum not in `needs` are errors naming the file and the key. Whether every datum used is produced is checked on a catalogue
//! (a set of manifests plus what the task makes available), see
//! [`Catalogue::check_produced`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{parse_toml, read_file, Error, Result};

/// When an sm function runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Runs periodically at `frequency_hz` while started.
    Cyclic,
    /// Runs when another function or the executive requests it; `frequency_hz`,
    /// if given, caps how often.
    OnRequest,
}

/// How a cyclic function relates to its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InputSync {
    /// Runs at its own pace on whatever data is latest.
    #[default]
    Asynchronous,
    /// Runs when its inputs are new (at most at `frequency_hz`).
    Synchronous,
}

/// Resources a function claims.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Resources {
    /// Physical devices claimed exclusively.
    #[serde(default)]
    pub devices: Vec<String>,
    /// Share of one core the function needs.
    #[serde(default)]
    pub cpu: f64,
    #[serde(default)]
    pub memory_mb: Option<f64>,
}

/// Settings of one input (`[inputs.<datum>]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// The input is stale when no sample arrived for this long, milliseconds
    /// of clock time (0: never stale). Overrides the timeout derived from the
    /// producer's rate; see `actor::FaultConfig`.
    pub stale_after_ms: u64,
}

/// What becomes of a process actor's process when a switch stops the function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OnStop {
    /// It stays, idle (no CPU), and a later start resumes the same
    /// instance, as an in-process actor's object stays: runs with switches
    /// are the same in and out of process, and a switch back costs no boot.
    #[default]
    Idle,
    /// It is ended: SIGTERM, then SIGKILL after `stop_grace_ms`; a later
    /// start spawns a fresh one.
    Exit,
}

/// How a process actor is waited for and stopped (`[process]`, with `exec`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessSettings {
    /// From the spawn until the process says it is ready, milliseconds.
    pub ready_timeout_ms: u64,
    /// For the answer to one command (a silent process fails after it), milliseconds.
    pub reply_timeout_ms: u64,
    /// For the answer to a stop, and after SIGTERM before SIGKILL, milliseconds.
    pub stop_grace_ms: u64,
    pub on_stop: OnStop,
}

impl Default for ProcessSettings {
    fn default() -> Self {
        ProcessSettings { ready_timeout_ms: 10_000, reply_timeout_ms: 2_000, stop_grace_ms: 500, on_stop: OnStop::Idle }
    }
}

/// One sm function's manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Data consumed, in order.
    #[serde(default)]
    pub needs: Vec<String>,
    /// Data produced.
    #[serde(default)]
    pub produces: Vec<String>,
    pub mode: Mode,
    #[serde(default)]
    pub frequency_hz: Option<f64>,
    #[serde(default)]
    pub sync: InputSync,
    #[serde(default)]
    pub resources: Resources,
    /// Per-input settings, keyed by datum (each must be in `needs`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, InputSpec>,
    /// Runs the function as a process of its own: the program (a path
    /// relative to the manifest's folder, or a name looked up beside the
    /// running executable, then on `PATH`) and its arguments. The process
    /// runs in the manifest's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process: Option<ProcessSettings>,
    /// The folder of the manifest file (where `exec` is resolved from).
    #[serde(skip)]
    pub dir: PathBuf,
}

impl Manifest {
    /// Reads and validates one manifest file.
    pub fn load(path: &Path) -> Result<Manifest> {
        let text = read_file(path)?;
        let mut m = Self::parse(path, &text)?;
        if let Ok(dir) = m.dir.canonicalize() {
            m.dir = dir;
        }
        Ok(m)
    }

    /// The manifest's file (for error messages).
    pub fn file(&self) -> PathBuf {
        self.dir.join(format!("{}.toml", self.name))
    }

    /// Parses and validates manifest text; `path` names it in errors and its
    /// stem must equal `name`.
    pub fn parse(path: &Path, text: &str) -> Result<Manifest> {
        let mut m: Manifest = parse_toml(path, text)?;
        m.validate(path)?;
        m.dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Ok(m)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let bad = |key: &str, what: String| Err(Error::file(path, format!("key '{key}': {what}")));
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.') {
            return bad("name", format!("expected a non-empty identifier of [A-Za-z0-9_.], found \"{}\"", self.name));
        }
        if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
            if stem != self.name {
                return bad("name", format!("expected \"{stem}\" (the file name), found \"{}\"", self.name));
            }
        }
        if self.produces.is_empty() {
            return bad("produces", "expected at least one datum".into());
        }
        for (key, list) in [("needs", &self.needs), ("produces", &self.produces)] {
            let mut seen = std::collections::BTreeSet::new();
            for d in list {
                if d.is_empty() || !d.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.') {
                    return bad(key, format!("expected datum identifiers, found \"{d}\""));
                }
                if !seen.insert(d) {
                    return bad(key, format!("datum \"{d}\" listed twice"));
                }
            }
        }
        if let Some(d) = self.needs.iter().find(|d| self.produces.contains(d)) {
            return bad("needs", format!("datum \"{d}\" is both needed and produced"));
        }
        match (self.mode, self.frequency_hz) {
            (Mode::Cyclic, None) => return bad("frequency_hz", "required for mode = \"cyclic\"".into()),
            (_, Some(f)) if !(f.is_finite() && f > 0.0) => {
                return bad("frequency_hz", format!("expected a positive number, found {f}"))
            }
            _ => {}
        }
        if let Some(d) = self.inputs.keys().find(|d| !self.needs.contains(d)) {
            return bad(&format!("inputs.{d}"), format!("\"{d}\" is not in needs ({})", self.needs.join(", ")));
        }
        match &self.exec {
            Some(exec) if exec.is_empty() || exec[0].trim().is_empty() => {
                return bad("exec", "expected [\"program\", \"argument\", ...] with a program".into())
            }
            None if self.process.is_some() => return bad("process", "only a function with `exec` has one".into()),
            _ => {}
        }
        if let Some(p) = &self.process {
            if p.ready_timeout_ms == 0 || p.reply_timeout_ms == 0 {
                return bad("process", "timeouts must be positive milliseconds".into());
            }
        }
        if !(self.resources.cpu.is_finite() && self.resources.cpu >= 0.0) {
            return bad("resources.cpu", format!("expected a non-negative number, found {}", self.resources.cpu));
        }
        Ok(())
    }

    /// The period of a cyclic function, in nanoseconds.
    pub fn period_ns(&self) -> Option<u64> {
        self.frequency_hz.map(|f| (1e9 / f).round() as u64)
    }
}

/// A set of manifests, keyed by function name.
#[derive(Debug, Clone, Default)]
pub struct Catalogue {
    pub functions: BTreeMap<String, Manifest>,
}

impl Catalogue {
    /// Loads every `*.toml` directly inside `dir` (not subfolders).
    pub fn load_dir(dir: &Path) -> Result<Catalogue> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::file(dir, format!("cannot read directory: {e}")))?;
        let mut paths: Vec<_> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(Error::file(dir, "no sm-function manifests (*.toml) found"));
        }
        let mut cat = Catalogue::default();
        for p in paths {
            let m = Manifest::load(&p)?;
            if cat.functions.contains_key(&m.name) {
                return Err(Error::file(&p, format!("key 'name': function \"{}\" is declared twice", m.name)));
            }
            cat.functions.insert(m.name.clone(), m);
        }
        Ok(cat)
    }

    pub fn get(&self, name: &str) -> Option<&Manifest> {
        self.functions.get(name)
    }

    /// The same catalogue with every function run as a process:
    /// `exec = [program..., NAME]` (e.g. `[robel, "sm", "run"]`).
    pub fn as_processes(&self, program: &[String]) -> Catalogue {
        let mut cat = self.clone();
        for m in cat.functions.values_mut() {
            m.exec = Some(program.iter().cloned().chain([m.name.clone()]).collect());
        }
        cat
    }

    /// The functions that produce a datum, in name order.
    pub fn producers_of<'a>(&'a self, datum: &'a str) -> impl Iterator<Item = &'a Manifest> + 'a {
        self.functions.values().filter(move |m| m.produces.iter().any(|d| d == datum))
    }

    /// Checks that every datum some function needs is produced by a function
    /// or made `available` by the task; the error names the datum and who needs it.
    pub fn check_produced(&self, available: &[String]) -> Result<()> {
        for m in self.functions.values() {
            for d in &m.needs {
                if !available.contains(d) && self.producers_of(d).next().is_none() {
                    return Err(Error::invalid(format!(
                        "datum \"{d}\" needed by \"{}\" is produced by no function and not available from the task",
                        m.name
                    )));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "segment_loc"
description = "x"
needs = ["laser_scan", "odo_pose"]
produces = ["pose"]
mode = "cyclic"
frequency_hz = 10.0
sync = "asynchronous"
[resources]
devices = []
cpu = 0.15
"#;

    #[test]
    fn parses_the_documented_schema() {
        let m = Manifest::parse(Path::new("sm_functions/segment_loc.toml"), GOOD).unwrap();
        assert_eq!(m.needs, vec!["laser_scan", "odo_pose"]);
        assert_eq!(m.period_ns(), Some(100_000_000));
    }

    #[test]
    fn a_bad_mode_names_file_line_and_key() {
        let text = GOOD.replace("mode = \"cyclic\"", "mode = \"cycle\"");
        let e = Manifest::parse(Path::new("sm_functions/segment_loc.toml"), &text).unwrap_err().to_string();
        assert!(e.contains("segment_loc.toml") && e.contains("line 6") && e.contains("cycle"), "{e}");
    }

    #[test]
    fn an_unknown_key_is_refused() {
        let text = format!("{GOOD}\nspeed = 3\n");
        let e = Manifest::parse(Path::new("segment_loc.toml"), &text).unwrap_err().to_string();
        assert!(e.contains("speed"), "{e}");
    }

    #[test]
    fn the_name_must_match_the_file() {
        let e = Manifest::parse(Path::new("other.toml"), GOOD).unwrap_err().to_string();
        assert!(e.contains("key 'name'") && e.contains("other"), "{e}");
    }

    #[test]
    fn input_settings_must_name_a_needed_datum() {
        let text = format!("{GOOD}[inputs.odo_pose]\nstale_after_ms = 300\n");
        let m = Manifest::parse(Path::new("segment_loc.toml"), &text).unwrap();
        assert_eq!(m.inputs["odo_pose"].stale_after_ms, 300);
        let text = format!("{GOOD}[inputs.goal]\nstale_after_ms = 300\n");
        let e = Manifest::parse(Path::new("segment_loc.toml"), &text).unwrap_err().to_string();
        assert!(e.contains("key 'inputs.goal'"), "{e}");
        let text = format!("{GOOD}[inputs.odo_pose]\nstale_ms = 300\n");
        let e = Manifest::parse(Path::new("segment_loc.toml"), &text).unwrap_err().to_string();
        assert!(e.contains("stale_ms"), "{e}");
    }

    #[test]
    fn exec_and_process_settings_are_checked() {
        let with_exec = |exec: &str| {
            GOOD.replace("sync = \"asynchronous\"\n", &format!("sync = \"asynchronous\"\nexec = {exec}\n"))
        };
        let text =
            format!("{}[process]\nreply_timeout_ms = 500\n", with_exec(r#"["robel", "sm", "run", "segment_loc"]"#));
        let m = Manifest::parse(Path::new("fns/segment_loc.toml"), &text).unwrap();
        assert_eq!(m.exec.as_deref().unwrap()[3], "segment_loc");
        assert_eq!(m.process.unwrap().reply_timeout_ms, 500);
        assert_eq!(m.process.unwrap().ready_timeout_ms, 10_000);
        assert_eq!(m.dir, Path::new("fns"));
        let e = Manifest::parse(Path::new("segment_loc.toml"), &with_exec("[]")).unwrap_err().to_string();
        assert!(e.contains("key 'exec'"), "{e}");
        let e = Manifest::parse(Path::new("segment_loc.toml"), &format!("{GOOD}[process]\nstop_grace_ms = 5\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("key 'process'"), "{e}");
    }

    #[test]
    fn missing_name_is_an_error() {
        let text = GOOD.replace("name = \"segment_loc\"\n", "");
        let e = Manifest::parse(Path::new("segment_loc.toml"), &text).unwrap_err().to_string();
        assert!(e.contains("name"), "{e}");
    }
}

#[cfg(test)]
mod catalogue_tests {
    use super::*;

    #[test]
    fn the_shipped_catalogue_loads_and_every_datum_is_produced() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sm_functions");
        let cat = Catalogue::load_dir(&dir).unwrap();
        assert!(cat.get("segment_loc").is_some());
        cat.check_produced(&["goal".to_string()]).unwrap();
        let e = cat.check_produced(&[]).unwrap_err().to_string();
        assert!(e.contains("\"goal\""), "{e}");
    }
}
