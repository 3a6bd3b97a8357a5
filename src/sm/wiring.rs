//! What each built-in sm function reads and writes, declared beside its
//! code, and the check that its manifest says the same: a function whose
//! manifest lacks a datum it reads would see no input (its port is never
//! opened) and one whose manifest lists a datum it never publishes would
//! leave its consumers waiting, so either is an error when the function is
//! created, naming the function and the datum.

use crate::actor::Manifest;
use crate::error::{Error, Result};

/// The data a function's code reads (`io.latest`, `io.fresh`) and publishes.
#[derive(Debug, Clone, Copy)]
pub struct Wiring {
    pub reads: &'static [&'static str],
    pub writes: &'static [&'static str],
}

/// Checks `wiring` against `manifest`: reads equal to `needs`, writes to `produces`.
pub fn check(manifest: &Manifest, wiring: &Wiring) -> Result<()> {
    let name = &manifest.name;
    let differ = |declared: &[String], code: &[&str], key: &str, what: &str| -> Result<()> {
        if let Some(d) = code.iter().find(|d| !declared.iter().any(|m| m == *d)) {
            return Err(Error::invalid(format!(
                "sm function \"{name}\": its code {what} \"{d}\", which its manifest's `{key}` does not list ({key} = {declared:?})"
            )));
        }
        if let Some(d) = declared.iter().find(|m| !code.contains(&m.as_str())) {
            return Err(Error::invalid(format!(
                "sm function \"{name}\": its manifest's `{key}` lists \"{d}\", which its code never {what} (it {what} {code:?})"
            )));
        }
        Ok(())
    };
    differ(&manifest.needs, wiring.reads, "needs", "reads")?;
    differ(&manifest.produces, wiring.writes, "produces", "publishes")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::Catalogue;

    fn shipped() -> Catalogue {
        Catalogue::load_dir(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sm_functions")).unwrap()
    }

    #[test]
    fn every_shipped_manifest_matches_its_code() {
        let catalogue = shipped();
        for manifest in catalogue.functions.values() {
            let wiring = crate::sm::wiring_of(&manifest.name).expect("every shipped function is built in");
            check(manifest, &wiring).unwrap();
        }
    }

    #[test]
    fn a_missing_input_and_an_unpublished_output_are_named() {
        let mut nd = shipped().get("nd").unwrap().clone();
        nd.needs.retain(|d| d != "laser_scan");
        let e = check(&nd, &crate::sm::wiring_of("nd").unwrap()).unwrap_err().to_string();
        assert!(e.contains("\"nd\"") && e.contains("reads \"laser_scan\"") && e.contains("needs"), "{e}");
        let mut sick = shipped().get("sick").unwrap().clone();
        sick.produces.push("pose".into());
        let e = check(&sick, &crate::sm::wiring_of("sick").unwrap()).unwrap_err().to_string();
        assert!(e.contains("\"sick\"") && e.contains("\"pose\"") && e.contains("never publishes"), "{e}");
    }

    #[test]
    fn creating_a_function_with_a_wrong_manifest_fails() {
        let mut eb = shipped().get("elastic_band").unwrap().clone();
        eb.needs.push("odo_pose".into());
        let mut env = crate::sm::FunctionEnv {
            map: std::sync::Arc::new(crate::map::Map::default()),
            robot: crate::device::RobotSpec::default(),
            devices: Default::default(),
            seed: 1,
        };
        let e = crate::sm::create(&eb, &toml::Table::new(), &mut env).err().expect("a wiring error").to_string();
        assert!(e.contains("odo_pose") && e.contains("never reads"), "{e}");
    }
}
