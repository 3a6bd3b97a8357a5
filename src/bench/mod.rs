//! Benchmarks behind `robel bench` (and `cargo bench`): each measures the
//! product's path beside a baseline in the same run, and reports numbers;
//! none asserts a timing.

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

/// p50 and p99 of nanosecond samples, in microseconds.
pub fn percentiles_us(samples: &mut [u64]) -> (f64, f64) {
    if samples.is_empty() {
        return (0.0, 0.0);
    }
    samples.sort_unstable();
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    (at(0.5), at(0.99))
}
