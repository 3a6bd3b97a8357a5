//! The bridge process's loop: ROS 2 topics in, robel device services out,
//! and back. DDS → robel on the calling thread (a `mio` poll over the
//! subscriptions): the sensors through [`Sensors`], goals to robeld
//! ([`goals`](super::goals)), robel's pose, plan, modality and control
//! state (followed on robeld's event stream by a thread of its own) out
//! through [`Citizen`]. robel → DDS on a thread of its own: `device/motors` to
//! `/cmd_vel` under the [`CommandWatchdog`]. Every refusal is counted (and
//! logged, the first and every hundredth) in the [`BridgeReport`]; nothing
//! refused is forwarded.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile};
use rustdds::mio1::{Events, Interest, Poll, Token};
use serde::Serialize;

use crate::bus::{devices, Bus, Subscriber};
use crate::data::SpeedRef;
use crate::error::{Error, Result};

use super::citizen::{Citizen, CitizenTopics, ExecutivePublishers};
use super::config::{DiscoveryRange, Reliability, Ros2Config};
use super::executive_events::{follow, ExecutiveEvent};
use super::goals::{goal_point, navigate};
use super::laser::Mounting;
use super::msgs::{self, MessageType, Twist};
use super::participant::{participant, range_name};
use super::sensors::{SensorPorts, Sensors};
use super::status::{BridgeReport, CommandCounts, TopicCounts};
use super::watchdog::CommandWatchdog;

/// The robot's geometry the bridge needs (robeld's world `[robot]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotGeometry {
    pub wheel_base_m: f64,
    pub max_v_mps: f64,
    pub max_omega_radps: f64,
}

/// Everything a bridge runs with.
#[derive(Debug, Clone)]
pub struct BridgeSettings {
    pub config: Ros2Config,
    pub robot: RobotGeometry,
    pub domain: u16,
    pub range: DiscoveryRange,
    /// robeld's command socket, for goals from `goal_topic`.
    pub socket: std::path::PathBuf,
}

fn qos(reliability: Reliability, depth: usize) -> QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    let q = QosProfile::subscription_default().durability(Durability::Volatile).history(History::KeepLast { depth });
    match reliability {
        Reliability::BestEffort => q.reliability_best_effort(),
        Reliability::Reliable => q.reliability_reliable(WhenFull::DEFAULT),
    }
}

/// A ROS 2 topic name as `ros2_client` takes it (`/a/b/scan` → namespace `/a/b`, base `scan`).
fn topic_name(topic: &str) -> Result<Name> {
    Name::parse(topic).map_err(|e| Error::invalid(format!("ros2: topic \"{topic}\": {e:?}")))
}

fn type_name<M: MessageType>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

fn publisher<M: MessageType + Serialize>(
    node: &mut Node,
    topic: &str,
    q: QosProfile,
) -> Result<ros2_client::Publisher<M>> {
    let t = node
        .create_topic(&topic_name(topic)?, type_name::<M>(), &q)
        .map_err(|e| Error::invalid(format!("ros2: topic {topic}: {e:?}")))?;
    node.create_publisher::<M>(&t, Some(q)).map_err(|e| Error::invalid(format!("ros2: publisher of {topic}: {e:?}")))
}

fn subscription<M: MessageType + serde::de::DeserializeOwned + 'static>(
    node: &mut Node,
    topic: &str,
    reliability: Reliability,
) -> Result<ros2_client::Subscription<M>> {
    let q = qos(reliability, 10);
    let t = node
        .create_topic(&topic_name(topic)?, type_name::<M>(), &q)
        .map_err(|e| Error::invalid(format!("ros2: topic {topic}: {e:?}")))?;
    node.create_subscription::<M>(&t, Some(q))
        .map_err(|e| Error::invalid(format!("ros2: subscription to {topic}: {e:?}")))
}

/// Every message that arrived on `sub` (a read error is logged and ends the drain).
fn take_all<M: serde::de::DeserializeOwned + 'static>(sub: &ros2_client::Subscription<M>, topic: &str) -> Vec<M> {
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, _))) => out.push(m),
            Ok(None) => break,
            Err(e) => {
                tracing::warn!(topic, "cannot read a message: {e:?}");
                break;
            }
        }
    }
    out
}

/// The DDS side's description of a topic, for messages: `/scan (rt/scan, sensor_msgs/msg/LaserScan, best effort)`.
fn describe<M: MessageType>(topic: &str, reliability: Reliability) -> String {
    let q = match reliability {
        Reliability::BestEffort => "best effort",
        Reliability::Reliable => "reliable",
    };
    format!("{topic} (DDS rt{topic}, {}/msg/{}, {q})", M::PACKAGE, M::NAME)
}

