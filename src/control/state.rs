//! The control state: the tuple of discretized control variables, and its
//! stable string key (the identity of a state in Σ and in every export).
//!
//! A key is a comma-separated list of `name=value` fields in a fixed order:
//! `clutter=high,angular=low,inacc=low,conf=high,colour=open_area,modality=M1`.
//! With the optional unmapped-obstacle variable configured, an
//! `unmapped=<level>` field follows `conf`; with the optional route-areas
//! variable, an `areas=<n>` field follows them. A pose outside every cell has
//! `colour=none`; before any modality runs, `modality=none`. Σ itself accepts any key; it reads only its `colour` field.

use std::fmt;

use super::{ControlConfig, ControlVariables, Level};
use crate::map::CellColour;
use crate::{Error, Result};

/// A discrete control state (paper section 3.2).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ControlState {
    pub clutter: Level,
    pub angular: Level,
    pub inaccuracy: Level,
    pub confidence: Level,
    /// The unmapped-obstacle level, when that variable is configured (not in the paper).
    pub unmapped: Option<Level>,
    /// Areas left on the route, capped at `route_areas` (the cap means "at
    /// least"), when that variable is configured (not in the paper).
    pub route_areas: Option<u32>,
    /// The colour of the topological cell containing the estimated pose.
    pub colour: Option<CellColour>,
    /// The modality running when the state was observed.
    pub modality: Option<String>,
}

impl ControlState {
    /// Discretizes control variables with the configured thresholds.
    pub fn from_variables(v: &ControlVariables, config: &ControlConfig) -> Self {
        Self {
            clutter: config.clutter.level(v.clutter),
            angular: config.angular.level(v.angular_variation),
            inaccuracy: config.inaccuracy_m.level(v.inaccuracy_m),
            confidence: config.confidence.level(v.confidence),
            unmapped: config.unmapped.zip(v.unmapped).map(|(t, u)| t.level(u)),
            route_areas: config.route_areas.zip(v.route_areas_left).map(|(cap, n)| (n as u32).min(cap)),
            colour: v.colour,
            modality: v.modality.clone(),
        }
    }

    /// The stable key, e.g. `clutter=high,angular=low,inacc=low,conf=high,colour=open_area,modality=M1`.
    pub fn key(&self) -> String {
        self.to_string()
    }

    /// Parses a key written by [`ControlState::key`].
    pub fn parse_key(key: &str) -> Result<Self> {
        let bad = |what: String| Error::invalid(format!("control state \"{key}\": {what}"));
        let mut fields: Vec<&str> = key.split(',').collect();
        // the optional fields, in key order, sit after `conf` (index 4) when present
        let mut optional = |name: &str| {
            let value = fields.get(4).and_then(|f| f.strip_prefix(name)?.strip_prefix('='));
            if value.is_some() {
                fields.remove(4);
            }
            value
        };
        let unmapped = optional("unmapped").map(|v| v.parse::<Level>().map_err(|e| bad(format!("unmapped: {e}"))));
        let route_areas = optional("areas").map(|v| v.parse::<u32>().map_err(|e| bad(format!("areas: {e}"))));
        let (unmapped, route_areas) = (unmapped.transpose()?, route_areas.transpose()?);
        let names = ["clutter", "angular", "inacc", "conf", "colour", "modality"];
        if fields.len() != names.len() {
            return Err(bad(format!("expected the {} fields {}", names.len(), names.join(","))));
        }
        let mut values = Vec::with_capacity(names.len());
        for (field, name) in fields.iter().zip(names) {
            match field.split_once('=') {
                Some((n, v)) if n == name => values.push(v),
                _ => return Err(bad(format!("expected field \"{name}=...\", found \"{field}\""))),
            }
        }
        let level = |i: usize| values[i].parse::<Level>().map_err(|e| bad(format!("{}: {e}", names[i])));
        Ok(Self {
            clutter: level(0)?,
            angular: level(1)?,
            inaccuracy: level(2)?,
            confidence: level(3)?,
            unmapped,
            route_areas,
            colour: match values[4] {
                "none" => None,
                c => Some(c.parse().map_err(|e| bad(format!("colour: {e}")))?),
            },
            modality: match values[5] {
                "none" => None,
                "" => return Err(bad("modality: empty name".into())),
                m => Some(m.to_string()),
            },
        })
    }
}

