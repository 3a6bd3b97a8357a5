//! The `[faults]` configuration: restart policies (a default and
//! per-function overrides), input staleness timeouts, and fault injection
//! for tests and demonstrations. The daemon reads it from its configuration
//! file; `robel sim --faults FILE` from a file holding the same section.
//!
//! ```toml
//! [faults]
//! restart = "on-failure"        # "on-failure" | "never"
//! max_restarts = 3              # restarts allowed per start of an actor
//! backoff_initial_ms = 100      # delay before the first restart; doubles each time
//! backoff_max_ms = 2000         # cap of the delay
//! stale_periods = 5.0           # derived input timeout: this many periods of the cyclic producer (0: none)
//! stale_min_ms = 500            # derived timeouts are at least this long
//! stale_grace_ms = 1000         # extra time for the first sample after a (re)start
//! [faults.actors.segment_loc]   # overrides for one function; every key optional
//! restart = "never"
//! stale_after_ms = { odo_pose = 300, laser_scan = 0 }   # per input; 0: never stale
//! [faults.inject.nd]            # deliberate faults, counted over the actor's steps
//! panic_at_tick = 50            # the 50th step panics
//! ```
//!
//! An input's timeout is, first match wins: `faults.actors.<fn>.stale_after_ms.<datum>`,
//! the manifest's `[inputs.<datum>] stale_after_ms`, else derived from the
//! producer in the running modality when it is cyclic (`stale_periods` ×
//! its period, at least `stale_min_ms`). Inputs from on-request producers
//! (a planner's waypoints) or from outside the graph (the task's goal) are
//! legitimately quiet and have no timeout unless one is declared.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Catalogue, Manifest, Mode, Restart, RestartPolicy};
use crate::error::{parse_toml, read_file, Error, Result};

/// The `[faults]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    pub restart: Restart,
    pub max_restarts: u32,
    pub backoff_initial_ms: u64,
    pub backoff_max_ms: u64,
    /// Derived input timeout in periods of the producer; 0 derives none.
    pub stale_periods: f64,
    pub stale_min_ms: u64,
    pub stale_grace_ms: u64,
    /// Per-function overrides.
    pub actors: BTreeMap<String, ActorFaults>,
    /// Deliberate faults, per function.
    pub inject: BTreeMap<String, Injection>,
}

impl Default for FaultConfig {
    fn default() -> Self {
        let p = RestartPolicy::default();
        FaultConfig {
            restart: p.restart,
            max_restarts: p.max_restarts,
            backoff_initial_ms: p.backoff_initial_ms,
            backoff_max_ms: p.backoff_max_ms,
            stale_periods: 5.0,
            stale_min_ms: 500,
            stale_grace_ms: 1000,
            actors: BTreeMap::new(),
            inject: BTreeMap::new(),
        }
    }
}

/// `[faults.actors.<function>]`: what differs from the defaults for one function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ActorFaults {
    pub restart: Option<Restart>,
    pub max_restarts: Option<u32>,
    pub backoff_initial_ms: Option<u64>,
    pub backoff_max_ms: Option<u64>,
    /// Input datum -> timeout in ms (0: never stale).
    pub stale_after_ms: BTreeMap<String, u64>,
}

/// `[faults.inject.<function>]`: faults the runtime injects into a function,
/// at its n-th step counted over every instance of it (a restarted actor
/// does not fault again at the same count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Injection {
    /// That step panics.
    pub panic_at_tick: Option<u64>,
    /// That step returns an error.
    pub error_at_tick: Option<u64>,
    /// From that step on, the function no longer steps (it publishes nothing).
    pub silent_from_tick: Option<u64>,
}

/// A file holding only a `[faults]` section (`robel sim --faults`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultsFile {
    #[serde(default)]
    faults: FaultConfig,
}

impl FaultConfig {
    /// Reads a file holding a `[faults]` section (the daemon configuration's
    /// syntax) and checks it against `catalogue`; errors name the file and key.
    pub fn load(path: &Path, catalogue: Option<&Catalogue>) -> Result<FaultConfig> {
        let text = read_file(path)?;
        let file: FaultsFile = parse_toml(path, &text)?;
        file.faults.check(catalogue).map_err(|m| Error::file(path, m))?;
        Ok(file.faults)
    }