/// Serves robel's devices of `bus` from the ROS 2 robot and back until
/// `stop` is set. `on_ready` runs once both `/scan` and `/odom` have been
/// forwarded. Returns the counts.
pub fn serve(settings: &BridgeSettings, bus: &Bus, stop: &AtomicBool, on_ready: impl FnOnce()) -> Result<BridgeReport> {
    let c = &settings.config;
    let dp = participant(settings.domain, settings.range)?;
    let context = Context::from_domain_participant(dp).map_err(|e| Error::invalid(format!("ros2: context: {e:?}")))?;
    let node_name = NodeName::new(&c.namespace, &c.node_name)
        .map_err(|e| Error::invalid(format!("ros2: node name {}/{}: {e:?}", c.namespace, c.node_name)))?;
    let mut node = context
        .new_node(node_name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| Error::invalid(format!("ros2: node: {e:?}")))?;

    let mut scan_sub = subscription::<msgs::LaserScan>(&mut node, &c.scan_topic, c.scan_reliability)?;
    let mut odom_sub = subscription::<msgs::Odometry>(&mut node, &c.odom_topic, c.odom_reliability)?;
    let mut bumper_sub = if c.bumper_topic.is_empty() {
        None
    } else {
        Some(subscription::<msgs::Bool>(&mut node, &c.bumper_topic, c.bumper_reliability)?)
    };
    let mut goal_sub = if c.goal_topic.is_empty() {
        None
    } else {
        Some(subscription::<msgs::PoseStamped>(&mut node, &c.goal_topic, c.goal_reliability)?)
    };
    let cmd_pub = publisher::<Twist>(&mut node, &c.cmd_vel_topic, qos(c.cmd_vel_reliability, 10))?;
    let pose_pub = (!c.pose_topic.is_empty())
        .then(|| publisher(&mut node, &c.pose_topic, qos(Reliability::Reliable, 10)))
        .transpose()?;
    let plan_pub = (!c.plan_topic.is_empty())
        .then(|| publisher(&mut node, &c.plan_topic, qos(Reliability::Reliable, 10)))
        .transpose()?;
    let tf_pub = (c.publish_tf || c.publish_odom_tf)
        .then(|| publisher(&mut node, "/tf", qos(Reliability::Reliable, 100)))
        .transpose()?;
    let mut text_pub = |topic: &str| {
        (!topic.is_empty())
            .then(|| publisher::<msgs::Text>(&mut node, topic, qos(Reliability::Reliable, 10)))
            .transpose()
    };
    let executive_pubs = ExecutivePublishers {
        modality: text_pub(&c.modality_topic)?,
        control_state: text_pub(&c.control_state_topic)?,
    };
    let mut citizen = Citizen::new(
        bus,
        pose_pub,
        plan_pub,
        tf_pub,
        executive_pubs,
        CitizenTopics {
            map_frame: c.map_frame.clone(),
            odom_frame: c.odom_frame.clone(),
            map_odom: c.publish_tf,
            base_frame: c.publish_odom_tf.then(|| c.base_frame.clone()),
        },
    )?;

    let ports = SensorPorts {
        laser: bus.publisher_on(devices::LASER)?,
        encoders: bus.publisher_on(devices::ENCODERS)?,
        bumper: if bumper_sub.is_some() { Some(bus.publisher_on(devices::BUMPER)?) } else { None },
    };
    let mut motors: Subscriber<SpeedRef> = bus.subscriber_on(devices::MOTORS)?;
    // A command left in the service's history by an earlier executive is not ours to forward.
    motors.drain(|_| {})?;

    let report = Arc::new(Mutex::new(BridgeReport {
        domain_id: settings.domain,
        discovery_range: range_name(settings.range).to_string(),
        scan: TopicCounts::new(&c.scan_topic),
        odom: TopicCounts::new(&c.odom_topic),
        bumper: bumper_sub.as_ref().map(|_| TopicCounts::new(&c.bumper_topic)),
        goals: goal_sub.as_ref().map(|_| TopicCounts::new(&c.goal_topic)),
        cmd_vel: CommandCounts { topic: c.cmd_vel_topic.clone(), ..Default::default() },
        ..Default::default()
    }));

    let mut poll = Poll::new().map_err(|e| Error::invalid(format!("ros2: poll: {e}")))?;
    let register = |poll: &mut Poll, source: &mut dyn rustdds::mio1::event::Source, token: usize| {
        poll.registry()
            .register(source, Token(token), Interest::READABLE)
            .map_err(|e| Error::invalid(format!("ros2: poll register: {e}")))
    };
    register(&mut poll, &mut scan_sub, 0)?;
    register(&mut poll, &mut odom_sub, 1)?;
    if let Some(b) = bumper_sub.as_mut() {
        register(&mut poll, b, 2)?;
    }
    if let Some(g) = goal_sub.as_mut() {
        register(&mut poll, g, 3)?;
    }

    let begun = Instant::now();
    let watchdog = Duration::from_millis(c.cmd_vel_watchdog_ms);
    std::thread::scope(|scope| -> Result<()> {
        let out_report = report.clone();
        let commands = scope.spawn(move || forward_commands(motors, cmd_pub, watchdog, stop, &out_report));
        // robeld's modality switches and control-state changes, for the citizen to publish
        let (executive_tx, executive_rx) = std::sync::mpsc::channel::<ExecutiveEvent>();
        if citizen.follows_the_executive() {
            let socket = settings.socket.clone();
            scope.spawn(move || follow(&socket, stop, &executive_tx));
        }

        // The loop, whose error (a bus that failed) also stops the command thread.
        let forward_sensors = || -> Result<()> {
            let mut events = Events::with_capacity(16);
            let mut sensors = Sensors::new(ports, Mounting { yaw_rad: c.laser_yaw_rad }, settings.robot);
            let (mut last_scan_at, mut last_odom_at) = (None, None);
            let mut on_ready = Some(on_ready);
            let timeout = Duration::from_secs_f64(c.discovery_timeout_s);
            let mut next_discovery_check = begun + timeout;
            let status_period = (c.status_period_s > 0.0).then(|| Duration::from_secs_f64(c.status_period_s));
            let mut next_status = status_period.map(|p| begun + p);
            while !stop.load(Ordering::Relaxed) && !commands.is_finished() {
                if let Err(e) = poll.poll(&mut events, Some(Duration::from_millis(100))) {
                    if e.kind() != std::io::ErrorKind::Interrupted {
                        return Err(Error::invalid(format!("ros2: poll: {e}")));
                    }
                }
                let scans = take_all(&scan_sub, &c.scan_topic);
                let odoms = take_all(&odom_sub, &c.odom_topic);
                let bumps = bumper_sub.as_ref().map(|b| take_all(b, &c.bumper_topic)).unwrap_or_default();
                let goals = goal_sub.as_ref().map(|g| take_all(g, &c.goal_topic)).unwrap_or_default();
                let now = Instant::now();
                if !scans.is_empty() {
                    last_scan_at = Some(now);
                }
                if !odoms.is_empty() {
                    last_odom_at = Some(now);
                }
                let mut rep = report.lock().expect("not poisoned");
                for s in &scans {
                    sensors.scan(s, &mut rep.scan)?;
                }
                for o in &odoms {
                    sensors.odom(o, &mut rep.odom)?;
                }
                rep.odom_jumps = sensors.odom_jumps;
                if let Some(counts) = rep.bumper.as_mut() {
                    for b in bumps {
                        sensors.bumper(b, counts)?;
                    }
                }
                for g in goals {
                    let Some(counts) = rep.goals.as_mut() else { break };
                    counts.received += 1;
                    match goal_point(&g, &c.map_frame) {
                        Ok((x, y)) => {
                            // robeld answers at once; still, not on the thread that forwards the sensors.
                            let (socket, report) = (settings.socket.clone(), report.clone());
                            scope.spawn(move || {
                                let sent = navigate(&socket, x, y);
                                let mut rep = report.lock().expect("not poisoned");
                                let counts = rep.goals.as_mut().expect("goals counted");
                                match sent {
                                    Ok(task) => {
                                        tracing::info!("goal ({x:.2}, {y:.2}): robeld's task {task}");
                                        counts.forwarded += 1;
                                    }
                                    Err(reason) => counts.refuse(format!("goal ({x:.2}, {y:.2}): {reason}")),
                                }
                            });
                        }
                        Err(reason) => counts.refuse(reason),
                    }
                }
                citizen.step(sensors.last_odom)?;
                while let Ok(e) = executive_rx.try_recv() {
                    citizen.executive(e)?;
                }
                rep.robel = citizen.counts.clone();
                if rep.scan.forwarded > 0 && rep.odom.forwarded > 0 {
                    if let Some(f) = on_ready.take() {
                        f();
                    }
                }
                let now = Instant::now();
                if now >= next_discovery_check {
                    next_discovery_check = now + timeout;
                    let last_seen = [last_scan_at, last_odom_at];
                    warn_of_silence(settings, &node, &rep, last_seen, now.duration_since(begun), timeout);
                }
                if let (Some(at), Some(p)) = (next_status, status_period) {
                    if now >= at {
                        next_status = Some(now + p);
                        rep.seconds = begun.elapsed().as_secs_f64();
                        tracing::info!("status: {}", serde_json::to_string(&*rep).unwrap_or_default());
                    }
                }
            }
            Ok(())
        };
        let forwarded = forward_sensors();
        stop.store(true, Ordering::SeqCst);
        let commanded = commands.join().map_err(|_| Error::invalid("ros2: the /cmd_vel thread panicked"))?;
        forwarded.and(commanded)
    })?;
    let mut rep = report.lock().expect("not poisoned").clone();
    rep.seconds = begun.elapsed().as_secs_f64();
    drop(node);
    Ok(rep)
}

