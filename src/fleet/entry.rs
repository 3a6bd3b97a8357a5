//! One transition as a fleet exchanges and keeps it: who recorded it
//! (`robot`), its place in that robot's sequence (`seq`, 1, 2, 3, ...), and
//! the transition itself as the local journal has it (from, modality, the
//! outcome, the cost). A peer's entry is checked here before anything keeps
//! or merges it.

use serde::{Deserialize, Serialize};

use crate::control::Successor;

/// The longest state key accepted from a peer, bytes (robel's keys are ~100).
pub const MAX_KEY_BYTES: usize = 512;
/// The longest robot or fleet name.
pub const MAX_NAME_BYTES: usize = 64;
/// The largest transition cost accepted from a peer, seconds (a day).
pub const MAX_COST_S: f64 = 86_400.0;

/// One transition of one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetEntry {
    pub robot: String,
    /// 1 for the robot's first shared transition, then one more each.
    pub seq: u64,
    pub from: String,
    pub modality: String,
    /// s'; `null` for a failure or, with `arrived`, an arrival.
    #[serde(deserialize_with = "Option::deserialize")]
    pub to: Option<String>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub arrived: bool,
    pub cost: f64,
    /// In this robot's own log only: the sequence number the transition has
    /// (or will have) in the local journal, which is how a restart finds a
    /// transition logged for the fleet but not yet in the journal. Never sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local_seq: Option<u64>,
}

impl FleetEntry {
    /// Where the transition ends.
    pub fn successor(&self) -> Result<Successor<&str>, &'static str> {
        Successor::from_parts(self.to.as_deref(), self.arrived)
    }

    /// The entry as it goes on the wire (without `local_seq`).
    pub fn shared(&self) -> FleetEntry {
        FleetEntry { local_seq: None, ..self.clone() }
    }

    /// Checks an entry before it is kept or merged: a valid robot name, a
    /// sequence number, keys of a sane size, a known modality, a coherent
    /// outcome and a finite cost. The error says what is wrong.
    pub fn check(&self, modalities: &[String]) -> Result<(), String> {
        check_name("robot", &self.robot)?;
        if self.seq == 0 {
            return Err("seq: sequence numbers start at 1".into());
        }
        for (field, key) in [("from", Some(&self.from)), ("to", self.to.as_ref())] {
            if let Some(k) = key {
                if k.is_empty() || k.len() > MAX_KEY_BYTES {
                    return Err(format!("{field}: a state key of 1 to {MAX_KEY_BYTES} bytes, found {} bytes", k.len()));
                }
            }
        }
        if !modalities.contains(&self.modality) {
            return Err(format!("modality: \"{}\" is not one of {}", self.modality, modalities.join(", ")));
        }
        self.successor().map_err(|e| format!("to: {e}"))?;
        if !(self.cost.is_finite() && (0.0..=MAX_COST_S).contains(&self.cost)) {
            return Err(format!("cost: expected 0 to {MAX_COST_S} seconds, found {}", self.cost));
        }
        Ok(())
    }
}

/// A robot or fleet name: 1 to 64 letters, digits, '_' or '-' (it is a
/// chunk of zenoh key expressions and a file name).
pub fn check_name(what: &str, name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= MAX_NAME_BYTES
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(format!("{what}: expected 1 to {MAX_NAME_BYTES} letters, digits, '_' or '-', found \"{name}\""))
    }
}

#[cfg(test)]
pub(crate) fn entry(robot: &str, seq: u64, from: &str, modality: &str, to: Option<&str>, cost: f64) -> FleetEntry {
    FleetEntry {
        robot: robot.into(),
        seq,
        from: from.into(),
        modality: modality.into(),
        to: to.map(str::to_string),
        arrived: false,
        cost,
        local_seq: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn modalities() -> Vec<String> {
        vec!["M1".into(), "M2".into()]
    }

    #[test]
    fn a_good_entry_passes_and_round_trips_without_its_local_seq() {
        let mut e = entry("r1", 3, "s", "M1", Some("t"), 4.5);
        e.local_seq = Some(40);
        assert_eq!(e.check(&modalities()), Ok(()));
        let wire = serde_json::to_string(&e.shared()).unwrap();
        assert!(!wire.contains("local_seq"), "{wire}");
        assert_eq!(serde_json::from_str::<FleetEntry>(&wire).unwrap(), e.shared());
    }

    #[test]
    fn bad_entries_say_what_is_wrong() {
        let m = modalities();
        let bad = |e: FleetEntry, wanted: &str| {
            let err = e.check(&m).unwrap_err();
            assert!(err.contains(wanted), "{err}");
        };
        bad(entry("r 1", 1, "s", "M1", None, 1.0), "robot");
        bad(entry("r1", 0, "s", "M1", None, 1.0), "seq");
        bad(entry("r1", 1, "", "M1", None, 1.0), "from");
        bad(entry("r1", 1, "s", "M1", Some(&"x".repeat(600)), 1.0), "to");
        bad(entry("r1", 1, "s", "M9", None, 1.0), "\"M9\"");
        bad(entry("r1", 1, "s", "M1", None, f64::NAN), "cost");
        bad(entry("r1", 1, "s", "M1", None, -1.0), "cost");
        let mut arrival_with_state = entry("r1", 1, "s", "M1", Some("t"), 1.0);
        arrival_with_state.arrived = true;
        bad(arrival_with_state, "to:");
        assert!(serde_json::from_str::<FleetEntry>(
            r#"{"robot":"r1","seq":1,"from":"s","modality":"M1","to":null,"cost":1,"x":2}"#
        )
        .is_err());
    }
}