impl fmt::Display for ControlState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "clutter={},angular={},inacc={},conf={}",
            self.clutter, self.angular, self.inaccuracy, self.confidence
        )?;
        if let Some(u) = self.unmapped {
            write!(f, ",unmapped={u}")?;
        }
        if let Some(n) = self.route_areas {
            write!(f, ",areas={n}")?;
        }
        write!(
            f,
            ",colour={},modality={}",
            self.colour.map_or("none", |c| c.as_str()),
            self.modality.as_deref().unwrap_or("none")
        )
    }
}

/// The colour field of any state key (`colour=<name>`), if present and a known colour.
pub fn key_colour(key: &str) -> Option<CellColour> {
    key.split(',').find_map(|f| f.strip_prefix("colour=")).and_then(|c| c.parse().ok())
}

/// The modality field of any state key (`modality=<name>`), unless absent or `none`.
pub fn key_modality(key: &str) -> Option<&str> {
    key.split(',').find_map(|f| f.strip_prefix("modality=")).filter(|m| *m != "none")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_round_trips_and_names_bad_fields() {
        let s = ControlState {
            clutter: Level::High,
            angular: Level::Low,
            inaccuracy: Level::Low,
            confidence: Level::High,
            unmapped: None,
            route_areas: None,
            colour: Some(CellColour::OpenArea),
            modality: Some("M1".into()),
        };
        let key = s.key();
        assert_eq!(key, "clutter=high,angular=low,inacc=low,conf=high,colour=open_area,modality=M1");
        assert_eq!(ControlState::parse_key(&key).unwrap(), s);
        assert_eq!(key_colour(&key), Some(CellColour::OpenArea));
        assert_eq!(key_modality(&key), Some("M1"));
        let none = ControlState { colour: None, modality: None, ..s };
        assert_eq!(ControlState::parse_key(&none.key()).unwrap(), none);
        assert_eq!(key_colour(&none.key()), None);
        let e = ControlState::parse_key("clutter=huge,angular=low,inacc=low,conf=high,colour=none,modality=none")
            .unwrap_err()
            .to_string();
        assert!(e.contains("clutter") && e.contains("huge"), "{e}");
        assert!(ControlState::parse_key("clutter=low").is_err());
        let with_unmapped = ControlState { unmapped: Some(Level::Medium), ..s.clone() };
        let key = with_unmapped.key();
        assert_eq!(key, "clutter=high,angular=low,inacc=low,conf=high,unmapped=medium,colour=open_area,modality=M1");
        assert_eq!(ControlState::parse_key(&key).unwrap(), with_unmapped);
        assert_eq!((key_colour(&key), key_modality(&key)), (Some(CellColour::OpenArea), Some("M1")));
        let e = ControlState::parse_key(&key.replace("unmapped=medium", "unmapped=lots")).unwrap_err().to_string();
        assert!(e.contains("unmapped") && e.contains("lots"), "{e}");
        let with_areas = ControlState { route_areas: Some(2), ..with_unmapped.clone() };
        let key = with_areas.key();
        assert_eq!(
            key,
            "clutter=high,angular=low,inacc=low,conf=high,unmapped=medium,areas=2,colour=open_area,modality=M1"
        );
        assert_eq!(ControlState::parse_key(&key).unwrap(), with_areas);
        let areas_only = ControlState { unmapped: None, ..with_areas };
        assert_eq!(ControlState::parse_key(&areas_only.key()).unwrap(), areas_only);
        let e = ControlState::parse_key(&key.replace("areas=2", "areas=two")).unwrap_err().to_string();
        assert!(e.contains("areas") && e.contains("two"), "{e}");
    }

    #[test]
    fn areas_left_are_capped() {
        let v = ControlVariables {
            clutter: 0.0,
            angular_variation: 0.0,
            inaccuracy_m: 0.0,
            confidence: 1.0,
            unmapped: None,
            route_areas_left: Some(5),
            cell: None,
            colour: None,
            modality: None,
            invalid_beams: 0,
        };
        let config = ControlConfig { route_areas: Some(3), ..ControlConfig::default() };
        assert_eq!(ControlState::from_variables(&v, &config).route_areas, Some(3), "5 areas left: \"3 or more\"");
        let one = ControlVariables { route_areas_left: Some(1), ..v.clone() };
        assert_eq!(ControlState::from_variables(&one, &config).route_areas, Some(1));
        assert_eq!(ControlState::from_variables(&v, &ControlConfig::default()).route_areas, None, "off by default");
    }
}
