//! One hop between two *processes*: a `LaserScan` ping from this process to
//! an echo process (`robel bench bus-echo`), which answers with a pose; the
//! hop is half the round trip. robel's ports (`Publisher`/`Subscriber`,
//! their events) against raw iceoryx2 with the same payloads, the same
//! quality of service and the same wake-up mode, both sides blocking on the
//! event (`event`) or spinning on the subscriber (`poll`).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::bus_hop::{raw_err, raw_node, HopReport, RawService, WakeMode};
use crate::bus::{qos, Bus};
use crate::data::{LaserScan, PoseEstimate};
use crate::error::{Error, Result};

/// The last ping: the echo process exits on it.
const LAST: u64 = u64::MAX;

/// Both measurements, side by side (robel's and raw iceoryx2's echo processes).
pub fn run(mode: WakeMode, hops: usize) -> Result<HopReport> {
    let robel = robel_round_trips(mode, hops)?;
    let raw = raw_round_trips(mode, hops)?;
    Ok(HopReport::from_round_trips(mode, hops, robel, raw))
}

fn mode_name(mode: WakeMode) -> &'static str {
    match mode {
        WakeMode::Event => "event",
        WakeMode::Poll => "poll",
    }
}

/// Starts `robel bench bus-echo` with the given side and wake-up mode.
fn spawn_echo(prefix: &str, raw: bool, mode: WakeMode) -> Result<Child> {
    let exe = std::env::current_exe()?;
    Command::new(exe)
        .args(["bench", "bus-echo", "--prefix", prefix, "--wake", mode_name(mode)])
        .args(raw.then_some("--raw"))
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| Error::invalid(format!("cannot start the echo process: {e}")))
}

