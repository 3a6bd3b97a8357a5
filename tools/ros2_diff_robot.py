#!/usr/bin/env python3
"""A small differential robot on ROS 2's wire, with Eclipse Cyclone DDS.

It plays what a TurtleBot-class base's drivers serve, without ROS: it
integrates the Twists it receives on /cmd_vel, publishes its odometry on
/odom (nav_msgs/Odometry, its odom frame starting at the start pose) and a
360-beam scan on /scan (sensor_msgs/LaserScan, 0 to 2*pi at 1 degree, +inf
for no return) ray-cast in the walls of a robel world file. It uses the
ROS 2 conventions directly on DDS: topics rt/<name>, type names
<pkg>::msg::dds_::<Type>_, CDR, sensor topics best effort and commands
reliable. A second DDS implementation to test robel's bridge against.

    python3 tools/ros2_diff_robot.py --world config/worlds/ros2_room.toml \
        --start 1.5,1.5,0 --domain 7

On stdout, one JSON object a line: {"event": "ready"}, "pose" (2 Hz),
"stop" / "move" when the commanded (v, w) becomes zero / non-zero, and
"final" at SIGTERM or SIGINT (pose, counts). "pose" also
gives what robel publishes about itself: its pose estimate (/robel/pose),
the map -> odom and odom -> base_link transforms (/tf), and the last modality and control state
(/robel/modality, /robel/control_state). "t" is CLOCK_MONOTONIC in
seconds. Needs `pip install cyclonedds`; loopback-only discovery comes
from CYCLONEDDS_URI (see tests/ros2_bridge.rs).
"""

import argparse
import json
import math
import random
import signal
import sys
import threading
import time
import tomllib
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header = field(default_factory=Header)
    angle_min: float32 = 0.0
    angle_max: float32 = 0.0
    angle_increment: float32 = 0.0
    time_increment: float32 = 0.0
    scan_time: float32 = 0.0
    range_min: float32 = 0.0
    range_max: float32 = 0.0
    ranges: sequence[float32] = field(default_factory=list)
    intensities: sequence[float32] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class PoseWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
    header: Header = field(default_factory=Header)
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = field(default_factory=list)


def yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool = False


