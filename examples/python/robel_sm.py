"""robel_sm: write a robel sm function in Python.

A process actor is a program that the robel executive spawns from an sm
function manifest's ``exec`` and drives with the step protocol over iceoryx2
shared memory (the Rust reference is ``crates/robel-sm/src/process/``). This
module holds what a Python sm function needs:

- ctypes structures with exactly the layouts (size, alignment, iceoryx2 type
  name) of the Rust messages in ``crates/robel-sm/src/data/`` and of the
  protocol's ``StepCommand`` / ``StepReply``;
- ``DATUM_TYPES``: datum name (as in manifests) -> message type;
- ``Env``: what the executive tells the process in ``ROBEL_*`` variables;
- ``run(step)``: the run loop. It opens the ports the executive named, says
  READY, then carries out START / STEP / STOP commands (a stopped function
  may be started again) until SIGTERM or the death of the executive.

    import robel_sm

    def step(io):
        io.publish("speed_ref", robel_sm.SpeedRef(stamp_ns=io.now_ns, v_mps=0.2))

    sys.exit(robel_sm.run(step))

Needs the PyPI package ``iceoryx2`` of the same minor version as the Rust
crate (0.10).
"""

from __future__ import annotations

import ctypes
import math
import os
import signal
import sys
import tomllib
import traceback
from dataclasses import dataclass, field
from typing import Callable, Optional

try:
    import iceoryx2 as iox2
except ImportError as e:  # pragma: no cover - depends on the interpreter
    raise ImportError(
        f"robel_sm needs the iceoryx2 Python package 0.10.x ({e}); install it with "
        "`pip install 'iceoryx2==0.10.*'` and make sure the manifest's exec runs that python"
    ) from e

# ---------------------------------------------------------------------------
# Messages: #[repr(C)] layouts of crates/robel-sm/src/data/*.rs
# ---------------------------------------------------------------------------

LASER_BEAMS = 361
WAYPOINTS_CAPACITY = 64


class _Message(ctypes.Structure):
    """Base of every robel message; each has a static ``type_name()``, the
    iceoryx2 type name the Rust side declares with ``#[type_name(...)]``."""

    def __repr__(self) -> str:
        parts = []
        for name, _ in self._fields_:
            value = getattr(self, name)
            if isinstance(value, ctypes.Array):
                value = f"[{len(value)} items]"
            parts.append(f"{name}={value}")
        return f"{type(self).__name__}({', '.join(parts)})"


class Pose(_Message):
    _fields_ = [("x_m", ctypes.c_double), ("y_m", ctypes.c_double), ("theta_rad", ctypes.c_double)]

    @staticmethod
    def type_name() -> str:
        return "robel::Pose"


