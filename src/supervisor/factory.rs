//! Creating sm functions for a robot: each gets the robot's map and
//! geometry, fresh handles on the devices, a seed of its own, and its
//! modality parameters (the odometry also gets the known start pose).

use std::sync::Arc;

use crate::actor::{ActorFactory, Manifest, SmFunction};
use crate::data::Pose;
use crate::device::{Devices, RobotSpec};
use crate::error::Result;
use crate::map::Map;
use crate::sm::{self, FunctionEnv};

/// Where a function's devices come from (the simulator, or hardware).
pub trait DeviceSource {
    fn devices(&self) -> Devices;
}

impl DeviceSource for crate::sim::Simulation {
    fn devices(&self) -> Devices {
        crate::sim::Simulation::devices(self)
    }
}

pub struct RobotFactory {
    pub map: Arc<Map>,
    pub robot: RobotSpec,
    pub devices: Box<dyn DeviceSource>,
    pub seed: u64,
    /// The pose the robot starts at, known to the executive.
    pub start: Pose,
}

impl ActorFactory for RobotFactory {
    fn create(&mut self, manifest: &Manifest, parameters: &toml::Table) -> Result<Box<dyn SmFunction>> {
        let mut params = parameters.clone();
        if manifest.name == "odometry" && !params.contains_key("initial_pose_m_rad") {
            let p = self.start;
            params.insert(
                "initial_pose_m_rad".into(),
                toml::Value::Array(vec![p.x_m.into(), p.y_m.into(), p.theta_rad.into()]),
            );
        }
        let name_seed = manifest.name.bytes().fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64));
        let mut env = FunctionEnv {
            map: self.map.clone(),
            robot: self.robot,
            devices: self.devices.devices(),
            seed: self.seed ^ name_seed,
        };
        sm::create(manifest, &params, &mut env)
    }
}
