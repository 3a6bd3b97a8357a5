//! The sm-function trait and its step I/O, from the SDK
//! ([`robel_sm::SmFunction`]), so an in-process function and one built on the
//! SDK alone are the same kind of thing.

pub use robel_sm::{InputSource, MemoryIo, OutputSink, SmFunction, StepIo};