class LaserScan(_Message):
    """A scan: beam i has angle ``angle_min_rad + i * angle_increment_rad`` in
    the robot frame; a beam without a return has a range that is not finite,
    not positive or above ``range_max_m``."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("angle_min_rad", ctypes.c_float),
        ("angle_increment_rad", ctypes.c_float),
        ("range_max_m", ctypes.c_float),
        ("valid_beams", ctypes.c_uint32),
        ("ranges_m", ctypes.c_float * LASER_BEAMS),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::LaserScan"

    def angle_rad(self, i: int) -> float:
        return self.angle_min_rad + i * self.angle_increment_rad

    def has_return(self, i: int) -> bool:
        r = self.ranges_m[i]
        return math.isfinite(r) and 0.0 < r <= self.range_max_m

    def returns(self):
        """(angle_rad, range_m) of every beam with a return."""
        for i in range(LASER_BEAMS):
            if self.has_return(i):
                yield self.angle_rad(i), float(self.ranges_m[i])


class PoseEstimate(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("pose", Pose),
        ("covariance", ctypes.c_double * 9),
        ("confidence", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::PoseEstimate"


class GroundTruth(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("pose", Pose),
        ("v_mps", ctypes.c_double),
        ("omega_radps", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::GroundTruth"


BAND_CAPACITY = 128


class ElasticBand(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("plan_id", ctypes.c_uint32),
        ("len", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
        ("bubbles", (ctypes.c_double * 3) * BAND_CAPACITY),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::ElasticBand"


class Goal(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("goal_id", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
        ("x_m", ctypes.c_double),
        ("y_m", ctypes.c_double),
        ("tolerance_m", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::Goal"


class SpeedRef(_Message):
    _fields_ = [("stamp_ns", ctypes.c_uint64), ("v_mps", ctypes.c_double), ("omega_radps", ctypes.c_double)]

    @staticmethod
    def type_name() -> str:
        return "robel::SpeedRef"


class WheelEncoders(_Message):
    _fields_ = [("stamp_ns", ctypes.c_uint64), ("left_m", ctypes.c_double), ("right_m", ctypes.c_double)]

    @staticmethod
    def type_name() -> str:
        return "robel::WheelEncoders"


class OdoPose(_Message):
    _fields_ = [("stamp_ns", ctypes.c_uint64), ("estimate", PoseEstimate), ("travelled_m", ctypes.c_double)]

    @staticmethod
    def type_name() -> str:
        return "robel::OdoPose"


class Waypoints(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("plan_id", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("len", ctypes.c_uint32),
        ("goal_id", ctypes.c_uint32),
        ("xy_m", (ctypes.c_double * 2) * WAYPOINTS_CAPACITY),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::Waypoints"


class Bumper(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("contact", ctypes.c_uint32),
        ("contacts", ctypes.c_uint32),
        ("x_m", ctypes.c_double),
        ("y_m", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::Bumper"


class Motion(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("v_mps", ctypes.c_double),
        ("omega_radps", ctypes.c_double),
        ("stale", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::Motion"


# ---------------------------------------------------------------------------
# The step protocol: crates/robel-sm/src/process/protocol.rs
# ---------------------------------------------------------------------------

# StepCommand.kind
START, STEP, STOP = 1, 2, 3
# StepReply.status
READY, OK, ERROR = 1, 2, 3

MAX_REQUESTS = 4
NAME_BYTES = 32
MESSAGE_BYTES = 256


class StepCommand(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("sequence", ctypes.c_uint64),
        ("generation", ctypes.c_uint64),
        ("kind", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::StepCommand"


class StepReply(_Message):
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("sequence", ctypes.c_uint64),
        ("generation", ctypes.c_uint64),
        ("status", ctypes.c_uint32),
        ("request_count", ctypes.c_uint32),
        ("requests", (ctypes.c_uint8 * NAME_BYTES) * MAX_REQUESTS),
        ("message", ctypes.c_uint8 * MESSAGE_BYTES),
    ]

    @staticmethod
    def type_name() -> str:
        return "robel::StepReply"


def write_text(text: str, buffer: ctypes.Array) -> None:
    """Copies ``text`` into a NUL-padded byte array, cut at a character boundary."""
    data = text.encode("utf-8")[: len(buffer)]
    data = data.decode("utf-8", errors="ignore").encode("utf-8")  # drop a cut character
    ctypes.memset(buffer, 0, len(buffer))
    ctypes.memmove(buffer, data, len(data))


def read_text(buffer: ctypes.Array) -> str:
    """The text of a NUL-padded byte array (invalid UTF-8 replaced)."""
    data = bytes(buffer)
    return data.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def command_service(function: str) -> str:
    return f"actor/{function}/command"


def reply_service(function: str) -> str:
    return f"actor/{function}/reply"


# ---------------------------------------------------------------------------
# Datum names (manifests' needs/produces, service names robel/<instance>/<datum>)
# ---------------------------------------------------------------------------

DATUM_TYPES: dict[str, type] = {
    "laser_scan": LaserScan,
    "wheel_encoders": WheelEncoders,
    "odo_pose": OdoPose,
    "pose": PoseEstimate,
    "speed_ref": SpeedRef,
    "waypoints": Waypoints,
    "goal": Goal,
    "bumper": Bumper,
    "motion": Motion,
    "ground_truth": GroundTruth,
    "band": ElasticBand,
}

# The Rust layouts (size, alignment); checked at import so that a wrong field
# fails here rather than as a type mismatch when a service is opened.
_LAYOUTS = {
    Pose: (24, 8),
    LaserScan: (1472, 8),
    PoseEstimate: (112, 8),
    GroundTruth: (48, 8),
    ElasticBand: (3096, 8),
    Goal: (40, 8),
    SpeedRef: (24, 8),
    WheelEncoders: (24, 8),
    OdoPose: (128, 8),
    Waypoints: (1048, 8),
    Bumper: (32, 8),
    Motion: (32, 8),
    StepCommand: (32, 8),
    StepReply: (416, 8),
}


def _check(ok: bool, what: str) -> None:
    # Not `assert`: the layouts are checked under `python -O` too.
    if not ok:
        raise AssertionError(f"robel_sm: {what} differs from the Rust layout")


for _t, (_size, _align) in _LAYOUTS.items():
    _check(ctypes.sizeof(_t) == _size, f"{_t.__name__}: size {ctypes.sizeof(_t)} (Rust: {_size})")
    _check(ctypes.alignment(_t) == _align, f"{_t.__name__}: alignment {ctypes.alignment(_t)} (Rust: {_align})")
    _check(_t.type_name() == "robel::" + _t.__name__, f"{_t.__name__}: type name {_t.type_name()}")
_check(StepReply.requests.offset == 32 and StepReply.message.offset == 160, "StepReply's field offsets")
_check(LaserScan.ranges_m.offset == 24, "LaserScan.ranges_m's offset")
_check(Goal.x_m.offset == 16 and PoseEstimate.confidence.offset == 104, "Goal's or PoseEstimate's offsets")
_check(set(DATUM_TYPES.values()) <= set(_LAYOUTS), "the datum table")

# ---------------------------------------------------------------------------
# The environment: crates/robel-sm/src/process/env.rs
# ---------------------------------------------------------------------------


class EnvError(Exception):
    pass


def _list(value: str) -> list[str]:
    return [s.strip() for s in value.split(",") if s.strip()]


@dataclass
class Env:
    """What the executive told this process (``ROBEL_*`` variables)."""

    instance: str
    prefix: str
    function: str
    generation: int
    needs: list[str] = field(default_factory=list)
    produces: list[str] = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    devices: list[str] = field(default_factory=list)
    world: Optional[str] = None
    seed: int = 0

    @staticmethod
    def from_environ(environ=os.environ) -> "Env":
        def required(key: str) -> str:
            value = environ.get(key, "")
            if not value:
                raise EnvError(
                    f"environment variable {key} is not set: a process actor is started by the robel "
                    "executive (a manifest's `exec`), which sets it"
                )
            return value

        def number(key: str, default: Optional[int]) -> int:
            value = environ.get(key, "")
            if not value:
                if default is None:
                    required(key)
                return default
            try:
                return int(value)
            except ValueError:
                raise EnvError(f'environment variable {key}: expected an integer, found "{value}"') from None

        try:
            parameters = tomllib.loads(environ.get("ROBEL_PARAMETERS", ""))
        except tomllib.TOMLDecodeError as e:
            raise EnvError(f"environment variable ROBEL_PARAMETERS: not a TOML table: {e}") from None
        return Env(
            instance=required("ROBEL_INSTANCE"),
            prefix=required("ROBEL_PREFIX"),
            function=required("ROBEL_FUNCTION"),
            generation=number("ROBEL_GENERATION", None),
            needs=_list(environ.get("ROBEL_NEEDS", "")),
            produces=_list(environ.get("ROBEL_PRODUCES", "")),
            parameters=parameters,
            devices=_list(environ.get("ROBEL_DEVICES", "")),
            world=environ.get("ROBEL_WORLD") or None,
            seed=number("ROBEL_SEED", 0),
        )


# ---------------------------------------------------------------------------
# The bus: crates/robel-sm/src/bus/ (same services, same quality of service)
# ---------------------------------------------------------------------------

HISTORY = 1
BUFFER = 2
MAX_PUBLISHERS = 8
MAX_SUBSCRIBERS = 32
MAX_EVENT_PORTS = 32


class Bus:
    """An iceoryx2 node with the executive's prefix; services are
    ``robel/<instance>/<name>``."""

    def __init__(self, instance: str, prefix: str):
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        self.node = (
            iox2.NodeBuilder.new()
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        # As the Rust bus does: remove what dead nodes of this prefix left.
        self.node.try_cleanup_dead_nodes()
        self.instance = instance

    def service_name(self, name: str) -> str:
        return f"robel/{self.instance}/{name}"

    def _pubsub(self, name: str, t: type):
        return (
            self.node.service_builder(iox2.ServiceName.new(self.service_name(name)))
            .publish_subscribe(t)
            .history_size(HISTORY)
            .subscriber_max_buffer_size(BUFFER)
            .enable_safe_overflow(True)
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .open_or_create()
        )

    def _event(self, name: str):
        return (
            self.node.service_builder(iox2.ServiceName.new(self.service_name(name)))
            .event()
            .max_notifiers(MAX_EVENT_PORTS)
            .max_listeners(MAX_EVENT_PORTS)
            .open_or_create()
        )

    def publisher(self, name: str, t: type) -> "Publisher":
        return Publisher(self, name, t)

    def subscriber(self, name: str, t: type, listen: bool = False) -> "Subscriber":
        return Subscriber(self, name, t, listen)


class Publisher:
    """Publishes samples of one type and notifies the service's listeners."""

    def __init__(self, bus: Bus, name: str, t: type):
        self.name, self.type = name, t
        self.port = bus._pubsub(name, t).publisher_builder().create()
        self.notifier = bus._event(name).notifier_builder().create()

    def publish(self, value) -> None:
        if not isinstance(value, self.type):
            raise TypeError(f'"{self.name}" carries {self.type.__name__}, not {type(value).__name__}')
        self.port.send_copy(value)
        self.notifier.notify()


