//! The simulated world: parry2d geometry, differential-drive kinematics,
//! simulated devices.
//!
//! A [`World`] is read from a TOML world file (docs/world.md): the robot's
//! [`Map`](crate::map::Map) plus obstacles and people the map does not
//! contain. A [`Simulation`] moves one robot in it on the caller's clock
//! (fixed 10 ms sub-steps) and offers the devices the driver sm functions
//! use ([`Simulation::devices`]); [`WorldActor`] publishes the bumper and
//! the ground truth. [`plot`] draws a world and a run as SVG; [`base`] runs
//! a simulation as a robot base serving device services (`robel sim serve`).
//!
//! ```
//! use robel::data::Pose;
//! use robel::sim::{Simulation, World};
//! let world = World::load(std::path::Path::new("config/worlds/open_hall.toml")).unwrap();
//! let sim = Simulation::new(world, Pose::new(5.0, 15.0, 0.0), 7);
//! let mut devices = sim.devices();
//! devices.motors.as_mut().unwrap().command(0, 0.5, 0.0);
//! sim.step(2_000_000_000);
//! assert!(sim.ground_truth().pose.x_m > 5.5);
//! let scan = devices.laser.as_mut().unwrap().read_scan(2_000_000_000).unwrap();
//! assert!(scan.valid_beams > 0);
//! ```
//!
//! This module does not decide anything for the robot: no sm function reads
//! the ground truth or the unmapped obstacles.

pub mod base;
mod devices;
pub mod draw;
mod encoders;
mod kinematics;
mod laser;
mod person;
pub mod plot;
mod scene;
mod shape;
mod simulation;
mod world;
mod world_actor;
mod world_file;

pub use devices::{SimEncoders, SimLaser, SimMotors};
pub use encoders::{EncoderSpec, Encoders};
pub use kinematics::{wrap_angle, DiffDrive};
pub use laser::{ray_disc, scan, Disc, LaserSpec, NO_RETURN_MARGIN_M};
pub use person::{PersonSpec, Walker, YIELD_GAP_M};
pub use scene::Scene;
pub use shape::{polygon_area, polygon_centroid, polygon_contains, Shape, CIRCLE_SIDES};
pub use simulation::{Simulation, CONTACT_RELEASE_M, SUBSTEP_NS};
pub use world::{Obstacle, World, FREE_POINT_ATTEMPTS};
pub use world_actor::WorldActor;
