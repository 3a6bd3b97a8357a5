"""go_to_goal: a reactive sm function in Python.

Needs ``goal``, ``laser_scan`` and ``pose``; produces ``speed_ref``: the same
data as the built-in ``nd``, so it can stand in for it in a modality
(``modalities/MPY.toml``).

Each step it brings the goal into the robot frame, then looks at candidate
headings across the laser's field of view: the free distance along each is
how far a corridor as wide as the robot plus a margin runs before it meets a
laser return. It steers to the heading nearest to the goal whose corridor is
free far enough (the goal's distance, capped at ``lookahead_m``; a corridor
free only without the margin, e.g. a gap, costs ``narrow_penalty_rad`` more),
or else to the freest one, with a little hysteresis so that it keeps to one
side of an obstacle. A goal outside the field of view is aimed at through its
edge: the robot turns in place toward it, or follows what hides it. The speed
falls with the heading error, the clearance ahead, the nearest obstacle and
the distance left to the goal. Parameters (a modality's
``[parameters.go_to_goal]`` table) override ``DEFAULTS``; the robot's radius
and speed limits of the world file (``ROBEL_WORLD``) cap them.
"""

import math
import os
import sys
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import robel_sm  # noqa: E402

DEFAULTS = {
    "max_v_mps": 0.8,
    "max_omega_radps": 1.2,
    "robot_radius_m": 0.3,
    "margin_m": 0.3,
    "lookahead_m": 2.5,
    "goal_tolerance_m": 0.3,
    "decel_mps2": 0.5,
    "heading_gain": 1.5,
    "candidate_step_deg": 5.0,
    "narrow_penalty_rad": 0.5,
    "hysteresis": 0.3,
}


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def robot_limits(world_file) -> dict:
    """The robot's radius and speed limits from the world file, if any."""
    if not world_file:
        return {}
    with open(world_file, "rb") as f:
        robot = tomllib.load(f).get("robot", {})
    limits = {}
    if "radius_m" in robot:
        limits["robot_radius_m"] = robot["radius_m"]
    for ours, theirs in (("max_v_mps", "max_v_mps"), ("max_omega_radps", "max_omega_radps")):
        if theirs in robot:
            limits[ours] = min(DEFAULTS[ours], robot[theirs])
    return limits


