//! The numbers the paper reports for its experiment, computed from an
//! experiment's records, to print beside the paper's.

use serde::Serialize;

use super::paper::{policy_share, NavRecord};

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PaperSummary {
    pub seed: u64,
    /// |S| and distinct transitions at the end of phase 1 (paper: 86 / 159).
    pub phase1_states: usize,
    pub phase1_transitions: usize,
    /// Share of M1 among π's choices over phase 1's last 30 navigations.
    pub phase1_last30_m1_share: f64,
    /// Failures of M1 in phase 2 (paper: 6, in its first 9 navigations), and of M2.
    pub phase2_m1_failures: u32,
    pub phase2_m2_failures: u32,
    /// Failures of M1 in phase 2's first 9 navigations and last 14 (paper: 6 and 0).
    pub phase2_first9_m1_failures: u32,
    pub phase2_last14_m1_failures: u32,
    /// Share of M2 among π's choices in high-clutter states over phase 2's last 14 navigations.
    pub phase2_last14_high_clutter_m2_share: Option<f64>,
    /// New states and transitions in phase 3 (paper: 10 / 23).
    pub phase3_new_states: usize,
    pub phase3_new_transitions: usize,
    /// Navigations of phase 3 in which every choice of π was M1 (paper: 30 of its first 38, then 21 in a row).
    pub phase3_all_m1_navigations: usize,
    pub phase3_navigations: usize,
    pub phase3_m1_share: f64,
    pub reached: usize,
    pub navigations: usize,
}

fn last_of(records: &[NavRecord], phase: usize) -> Option<&NavRecord> {
    records.iter().rfind(|r| r.phase == phase)
}

/// The last `k` records of a phase.
fn last<'a>(rs: &[&'a NavRecord], k: usize) -> Vec<&'a NavRecord> {
    rs[rs.len().saturating_sub(k)..].to_vec()
}

fn share(records: &[&NavRecord], pick: impl Fn(&NavRecord) -> (u32, u32)) -> Option<f64> {
    let (num, den) = records.iter().fold((0, 0), |(a, b), r| {
        let (x, y) = pick(r);
        (a + x, b + y)
    });
    (den > 0).then(|| num as f64 / den as f64)
}

pub fn summarize(seed: u64, records: &[NavRecord]) -> PaperSummary {
    let phase = |p: usize| records.iter().filter(|r| r.phase == p).collect::<Vec<_>>();
    let (p1, p2, p3) = (phase(1), phase(2), phase(3));
    let end1 = last_of(records, 1);
    let end2 = last_of(records, 2);
    let end3 = last_of(records, 3);
    let m1 = |r: &NavRecord| (*r.policy_choices.get("M1").unwrap_or(&0), r.policy_choices.values().sum());
    let fail =
        |rs: &[&NavRecord], m: &str| rs.iter().map(|r| *r.failures_by_modality.get(m).unwrap_or(&0)).sum::<u32>();
    PaperSummary {
        seed,
        phase1_states: end1.map_or(0, |r| r.states),
        phase1_transitions: end1.map_or(0, |r| r.transitions),
        phase1_last30_m1_share: share(&last(&p1, 30), m1).unwrap_or(0.0),
        phase2_m1_failures: fail(&p2, "M1"),
        phase2_m2_failures: fail(&p2, "M2"),
        phase2_first9_m1_failures: fail(&p2[..p2.len().min(9)], "M1"),
        phase2_last14_m1_failures: fail(&last(&p2, 14), "M1"),
        phase2_last14_high_clutter_m2_share: share(&last(&p2, 14), |r| {
            (*r.policy_choices_high_clutter.get("M2").unwrap_or(&0), r.policy_choices_high_clutter.values().sum())
        }),
        phase3_new_states: match (end2, end3) {
            (Some(a), Some(b)) => b.states - a.states,
            _ => 0,
        },
        phase3_new_transitions: match (end2, end3) {
            (Some(a), Some(b)) => b.transitions - a.transitions,
            _ => 0,
        },
        phase3_all_m1_navigations: p3.iter().filter(|r| policy_share(r, "M1") == Some(1.0)).count(),
        phase3_navigations: p3.len(),
        phase3_m1_share: share(&p3, m1).unwrap_or(0.0),
        reached: records.iter().filter(|r| r.reached).count(),
        navigations: records.len(),
    }
}
