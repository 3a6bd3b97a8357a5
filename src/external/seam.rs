//! What every external device's seam shares: counting what a driver sent
//! (taken, refused and why), and watching for a driver gone silent, on the
//! robot's clock.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::Serialize;

/// The counts of one device's seam, shared between the device (which
/// counts) and the robot's status (which reports).
#[derive(Debug, Default)]
pub struct SeamStats {
    taken: AtomicU64,
    refused: AtomicU64,
    last_refusal: Mutex<Option<String>>,
}

/// A copy of a seam's counts.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SeamReport {
    /// Samples forwarded to the driver function.
    pub taken: u64,
    /// Samples refused at the seam (never forwarded).
    pub refused: u64,
    /// Why the last refused sample was refused.
    pub last_refusal: Option<String>,
}

impl SeamStats {
    pub fn shared() -> Arc<SeamStats> {
        Arc::new(SeamStats::default())
    }

    pub fn take(&self) {
        self.taken.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts a refused sample; the first refusal of a run and every
    /// hundredth after it are logged, so a babbling driver cannot flood the log.
    pub fn refuse(&self, service: &str, why: String) {
        let n = self.refused.fetch_add(1, Ordering::Relaxed);
        if n.is_multiple_of(100) {
            tracing::warn!(service, refused = n + 1, "refused a device sample: {why}");
        }
        *self.last_refusal.lock().unwrap_or_else(|p| p.into_inner()) = Some(why);
    }

    pub fn report(&self) -> SeamReport {
        SeamReport {
            taken: self.taken.load(Ordering::Relaxed),
            refused: self.refused.load(Ordering::Relaxed),
            last_refusal: self.last_refusal.lock().unwrap_or_else(|p| p.into_inner()).clone(),
        }
    }
}

/// The seams of a robot's external devices, by device name.
#[derive(Debug, Clone, Default)]
pub struct DeviceSeams {
    pub laser: Arc<SeamStats>,
    pub encoders: Arc<SeamStats>,
    pub bumper: Arc<SeamStats>,
}

impl DeviceSeams {
    /// Each device's counts: `{"laser": {...}, "encoders": {...}, "bumper": {...}}`.
    pub fn report(&self) -> std::collections::BTreeMap<&'static str, SeamReport> {
        [("laser", &self.laser), ("encoders", &self.encoders), ("bumper", &self.bumper)]
            .into_iter()
            .map(|(name, s)| (name, s.report()))
            .collect()
    }
}

/// Watches a device's silence on the caller's clock: silent since the last
/// sample, or since the first read when none came yet.
#[derive(Debug, Clone)]
pub struct SilenceWatch {
    timeout_ns: u64,
    last_heard_ns: Option<u64>,
    first_read_ns: Option<u64>,
    silent: bool,
}

impl SilenceWatch {
    pub fn new(timeout: Duration) -> SilenceWatch {
        SilenceWatch { timeout_ns: timeout.as_nanos() as u64, last_heard_ns: None, first_read_ns: None, silent: false }
    }

    /// A sample arrived at `now_ns`; true when the device had been silent
    /// (it came back).
    pub fn heard(&mut self, now_ns: u64) -> bool {
        self.first_read_ns.get_or_insert(now_ns);
        self.last_heard_ns = Some(now_ns);
        std::mem::replace(&mut self.silent, false)
    }

    /// Whether any sample arrived yet.
    pub fn ever_heard(&self) -> bool {
        self.last_heard_ns.is_some()
    }

    /// No sample at `now_ns`: why the device counts as missing when it has
    /// been silent for longer than the timeout, else `None`.
    pub fn quiet(&mut self, now_ns: u64, service: &str, what: &str) -> Option<String> {
        self.first_read_ns.get_or_insert(now_ns);
        let since = self.last_heard_ns.or(self.first_read_ns).unwrap_or(now_ns);
        let silent_ns = now_ns.saturating_sub(since);
        if silent_ns <= self.timeout_ns {
            return None;
        }
        self.silent = true;
        Some(format!(
            "no {what} on \"{service}\" for {:.2} s (timeout {:.2} s){}: is the driver running?",
            silent_ns as f64 * 1e-9,
            self.timeout_ns as f64 * 1e-9,
            if self.last_heard_ns.is_none() { ", none since it was opened" } else { "" }
        ))
    }
}

/// Refuses a sample whose stamp is not after the previous one's (a
/// driver's clock going backwards, or a repeated sample).
pub fn check_stamp(previous_ns: Option<u64>, stamp_ns: u64) -> Result<(), String> {
    match previous_ns {
        Some(p) if stamp_ns < p => Err(format!("field 'stamp_ns': time went backwards, {stamp_ns} after {p}")),
        Some(p) if stamp_ns == p => Err(format!("field 'stamp_ns': the same stamp {stamp_ns} twice")),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silence_is_counted_from_the_last_sample_and_ends_when_one_comes() {
        let mut w = SilenceWatch::new(Duration::from_millis(500));
        assert!(w.quiet(0, "s", "scan").is_none());
        let why = w.quiet(600_000_000, "robel/r/device/laser", "scan").unwrap();
        assert!(why.contains("0.60 s") && why.contains("none since it was opened"), "{why}");
        assert!(w.heard(700_000_000), "it came back");
        assert!(!w.heard(710_000_000));
        assert!(w.quiet(1_100_000_000, "s", "scan").is_none());
        assert!(w.quiet(1_300_000_000, "s", "scan").unwrap().contains("0.59 s"));
    }

    #[test]
    fn stamps_must_move_forward() {
        assert!(check_stamp(None, 0).is_ok() && check_stamp(Some(5), 6).is_ok());
        assert!(check_stamp(Some(5), 4).unwrap_err().contains("backwards"));
        assert!(check_stamp(Some(5), 5).unwrap_err().contains("twice"));
    }

    #[test]
    fn refusals_are_counted_with_the_last_reason() {
        let s = SeamStats::default();
        s.take();
        s.refuse("svc", "a".into());
        s.refuse("svc", "b".into());
        assert_eq!(s.report(), SeamReport { taken: 1, refused: 2, last_refusal: Some("b".into()) });
    }
}
