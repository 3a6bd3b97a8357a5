//! The executive's thread: the daemon owns the [`Executive`] on one
//! dedicated thread fed by a channel of jobs, so the executive may be
//! `!Sync` and never sees two calls at once, while socket clients never
//! wait on each other for `status`, which is served from the snapshot the
//! thread refreshes after every job and every tick.
//!
//! After each job and tick the thread drains [`Executive::poll_events`]
//! into the [`EventBus`]. A panic in the executive ends the thread; every
//! later call fails with `executive_failed` and [`ExecutiveHost::stopped`]
//! resolves, so the daemon exits with a failure and systemd restarts it.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, RwLock};
use std::thread::JoinHandle;
use std::time::Instant;

use serde_json::Value;
use tokio::sync::{oneshot, watch};
use tracing::{error, warn};

use super::events::EventBus;
use super::executive::{Event, Executive};
use super::protocol::{CommandError, ErrorCode};

/// A job runs on the executive and returns the delivery of its result,
/// which the thread performs after refreshing the snapshot, so a client
/// that gets a reply and then asks `status` sees the effect of its request.
type Job = Box<dyn FnOnce(&mut dyn Executive) -> Delivery + Send>;
type Delivery = Box<dyn FnOnce() + Send>;

/// The handle the daemon's tasks use to reach the executive.
#[derive(Debug)]
pub struct ExecutiveHost {
    jobs: mpsc::Sender<Job>,
    snapshot: Arc<RwLock<Arc<Value>>>,
    stopped: watch::Receiver<Option<String>>,
    quit: Arc<AtomicBool>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

impl ExecutiveHost {
    /// Moves the executive onto its own thread.
    /// The first snapshot is taken before this returns, so no `status`
    /// is served before the executive has one.
    pub fn spawn(mut executive: Box<dyn Executive>, events: EventBus) -> std::io::Result<ExecutiveHost> {
        let (jobs, rx) = mpsc::channel::<Job>();
        let snapshot = Arc::new(RwLock::new(Arc::new(executive.status())));
        let (stopped_tx, stopped) = watch::channel(None);
        let snap = snapshot.clone();
        let quit = Arc::new(AtomicBool::new(false));
        let quit_flag = quit.clone();
        let thread = std::thread::Builder::new().name("executive".into()).spawn(move || {
            let mut executive = executive;
            let result =
                std::panic::catch_unwind(AssertUnwindSafe(|| run(&mut *executive, &rx, &snap, &events, &quit_flag)));
            let why = match result {
                Ok(()) => "the executive stopped".to_string(),
                Err(p) => {
                    let msg = p
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| p.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "unknown panic".into());
                    error!("the executive panicked: {msg}");
                    format!("the executive panicked: {msg}")
                }
            };
            let _ = stopped_tx.send(Some(why));
        })?;
        Ok(ExecutiveHost { jobs, snapshot, stopped, quit, thread: Mutex::new(Some(thread)) })
    }

    /// Runs `f` on the executive's thread and returns its result.
    pub async fn call<T, F>(&self, f: F) -> Result<T, CommandError>
    where
        T: Send + 'static,
        F: FnOnce(&mut dyn Executive) -> T + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move |e| {
            let result = f(e);
            Box::new(move || {
                let _ = tx.send(result);
            })
        });
        if self.jobs.send(job).is_err() {
            return Err(self.gone());
        }
        rx.await.map_err(|_| self.gone())
    }

    fn gone(&self) -> CommandError {
        let why = self.stopped.borrow().clone().unwrap_or_else(|| "the executive stopped".into());
        CommandError::new(ErrorCode::ExecutiveFailed, why)
    }

    /// The executive's latest status (refreshed after every job and tick).
    pub fn snapshot(&self) -> Arc<Value> {
        self.snapshot.read().map(|s| s.clone()).unwrap_or_else(|p| p.into_inner().clone())
    }

    /// Resolves with the reason when the executive's thread has ended.
    pub async fn stopped(&self) -> String {
        let mut rx = self.stopped.clone();
        loop {
            if let Some(why) = rx.borrow_and_update().clone() {
                return why;
            }
            if rx.changed().await.is_err() {
                return "the executive stopped".into();
            }
        }
    }

    /// Stops the robot, flushes learned data, and ends the thread; later
    /// calls fail with `executive_failed`.
    pub async fn shutdown(&self) -> Result<(), CommandError> {
        let quit = self.quit.clone();
        let result = self
            .call(move |e| {
                e.stop_robot();
                let flushed = e.flush();
                quit.store(true, Ordering::SeqCst);
                flushed
            })
            .await
            .and_then(|r| r);
        let thread = self.thread.lock().ok().and_then(|mut t| t.take());
        if let Some(t) = thread {
            let _ = tokio::task::spawn_blocking(move || t.join()).await;
        }
        result
    }
}

