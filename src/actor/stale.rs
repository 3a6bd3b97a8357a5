//! Staleness of one actor input: how long since a sample last arrived, on
//! the executor's clock, against the input's timeout.
//!
//! A watch starts when its consumer starts or its producer (re)starts. Until
//! the first sample after that, the allowed age is `timeout + grace`, so a
//! freshly started producer has time to produce (a localizer waits for its
//! first scan and odometry); after it, the allowed age is `timeout`. A watch
//! is paused while its producer waits for a restart, and reports a stale
//! input once per episode: it is re-armed by the next sample.
//!
//! ```
//! use robel::actor::InputWatch;
//! let mut w = InputWatch::new(Some(500), 1000, 0);
//! assert_eq!(w.observe(1_400, false), None, "grace until the first sample");
//! assert_eq!(w.observe(1_600, false), Some(1_600));
//! assert_eq!(w.observe(1_700, false), None, "once per episode");
//! assert_eq!(w.observe(1_800, true), None);
//! assert_eq!(w.observe(2_400, false), Some(600));
//! ```

/// The staleness watch of one input; times in any one unit (the runtime uses ns).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputWatch {
    timeout: Option<u64>,
    grace: u64,
    since: u64,
    last_update: Option<u64>,
    reported: bool,
    paused: bool,
}

impl InputWatch {
    /// A watch with `timeout` (None: never stale) and the start-up `grace`, started at `now`.
    pub fn new(timeout: Option<u64>, grace: u64, now: u64) -> Self {
        InputWatch { timeout, grace, since: now, last_update: None, reported: false, paused: false }
    }

    pub fn timeout(&self) -> Option<u64> {
        self.timeout
    }

    /// Starts the watch afresh at `now` (consumer or producer started), with the grace.
    pub fn restart(&mut self, now: u64) {
        self.since = now;
        self.last_update = None;
        self.reported = false;
        self.paused = false;
    }

    /// Stops checking until the next [`InputWatch::restart`] (the producer is down on purpose).
    pub fn pause(&mut self) {
        self.paused = true;
    }

    /// Records whether a sample arrived at `now`; `Some(age)` when the input
    /// just became stale (age since the last sample, or since the watch began).
    pub fn observe(&mut self, now: u64, updated: bool) -> Option<u64> {
        if updated {
            self.last_update = Some(now);
            self.reported = false;
            return None;
        }
        let timeout = self.timeout?;
        if self.paused || self.reported {
            return None;
        }
        let (from, allowed) = match self.last_update {
            Some(t) => (t, timeout),
            None => (self.since, timeout.saturating_add(self.grace)),
        };
        let age = now.saturating_sub(from);
        if age > allowed {
            self.reported = true;
            Some(age)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_timeout_is_never_stale() {
        let mut w = InputWatch::new(None, 0, 0);
        assert_eq!(w.observe(u64::MAX, false), None);
    }

    #[test]
    fn a_paused_watch_is_quiet_until_restarted_with_a_new_grace() {
        let mut w = InputWatch::new(Some(100), 50, 0);
        w.observe(10, true);
        w.pause();
        assert_eq!(w.observe(1000, false), None);
        w.restart(1000);
        assert_eq!(w.observe(1150, false), None, "grace after the restart");
        assert_eq!(w.observe(1151, false), Some(151));
    }

    #[test]
    fn regular_samples_keep_it_fresh() {
        let mut w = InputWatch::new(Some(100), 0, 0);
        for t in (0..10_000).step_by(50) {
            assert_eq!(w.observe(t, t % 100 == 0), None, "at {t}");
        }
    }
}
