//! Sm functions as actors: the trait they implement, their manifests, and
//! the runtime that ticks cyclic actors at their rate, runs synchronous ones
//! on new input and serves on-request ones, with per-actor statistics.

mod function;
mod manifest;

pub use function::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
pub use manifest::{Catalogue, Manifest, Mode, Resources, Sync};
