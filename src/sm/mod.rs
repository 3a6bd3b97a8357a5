//! The sm-function implementations, one module each (a folder when the
//! function has helpers of its own: `nd/diagram.rs`, `elastic_band/band.rs`,
//! `m2d/grid.rs`, `segment_loc/lines.rs`), and the registry that creates one
//! from its manifest and a modality's parameters. `obstacle_memory` is shared
//! by ND and the elastic band.
//!
//! Each function's module holds the function's state, a pure core that turns inputs into
//! outputs (unit-tested beside it) and its [`SmFunction`] impl. Parameters
//! come from the modality file (`[parameters.<function>]`); unknown keys are
//! errors naming the function and the key.

pub mod effector;
pub mod elastic_band;
pub mod m2d;
#[cfg(test)]
mod motion_scene;
pub mod nd;
pub mod obstacle_memory;
pub mod odometry;
pub mod segment_loc;
pub mod sick;
pub mod wiring;

use std::sync::Arc;

use serde::de::DeserializeOwned;

use crate::actor::{Manifest, SmFunction};
use crate::device::{Devices, RobotSpec};
use crate::error::{Error, Result};
use crate::map::Map;

/// What a function may use when it is created: the robot's map and
/// geometry, the devices (a driver takes the one it claims), a seed for
/// any randomness.
pub struct FunctionEnv {
    pub map: Arc<Map>,
    pub robot: RobotSpec,
    pub devices: Devices,
    pub seed: u64,
}

/// Creates the sm function a manifest declares, with a modality's parameters.
pub fn create(manifest: &Manifest, params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let wiring = wiring_of(&manifest.name).ok_or_else(|| {
        Error::invalid(format!("sm function \"{}\" has no implementation in this build", manifest.name))
    })?;
    wiring::check(manifest, &wiring)?;
    match manifest.name.as_str() {
        "sick" => sick::create(params, env),
        "odometry" => odometry::create(params, env),
        "segment_loc" => segment_loc::create(params, env),
        "m2d" => m2d::create(params, env),
        "effector" => effector::create(params, env),
        nd::NAME => nd::create(params, env),
        elastic_band::NAME => elastic_band::create(params, env),
        _ => Err(Error::invalid(format!("sm function \"{}\" has no implementation in this build", manifest.name))),
    }
}

/// What a built-in function reads and writes; `None` for a name with no implementation.
pub fn wiring_of(function: &str) -> Option<wiring::Wiring> {
    Some(match function {
        "sick" => sick::WIRING,
        "odometry" => odometry::WIRING,
        "segment_loc" => segment_loc::WIRING,
        "m2d" => m2d::WIRING,
        "effector" => effector::WIRING,
        nd::NAME => nd::WIRING,
        elastic_band::NAME => elastic_band::WIRING,
        _ => return None,
    })
}

/// Parses a function's parameter table into its typed parameters
/// (`#[serde(deny_unknown_fields, default)]`); the error names the function and key.
pub fn parse_params<P: DeserializeOwned>(function: &str, params: &toml::Table) -> Result<P> {
    P::deserialize(toml::Value::Table(params.clone()))
        .map_err(|e| Error::invalid(format!("parameters of \"{function}\": {}", e.message())))
}
