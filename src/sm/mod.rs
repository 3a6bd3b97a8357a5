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

/// How a built-in function is created from a modality's parameters.
type Create = fn(&toml::Table, &mut FunctionEnv) -> Result<Box<dyn SmFunction>>;

/// The built-in functions: what each one's code reads and writes, and how it is created.
fn builtin(function: &str) -> Option<(wiring::Wiring, Create)> {
    Some(match function {
        "sick" => (sick::WIRING, sick::create),
        "odometry" => (odometry::WIRING, odometry::create),
        "segment_loc" => (segment_loc::WIRING, segment_loc::create),
        "m2d" => (m2d::WIRING, m2d::create),
        "effector" => (effector::WIRING, effector::create),
        nd::NAME => (nd::WIRING, nd::create),
        elastic_band::NAME => (elastic_band::WIRING, elastic_band::create),
        _ => return None,
    })
}

/// Creates the sm function a manifest declares, with a modality's
/// parameters, once its manifest is checked against its code ([`wiring`]).
pub fn create(manifest: &Manifest, params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let (wiring, create) = builtin(&manifest.name).ok_or_else(|| {
        Error::invalid(format!("sm function \"{}\" has no implementation in this build", manifest.name))
    })?;
    wiring::check(manifest, &wiring)?;
    create(params, env)
}

/// What a built-in function reads and writes; `None` for a name with no implementation.
pub fn wiring_of(function: &str) -> Option<wiring::Wiring> {
    builtin(function).map(|(w, _)| w)
}

/// Parses a function's parameter table into its typed parameters
/// (`#[serde(deny_unknown_fields, default)]`); the error names the function and key.
pub fn parse_params<P: DeserializeOwned>(function: &str, params: &toml::Table) -> Result<P> {
    P::deserialize(toml::Value::Table(params.clone()))
        .map_err(|e| Error::invalid(format!("parameters of \"{function}\": {}", e.message())))
}
