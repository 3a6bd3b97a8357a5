//! What changes when switching from one modality to another: only the
//! actors that differ are stopped and started.

use std::collections::BTreeSet;

use super::Modality;

/// The actors to stop, to start, and to keep running across a switch.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModalityDiff {
    pub stop: BTreeSet<String>,
    pub start: BTreeSet<String>,
    pub keep: BTreeSet<String>,
}

/// The switch from `from` (None: nothing running) to `to`. A function both
/// use but with different parameters is restarted.
pub fn diff(from: Option<&Modality>, to: &Modality) -> ModalityDiff {
    let mut d = ModalityDiff::default();
    let old: BTreeSet<&str> = from.map(|m| m.functions()).unwrap_or_default();
    for f in to.functions() {
        let same_params = from.is_some_and(|m| m.parameters.get(f) == to.parameters.get(f));
        if old.contains(f) && same_params {
            d.keep.insert(f.to_string());
        } else {
            if old.contains(f) {
                d.stop.insert(f.to_string());
            }
            d.start.insert(f.to_string());
        }
    }
    for f in old {
        if !to.functions().contains(f) {
            d.stop.insert(f.to_string());
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn modality(name: &str, pairs: &[(&str, &str)]) -> Modality {
        Modality {
            name: name.into(),
            task: "navigate".into(),
            description: String::new(),
            producers: pairs.iter().map(|(d, f)| (d.to_string(), f.to_string())).collect(),
            parameters: Default::default(),
        }
    }

    #[test]
    fn only_differing_actors_switch() {
        let m1 = modality("M1", &[("motion", "effector"), ("speed_ref", "elastic_band"), ("waypoints", "m2d")]);
        let m2 = modality("M2", &[("motion", "effector"), ("speed_ref", "nd")]);
        let d = diff(Some(&m1), &m2);
        assert_eq!(d.keep, ["effector".to_string()].into());
        assert_eq!(d.stop, ["elastic_band".to_string(), "m2d".to_string()].into());
        assert_eq!(d.start, ["nd".to_string()].into());
    }

    #[test]
    fn changed_parameters_restart_a_shared_actor() {
        let m1 = modality("M1", &[("motion", "effector")]);
        let mut m2 = m1.clone();
        m2.parameters.insert("effector".into(), toml::Table::from_iter([("max_v_mps".to_string(), 0.5.into())]));
        let d = diff(Some(&m1), &m2);
        assert!(d.stop.contains("effector") && d.start.contains("effector") && d.keep.is_empty());
    }
}
