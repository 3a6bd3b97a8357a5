//! One actor-to-actor hop through the bus against raw iceoryx2 pub/sub with
//! the same payloads and wake-up mode. A ping (a `LaserScan`, 1.5 kB) goes
//! from thread A to an echo on thread B, which answers with a pose; the hop
//! is half the round trip. Wake-up modes: `event` (B sleeps on the
//! iceoryx2 event; robel through tokio `AsyncFd`, raw through the
//! listener's blocking wait) and `poll` (B spins on the subscriber, as a
//! cyclic actor that reads the latest sample would).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use serde::Serialize;

use crate::actor::{Actor, Manifest, SmFunction, StepIo};
use crate::bus::{Bus, InputPort, Wakeup};
use crate::data::{LaserScan, PoseEstimate};
use crate::error::{Error, Result};
use crate::stats::p50_p99_us;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WakeMode {
    Event,
    Poll,
}

#[derive(Debug, Clone, Serialize)]
pub struct HopReport {
    pub mode: WakeMode,
    pub hops: usize,
    pub robel_p50_us: f64,
    pub robel_p99_us: f64,
    pub raw_p50_us: f64,
    pub raw_p99_us: f64,
    /// robel p50 / raw p50.
    pub ratio_p50: f64,
    pub ratio_p99: f64,
}

/// Echoes each fresh scan as a pose stamped with the scan's stamp.
struct Echo;
impl SmFunction for Echo {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        if let Some(scan) = io.fresh::<LaserScan>() {
            io.publish(PoseEstimate { stamp_ns: scan.stamp_ns, ..Default::default() });
        }
        Ok(())
    }
}

fn echo_manifest() -> Manifest {
    let text = "name = \"echo\"\nneeds = [\"laser_scan\"]\nproduces = [\"pose\"]\nmode = \"cyclic\"\nfrequency_hz = 1000000.0\nsync = \"synchronous\"\n";
    Manifest::parse(std::path::Path::new("echo.toml"), text).expect("valid")
}

/// Runs both measurements in one process and reports them side by side.
pub fn run(mode: WakeMode, hops: usize) -> Result<HopReport> {
    let robel = robel_round_trips(mode, hops)?;
    let raw = raw_round_trips(mode, hops)?;
    Ok(HopReport::from_round_trips(mode, hops, robel, raw))
}

impl HopReport {
    /// The hop (half the round trip) percentiles of both sides, nanosecond round trips in.
    pub fn from_round_trips(mode: WakeMode, hops: usize, mut robel: Vec<u64>, mut raw: Vec<u64>) -> HopReport {
        robel.iter_mut().chain(raw.iter_mut()).for_each(|rtt| *rtt /= 2);
        let (rp50, rp99) = p50_p99_us(&mut robel);
        let (wp50, wp99) = p50_p99_us(&mut raw);
        HopReport {
            mode,
            hops,
            robel_p50_us: rp50,
            robel_p99_us: rp99,
            raw_p50_us: wp50,
            raw_p99_us: wp99,
            ratio_p50: rp50 / wp50.max(1e-9),
            ratio_p99: rp99 / wp99.max(1e-9),
        }
    }
}

fn prefix(tag: &str) -> String {
    crate::bus::unique_prefix(&format!("bench_{tag}"))
}

fn robel_round_trips(mode: WakeMode, hops: usize) -> Result<Vec<u64>> {
    let p = prefix("hop");
    let bus = Bus::open("bench", &p)?;
    let mut echo = Actor::new(&bus, echo_manifest(), Default::default(), Box::new(Echo))?;
    let ping = bus.publisher::<LaserScan>()?;
    let mut pong = bus.subscriber::<PoseEstimate>()?;
    echo.start(0)?;
    let done = Arc::new(AtomicBool::new(false));
    let done_b = done.clone();
    let origin = Instant::now();
    let echo_thread = std::thread::spawn(move || -> Result<()> {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        rt.block_on(async {
            let wakeup = Wakeup::new(&echo.input_fds())?;
            let mut requests = Vec::new();
            while !done_b.load(Ordering::Relaxed) {
                if mode == WakeMode::Event && wakeup.wait(Duration::from_millis(50)).await {
                    echo.drain_wakeups();
                }
                let now = origin.elapsed().as_nanos() as u64;
                if echo.is_due(now)? {
                    echo.run_step(now, now, &mut requests)?;
                }
            }
            Ok(())
        })
    });
    let pong_wakeup_fd = pong.wakeup_fd();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let samples = rt.block_on(async {
        let wakeup = Wakeup::new(&[pong_wakeup_fd])?;
        let mut samples = Vec::with_capacity(hops);
        for i in 0..hops + hops / 10 {
            let t0 = Instant::now();
            let stamp = i as u64 + 1;
            ping.publish(&LaserScan { stamp_ns: stamp, ..Default::default() })?;
            loop {
                if mode == WakeMode::Event {
                    wakeup.wait(Duration::from_millis(50)).await;
                    pong.drain_wakeups();
                }
                if pong.refresh()? && pong.latest().is_some_and(|p| p.stamp_ns == stamp) {
                    break;
                }
            }
            if i >= hops / 10 {
                samples.push(t0.elapsed().as_nanos() as u64);
            }
        }
        Ok::<_, Error>(samples)
    })?;
    done.store(true, Ordering::Relaxed);
    echo_thread.join().map_err(|_| Error::invalid("echo thread panicked"))??;
    drop((ping, pong, bus));
    let _ = crate::bus::remove_unused_prefix(&p);
    Ok(samples)
}

