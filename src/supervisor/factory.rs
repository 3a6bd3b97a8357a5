//! Creating sm functions for a robot: each gets the robot's map and
//! geometry, fresh handles on the devices, a seed of its own, and its
//! modality parameters (the odometry also gets the known start pose). A
//! function whose manifest has `exec` becomes a process actor
//! ([`ProcessFunction`]) told the same things through its environment,
//! with the devices it claims served on their device services.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use robel_sm::process::ProcessEnv;

use crate::actor::process::{DeviceBridge, Pacing, ProcessFunction, ProcessSpec, ProcessTimeouts};
use crate::actor::{ActorFactory, Manifest, SmFunction};
use crate::bus::Bus;
use crate::data::Pose;
use crate::device::{Devices, RobotSpec};
use crate::error::{Error, Result};
use crate::map::Map;
use crate::sm::{self, FunctionEnv};

/// Where a function's devices come from (the simulator, or hardware).
pub trait DeviceSource {
    fn devices(&self) -> Devices;
    /// Whether `device` (a manifest's `resources.devices` name) is served on
    /// its device service by another process (a base's driver), so a process
    /// driver reads it there and the executive must not serve it too.
    fn served_externally(&self, _device: &str) -> bool {
        false
    }
}

impl DeviceSource for crate::sim::Simulation {
    fn devices(&self) -> Devices {
        crate::sim::Simulation::devices(self)
    }
}

/// What process actors of a robot are told and how they are paced.
pub struct ProcessContext {
    /// A bus node of the robot's instance, for the step protocol's ports.
    pub bus: Bus,
    pub prefix: String,
    /// The world file whose map and robot the functions use.
    pub world: PathBuf,
    pub pacing: Pacing,
}

pub struct RobotFactory {
    pub map: Arc<Map>,
    pub robot: RobotSpec,
    pub devices: Box<dyn DeviceSource>,
    pub seed: u64,
    /// The pose the robot starts at, known to the executive.
    pub start: Pose,
    pub processes: ProcessContext,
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
        match &manifest.exec {
            None => sm::create(manifest, &params, &mut env),
            Some(exec) => self.create_process(manifest, exec, &params, env),
        }
    }
}

impl RobotFactory {
    fn create_process(
        &self,
        manifest: &Manifest,
        exec: &[String],
        params: &toml::Table,
        mut env: FunctionEnv,
    ) -> Result<Box<dyn SmFunction>> {
        let ctx = &self.processes;
        let devices = self.bridge(manifest, &mut env.devices)?;
        let parameters =
            toml::to_string(params).map_err(|e| Error::invalid(format!("parameters of \"{}\": {e}", manifest.name)))?;
        let settings = manifest.process.unwrap_or_default();
        let spec = ProcessSpec {
            manifest: manifest.file(),
            exec: exec.to_vec(),
            dir: manifest.dir.clone(),
            env: ProcessEnv {
                instance: ctx.bus.instance().to_string(),
                prefix: ctx.prefix.clone(),
                function: manifest.name.clone(),
                generation: 0,
                needs: manifest.needs.clone(),
                produces: manifest.produces.clone(),
                parameters,
                devices: manifest.resources.devices.clone(),
                world: Some(ctx.world.clone()),
                seed: env.seed,
            },
            timeouts: ProcessTimeouts {
                ready: Duration::from_millis(settings.ready_timeout_ms),
                reply: Duration::from_millis(settings.reply_timeout_ms),
                stop_grace: Duration::from_millis(settings.stop_grace_ms),
            },
            pacing: ctx.pacing,
            exit_on_stop: settings.on_stop == crate::actor::OnStop::Exit,
        };
        Ok(Box::new(ProcessFunction::new(&ctx.bus, spec, devices)?))
    }

    /// The devices a process driver claims, served on their device services
    /// (unless a base's driver serves them already).
    fn bridge(&self, manifest: &Manifest, devices: &mut Devices) -> Result<DeviceBridge> {
        let bus = &self.processes.bus;
        let mut bridge = DeviceBridge::none();
        let missing = |d: &str| {
            Error::actor(&manifest.name, format!("device \"{d}\" is not available (absent or already claimed)"))
        };
        for d in &manifest.resources.devices {
            if self.devices.served_externally(d) {
                continue;
            }
            bridge = match d.as_str() {
                "laser" => bridge.with_laser(bus, devices.laser.take().ok_or_else(|| missing(d))?)?,
                "wheel_encoders" => bridge.with_encoders(bus, devices.encoders.take().ok_or_else(|| missing(d))?)?,
                "motors" => bridge.with_motors(bus, devices.motors.take().ok_or_else(|| missing(d))?)?,
                _ => bridge,
            };
        }
        Ok(bridge)
    }
}
