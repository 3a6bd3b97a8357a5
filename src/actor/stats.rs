//! Per-actor run-time statistics: ticks, overruns, errors, restarts, stale
//! inputs, step time and start
//! jitter percentiles. Samples are kept in a bounded ring so memory does not
//! grow with run time; percentiles are computed on demand by
//! [`crate::stats::quantile`] over the exact samples (at 32 Ki samples a ring
//! is small and exact, where a histogram would round).

use serde::Serialize;

const RING: usize = 1 << 15;

/// A bounded ring of duration samples in nanoseconds.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    ring: Vec<u64>,
    next: usize,
}

impl Samples {
    pub fn record(&mut self, ns: u64) {
        if self.ring.len() < RING {
            self.ring.push(ns);
        } else {
            self.ring[self.next] = ns;
            self.next = (self.next + 1) % RING;
        }
    }

    /// The `q`-quantile (0..=1) of the recorded samples, nanoseconds.
    pub fn quantile(&self, q: f64) -> u64 {
        crate::stats::quantile(&mut self.ring.clone(), q).unwrap_or(0)
    }

    pub fn len(&self) -> usize {
        self.ring.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }
}

/// What the runtime records for one actor.
#[derive(Debug, Clone, Default)]
pub struct ActorStats {
    pub ticks: u64,
    /// Steps that took longer than the actor's period.
    pub overruns: u64,
    pub errors: u64,
    /// Restarts after failures (by the restart policy).
    pub restarts: u64,
    /// Times an input went stale.
    pub stale_inputs: u64,
    pub step_ns: Samples,
    /// How late each cyclic step started after its deadline.
    pub start_jitter_ns: Samples,
}

/// A serializable summary of [`ActorStats`].
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ActorReport {
    pub name: String,
    pub running: bool,
    pub frequency_hz: Option<f64>,
    pub ticks: u64,
    pub overruns: u64,
    pub errors: u64,
    pub restarts: u64,
    pub stale_inputs: u64,
    pub step_p50_us: f64,
    pub step_p99_us: f64,
    pub start_jitter_p99_us: f64,
}

impl ActorStats {
    pub fn report(&self, name: &str, running: bool, frequency_hz: Option<f64>) -> ActorReport {
        ActorReport {
            name: name.to_string(),
            running,
            frequency_hz,
            ticks: self.ticks,
            overruns: self.overruns,
            errors: self.errors,
            restarts: self.restarts,
            stale_inputs: self.stale_inputs,
            step_p50_us: self.step_ns.quantile(0.5) as f64 / 1e3,
            step_p99_us: self.step_ns.quantile(0.99) as f64 / 1e3,
            start_jitter_p99_us: self.start_jitter_ns.quantile(0.99) as f64 / 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_set() {
        let mut s = Samples::default();
        for i in 1..=100 {
            s.record(i);
        }
        assert_eq!(s.quantile(0.5), 51);
        assert_eq!(s.quantile(0.99), 99);
        assert_eq!(s.quantile(1.0), 100);
    }

    #[test]
    fn the_ring_is_bounded() {
        let mut s = Samples::default();
        for i in 0..(RING as u64 + 10) {
            s.record(i);
        }
        assert_eq!(s.len(), RING);
    }
}
