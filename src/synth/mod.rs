//! Modality synthesis: manifests + task -> planner problem -> modalities.
