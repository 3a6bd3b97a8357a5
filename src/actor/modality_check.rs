//! Whether a modality's wiring fits the sm functions' manifests: the
//! check a modality passes before its actors are created.

use std::collections::BTreeMap;

use super::Catalogue;
use crate::error::{Error, Result};
use crate::modality::Modality;

impl Catalogue {
    /// Checks a modality against the manifests: every producer exists and
    /// produces its datum; every input of every function is produced in the
    /// modality or `available` from the task; no device is claimed twice.
    pub fn check_modality(&self, modality: &Modality, available: &[String]) -> Result<()> {
        let err = |msg: String| Err(Error::invalid(format!("modality \"{}\": {msg}", modality.name)));
        for (datum, f) in &modality.producers {
            let Some(m) = self.get(f) else {
                return err(format!("producer of \"{datum}\" is \"{f}\", which has no manifest"));
            };
            if !m.produces.contains(datum) {
                return err(format!("\"{f}\" is named producer of \"{datum}\" but its manifest does not produce it"));
            }
        }
        let mut claimed: BTreeMap<&str, &str> = BTreeMap::new();
        for f in modality.functions() {
            let m = self.get(f).expect("checked above");
            for d in &m.needs {
                if !available.contains(d) && !modality.producers.contains_key(d) {
                    return err(format!("\"{f}\" needs \"{d}\", which no function of the modality produces"));
                }
            }
            for dev in &m.resources.devices {
                if let Some(other) = claimed.insert(dev, f) {
                    return err(format!("device \"{dev}\" is claimed by both \"{other}\" and \"{f}\""));
                }
            }
        }
        Ok(())
    }
}
