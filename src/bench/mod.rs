//! Benchmarks behind `robel bench` (and `cargo bench`): each measures the
//! product's path beside a baseline in the same run, and reports numbers;
//! none asserts a timing. Their percentiles are [`crate::stats`]'s.

pub mod bus_hop;
pub mod device_latency;
pub mod htn;
pub mod mdp;
pub mod process_hop;
pub mod realtime;
pub mod ros2_latency;
pub mod route_distance;
pub mod synth;
pub mod virtual_speed;
