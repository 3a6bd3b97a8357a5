//! A modality: one consistent wiring of sm functions for a task, as a
//! producer for each datum plus per-function parameters. Handwritten and
//! synthesized modalities share the same file format (`docs/modality.md`).
//! This module loads, validates, saves and diffs them.

mod diff;
mod file;

pub use diff::{diff, ModalityDiff};
pub use file::{Modality, ModalitySet};
