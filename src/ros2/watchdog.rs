//! The `/cmd_vel` watchdog: robel's motor commands (`device/motors`,
//! published by the `effector` at 50 Hz while a modality runs) become
//! Twists; when no fresh command has come for the watchdog time while the
//! last one was not a stop, one zero Twist is published, so a base whose
//! executive died, hangs or lost its bus stops even if its own driver has no
//! timeout. A pure state machine on a time in nanoseconds, tested without
//! clocks.

/// What the bridge publishes on `/cmd_vel` and when.
#[derive(Debug, Clone)]
pub struct CommandWatchdog {
    timeout_ns: u64,
    last_command_ns: Option<u64>,
    /// The last Twist published was not a stop.
    moving: bool,
}

impl CommandWatchdog {
    pub fn new(timeout: std::time::Duration) -> CommandWatchdog {
        CommandWatchdog { timeout_ns: timeout.as_nanos() as u64, last_command_ns: None, moving: false }
    }

    /// A command (v, ω) from robel at `now_ns`: it is to be published.
    pub fn command(&mut self, now_ns: u64, v_mps: f64, omega_radps: f64) {
        self.last_command_ns = Some(now_ns);
        self.moving = v_mps != 0.0 || omega_radps != 0.0;
    }

    /// True when a zero Twist must be published now (once per silence).
    pub fn expired(&mut self, now_ns: u64) -> bool {
        let stale = self.last_command_ns.is_some_and(|t| now_ns.saturating_sub(t) > self.timeout_ns);
        if self.moving && stale {
            self.moving = false;
            return true;
        }
        false
    }

    /// How long from `now_ns` until [`expired`](Self::expired) may fire;
    /// `None` while the base is not moving.
    pub fn time_left_ns(&self, now_ns: u64) -> Option<u64> {
        let t = self.last_command_ns?;
        self.moving.then(|| (t + self.timeout_ns + 1).saturating_sub(now_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_silence_while_moving_stops_the_base_once() {
        let mut w = CommandWatchdog::new(Duration::from_millis(500));
        assert!(!w.expired(10_000 * MS), "no command yet: nothing to stop");
        w.command(0, 0.5, 0.0);
        assert!(!w.expired(500 * MS));
        assert_eq!(w.time_left_ns(400 * MS), Some(100 * MS + 1));
        assert!(w.expired(501 * MS));
        assert!(!w.expired(900 * MS), "once per silence");
        assert_eq!(w.time_left_ns(900 * MS), None);
        w.command(1000 * MS, 0.0, 0.3);
        assert!(w.expired(1600 * MS));
    }

    #[test]
    fn a_stop_needs_no_watchdog() {
        let mut w = CommandWatchdog::new(Duration::from_millis(100));
        w.command(0, 0.5, 0.0);
        w.command(50 * MS, 0.0, 0.0);
        assert!(!w.expired(1000 * MS));
    }
}