fn run(
    executive: &mut dyn Executive,
    jobs: &mpsc::Receiver<Job>,
    snapshot: &RwLock<Arc<Value>>,
    events: &EventBus,
    quit: &AtomicBool,
) {
    // The snapshot is taken after the events are collected and stored before
    // they are published: a `status` asked on an event reflects it.
    let refresh = |executive: &mut dyn Executive| {
        let new_events = executive.poll_events();
        let s = Arc::new(executive.status());
        match snapshot.write() {
            Ok(mut w) => *w = s,
            Err(p) => *p.into_inner() = s,
        }
        for e in new_events {
            events.publish(&e);
        }
    };
    refresh(executive);
    let mut next_tick = executive.tick_period().map(|p| Instant::now() + p);
    loop {
        let job = match next_tick {
            Some(t) => jobs.recv_timeout(t.saturating_duration_since(Instant::now())),
            None => jobs.recv().map_err(|_| mpsc::RecvTimeoutError::Disconnected),
        };
        match job {
            Ok(job) => {
                let deliver = job(executive);
                refresh(executive);
                deliver();
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(e) = executive.tick() {
                    warn!("executive tick: {}", e.message);
                    events.publish(&Event::Failure { task: None, modality: None, message: e.message });
                }
                let now = Instant::now();
                next_tick = executive.tick_period().map(|p| match next_tick {
                    Some(t) if t + p > now => t + p,
                    _ => now + p,
                });
                refresh(executive);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if quit.load(Ordering::SeqCst) {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::config::RobotConfig;
    use crate::daemon::executive::{AutomatonView, ExecResult, NavTarget};
    use std::time::Duration;

    /// Counts ticks and calls; panics when asked to navigate to "panic";
    /// each tick is an event (learning switched, alternately off and on).
    struct Counter {
        ticks: u64,
        calls: u64,
        events: Vec<Event>,
    }

    fn counter() -> Box<Counter> {
        Box::new(Counter { ticks: 0, calls: 0, events: Vec::new() })
    }

    impl Executive for Counter {
        fn status(&mut self) -> Value {
            serde_json::json!({"ticks": self.ticks, "calls": self.calls})
        }
        fn navigate(&mut self, target: NavTarget) -> ExecResult<u64> {
            assert!(target != NavTarget::Cell("panic".into()), "asked to panic");
            self.calls += 1;
            Ok(self.calls)
        }
        fn cancel(&mut self) -> ExecResult<()> {
            Ok(())
        }
        fn modalities(&mut self) -> Value {
            Value::Null
        }
        fn force_modality(&mut self, _: Option<String>) -> ExecResult<()> {
            Ok(())
        }
        fn set_learning(&mut self, _: bool) -> ExecResult<()> {
            Ok(())
        }
        fn automaton(&mut self, _: AutomatonView) -> ExecResult<Value> {
            Ok(Value::Null)
        }
        fn explain(&mut self) -> ExecResult<Value> {
            Ok(Value::Null)
        }
        fn actors(&mut self) -> Value {
            Value::Null
        }
        fn poll_events(&mut self) -> Vec<Event> {
            std::mem::take(&mut self.events)
        }
        fn tick_period(&self) -> Option<Duration> {
            Some(Duration::from_millis(5))
        }
        fn tick(&mut self) -> ExecResult<()> {
            self.ticks += 1;
            self.events.push(Event::LearningChanged { on: self.ticks.is_multiple_of(2) });
            Ok(())
        }
        fn reconfigure(&mut self, _: &RobotConfig) -> ExecResult<()> {
            Ok(())
        }
        fn flush(&mut self) -> ExecResult<()> {
            Ok(())
        }
        fn stop_robot(&mut self) {}
    }

    #[tokio::test]
    async fn calls_run_in_order_and_refresh_the_snapshot() {
        let host = ExecutiveHost::spawn(counter(), EventBus::new(Instant::now())).unwrap();
        assert_eq!(host.snapshot()["calls"], 0, "a snapshot from the start");
        for want in 1..=3 {
            assert_eq!(host.call(|e| e.navigate(NavTarget::Cell("a".into()))).await.unwrap().unwrap(), want);
        }
        assert_eq!(host.snapshot()["calls"], 3);
        let deadline = Instant::now() + Duration::from_secs(10);
        while host.snapshot()["ticks"].as_u64().unwrap_or(0) < 2 {
            assert!(Instant::now() < deadline, "the executive did not tick twice within 10 s");
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        host.shutdown().await.unwrap();
    }

    #[tokio::test]
    async fn the_snapshot_reflects_an_event_by_the_time_it_is_published() {
        let events = EventBus::new(Instant::now());
        let mut rx = events.subscribe();
        let host = ExecutiveHost::spawn(counter(), events).unwrap();
        for k in 1..=20u64 {
            let line = rx.recv().await.unwrap();
            assert!(line.contains("learning_changed"), "{line}");
            let ticks = host.snapshot()["ticks"].as_u64().unwrap();
            assert!(ticks >= k, "event {k} published before the snapshot showed it (ticks {ticks})");
        }
        host.shutdown().await.unwrap();
    }

    #[tokio::test]
    async fn a_panicking_executive_fails_later_calls() {
        let host = ExecutiveHost::spawn(counter(), EventBus::new(Instant::now())).unwrap();
        let r = host.call(|e| e.navigate(NavTarget::Cell("panic".into()))).await;
        assert_eq!(r.unwrap_err().code, ErrorCode::ExecutiveFailed);
        assert!(host.stopped().await.contains("asked to panic"));
        let e = host.call(|e| e.cancel()).await.unwrap_err();
        assert!(e.message.contains("panicked"), "{}", e.message);
    }
}