pub(super) type RawService = crate::bus::Service;

pub(super) fn raw_err(e: impl std::fmt::Debug) -> Error {
    Error::Bus(format!("{e:?}"))
}

/// A raw iceoryx2 node under `prefix`, with iceoryx2's signal handling off.
pub(super) fn raw_node(prefix: &str) -> Result<Node<RawService>> {
    let mut config = iceoryx2::config::Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(raw_err)?;
    NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<RawService>()
        .map_err(raw_err)
}

fn raw_round_trips(mode: WakeMode, hops: usize) -> Result<Vec<u64>> {
    let p = prefix("raw");
    let node = raw_node(&p)?;
    let name = |s: &str| ServiceName::new(s).map_err(raw_err);
    let ping_svc =
        node.service_builder(&name("raw/ping")?).publish_subscribe::<LaserScan>().open_or_create().map_err(raw_err)?;
    let pong_svc = node
        .service_builder(&name("raw/pong")?)
        .publish_subscribe::<PoseEstimate>()
        .open_or_create()
        .map_err(raw_err)?;
    let ping_ev = node.service_builder(&name("raw/ping")?).event().open_or_create().map_err(raw_err)?;
    let pong_ev = node.service_builder(&name("raw/pong")?).event().open_or_create().map_err(raw_err)?;
    let ping_pub = ping_svc.publisher_builder().create().map_err(raw_err)?;
    let ping_sub = ping_svc.subscriber_builder().create().map_err(raw_err)?;
    let pong_pub = pong_svc.publisher_builder().create().map_err(raw_err)?;
    let pong_sub = pong_svc.subscriber_builder().create().map_err(raw_err)?;
    let ping_notify = ping_ev.notifier_builder().create().map_err(raw_err)?;
    let ping_listen = ping_ev.listener_builder().create().map_err(raw_err)?;
    let pong_notify = pong_ev.notifier_builder().create().map_err(raw_err)?;
    let pong_listen = pong_ev.listener_builder().create().map_err(raw_err)?;
    let done = Arc::new(AtomicBool::new(false));
    let done_b = done.clone();
    let echo = std::thread::spawn(move || -> Result<()> {
        while !done_b.load(Ordering::Relaxed) {
            if mode == WakeMode::Event {
                ping_listen.timed_wait(|_| {}, Duration::from_millis(50)).map_err(raw_err)?;
            }
            while let Some(s) = ping_sub.receive().map_err(raw_err)? {
                let reply = PoseEstimate { stamp_ns: s.stamp_ns, ..Default::default() };
                pong_pub.loan_uninit().map_err(raw_err)?.write_payload(reply).send().map_err(raw_err)?;
                pong_notify.notify().map_err(raw_err)?;
            }
        }
        Ok(())
    });
    let mut samples = Vec::with_capacity(hops);
    for i in 0..hops + hops / 10 {
        let t0 = Instant::now();
        let stamp = i as u64 + 1;
        let scan = LaserScan { stamp_ns: stamp, ..Default::default() };
        ping_pub.loan_uninit().map_err(raw_err)?.write_payload(scan).send().map_err(raw_err)?;
        ping_notify.notify().map_err(raw_err)?;
        'wait: loop {
            if mode == WakeMode::Event {
                pong_listen.timed_wait(|_| {}, Duration::from_millis(50)).map_err(raw_err)?;
            }
            while let Some(s) = pong_sub.receive().map_err(raw_err)? {
                if s.stamp_ns == stamp {
                    break 'wait;
                }
            }
        }
        if i >= hops / 10 {
            samples.push(t0.elapsed().as_nanos() as u64);
        }
    }
    done.store(true, Ordering::Relaxed);
    echo.join().map_err(|_| Error::invalid("echo thread panicked"))??;
    drop((ping_pub, pong_sub, pong_listen, ping_notify, ping_svc, pong_svc, ping_ev, pong_ev, node));
    let _ = crate::bus::remove_unused_prefix(&p);
    Ok(samples)
}