/// After each discovery period: an error naming the sensor topics nothing
/// ever came on (and how many publishers of each were discovered), a
/// warning for each that went silent after its first messages.
fn warn_of_silence(
    settings: &BridgeSettings,
    node: &Node,
    rep: &BridgeReport,
    last_seen: [Option<Instant>; 2],
    running: Duration,
    timeout: Duration,
) {
    let c = &settings.config;
    let now = Instant::now();
    for (counts, last) in [(&rep.scan, last_seen[0]), (&rep.odom, last_seen[1])] {
        if let Some(at) = last.filter(|at| now.duration_since(*at) >= timeout) {
            tracing::warn!(
                "nothing on {} for {:.1} s ({} received before): has the robot's driver stopped?",
                counts.topic,
                now.duration_since(at).as_secs_f64(),
                counts.received
            );
        }
    }
    let mut never = Vec::new();
    if rep.scan.received == 0 {
        never.push((describe::<msgs::LaserScan>(&c.scan_topic, c.scan_reliability), &c.scan_topic));
    }
    if rep.odom.received == 0 {
        never.push((describe::<msgs::Odometry>(&c.odom_topic, c.odom_reliability), &c.odom_topic));
    }
    if never.is_empty() {
        return;
    }
    let what: Vec<String> =
        never.iter().map(|(d, t)| format!("{d}: {} publisher(s) discovered", node.publisher_count(t))).collect();
    tracing::error!(
        "no ROS 2 robot found: nothing received for {:.0} s on {} in domain {} (discovery range {}); is the robot's \
         driver running, with the same ROS_DOMAIN_ID and ROS_LOCALHOST_ONLY / ROS_AUTOMATIC_DISCOVERY_RANGE? (a \
         discovered publisher that sends nothing may have an incompatible QoS: a reliable reader never matches a \
         best-effort writer)",
        running.as_secs_f64(),
        what.join("; "),
        settings.domain,
        range_name(settings.range)
    );
}

