//! The ROS 2 bridge's latency and CPU: `robel ros2 bridge` (this
//! executable, a process of its own) between a ROS 2 robot played here — a
//! second RustDDS participant publishing a 360-beam `/scan` at `scan_hz`
//! and `/odom` at 50 Hz on loopback — and robel's device services. Each
//! scan carries its sequence number in its forward beam (robel's beam 180
//! after resampling), each motor command in its speed, so both ends are
//! matched exactly: `/scan` published → `device/laser` received, and
//! `device/motors` published → `/cmd_vel` received, p50/p99. Beside them,
//! robel's own bus hop in the same run ([`bus_hop`](super::bus_hop)), and
//! the bridge process's CPU from `/proc/<pid>/stat` over the measured time.

use std::collections::HashMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
use serde::Serialize;

use super::bus_hop;
use crate::bus::{devices, Bus, PrefixGuard, Publisher, Subscriber};
use crate::data::{LaserScan as RobelScan, SpeedRef};
use crate::error::{Error, Result};
use crate::ros2::config::DiscoveryRange;
use crate::ros2::msgs::{self, MessageType, Time, Twist};
use crate::ros2::participant::participant;
use crate::stats::p50_p99_us;

#[derive(Debug, Clone, Serialize)]
pub struct Ros2LatencyReport {
    pub seconds: f64,
    pub scan_hz: f64,
    pub scans_sent: usize,
    pub scans_received: usize,
    /// `/scan` published → `device/laser` received.
    pub scan_p50_us: f64,
    pub scan_p99_us: f64,
    pub commands_sent: usize,
    pub commands_received: usize,
    /// `device/motors` published → `/cmd_vel` received.
    pub command_p50_us: f64,
    pub command_p99_us: f64,
    /// The bridge process's CPU over the measured time, % of one core.
    pub bridge_cpu_percent: f64,
    /// robel's own bus hop (in process, event wake-ups), the baseline.
    pub bus_hop_p50_us: f64,
    pub bus_hop_p99_us: f64,
}

/// The forward range that encodes a sequence number.
fn encode(seq: usize) -> f32 {
    1.0 + (seq % 20_000) as f32 * 1e-4
}

fn decode(r: f32) -> usize {
    ((r - 1.0) / 1e-4).round() as usize
}

/// utime + stime of a process, seconds.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The fields after the command (in parentheses, which may hold spaces).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // SAFETY: sysconf only reads a configuration value.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (ticks(11) + ticks(12)) / hz.max(1.0)
}

fn topic<M: MessageType>(node: &mut ros2_client::Node, name: &str, q: &QosProfile) -> Result<rustdds::Topic> {
    let n = Name::parse(name).map_err(|e| Error::invalid(format!("{name}: {e:?}")))?;
    node.create_topic(&n, MessageTypeName::new(M::PACKAGE, M::NAME), q)
        .map_err(|e| Error::invalid(format!("{name}: {e:?}")))
}

