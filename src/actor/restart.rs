//! What the runtime does when an actor's step fails (returns an error or
//! panics): a [`RestartPolicy`] says whether the actor is restarted and
//! after how long. The delay before the k-th restart (k = 0, 1, ...) is
//! `backoff_initial_ms · 2^k`, capped at `backoff_max_ms`; after
//! `max_restarts` restarts, or at once with [`Restart::Never`], the actor
//! fails for good and its modality fails.
//!
//! ```
//! use robel::actor::{Restart, RestartPolicy};
//! let p = RestartPolicy { restart: Restart::OnFailure, max_restarts: 3, backoff_initial_ms: 100, backoff_max_ms: 250 };
//! assert_eq!(p.delay_ns(0), Some(100_000_000));
//! assert_eq!(p.delay_ns(1), Some(200_000_000));
//! assert_eq!(p.delay_ns(2), Some(250_000_000));
//! assert_eq!(p.delay_ns(3), None);
//! ```
//!
//! This module only computes; the graph stops, re-creates and starts actors.

use serde::{Deserialize, Serialize};

/// Whether a failed actor is restarted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// A failure fails the actor's modality at once.
    Never,
    /// The actor is re-created and started again, up to `max_restarts` times.
    #[default]
    OnFailure,
}

/// One actor's restart policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RestartPolicy {
    pub restart: Restart,
    /// Restarts allowed from one start of the actor by the supervisor.
    pub max_restarts: u32,
    /// Delay before the first restart, milliseconds of clock time.
    pub backoff_initial_ms: u64,
    /// Cap of the doubling delay, milliseconds.
    pub backoff_max_ms: u64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy { restart: Restart::OnFailure, max_restarts: 3, backoff_initial_ms: 100, backoff_max_ms: 2000 }
    }
}

impl RestartPolicy {
    /// A policy that never restarts.
    pub fn never() -> Self {
        RestartPolicy { restart: Restart::Never, ..Default::default() }
    }

    /// The delay before restart number `done` + 1, given that `done`
    /// restarts already happened; `None` when no restart is allowed.
    pub fn delay_ns(&self, done: u32) -> Option<u64> {
        if self.restart == Restart::Never || done >= self.max_restarts {
            return None;
        }
        let initial = self.backoff_initial_ms.saturating_mul(1_000_000);
        let factor = 1u64.checked_shl(done).unwrap_or(u64::MAX);
        Some(initial.saturating_mul(factor).min(self.backoff_max_ms.saturating_mul(1_000_000)))
    }

    /// Checks the bounds; the message names the key under `key_prefix`.
    pub fn check(&self, key_prefix: &str) -> std::result::Result<(), String> {
        if self.max_restarts > 1000 {
            return Err(format!("key '{key_prefix}max_restarts': expected 0 to 1000, found {}", self.max_restarts));
        }
        if self.backoff_max_ms > 3_600_000 {
            return Err(format!(
                "key '{key_prefix}backoff_max_ms': expected at most 3600000 (an hour), found {}",
                self.backoff_max_ms
            ));
        }
        if self.backoff_initial_ms > self.backoff_max_ms {
            return Err(format!(
                "key '{key_prefix}backoff_initial_ms': {} exceeds backoff_max_ms = {}",
                self.backoff_initial_ms, self.backoff_max_ms
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_delay_doubles_up_to_the_cap_and_stops_at_the_budget() {
        let p = RestartPolicy {
            restart: Restart::OnFailure,
            max_restarts: 6,
            backoff_initial_ms: 100,
            backoff_max_ms: 2000,
        };
        let delays: Vec<Option<u64>> = (0..7).map(|k| p.delay_ns(k)).collect();
        assert_eq!(
            delays,
            [Some(100 * MS), Some(200 * MS), Some(400 * MS), Some(800 * MS), Some(1600 * MS), Some(2000 * MS), None]
        );
    }

    #[test]
    fn never_and_a_zero_budget_give_no_restart() {
        assert_eq!(RestartPolicy::never().delay_ns(0), None);
        let p = RestartPolicy { max_restarts: 0, ..Default::default() };
        assert_eq!(p.delay_ns(0), None);
    }

    #[test]
    fn huge_attempt_counts_saturate_at_the_cap() {
        let p = RestartPolicy { max_restarts: 1000, backoff_initial_ms: 1, backoff_max_ms: 5, ..Default::default() };
        assert_eq!(p.delay_ns(999), Some(5 * MS));
        let zero = RestartPolicy { backoff_initial_ms: 0, backoff_max_ms: 0, ..Default::default() };
        assert_eq!(zero.delay_ns(2), Some(0));
    }

    #[test]
    fn bad_bounds_name_the_key() {
        let p = RestartPolicy { backoff_initial_ms: 300, backoff_max_ms: 200, ..Default::default() };
        let e = p.check("faults.").unwrap_err();
        assert!(e.contains("faults.backoff_initial_ms"), "{e}");
        let p = RestartPolicy { max_restarts: 5000, ..Default::default() };
        assert!(p.check("faults.actors.nd.").unwrap_err().contains("faults.actors.nd.max_restarts"));
    }
}