class GoToGoal:
    def __init__(self, parameters: dict, limits: dict = None):
        unknown = set(parameters) - set(DEFAULTS)
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)} (known: {sorted(DEFAULTS)})")
        p = {**DEFAULTS, **(limits or {}), **parameters}
        for k, v in p.items():
            if not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"parameter {k}: expected a positive number, found {v!r}")
        self.p = p
        self.half_width = p["robot_radius_m"] + p["margin_m"]
        self.situation = "waiting"
        self.last_heading = None

    def start(self, _now_ns: int) -> None:
        self.situation = "waiting"
        self.last_heading = None

    def decide(self, goal, scan, pose) -> tuple:
        """(v, omega) for the latest goal, scan and pose estimate."""
        p = self.p
        dx, dy = goal.x_m - pose.pose.x_m, goal.y_m - pose.pose.y_m
        th = pose.pose.theta_rad
        gx, gy = math.cos(th) * dx + math.sin(th) * dy, -math.sin(th) * dx + math.cos(th) * dy
        d_goal = math.hypot(gx, gy)
        tolerance = goal.tolerance_m if goal.tolerance_m > 0 and math.isfinite(goal.tolerance_m) else p["goal_tolerance_m"]
        if not math.isfinite(d_goal):
            return 0.0, 0.0
        if d_goal <= 0.5 * tolerance:
            self.situation = "arrived"
            self.last_heading = None
            return 0.0, 0.0
        bearing = math.atan2(gy, gx)
        points = [(r * math.cos(a), r * math.sin(a)) for a, r in scan.returns()]
        lo = min(scan.angle_rad(0), scan.angle_rad(robel_sm.LASER_BEAMS - 1))
        hi = max(scan.angle_rad(0), scan.angle_rad(robel_sm.LASER_BEAMS - 1))

        # A goal beside or behind the robot, where the laser does not see, is
        # aimed at through the edge of the field of view: the robot turns in
        # place toward it where it is free, or follows the obstacle that hides it.
        aim = min(max(bearing, lo + 0.35), hi - 0.35)
        needed = min(d_goal, p["lookahead_m"])
        horizon = p["lookahead_m"] + 1.0
        step = math.radians(p["candidate_step_deg"])
        n = int((hi - lo - 0.7) / step)
        candidates = [lo + 0.35 + i * step for i in range(n + 1)] + [aim]
        # Cost of a heading: its angle to the goal, plus a penalty when only
        # the narrow corridor (no margin) is free far enough, e.g. in a gap.
        best, best_cost, best_free = None, math.inf, 0.0
        freest, freest_free = 0.0, -1.0
        for phi in candidates:
            wide, narrow = self.free_distances(points, phi, horizon)
            if narrow > freest_free:
                freest, freest_free = phi, narrow
            if wide >= needed:
                cost = abs(phi - aim)
            elif narrow >= needed:
                cost = abs(phi - aim) + p["narrow_penalty_rad"]
            else:
                continue
            if self.last_heading is not None:
                # Hysteresis: keep to the side chosen before (no dithering at a wall).
                cost += p["hysteresis"] * abs(wrap(phi + th - self.last_heading))
            if cost < best_cost:
                best, best_cost, best_free = phi, cost, narrow
        if best is None:
            heading, free = freest, freest_free
            self.situation = "avoiding"
        else:
            heading, free = best, best_free
            self.situation = "free" if best == bearing == aim else "steering"
        self.last_heading = wrap(heading + th)

        error = wrap(heading)
        omega = max(-p["max_omega_radps"], min(p["max_omega_radps"], p["heading_gain"] * error))
        _, clearance = self.free_distances(points, 0.0, horizon)
        v = p["max_v_mps"] * max(0.0, math.cos(error)) ** 2
        v = min(v, 0.5 * max(0.0, clearance - 0.1), 0.5 * max(0.0, free))
        # Slow down beside obstacles too, but keep creeping while the way ahead is free.
        nearest = min((math.hypot(px, py) for px, py in points), default=math.inf)
        v = min(v, max(0.1, 0.8 * (nearest - p["robot_radius_m"])))
        v = min(v, math.sqrt(2.0 * p["decel_mps2"] * max(0.0, d_goal - 0.5 * tolerance)) + 0.05)
        if abs(error) > math.radians(60):
            v = 0.0
        return v, omega

    def free_distances(self, points, phi: float, horizon: float) -> tuple:
        """How far a corridor along heading ``phi`` (robot frame) runs before
        it meets a point, up to ``horizon``: (with the margin, without it)."""
        c, s = math.cos(phi), math.sin(phi)
        w_wide, w_narrow = self.half_width, self.p["robot_radius_m"] + 0.05
        wide = narrow = horizon
        for px, py in points:
            along = px * c + py * s
            if along <= 0.0 or along >= horizon + w_wide:
                continue
            across = abs(-px * s + py * c)
            if across < w_wide:
                wide = min(wide, max(0.0, along - math.sqrt(w_wide * w_wide - across * across)))
                if across < w_narrow:
                    narrow = min(narrow, max(0.0, along - math.sqrt(w_narrow * w_narrow - across * across)))
        return wide, narrow

    def step(self, io: robel_sm.StepIo) -> None:
        goal, scan, pose = io.latest("goal"), io.latest("laser_scan"), io.latest("pose")
        if goal is None or scan is None or pose is None:
            v, omega = 0.0, 0.0
        else:
            v, omega = self.decide(goal, scan, pose)
        io.publish("speed_ref", robel_sm.SpeedRef(stamp_ns=io.now_ns, v_mps=v, omega_radps=omega))


def main() -> int:
    try:
        env = robel_sm.Env.from_environ()
        function = GoToGoal(env.parameters, robot_limits(env.world))
    except (robel_sm.EnvError, ValueError, OSError, tomllib.TOMLDecodeError) as e:
        print(f"go_to_goal: {e}", file=sys.stderr)
        return 1
    return robel_sm.run(function.step, start=function.start, env=env)


if __name__ == "__main__":
    sys.exit(main())
