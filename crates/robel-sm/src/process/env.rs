//! What the executive tells a process actor it spawns, through environment
//! variables (so a program in any language can read it):
//!
//! | variable | meaning |
//! |---|---|
//! | `ROBEL_INSTANCE` | the bus instance: services are `robel/<instance>/<datum>` |
//! | `ROBEL_PREFIX` | the iceoryx2 prefix (`Config::global.prefix`) |
//! | `ROBEL_FUNCTION` | the sm function's name (its manifest's `name`) |
//! | `ROBEL_GENERATION` | the spawn count, echoed in every reply ([`super::protocol`]) |
//! | `ROBEL_NEEDS`, `ROBEL_PRODUCES` | the manifest's data, comma-separated, in order |
//! | `ROBEL_PARAMETERS` | the modality's parameters of the function, as a TOML table |
//! | `ROBEL_DEVICES` | the devices it claims (the manifest's `resources.devices`), comma-separated |
//! | `ROBEL_WORLD` | the world file whose map and robot the function may use (may be empty) |
//! | `ROBEL_SEED` | a seed for the function's randomness |

use crate::error::{Error, Result};

pub const INSTANCE: &str = "ROBEL_INSTANCE";
pub const PREFIX: &str = "ROBEL_PREFIX";
pub const FUNCTION: &str = "ROBEL_FUNCTION";
pub const GENERATION: &str = "ROBEL_GENERATION";
pub const NEEDS: &str = "ROBEL_NEEDS";
pub const PRODUCES: &str = "ROBEL_PRODUCES";
pub const PARAMETERS: &str = "ROBEL_PARAMETERS";
pub const DEVICES: &str = "ROBEL_DEVICES";
pub const WORLD: &str = "ROBEL_WORLD";
pub const SEED: &str = "ROBEL_SEED";

/// A process actor's view of what the executive told it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProcessEnv {
    pub instance: String,
    pub prefix: String,
    pub function: String,
    pub generation: u64,
    pub needs: Vec<String>,
    pub produces: Vec<String>,
    /// TOML text of the parameter table (empty: no parameters).
    pub parameters: String,
    /// The devices it claims, read and driven on their device services.
    pub devices: Vec<String>,
    pub world: Option<std::path::PathBuf>,
    pub seed: u64,
}

impl ProcessEnv {
    /// Reads the variables of this process; the error names the missing or bad one.
    pub fn from_env() -> Result<ProcessEnv> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Reads the variables through `lookup` (for tests).
    pub fn from_lookup(lookup: impl Fn(&str) -> Option<String>) -> Result<ProcessEnv> {
        let required = |k: &str| {
            lookup(k).filter(|v| !v.is_empty()).ok_or_else(|| {
                Error::invalid(format!(
                    "environment variable {k} is not set: a process actor is started by the robel executive \
                     (a manifest's `exec`), which sets it"
                ))
            })
        };
        let number = |k: &str, default: Option<u64>| -> Result<u64> {
            match (lookup(k).filter(|v| !v.is_empty()), default) {
                (Some(v), _) => v.parse().map_err(|_| {
                    Error::invalid(format!("environment variable {k}: expected an integer, found \"{v}\""))
                }),
                (None, Some(d)) => Ok(d),
                (None, None) => required(k).map(|_| 0),
            }
        };
        let list = |k: &str| -> Vec<String> {
            lookup(k)
                .unwrap_or_default()
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect()
        };
        Ok(ProcessEnv {
            instance: required(INSTANCE)?,
            prefix: required(PREFIX)?,
            function: required(FUNCTION)?,
            generation: number(GENERATION, None)?,
            needs: list(NEEDS),
            produces: list(PRODUCES),
            parameters: lookup(PARAMETERS).unwrap_or_default(),
            devices: list(DEVICES),
            world: lookup(WORLD).filter(|w| !w.is_empty()).map(std::path::PathBuf::from),
            seed: number(SEED, Some(0))?,
        })
    }

    /// The variables to set for a process with this view.
    pub fn to_vars(&self) -> Vec<(&'static str, String)> {
        vec![
            (INSTANCE, self.instance.clone()),
            (PREFIX, self.prefix.clone()),
            (FUNCTION, self.function.clone()),
            (GENERATION, self.generation.to_string()),
            (NEEDS, self.needs.join(",")),
            (PRODUCES, self.produces.join(",")),
            (PARAMETERS, self.parameters.clone()),
            (DEVICES, self.devices.join(",")),
            (WORLD, self.world.as_ref().map(|w| w.display().to_string()).unwrap_or_default()),
            (SEED, self.seed.to_string()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_the_variables_and_names_a_missing_one() {
        let env = ProcessEnv {
            instance: "r1".into(),
            prefix: "robel_r1_".into(),
            function: "nd".into(),
            generation: 3,
            needs: vec!["laser_scan".into(), "pose".into()],
            produces: vec!["speed_ref".into()],
            parameters: "max_v_mps = 0.5\n".into(),
            devices: vec![],
            world: Some("/w/hall.toml".into()),
            seed: 42,
        };
        let vars: std::collections::BTreeMap<_, _> = env.to_vars().into_iter().collect();
        let back = ProcessEnv::from_lookup(|k| vars.get(k).cloned()).unwrap();
        assert_eq!(back, env);
        let e = ProcessEnv::from_lookup(|k| if k == FUNCTION { None } else { vars.get(k).cloned() }).unwrap_err();
        assert!(e.to_string().contains("ROBEL_FUNCTION"), "{e}");
        let e = ProcessEnv::from_lookup(|k| if k == SEED { Some("x".into()) } else { vars.get(k).cloned() });
        assert!(e.unwrap_err().to_string().contains("ROBEL_SEED"));
    }
}