    /// Checks values serde cannot; with a catalogue, also that every function
    /// and input named exists. The message names the key.
    pub fn check(&self, catalogue: Option<&Catalogue>) -> std::result::Result<(), String> {
        self.default_policy().check("faults.")?;
        if !(self.stale_periods.is_finite() && self.stale_periods >= 0.0) {
            return Err(format!(
                "key 'faults.stale_periods': expected a non-negative number, found {}",
                self.stale_periods
            ));
        }
        for (key, v) in [("stale_min_ms", self.stale_min_ms), ("stale_grace_ms", self.stale_grace_ms)] {
            if v > 3_600_000 {
                return Err(format!("key 'faults.{key}': expected at most 3600000 (an hour), found {v}"));
            }
        }
        let manifest = |section: &str, name: &str| -> std::result::Result<Option<&Manifest>, String> {
            match catalogue {
                None => Ok(None),
                Some(c) => c.get(name).map(Some).ok_or_else(|| {
                    let known: Vec<&str> = c.functions.keys().map(String::as_str).collect();
                    format!("key 'faults.{section}.{name}': no sm function \"{name}\"; known: {}", known.join(", "))
                }),
            }
        };
        for (name, a) in &self.actors {
            let m = manifest("actors", name)?;
            self.policy_for(name).check(&format!("faults.actors.{name}."))?;
            for (datum, ms) in &a.stale_after_ms {
                if *ms > 3_600_000 {
                    return Err(format!(
                        "key 'faults.actors.{name}.stale_after_ms.{datum}': expected at most 3600000, found {ms}"
                    ));
                }
                if let Some(m) = m {
                    if !m.needs.contains(datum) {
                        return Err(format!(
                            "key 'faults.actors.{name}.stale_after_ms.{datum}': \"{name}\" has no input \"{datum}\"; its inputs: {}",
                            m.needs.join(", ")
                        ));
                    }
                }
            }
        }
        for (name, i) in &self.inject {
            manifest("inject", name)?;
            let ticks = [
                ("panic_at_tick", i.panic_at_tick),
                ("error_at_tick", i.error_at_tick),
                ("silent_from_tick", i.silent_from_tick),
            ];
            if ticks.iter().all(|(_, t)| t.is_none()) {
                return Err(format!(
                    "key 'faults.inject.{name}': expected one of panic_at_tick, error_at_tick, silent_from_tick"
                ));
            }
            if let Some((key, _)) = ticks.iter().find(|(_, t)| *t == Some(0)) {
                return Err(format!("key 'faults.inject.{name}.{key}': steps count from 1, found 0"));
            }
        }
        Ok(())
    }

    /// The policy every function has unless overridden.
    pub fn default_policy(&self) -> RestartPolicy {
        RestartPolicy {
            restart: self.restart,
            max_restarts: self.max_restarts,
            backoff_initial_ms: self.backoff_initial_ms,
            backoff_max_ms: self.backoff_max_ms,
        }
    }

    /// The restart policy of `function`: the default with its overrides.
    pub fn policy_for(&self, function: &str) -> RestartPolicy {
        let mut p = self.default_policy();
        if let Some(a) = self.actors.get(function) {
            p.restart = a.restart.unwrap_or(p.restart);
            p.max_restarts = a.max_restarts.unwrap_or(p.max_restarts);
            p.backoff_initial_ms = a.backoff_initial_ms.unwrap_or(p.backoff_initial_ms);
            p.backoff_max_ms = a.backoff_max_ms.unwrap_or(p.backoff_max_ms);
        }
        p
    }

    /// The staleness timeout (ns) of input `datum` of `consumer`, whose
    /// producer in the running modality is `producer` (None: from outside
    /// the graph); None: the input is never stale.
    pub fn input_timeout_ns(&self, consumer: &Manifest, datum: &str, producer: Option<&Manifest>) -> Option<u64> {
        let ms = |v: u64| (v > 0).then(|| v.saturating_mul(1_000_000));
        if let Some(v) = self.actors.get(&consumer.name).and_then(|a| a.stale_after_ms.get(datum)) {
            return ms(*v);
        }
        if let Some(spec) = consumer.inputs.get(datum) {
            return ms(spec.stale_after_ms);
        }
        let producer = producer.filter(|p| p.mode == Mode::Cyclic)?;
        let period = producer.period_ns()?;
        if self.stale_periods <= 0.0 {
            return None;
        }
        let derived = (period as f64 * self.stale_periods).round() as u64;
        Some(derived.max(self.stale_min_ms.saturating_mul(1_000_000)))
    }

