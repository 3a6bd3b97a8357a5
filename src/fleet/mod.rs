//! Fleet learning over zenoh: robots share the transitions they learn, as
//! they happen and without a central server, and each decides on the merged
//! Σ (its own statistics plus every peer's). Owns the shared entry
//! ([`FleetEntry`]), the per-robot logs in the state directory
//! ([`FleetLogs`]), the checks on what peers send ([`Intake`]), the merged Σ
//! ([`FleetSigma`]), the zenoh node ([`FleetNode`]) and `[fleet]`
//! ([`FleetConfig`]). Imports `control` (Σ, the journal) only; docs/fleet.md
//! describes the keys, the delivery guarantees and deployment.

mod config;
mod entry;
mod intake;
mod log;
mod node;
mod sigma;

pub use config::{FleetConfig, FleetMode};
pub use entry::{check_name, FleetEntry, MAX_KEY_BYTES};
pub use intake::{FleetEvent, FleetStatus, Intake, PeerStatus, Sink};
pub use log::{FleetLogs, SourceLog};
pub use node::{FleetNode, CATCH_UP_LIMIT};
pub use sigma::FleetSigma;

/// The fleet's directory inside the state directory.
pub const FLEET_DIR: &str = "fleet";