class Subscriber:
    """Receives samples of one type and keeps the latest one."""

    def __init__(self, bus: Bus, name: str, t: type, listen: bool):
        self.name, self.type = name, t
        self.port = bus._pubsub(name, t).subscriber_builder().create()
        self.listener = bus._event(name).listener_builder().create() if listen else None
        self.latest = None

    def drain(self) -> list:
        """Every sample that arrived since the last call, oldest first; keeps the newest."""
        out = []
        while True:
            sample = self.port.receive()
            if sample is None:
                return out
            value = self.type()
            ctypes.memmove(ctypes.byref(value), sample.payload_ptr, ctypes.sizeof(self.type))
            sample.delete()
            out.append(value)
            self.latest = value

    def wait(self, seconds: float) -> None:
        """Waits for a notification for at most ``seconds``; a signal (e.g.
        SIGTERM) ends the wait early."""
        try:
            self.listener.timed_wait(iox2.Duration.from_secs_f64(seconds))
        except iox2.ListenerWaitError:
            pass  # InterruptSignal: the caller looks at why


# ---------------------------------------------------------------------------
# The run loop: crates/robel-sm/src/process/run.rs
# ---------------------------------------------------------------------------

#: How often the loop looks at SIGTERM and at its parent while no command comes.
IDLE_CHECK_S = 0.1


