//! Experiments on the simulated robot: the paper's learning experiment
//! (section 4.2), the portability of a learned automaton, paired
//! comparisons of modality choosers on planned navigations, a fleet learning
//! together over zenoh, their figures.

pub mod chart;
pub mod compare;
pub mod compare_figures;
pub mod figures;
pub mod fleet;
pub mod navigations;
pub mod paper;
pub mod progress;
mod random_switching;
mod recovery_budget;
pub mod summary;

pub use random_switching::RandomSwitching;
pub use recovery_budget::RecoveryBudget;