    /// The start-up grace of input watches, ns.
    pub fn grace_ns(&self) -> u64 {
        self.stale_grace_ms.saturating_mul(1_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn load(text: &str) -> Result<FaultConfig> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("faults.toml");
        std::fs::write(&path, text).unwrap();
        let catalogue = Catalogue::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("sm_functions")).unwrap();
        FaultConfig::load(&path, Some(&catalogue))
    }

    #[test]
    fn overrides_apply_to_their_function_only() {
        let c = load(
            "[faults]\nmax_restarts = 5\nbackoff_initial_ms = 50\n[faults.actors.segment_loc]\nrestart = \"never\"\n",
        )
        .unwrap();
        assert_eq!(c.policy_for("segment_loc").restart, Restart::Never);
        assert_eq!(c.policy_for("segment_loc").max_restarts, 5);
        let nd = c.policy_for("nd");
        assert_eq!(
            (nd.restart, nd.max_restarts, nd.backoff_initial_ms, nd.backoff_max_ms),
            (Restart::OnFailure, 5, 50, 2000)
        );
        assert_eq!(load("").unwrap(), FaultConfig::default());
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let cases = [
            ("[faults]\nrestart = \"sometimes\"\n", "line 2"),
            ("[faults]\nrestart_policy = \"never\"\n", "restart_policy"),
            ("[faults.actors.nd]\nrestarts = 2\n", "restarts"),
            ("[faults.actors.ndd]\nrestart = \"never\"\n", "faults.actors.ndd"),
            ("[faults.actors.nd]\nstale_after_ms = { odo_pose = 100 }\n", "faults.actors.nd.stale_after_ms.odo_pose"),
            ("[faults]\nbackoff_initial_ms = 5000\n", "faults.backoff_initial_ms"),
            ("[faults]\nstale_periods = -1.0\n", "faults.stale_periods"),
            ("[faults.inject.nd]\n", "faults.inject.nd"),
            ("[faults.inject.nd]\npanic_at_tick = 0\n", "faults.inject.nd.panic_at_tick"),
            ("[faults.inject.nd]\npanic_at_tick = -3\n", "line 2"),
            ("[robot]\nkind = \"none\"\n", "robot"),
        ];
        for (text, key) in cases {
            let e = load(text).unwrap_err().to_string();
            assert!(e.contains("faults.toml") && e.contains(key), "{text:?}: {e}");
        }
    }

    #[test]
    fn input_timeouts_come_from_config_then_manifest_then_the_producer() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sm_functions");
        let cat = Catalogue::load_dir(&dir).unwrap();
        let (nd, sick, odo, m2d) = (
            cat.get("nd").unwrap().clone(),
            cat.get("sick").unwrap(),
            cat.get("odometry").unwrap(),
            cat.get("m2d").unwrap(),
        );
        let mut c = FaultConfig::default();
        assert_eq!(c.input_timeout_ns(&nd, "laser_scan", Some(sick)), Some(500 * MS), "5 periods of 10 Hz");
        assert_eq!(c.input_timeout_ns(&nd, "goal", None), None, "the task's goal is not watched");
        let eb = cat.get("elastic_band").unwrap();
        assert_eq!(c.input_timeout_ns(eb, "waypoints", Some(m2d)), None, "on-request producers are quiet");
        let seg = cat.get("segment_loc").unwrap();
        assert_eq!(c.input_timeout_ns(seg, "odo_pose", Some(odo)), Some(500 * MS), "the floor");
        c.stale_min_ms = 0;
        assert_eq!(c.input_timeout_ns(seg, "odo_pose", Some(odo)), Some(100 * MS));

        let mut declared = nd.clone();
        declared.inputs.insert("goal".into(), super::super::InputSpec { stale_after_ms: 2000 });
        assert_eq!(c.input_timeout_ns(&declared, "goal", None), Some(2000 * MS));
        c.actors.insert(
            "nd".into(),
            ActorFaults {
                stale_after_ms: [("goal".into(), 0), ("laser_scan".into(), 900)].into(),
                ..Default::default()
            },
        );
        assert_eq!(c.input_timeout_ns(&declared, "goal", None), None, "0 turns it off");
        assert_eq!(c.input_timeout_ns(&declared, "laser_scan", Some(sick)), Some(900 * MS));
        c.stale_periods = 0.0;
        assert_eq!(c.input_timeout_ns(&declared, "pose", Some(seg)), None);
    }
}