class StepIo:
    """What a step sees: the command's time, the latest input of each datum,
    which inputs are fresh, and where outputs and on-request runs go."""

    def __init__(self, env: Env, now_ns: int, inputs: dict, fresh: set, outputs: dict):
        self.env = env
        self.now_ns = now_ns
        self._inputs, self._fresh, self._outputs = inputs, fresh, outputs
        self.requests: list[str] = []

    @property
    def now_s(self) -> float:
        return self.now_ns * 1e-9

    def latest(self, datum: str):
        """The latest sample of an input (``None`` before the first one)."""
        if datum not in self._inputs:
            raise KeyError(f'"{datum}" is not among the function\'s needs {sorted(self._inputs)}')
        return self._inputs[datum].latest

    def is_fresh(self, datum: str) -> bool:
        """True if a new sample of ``datum`` arrived for this step."""
        return datum in self._fresh

    def publish(self, datum: str, value) -> None:
        port = self._outputs.get(datum)
        if port is None:
            raise RuntimeError(f'published "{datum}", which its manifest does not produce')
        port.publish(value)

    def request(self, function: str) -> None:
        """Asks the executive to run the on-request function ``function``."""
        self.requests.append(function)


_terminated = False


def _on_sigterm(_signum, _frame) -> None:
    global _terminated
    _terminated = True