/// robel's motor commands to `/cmd_vel` until `stop`, under the watchdog;
/// a zero Twist at the end.
fn forward_commands(
    mut motors: Subscriber<SpeedRef>,
    cmd_vel: ros2_client::Publisher<Twist>,
    watchdog_time: Duration,
    stop: &AtomicBool,
    report: &Mutex<BridgeReport>,
) -> Result<()> {
    let mut watchdog = CommandWatchdog::new(watchdog_time);
    let publish = |t: Twist| {
        if let Err(e) = cmd_vel.publish(t) {
            tracing::warn!("cannot publish on /cmd_vel: {e:?}");
            report.lock().expect("not poisoned").cmd_vel.publish_errors += 1;
        }
    };
    let mut commands = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let now = devices::monotonic_ns();
        let wait = watchdog.time_left_ns(now).map_or(Duration::from_millis(50), Duration::from_nanos);
        motors.wait(wait.min(Duration::from_millis(50)));
        commands.clear();
        motors.drain(|c| commands.push(*c))?;
        let now = devices::monotonic_ns();
        for c in &commands {
            publish(Twist::planar(c.v_mps, c.omega_radps));
            watchdog.command(now, c.v_mps, c.omega_radps);
        }
        let expired = watchdog.expired(now);
        if expired {
            tracing::warn!("watchdog: no motor command from robel for {watchdog_time:?}: a zero Twist on /cmd_vel");
            publish(Twist::default());
        }
        if !commands.is_empty() || expired {
            let mut rep = report.lock().expect("not poisoned");
            rep.cmd_vel.commands += commands.len() as u64;
            rep.cmd_vel.watchdog_stops += expired as u64;
        }
    }
    publish(Twist::default());
    Ok(())
}
