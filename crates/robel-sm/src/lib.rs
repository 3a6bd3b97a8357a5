//! The robel SDK: what a device driver or an external sm function needs to
//! take part in a robel executive, and nothing more (no geometry, planner
//! or async runtime):
//!
//! - [`data`]: the `#[repr(C)]` messages, their iceoryx2 type names
//!   (`robel::LaserScan`, ...) and datum names;
//! - [`bus`]: the services `robel/<instance>/<datum>`, their quality of
//!   service, typed publishers and subscribers with wake-up events;
//! - [`SmFunction`] and [`StepIo`]: the lifecycle of an sm function and how
//!   a step reads its inputs and publishes its outputs;
//! - [`process`]: running an sm function as a process actor of the
//!   executive (`process::run(MyFunction)`), and the step protocol.
//!
//! The wire layout of every message is in docs/devices.md of the robel
//! repository, for authors in C, C++ or Python.

pub mod bus;
pub mod data;
mod error;
mod function;
pub mod process;

pub use error::{Error, Result};
pub use function::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