def _describe(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}"


def run(
    step: Callable[[StepIo], None],
    start: Optional[Callable[[int], None]] = None,
    stop: Optional[Callable[[int], None]] = None,
    env: Optional[Env] = None,
) -> int:
    """Runs an sm function as a process actor of the executive that spawned
    this process, and returns the exit code: 0 after SIGTERM or the
    executive's death, 1 when the environment or the ports are bad.

    ``step(io)`` is called for every STEP command with a :class:`StepIo`;
    ``start(now_ns)`` and ``stop(now_ns)``, if given, for START and STOP. An
    exception in any of them is answered with an ERROR reply carrying its
    message (the executive applies its restart policy); the loop goes on.

    stdout is the executive's (e.g. ``robel sim --json``): ``print`` goes to
    stderr while the loop runs, where the executive logs it.
    """
    sys.stdout = sys.stderr
    try:
        env = env or Env.from_environ()
        bus = Bus(env.instance, env.prefix)
        for d in env.needs + env.produces:
            if d not in DATUM_TYPES:
                raise EnvError(f'datum "{d}" has no message type (known: {", ".join(DATUM_TYPES)})')
        inputs = {d: bus.subscriber(d, DATUM_TYPES[d]) for d in env.needs}
        outputs = {d: bus.publisher(d, DATUM_TYPES[d]) for d in env.produces}
        commands = bus.subscriber(command_service(env.function), StepCommand, listen=True)
        replies = bus.publisher(reply_service(env.function), StepReply)
    except Exception as e:
        print(f"robel_sm: {_describe(e)}", file=sys.stderr)
        return 1

    signal.signal(signal.SIGTERM, _on_sigterm)
    parent = os.getppid()
    replies.publish(StepReply(generation=env.generation, status=READY))
    last_sequence = 0
    while True:
        if _terminated or os.getppid() != parent:
            return 0
        pending = commands.drain()
        if not pending:
            commands.wait(IDLE_CHECK_S)
            continue
        for c in pending:
            if c.generation != env.generation or c.sequence <= last_sequence:
                continue
            last_sequence = c.sequence
            reply = StepReply(stamp_ns=c.stamp_ns, sequence=c.sequence, generation=c.generation, status=OK)
            try:
                if c.kind == START:
                    if start is not None:
                        start(c.stamp_ns)
                elif c.kind == STEP:
                    fresh = {d for d, port in inputs.items() if port.drain()}
                    io = StepIo(env, c.stamp_ns, inputs, fresh, outputs)
                    step(io)
                    if len(io.requests) > MAX_REQUESTS:
                        raise RuntimeError("asked for more on-request runs in one step than a reply holds")
                    for i, name in enumerate(io.requests):
                        write_text(name, reply.requests[i])
                    reply.request_count = len(io.requests)
                elif c.kind == STOP:
                    if stop is not None:
                        stop(c.stamp_ns)
                else:
                    raise RuntimeError(f"unknown command kind {c.kind}")
            except Exception as e:
                traceback.print_exc(file=sys.stderr)
                reply.status = ERROR
                reply.request_count = 0
                write_text(_describe(e), reply.message)
            # After STOP the process stays, idle, until a new START (the
            # executive resumes a stopped function) or SIGTERM.
            replies.publish(reply)