/// Runs the bridge and the played robot for `seconds` of measurement.
pub fn run(seconds: f64, scan_hz: f64) -> Result<Ros2LatencyReport> {
    use ros2_client::qos::{Durability, History, WhenFull};
    let hop = bus_hop::run(bus_hop::WakeMode::Event, 5_000)?;
    let pid = std::process::id();
    let instance = format!("ros2lat{pid}");
    let prefix = crate::bus::instance_prefix(&instance);
    let _cleanup = PrefixGuard(prefix.clone());
    let domain = 150 + (pid % 50) as u16;
    let exe = std::env::current_exe().map_err(|e| Error::invalid(format!("cannot find this executable: {e}")))?;
    let mut bridge = Command::new(exe)
        .args(["ros2", "bridge", "--instance", &instance, "--world", "ros2_room"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| Error::invalid(format!("cannot start robel ros2 bridge: {e}")))?;
    let result = (|| {
        let bus = Bus::open(&instance, &prefix)?;
        let mut laser: Subscriber<RobelScan> = bus.subscriber_on(devices::LASER)?;
        let motors: Publisher<SpeedRef> = bus.publisher_on(devices::MOTORS)?;
        let context = Context::from_domain_participant(participant(domain, DiscoveryRange::Localhost)?)
            .map_err(|e| Error::invalid(format!("ros2 context: {e:?}")))?;
        let mut node = context
            .new_node(
                NodeName::new("/", "robel_bench_robot").map_err(|e| Error::invalid(format!("{e:?}")))?,
                NodeOptions::new(),
            )
            .map_err(|e| Error::invalid(format!("ros2 node: {e:?}")))?;
        let sensor = QosProfile::subscription_default().history(History::KeepLast { depth: 10 });
        let reliable = sensor.clone().reliability_reliable(WhenFull::DEFAULT).durability(Durability::Volatile);
        let scan_topic = topic::<msgs::LaserScan>(&mut node, "/scan", &sensor)?;
        let odom_topic = topic::<msgs::Odometry>(&mut node, "/odom", &sensor)?;
        let cmd_topic = topic::<Twist>(&mut node, "/cmd_vel", &reliable)?;
        let scans = node
            .create_publisher::<msgs::LaserScan>(&scan_topic, None)
            .map_err(|e| Error::invalid(format!("{e:?}")))?;
        let odoms =
            node.create_publisher::<msgs::Odometry>(&odom_topic, None).map_err(|e| Error::invalid(format!("{e:?}")))?;
        let commands =
            node.create_subscription::<Twist>(&cmd_topic, None).map_err(|e| Error::invalid(format!("{e:?}")))?;

        let scan_period = Duration::from_secs_f64(1.0 / scan_hz.clamp(1.0, 1000.0));
        let command_period = Duration::from_millis(20);
        let odom_period = Duration::from_millis(20);
        let mut scan_sent: HashMap<usize, u64> = HashMap::new();
        let mut command_sent: HashMap<usize, u64> = HashMap::new();
        let (mut scan_lat, mut command_lat) = (Vec::new(), Vec::new());
        let (mut scan_seq, mut command_seq) = (0usize, 0usize);
        let mut measuring: Option<(Instant, f64)> = None;
        let begun = Instant::now();
        let (mut next_scan, mut next_odom, mut next_command) = (begun, begun, begun);
        loop {
            let now = Instant::now();
            if measuring.is_none() && !scan_lat.is_empty() && now.duration_since(begun) > Duration::from_secs(1) {
                // The bridge forwards: the measured time begins.
                scan_lat.clear();
                command_lat.clear();
                scan_sent.clear();
                command_sent.clear();
                measuring = Some((now, cpu_seconds(bridge.id())));
            }
            if let Some((t0, _)) = measuring {
                if now.duration_since(t0).as_secs_f64() >= seconds {
                    break;
                }
            } else if now.duration_since(begun) > Duration::from_secs(30) {
                return Err(Error::invalid("robel ros2 bridge forwarded no scan within 30 s"));
            }
            let mono = devices::monotonic_ns();
            let stamp = Time::from_ns(mono);
            if now >= next_odom {
                next_odom += odom_period;
                let mut o = msgs::Odometry::default();
                o.header.stamp = stamp;
                let _ = odoms.publish(o);
            }
            if now >= next_scan {
                next_scan += scan_period;
                scan_seq += 1;
                let mut ranges = vec![3.0f32; 360];
                ranges[0] = encode(scan_seq);
                let s = msgs::LaserScan {
                    header: msgs::Header { stamp, frame_id: "base_scan".into() },
                    angle_min: 0.0,
                    angle_max: 359f32.to_radians(),
                    angle_increment: 1f32.to_radians(),
                    range_min: 0.1,
                    range_max: 8.0,
                    ranges,
                    ..Default::default()
                };
                scan_sent.insert(scan_seq % 20_000, devices::monotonic_ns());
                let _ = scans.publish(s);
            }
            if now >= next_command {
                next_command += command_period;
                command_seq += 1;
                let v = (command_seq % 1000 + 1) as f64 * 1e-3;
                command_sent.insert(command_seq % 1000 + 1, devices::monotonic_ns());
                motors.publish(&SpeedRef { stamp_ns: devices::monotonic_ns(), v_mps: v, omega_radps: 0.0 })?;
            }
            laser.drain(|s| {
                let t = devices::monotonic_ns();
                if let Some(sent) = scan_sent.remove(&decode(s.ranges_m[180])) {
                    scan_lat.push(t - sent);
                }
            })?;
            while let Ok(Some((tw, _))) = commands.take() {
                let t = devices::monotonic_ns();
                let k = (tw.linear.x * 1e3).round() as usize;
                if let Some(sent) = command_sent.remove(&k) {
                    command_lat.push(t - sent);
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        let (t0, cpu0) = measuring.expect("measured");
        let elapsed = t0.elapsed().as_secs_f64();
        let cpu = cpu_seconds(bridge.id()) - cpu0;
        let (scans_received, commands_received) = (scan_lat.len(), command_lat.len());
        let (scan_p50_us, scan_p99_us) = p50_p99_us(&mut scan_lat);
        let (command_p50_us, command_p99_us) = p50_p99_us(&mut command_lat);
        Ok(Ros2LatencyReport {
            seconds: elapsed,
            scan_hz,
            scans_sent: (elapsed * scan_hz).round() as usize,
            scans_received,
            scan_p50_us,
            scan_p99_us,
            commands_sent: (elapsed / command_period.as_secs_f64()).round() as usize,
            commands_received,
            command_p50_us,
            command_p99_us,
            bridge_cpu_percent: 100.0 * cpu / elapsed.max(1e-9),
            bus_hop_p50_us: hop.robel_p50_us,
            bus_hop_p99_us: hop.robel_p99_us,
        })
    })();
    // SAFETY: plain syscall on our child's pid, not reaped yet.
    unsafe { libc::kill(bridge.id() as i32, libc::SIGTERM) };
    let _ = bridge.wait();
    result
}
