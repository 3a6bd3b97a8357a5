//! Time for actors: the real monotonic clock and a deterministic virtual
//! clock behind one interface. Everything timed in robel reads a [`Clock`],
//! so experiments and tests run on virtual time, far faster than real time.
//!
//! The virtual clock is advanced only by the lock-step executor
//! (`actor::LockstepExecutor`); it never jumps on its own (unlike tokio's
//! paused time, which skips ahead whenever the runtime is idle).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// A source of time in nanoseconds since the clock's origin.
pub trait Clock: Send + Sync {
    fn now_ns(&self) -> u64;
}

/// Monotonic wall time since the clock was created.
#[derive(Debug, Clone)]
pub struct RealClock {
    origin: Instant,
}

impl RealClock {
    pub fn new() -> Self {
        Self { origin: Instant::now() }
    }

    /// The `Instant` at which this clock reads `t_ns`.
    pub fn instant_at(&self, t_ns: u64) -> Instant {
        self.origin + std::time::Duration::from_nanos(t_ns)
    }
}

impl Default for RealClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for RealClock {
    fn now_ns(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
    }
}

/// Virtual time, advanced explicitly; clones share the same time.
#[derive(Debug, Clone, Default)]
pub struct VirtualClock {
    now_ns: Arc<AtomicU64>,
}

impl VirtualClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time forward to `t_ns` (never backward).
    pub fn advance_to(&self, t_ns: u64) {
        self.now_ns.fetch_max(t_ns, Ordering::SeqCst);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_time_moves_only_forward_and_is_shared() {
        let c = VirtualClock::new();
        let d = c.clone();
        c.advance_to(10);
        c.advance_to(5);
        assert_eq!(d.now_ns(), 10);
    }

    #[test]
    fn real_time_is_monotonic() {
        let c = RealClock::new();
        let a = c.now_ns();
        assert!(c.now_ns() >= a);
    }
}
