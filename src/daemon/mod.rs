//! The daemon side of robel: `robeld`, a long-lived systemd-style service
//! that owns the robot's executive and is controlled over a local command
//! socket (JSON lines, `docs/protocol.md`).
//!
//! - [`client`]: a connection to the socket, for `robel`, tests and tools.
//! - [`config`]: the configuration file and its checks; [`config_schema`]: its JSON Schema.
//! - [`protocol`]: request parsing, reply and error formats; [`members`]: a request's members as written.
//! - [`executive`]: the [`executive::Executive`] trait the daemon drives; [`idle`]: the daemon with no robot.
//! - [`host`]: the executive's own thread; [`events`]: the event stream to subscribers.
//! - [`server`]: the socket, connections, dispatch; [`lines`]: bounded line reading.
//! - [`security`]: peer credentials, socket mode; [`exports`]: the exports folder, the only place a request writes.
//! - [`notify`]: sd_notify and the watchdog interval; [`signals`]: SIGTERM/SIGHUP.
//! - [`logging`]: tracing output; [`service`]: start, reload, stop; [`state_lock`]: one daemon per state directory.
//!
//! It does not run a robot: the robot comes in through [`executive::attach`].

pub mod args;
pub mod client;
pub mod config;
pub mod config_schema;
pub mod events;
pub mod executive;
pub mod exports;
pub mod host;
pub mod idle;
pub mod lines;
pub mod logging;
pub mod members;
pub mod notify;
pub mod protocol;
pub mod security;
pub mod server;
pub mod service;
pub mod signals;
pub mod sim_executive;
pub mod state_lock;
