//! Deliberate faults (`[faults.inject.<function>]`): a wrapper around an sm
//! function that panics, fails, or falls silent at a given step. The step
//! count is shared by every instance the graph creates of the function, so
//! a restarted actor does not fault again at the same count. For tests and
//! demonstrations of the restart and staleness machinery; a configuration
//! without `inject` wraps nothing.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use super::{Injection, SmFunction, StepIo};
use crate::error::{Error, Result};

/// An sm function with injected faults.
pub struct FaultInjector {
    name: String,
    inner: Box<dyn SmFunction>,
    injection: Injection,
    steps: Arc<AtomicU64>,
}

impl FaultInjector {
    /// Wraps `inner`; `steps` counts the function's steps over its instances.
    pub fn new(name: &str, inner: Box<dyn SmFunction>, injection: Injection, steps: Arc<AtomicU64>) -> Self {
        FaultInjector { name: name.to_string(), inner, injection, steps }
    }
}

impl SmFunction for FaultInjector {
    fn start(&mut self, now_ns: u64) -> Result<()> {
        self.inner.start(now_ns)
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let n = self.steps.fetch_add(1, Ordering::Relaxed) + 1;
        let i = &self.injection;
        if i.panic_at_tick == Some(n) {
            panic!("injected panic in \"{}\" at step {n}", self.name);
        }
        if i.error_at_tick == Some(n) {
            return Err(Error::actor(&self.name, format!("injected error at step {n}")));
        }
        if i.silent_from_tick.is_some_and(|s| n >= s) {
            return Ok(());
        }
        self.inner.step(io)
    }

    fn stop(&mut self, now_ns: u64) {
        self.inner.stop(now_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::data::SpeedRef;

    struct Ping;
    impl SmFunction for Ping {
        fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
            io.publish(SpeedRef { stamp_ns: io.now_ns(), ..Default::default() });
            Ok(())
        }
    }

    #[test]
    fn faults_fire_at_their_step_counted_over_instances() {
        let steps = Arc::new(AtomicU64::new(0));
        let injection = Injection { error_at_tick: Some(2), silent_from_tick: Some(4), ..Default::default() };
        let mut io = MemoryIo::new();
        let mut a = FaultInjector::new("ping", Box::new(Ping), injection, steps.clone());
        io.step(&mut a, 1).unwrap();
        assert!(io.step(&mut a, 2).unwrap_err().to_string().contains("injected error at step 2"));
        let mut b = FaultInjector::new("ping", Box::new(Ping), injection, steps);
        io.step(&mut b, 3).unwrap();
        io.step(&mut b, 4).unwrap();
        io.step(&mut b, 5).unwrap();
        let stamps: Vec<u64> = io.all_published::<SpeedRef>().iter().map(|s| s.stamp_ns).collect();
        assert_eq!(stamps, [1, 3], "silent from step 4");
    }

    #[test]
    fn a_panic_fires_once() {
        let steps = Arc::new(AtomicU64::new(0));
        let injection = Injection { panic_at_tick: Some(1), ..Default::default() };
        let mut a = FaultInjector::new("ping", Box::new(Ping), injection, steps);
        let mut io = MemoryIo::new();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| io.step(&mut a, 1)));
        assert!(r.is_err());
        io.step(&mut a, 2).unwrap();
    }
}