/// Pings until the echo answers (it has connected), for at most 10 s.
fn await_echo(mut ping: impl FnMut(u64) -> Result<bool>) -> Result<()> {
    let until = Instant::now() + Duration::from_secs(10);
    let mut k = 0;
    while Instant::now() < until {
        k += 1;
        if ping(k)? {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Err(Error::invalid("the echo process did not answer within 10 s"))
}

fn robel_round_trips(mode: WakeMode, hops: usize) -> Result<Vec<u64>> {
    let p = crate::bus::unique_prefix("bench_phop");
    let _cleanup = crate::bus::PrefixGuard(p.clone());
    let bus = Bus::open("bench", &p)?;
    let ping = bus.publisher::<LaserScan>()?;
    let mut pong = bus.subscriber::<PoseEstimate>()?;
    let mut child = spawn_echo(&p, false, mode)?;
    let mut round_trip = |stamp: u64, patience: Duration| -> Result<bool> {
        ping.publish(&LaserScan { stamp_ns: stamp, ..Default::default() })?;
        let until = Instant::now() + patience;
        loop {
            if mode == WakeMode::Event {
                pong.wait(Duration::from_millis(50));
            }
            if pong.refresh()? && pong.latest().is_some_and(|p| p.stamp_ns == stamp) {
                return Ok(true);
            }
            if Instant::now() > until {
                return Ok(false);
            }
        }
    };
    await_echo(|k| round_trip(1 << 40 | k, Duration::from_millis(20)))?;
    let samples = measure(hops, |stamp| round_trip(stamp, Duration::from_secs(5)))?;
    ping.publish(&LaserScan { stamp_ns: LAST, ..Default::default() })?;
    let _ = child.wait();
    Ok(samples)
}

/// `hops` round trips after a tenth as many to warm up, each timed.
fn measure(hops: usize, mut round_trip: impl FnMut(u64) -> Result<bool>) -> Result<Vec<u64>> {
    let mut samples = Vec::with_capacity(hops);
    for i in 0..hops + hops / 10 {
        let t0 = Instant::now();
        if !round_trip(i as u64 + 1)? {
            return Err(Error::invalid("the echo process stopped answering"));
        }
        if i >= hops / 10 {
            samples.push(t0.elapsed().as_nanos() as u64);
        }
    }
    Ok(samples)
}

/// Raw iceoryx2 ports of one side: publisher + notifier on `out`, subscriber + listener on `inp`.
struct RawSide<O: ZeroCopySend + std::fmt::Debug + 'static, I: ZeroCopySend + std::fmt::Debug + Copy + 'static> {
    publisher: iceoryx2::port::publisher::Publisher<RawService, O, ()>,
    notifier: iceoryx2::port::notifier::Notifier<RawService>,
    subscriber: iceoryx2::port::subscriber::Subscriber<RawService, I, ()>,
    listener: iceoryx2::port::listener::Listener<RawService>,
    _node: Node<RawService>,
}

impl<O: ZeroCopySend + std::fmt::Debug + 'static, I: ZeroCopySend + std::fmt::Debug + Copy + 'static> RawSide<O, I> {
    fn open(prefix: &str, out: &str, inp: &str) -> Result<Self> {
        let node = raw_node(prefix)?;
        let name = |s: &str| ServiceName::new(s).map_err(raw_err);
        let out_svc = node
            .service_builder(&name(out)?)
            .publish_subscribe::<O>()
            .history_size(qos::HISTORY)
            .subscriber_max_buffer_size(qos::BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(raw_err)?;
        let in_svc = node
            .service_builder(&name(inp)?)
            .publish_subscribe::<I>()
            .history_size(qos::HISTORY)
            .subscriber_max_buffer_size(qos::BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(raw_err)?;
        let out_ev = node.service_builder(&name(out)?).event().open_or_create().map_err(raw_err)?;
        let in_ev = node.service_builder(&name(inp)?).event().open_or_create().map_err(raw_err)?;
        Ok(RawSide {
            publisher: out_svc.publisher_builder().create().map_err(raw_err)?,
            notifier: out_ev.notifier_builder().create().map_err(raw_err)?,
            subscriber: in_svc.subscriber_builder().create().map_err(raw_err)?,
            listener: in_ev.listener_builder().create().map_err(raw_err)?,
            _node: node,
        })
    }

    fn send(&self, value: O) -> Result<()> {
        self.publisher.loan_uninit().map_err(raw_err)?.write_payload(value).send().map_err(raw_err)?;
        self.notifier.notify().map_err(raw_err)?;
        Ok(())
    }

    /// Waits (event mode) and returns the newest sample that arrived, if any.
    fn receive(&self, mode: WakeMode) -> Result<Option<I>> {
        if mode == WakeMode::Event {
            self.listener.timed_wait(|_| {}, Duration::from_millis(50)).map_err(raw_err)?;
        }
        let mut newest = None;
        while let Some(s) = self.subscriber.receive().map_err(raw_err)? {
            newest = Some(*s);
        }
        Ok(newest)
    }
}

fn raw_round_trips(mode: WakeMode, hops: usize) -> Result<Vec<u64>> {
    let p = crate::bus::unique_prefix("bench_prawhop");
    let _cleanup = crate::bus::PrefixGuard(p.clone());
    let side = RawSide::<LaserScan, PoseEstimate>::open(&p, "raw/ping", "raw/pong")?;
    let mut child = spawn_echo(&p, true, mode)?;
    let round_trip = |stamp: u64, patience: Duration| -> Result<bool> {
        side.send(LaserScan { stamp_ns: stamp, ..Default::default() })?;
        let until = Instant::now() + patience;
        loop {
            if side.receive(mode)?.is_some_and(|p| p.stamp_ns == stamp) {
                return Ok(true);
            }
            if Instant::now() > until {
                return Ok(false);
            }
        }
    };
    await_echo(|k| round_trip(1 << 40 | k, Duration::from_millis(20)))?;
    let samples = measure(hops, |stamp| round_trip(stamp, Duration::from_secs(5)))?;
    side.send(LaserScan { stamp_ns: LAST, ..Default::default() })?;
    let _ = child.wait();
    drop(side);
    Ok(samples)
}

/// The echo process (`robel bench bus-echo`): answers each ping with a pose
/// of the same stamp until the last ping, or its parent is gone.
pub fn echo(prefix: &str, raw: bool, mode: WakeMode) -> Result<()> {
    let parent = std::os::unix::process::parent_id();
    let gone = || std::os::unix::process::parent_id() != parent;
    if raw {
        let side = RawSide::<PoseEstimate, LaserScan>::open(prefix, "raw/pong", "raw/ping")?;
        while !gone() {
            if let Some(scan) = side.receive(mode)? {
                if scan.stamp_ns == LAST {
                    break;
                }
                side.send(PoseEstimate { stamp_ns: scan.stamp_ns, ..Default::default() })?;
            }
        }
        return Ok(());
    }
    let bus = Bus::open("bench", prefix)?;
    let mut ping = bus.subscriber::<LaserScan>()?;
    let pong = bus.publisher::<PoseEstimate>()?;
    while !gone() {
        if mode == WakeMode::Event {
            ping.wait(Duration::from_millis(50));
        }
        if ping.refresh()? {
            let stamp = ping.latest().map_or(0, |s| s.stamp_ns);
            if stamp == LAST {
                break;
            }
            pong.publish(&PoseEstimate { stamp_ns: stamp, ..Default::default() })?;
        }
    }
    Ok(())
}
