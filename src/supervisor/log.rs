//! What a navigation leaves behind for scoring and plots: trajectories,
//! the planned path, switches and failures, and a hash of the trajectory.

use serde::Serialize;

use crate::data::Pose;
use crate::sim::plot::PlotData;

/// Something that happened during the navigation: `t_s` seconds after its
/// start, at (`x_m`, `y_m`) (null when the robot had no estimate yet).
#[derive(Debug, Clone, Serialize, PartialEq, schemars::JsonSchema)]
#[schemars(title = "robel.NavEvent")]
pub struct NavEvent {
    pub t_s: f64,
    #[schemars(with = "Option<f64>")]
    pub x_m: f64,
    #[schemars(with = "Option<f64>")]
    pub y_m: f64,
    /// `switch`, `failure`, `recovery`, `reached`.
    pub kind: String,
    pub detail: String,
}

/// The record of one navigation.
#[derive(Debug, Clone, Default)]
pub struct NavLog {
    pub truth: Vec<[f64; 2]>,
    pub estimate: Vec<[f64; 2]>,
    pub planned: Vec<[f64; 2]>,
    pub events: Vec<NavEvent>,
    pub distance_m: f64,
    hash: u64,
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

impl NavLog {
    pub fn new() -> Self {
        Self { hash: FNV_OFFSET, ..Default::default() }
    }

    /// The plot of this navigation from `start` to `goal`, titled `title`.
    pub fn plot_data(&self, title: String, start: Pose, goal: [f64; 2]) -> PlotData {
        PlotData {
            title,
            trajectory_true: self.truth.clone(),
            trajectory_est: self.estimate.clone(),
            planned: self.planned.clone(),
            events: self.events.iter().map(|e| (e.x_m, e.y_m, format!("{} {}", e.kind, e.detail))).collect(),
            start: Some([start.x_m, start.y_m]),
            goal: Some(goal),
        }
    }

    /// Records the true and estimated pose at a control step.
    pub fn record(&mut self, truth: [f64; 3], estimate: Option<[f64; 2]>) {
        if let Some(last) = self.truth.last() {
            self.distance_m += (truth[0] - last[0]).hypot(truth[1] - last[1]);
        }
        self.truth.push([truth[0], truth[1]]);
        if let Some(e) = estimate {
            self.estimate.push(e);
        }
        for v in truth {
            self.mix(v.to_bits());
        }
    }

    pub fn event(&mut self, t_s: f64, at: [f64; 2], kind: &str, detail: impl Into<String>) {
        let detail = detail.into();
        for b in kind.bytes().chain(detail.bytes()) {
            self.mix(b as u64);
        }
        self.events.push(NavEvent { t_s, x_m: at[0], y_m: at[1], kind: kind.into(), detail });
    }

    fn mix(&mut self, v: u64) {
        for byte in v.to_le_bytes() {
            self.hash ^= byte as u64;
            self.hash = self.hash.wrapping_mul(FNV_PRIME);
        }
    }

    /// FNV-1a over every recorded true pose (exact bits) and event: equal
    /// exactly when two runs followed the same trajectory.
    pub fn trajectory_hash(&self) -> String {
        format!("{:016x}", self.hash)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_tells_trajectories_apart_and_distance_adds_up() {
        let (mut a, mut b) = (NavLog::new(), NavLog::new());
        for l in [&mut a, &mut b] {
            l.record([0.0, 0.0, 0.0], None);
            l.record([3.0, 4.0, 0.0], None);
        }
        assert_eq!(a.trajectory_hash(), b.trajectory_hash());
        assert_eq!(a.distance_m, 5.0);
        b.record([3.0, 4.0, 1e-12], None);
        assert_ne!(a.trajectory_hash(), b.trajectory_hash());
    }
}
