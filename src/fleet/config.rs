//! `[fleet]` in robeld's configuration: whether this robot shares what it
//! learns, under which fleet name and robot id, and how its zenoh session
//! reaches the others (mode, endpoints, scouting, and a zenoh configuration
//! file for TLS and user/password authentication).
//!
//! ```toml
//! [fleet]
//! enabled = true
//! name = "lab"                       # key space robel/fleet/<name>/...
//! robot_id = "r1"                    # default: the instance
//! mode = "peer"                      # "peer" | "client" (to a zenohd router)
//! listen = ["tcp/127.0.0.1:7447"]
//! connect = ["tcp/127.0.0.1:7448"]
//! multicast_scouting = false
//! zenoh_config = "/etc/robel/zenoh.json5"   # optional: TLS, user/password, ... (the keys above override it)
//! own_weight = 1                     # how many times an own transition counts in the merged Σ
//! ```

use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::entry::check_name;

/// The zenoh session's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FleetMode {
    /// A peer of the others (a mesh, no router needed).
    #[default]
    Peer,
    /// A client of a zenoh router (`connect` names it).
    Client,
}

/// `[fleet]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FleetConfig {
    pub enabled: bool,
    /// The fleet's name: its key space is `robel/fleet/<name>/...`.
    pub name: String,
    /// This robot's id in the fleet; empty: the instance name.
    pub robot_id: String,
    pub mode: FleetMode,
    /// zenoh endpoints to listen on (`tcp/127.0.0.1:7447`, `tls/host:7447`).
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to (peers, or a router).
    pub connect: Vec<String>,
    /// zenoh's UDP multicast scouting (peers on a LAN find each other).
    pub multicast_scouting: bool,
    /// A zenoh configuration file (JSON5) the session starts from: TLS
    /// certificates, user/password, anything zenoh configures. `mode`,
    /// `listen`, `connect` and `multicast_scouting` above override it.
    pub zenoh_config: Option<PathBuf>,
    /// How many times an own transition counts in the merged Σ (a peer's
    /// counts once): 1 weighs every robot's experience alike; more trusts
    /// this robot's own more.
    pub own_weight: u32,
    /// How often the peers' heads are asked for, to catch up on missed entries.
    pub catch_up_interval_s: f64,
    /// The most source robots held; entries of more are counted and ignored.
    pub max_peers: usize,
}

impl Default for FleetConfig {
    fn default() -> Self {
        FleetConfig {
            enabled: false,
            name: "robel".into(),
            robot_id: String::new(),
            mode: FleetMode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
            zenoh_config: None,
            own_weight: 1,
            catch_up_interval_s: 1.0,
            max_peers: 64,
        }
    }
}

impl FleetConfig {
    /// The robot id: `robot_id`, else the instance.
    pub fn robot<'a>(&'a self, instance: &'a str) -> &'a str {
        if self.robot_id.is_empty() {
            instance
        } else {
            &self.robot_id
        }
    }

    /// Checks the section (endpoints parse, the zenoh file reads); errors name the key.
    pub fn check(&self) -> Result<(), String> {
        if !self.enabled {
            return Ok(());
        }
        check_name("key 'fleet.name'", &self.name)?;
        if !self.robot_id.is_empty() {
            check_name("key 'fleet.robot_id'", &self.robot_id)?;
        }
        for (key, list) in [("listen", &self.listen), ("connect", &self.connect)] {
            for e in list {
                zenoh::config::EndPoint::from_str(e).map_err(|err| format!("key 'fleet.{key}': \"{e}\": {err}"))?;
            }
        }
        if self.mode == FleetMode::Client && self.connect.is_empty() && self.zenoh_config.is_none() {
            return Err("key 'fleet.connect': a client needs a router to connect to".into());
        }
        if !(1..=1000).contains(&self.own_weight) {
            return Err(format!("key 'fleet.own_weight': expected 1 to 1000, found {}", self.own_weight));
        }
        let i = self.catch_up_interval_s;
        if !(i.is_finite() && (0.05..=600.0).contains(&i)) {
            return Err(format!("key 'fleet.catch_up_interval_s': expected 0.05 to 600 seconds, found {i}"));
        }
        if !(1..=4096).contains(&self.max_peers) {
            return Err(format!("key 'fleet.max_peers': expected 1 to 4096, found {}", self.max_peers));
        }
        self.zenoh().map(|_| ())
    }

    /// The zenoh configuration of the session.
    pub fn zenoh(&self) -> Result<zenoh::Config, String> {
        let mut c = match &self.zenoh_config {
            Some(p) => {
                zenoh::Config::from_file(p).map_err(|e| format!("key 'fleet.zenoh_config': {}: {e}", p.display()))?
            }
            None => zenoh::Config::default(),
        };
        let mode = match self.mode {
            FleetMode::Peer => "peer",
            FleetMode::Client => "client",
        };
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value).map_err(|e| format!("key 'fleet': zenoh refuses {key} = {value}: {e}"))
        };
        set("mode", json(mode))?;
        if !self.listen.is_empty() || self.zenoh_config.is_none() {
            set("listen/endpoints", json(&self.listen))?;
        }
        if !self.connect.is_empty() || self.zenoh_config.is_none() {
            set("connect/endpoints", json(&self.connect))?;
        }
        set("scouting/multicast/enabled", json(self.multicast_scouting))?;
        Ok(c)
    }
}

/// A value as the JSON5 text zenoh's `insert_json5` takes.
fn json(v: impl Serialize) -> String {
    serde_json::to_string(&v).expect("plain values serialize")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enabled() -> FleetConfig {
        FleetConfig {
            enabled: true,
            name: "lab".into(),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            ..FleetConfig::default()
        }
    }

    #[test]
    fn a_good_section_builds_a_zenoh_config() {
        let c = enabled();
        assert_eq!(c.check(), Ok(()));
        assert_eq!(c.robot("inst"), "inst");
        assert_eq!(FleetConfig { robot_id: "r1".into(), ..enabled() }.robot("inst"), "r1");
        assert_eq!(FleetConfig::default().check(), Ok(()), "disabled: nothing to check");
    }

    #[test]
    fn bad_values_name_their_key() {
        let bad = |c: FleetConfig, key: &str| {
            let e = c.check().unwrap_err();
            assert!(e.contains(key), "{e}");
        };
        bad(FleetConfig { name: "a/b".into(), ..enabled() }, "fleet.name");
        bad(FleetConfig { robot_id: "r*".into(), ..enabled() }, "fleet.robot_id");
        bad(FleetConfig { listen: vec!["nonsense".into()], ..enabled() }, "fleet.listen");
        bad(FleetConfig { mode: FleetMode::Client, ..enabled() }, "fleet.connect");
        bad(FleetConfig { own_weight: 0, ..enabled() }, "fleet.own_weight");
        bad(FleetConfig { catch_up_interval_s: f64::NAN, ..enabled() }, "fleet.catch_up_interval_s");
        bad(FleetConfig { zenoh_config: Some("/nonexistent.json5".into()), ..enabled() }, "fleet.zenoh_config");
    }
}