@dataclass
class Text(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


def world_segments(path):
    """The wall segments of a robel world file: polylines and boxes."""
    with open(path, "rb") as f:
        world = tomllib.load(f)
    segments = []
    for wall in world.get("walls", []):
        if "polyline" in wall:
            p = wall["polyline"]
            segments += [(p[i], p[i + 1]) for i in range(len(p) - 1)]
        elif "box" in wall:
            b = wall["box"]
            (cx, cy), (w, h) = b["centre"], b["size"]
            a = math.radians(b.get("angle_deg", 0.0))
            c, s = math.cos(a), math.sin(a)
            corners = [(cx + c * dx - s * dy, cy + s * dx + c * dy)
                       for dx, dy in ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2))]
            segments += [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
        elif "polygon" in wall:
            p = wall["polygon"]
            segments += [(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]
    return segments, world.get("robot", {})


def cast(segments, x, y, a, range_max):
    """Distance along bearing a from (x, y) to the nearest wall, or inf."""
    dx, dy = math.cos(a), math.sin(a)
    best = math.inf
    for (x1, y1), (x2, y2) in segments:
        ex, ey = x2 - x1, y2 - y1
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        wx, wy = x1 - x, y1 - y
        t = (wx * ey - wy * ex) / den
        u = (wx * dy - wy * dx) / den
        if t > 0.0 and 0.0 <= u <= 1.0 and t < best:
            best = t
    return best if best <= range_max else math.inf


def stamp(now):
    return Time(sec=int(now), nanosec=int((now - int(now)) * 1e9))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--world", required=True)
    ap.add_argument("--start", default="1.5,1.5,0")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--scan-hz", type=float, default=10.0)
    ap.add_argument("--odom-hz", type=float, default=50.0)
    ap.add_argument("--bumper", default="", help="a std_msgs/Bool topic for the bumper (empty: none)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--goal", default="",
                    help="x,y: send this goal on /goal_pose (as RViz2 does) until the robot is commanded to move")
    ap.add_argument("--faults", action="store_true",
                    help="also publish bad data: scans of a wrong length or with stamps going back, odometry with "
                         "a NaN pose, one jump of the odom frame, NaN and negative beams")
    args = ap.parse_args()

    segments, robot = world_segments(args.world)
    range_max = float(robot.get("laser_range_max_m", 8.0))
    max_v = float(robot.get("max_v_mps", 1.0))
    max_w = float(robot.get("max_omega_radps", 1.5))
    x0, y0, th0 = (float(v) for v in (args.start.split(",") + ["0"])[:3])
    rng = random.Random(args.seed)

    dp = DomainParticipant(args.domain)
    sensor_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5),
                     Policy.DataRepresentation(use_cdrv0_representation=True))
    command_qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.Durability.Volatile,
                      Policy.History.KeepLast(10), Policy.DataRepresentation(use_cdrv0_representation=True))
    scan_w = DataWriter(dp, Topic(dp, "rt/scan", LaserScan), qos=sensor_qos)
    odom_w = DataWriter(dp, Topic(dp, "rt/odom", Odometry), qos=sensor_qos)
    bumper_w = DataWriter(dp, Topic(dp, "rt/" + args.bumper.lstrip("/"), Bool), qos=sensor_qos) if args.bumper else None
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=command_qos)
    # What robel publishes about itself: its pose estimate and map -> odom.
    robel_pose_r = DataReader(dp, Topic(dp, "rt/robel/pose", PoseWithCovarianceStamped), qos=sensor_qos)
    tf_r = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=sensor_qos)
    modality_r = DataReader(dp, Topic(dp, "rt/robel/modality", Text), qos=command_qos)
    state_r = DataReader(dp, Topic(dp, "rt/robel/control_state", Text), qos=command_qos)
    robel_pose = tf = tf_base = robel_modality = robel_state = None
    goal_w = DataWriter(dp, Topic(dp, "rt/goal_pose", PoseStamped), qos=command_qos) if args.goal else None
    next_goal = time.monotonic() + 1.0

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    def say(**kv):
        kv["t"] = time.monotonic()
        print(json.dumps(kv), flush=True)

    # The true pose (world frame) and the odom frame's origin at the start pose.
    x, y, th = x0, y0, th0
    v = w = 0.0
    counts = {"cmd_vel": 0, "stops": 0, "scans": 0, "odoms": 0}
    moving = False
    tick = 0.01
    next_scan = next_odom = next_pose = next_bumper = time.monotonic()
    # --faults: a shift of the odom frame (a reset of the base's odometry) once the robot moves.
    odom_shift = 0.0
    jump_at = None
    last = time.monotonic()
    say(event="ready")
    while not stop.is_set():
        now = time.monotonic()
        for t in cmd_r.take(N=100):
            if not isinstance(t, Twist):
                continue
            counts["cmd_vel"] += 1
            v = max(-max_v, min(max_v, t.linear.x))
            w = max(-max_w, min(max_w, t.angular.z))
            if (v != 0.0 or w != 0.0) and not moving:
                moving = True
                if args.faults and jump_at is None:
                    jump_at = now + 2.0
                say(event="move", v=v, w=w)
            elif v == 0.0 and w == 0.0 and moving:
                moving = False
                counts["stops"] += 1
                say(event="stop", x=x, y=y, theta=th)
        for p in robel_pose_r.take(N=100):
            if isinstance(p, PoseWithCovarianceStamped):
                robel_pose = [p.pose.pose.position.x, p.pose.pose.position.y, yaw(p.pose.pose.orientation)]
        for m in modality_r.take(N=100):
            if isinstance(m, Text):
                robel_modality = m.data
        for m in state_r.take(N=100):
            if isinstance(m, Text):
                robel_state = m.data
        for m in tf_r.take(N=100):
            if isinstance(m, TFMessage):
                for t in m.transforms:
                    tr = t.transform
                    if t.header.frame_id == "map" and t.child_frame_id == "odom":
                        tf = [tr.translation.x, tr.translation.y, yaw(tr.rotation)]
                    elif t.header.frame_id == "odom" and t.child_frame_id == "base_link":
                        tf_base = [tr.translation.x, tr.translation.y, yaw(tr.rotation)]
        if goal_w is not None and not moving and counts["cmd_vel"] == 0 and now >= next_goal:
            next_goal = now + 2.0
            gx, gy = (float(v) for v in args.goal.split(","))
            goal_w.write(PoseStamped(header=Header(stamp=stamp(now), frame_id="map"),
                                     pose=Pose(position=Point(x=gx, y=gy))))
            say(event="goal", x=gx, y=gy)
        dt = now - last
        last = now
        mid = th + 0.5 * w * dt
        x += v * dt * math.cos(mid)
        y += v * dt * math.sin(mid)
        th = math.atan2(math.sin(th + w * dt), math.cos(th + w * dt))
        if now >= next_odom:
            next_odom += 1.0 / args.odom_hz
            # The odom frame: the start pose is its origin.
            c, s = math.cos(-th0), math.sin(-th0)
            ox, oy = c * (x - x0) - s * (y - y0), s * (x - x0) + c * (y - y0)
            oth = th - th0
            if jump_at is not None and now >= jump_at and odom_shift == 0.0:
                odom_shift = 2.0
                counts["faults"] = counts.get("faults", 0) + 1
            o = Odometry(header=Header(stamp=stamp(now), frame_id="odom"), child_frame_id="base_link")
            o.pose.pose.position = Point(x=ox + odom_shift, y=oy)
            if args.faults and counts["odoms"] % 30 == 29:
                o.pose.pose.position = Point(x=math.nan, y=oy)
                counts["faults"] = counts.get("faults", 0) + 1
            o.pose.pose.orientation = Quaternion(z=math.sin(oth / 2), w=math.cos(oth / 2))
            o.twist.twist = Twist(linear=Vector3(x=v), angular=Vector3(z=w))
            odom_w.write(o)
            counts["odoms"] += 1
        if now >= next_scan:
            next_scan += 1.0 / args.scan_hz
            ranges = []
            for k in range(360):
                r = cast(segments, x, y, th + math.radians(k), range_max)
                ranges.append(r + rng.gauss(0.0, 0.005) if math.isfinite(r) else math.inf)
            scan_stamp = now
            if args.faults:
                # Beams without a return, as drivers report them: NaN, negative.
                for k in range(0, 360, 37):
                    ranges[k] = math.nan if k % 2 else -1.0
                if counts["scans"] % 15 == 14:
                    ranges = ranges[:200]
                    counts["faults"] = counts.get("faults", 0) + 1
                elif counts["scans"] % 20 == 19:
                    scan_stamp = now - 1.0
                    counts["faults"] = counts.get("faults", 0) + 1
            scan_w.write(LaserScan(header=Header(stamp=stamp(scan_stamp), frame_id="base_scan"), angle_min=0.0,
                                   angle_max=math.radians(359), angle_increment=math.radians(1),
                                   scan_time=1.0 / args.scan_hz, range_min=0.12, range_max=range_max,
                                   ranges=ranges, intensities=[]))
            counts["scans"] += 1
        if bumper_w is not None and now >= next_bumper:
            next_bumper += 0.05
            bumper_w.write(Bool(data=False))
        if now >= next_pose:
            next_pose += 0.5
            say(event="pose", x=x, y=y, theta=th, v=v, w=w, robel_pose=robel_pose, map_odom=tf, odom_base=tf_base,
                robel_modality=robel_modality, robel_state=robel_state)
        time.sleep(max(0.0, tick - (time.monotonic() - now)))
    say(event="final", x=x, y=y, theta=th, **counts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
