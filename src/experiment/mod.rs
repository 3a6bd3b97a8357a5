//! Experiments on the simulated robot: the paper's learning experiment
//! (section 4.2), the portability of a learned automaton, their figures.

pub mod chart;
pub mod figures;
pub mod paper;
pub mod summary;
