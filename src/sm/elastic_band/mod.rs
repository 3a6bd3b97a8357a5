//! `elastic_band`: Quinlan & Khatib's elastic band as a motion generator.
//! Needs `waypoints`, `laser_scan`, `pose`; produces `speed_ref`; asks the
//! planner `m2d` for a plan when it has none or is blocked.
//!
//! Each step:
//! 1. The scan's returns go to the map frame with the pose estimate and into
//!    a short obstacle memory ([`ObstacleMemory`]: `memory_s` seconds, 5 cm
//!    cells), so an obstacle just out of the 180° field of view is not
//!    forgotten at once; remembered points the current scan sees through are
//!    dropped. A [`ClearanceGrid`] of those points gives bubble radii.
//! 2. A plan (`Waypoints` with a new `plan_id` or `goal_id`) resets the band:
//!    bubbles from the robot along the path up to `horizon_m` of path length.
//!    No plan yet, or `status` = no path: stop and request `m2d` (at most
//!    once per `replan_period_s`).
//! 3. The first bubble moves to the robot, passed bubbles are dropped, the
//!    far end advances along the plan to keep `horizon_m` of band (skipping
//!    past a sub-goal that lies in an obstacle), and the band is deformed
//!    `iterations` times ([`Band::deform`]: contraction, repulsion, tangential
//!    component removed, insertion and deletion, endpoints fixed).
//! 4. If a bubble's clearance stays below `safety_margin_m` (or two bubbles
//!    stop overlapping) after deformation, the band is broken there. A break
//!    farther than `stop_distance_m` along the band only slows the robot (it
//!    can stop `stop_distance_m` short of it): the free part of the band is
//!    followed, and the break may still open as the robot comes closer and
//!    sees more. A break within `stop_distance_m` *blocks* the band: v = ω = 0,
//!    and once blocked for `replan_after_s` it requests `m2d` again (at most
//!    once per `replan_period_s`). `m2d` plans on the known map only, so an
//!    unmapped obstacle across the path gives the same plan and the same
//!    blocked band: the trap the paper names as the band's weakness.
//! 5. Otherwise the robot steers toward the band's point `lookahead_m` ahead:
//!    it turns in place when that point is more than `rotate_in_place_deg`
//!    off its heading, else v is limited by the heading error, the band's
//!    clearance (`clearance_full_speed_m`), its curvature
//!    (`lateral_accel_mps2`) and the distance left to the goal.
//!
//! The band cannot see the goal: a new goal reaches it as a new plan.
//! After [`SmFunction::start`] the plan on the bus is considered stale (it
//! may be from another place) and a fresh one is requested.

use serde::Deserialize;

pub mod band;

use super::obstacle_memory::ObstacleMemory;
use super::{parse_params, FunctionEnv};
use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{ElasticBand as BandMessage, LaserScan, Pose, PoseEstimate, SpeedRef, Waypoints};
use crate::device::RobotSpec;
use crate::error::{Error, Result};
use band::{Band, BandConfig, ClearanceGrid};

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: crate::sm::wiring::Wiring = crate::sm::wiring::Wiring {
    reads: &[<Waypoints as Datum>::NAME, <LaserScan as Datum>::NAME, <PoseEstimate as Datum>::NAME],
    writes: &[<SpeedRef as Datum>::NAME, <BandMessage as Datum>::NAME],
};

/// The function's name in manifests and modality files.
pub const NAME: &str = "elastic_band";
/// The on-request planner asked for paths.
pub const PLANNER: &str = "m2d";

/// Side of the cells of the clearance grid, m.
const GRID_CELL_M: f64 = 0.3;
/// Step by which the band's far end advances along the plan, m.
const EXTEND_STEP_M: f64 = 0.5;

/// Parameters of `elastic_band` (`[parameters.elastic_band]` of a modality file).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElasticBandParams {
    /// Largest linear speed, m/s; capped by the robot's `max_v_mps`.
    pub max_speed_mps: f64,
    /// Path length the band covers ahead of the robot, m.
    pub horizon_m: f64,
    /// Deformation iterations per step.
    pub iterations: usize,
    /// λ of the insertion rule (bubbles inserted when centres are farther than λ(ρ_i + ρ_{i+1})).
    pub overlap: f64,
    /// k_c, contraction gain (dimensionless).
    pub contraction_gain: f64,
    /// k_r, repulsion gain, 1/m.
    pub repulsion_gain: f64,
    /// ρ_0: clearance under which obstacles repel the band, m.
    pub influence_m: f64,
    /// α: bubble step per unit force and unit radius (dimensionless).
    pub step_gain: f64,
    /// Largest bubble radius, m.
    pub rho_max_m: f64,
    /// Largest number of bubbles.
    pub max_bubbles: usize,
    /// Smallest clearance of a valid bubble (beyond the robot's radius), m.
    pub safety_margin_m: f64,
    /// How long laser points are remembered, s.
    pub memory_s: f64,
    /// Distance along the band of the point the robot steers to, m.
    pub lookahead_m: f64,
    /// Heading error above which the robot turns in place, degrees.
    pub rotate_in_place_deg: f64,
    /// ω per radian of heading error, 1/s (saturated at the robot's limit).
    pub heading_gain: f64,
    /// Band clearance from which the robot may go at full speed, m.
    pub clearance_full_speed_m: f64,
    /// Lateral acceleration allowed along the band's curvature, m/s².
    pub lateral_accel_mps2: f64,
    /// Distance to the plan's last point at which the robot stops, m.
    pub goal_tolerance_m: f64,
    /// A break of the band nearer than this (arc length from the robot, m)
    /// stops the robot; a farther one only limits its speed.
    pub stop_distance_m: f64,
    /// How long the band stays blocked before a new plan is requested, s.
    pub replan_after_s: f64,
    /// Shortest interval between two plan requests, s.
    pub replan_period_s: f64,
}

impl Default for ElasticBandParams {
    fn default() -> Self {
        let band = BandConfig::default();
        Self {
            max_speed_mps: 0.9,
            horizon_m: 8.0,
            iterations: 5,
            overlap: band.overlap,
            contraction_gain: band.contraction_gain,
            repulsion_gain: band.repulsion_gain,
            influence_m: band.influence_m,
            step_gain: band.step_gain,
            rho_max_m: band.rho_max_m,
            max_bubbles: band.max_bubbles,
            safety_margin_m: 0.05,
            memory_s: 1.5,
            lookahead_m: 0.8,
            rotate_in_place_deg: 60.0,
            heading_gain: 2.0,
            clearance_full_speed_m: 0.5,
            lateral_accel_mps2: 0.6,
            goal_tolerance_m: 0.25,
            stop_distance_m: 1.0,
            replan_after_s: 1.0,
            replan_period_s: 3.0,
        }
    }
}

fn bad_param(key: &str, expected: &str, found: impl std::fmt::Display) -> Error {
    Error::invalid(format!("parameters of \"{NAME}\": key '{key}': expected {expected}, found {found}"))
}

fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad_param(key, "a positive number", v))
    }
}

impl ElasticBandParams {
    /// Checks every value; errors name the function and the key.
    pub fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("max_speed_mps", self.max_speed_mps),
            ("horizon_m", self.horizon_m),
            ("contraction_gain", self.contraction_gain),
            ("repulsion_gain", self.repulsion_gain),
            ("influence_m", self.influence_m),
            ("step_gain", self.step_gain),
            ("rho_max_m", self.rho_max_m),
            ("safety_margin_m", self.safety_margin_m),
            ("memory_s", self.memory_s),
            ("lookahead_m", self.lookahead_m),
            ("heading_gain", self.heading_gain),
            ("clearance_full_speed_m", self.clearance_full_speed_m),
            ("lateral_accel_mps2", self.lateral_accel_mps2),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("stop_distance_m", self.stop_distance_m),
            ("replan_after_s", self.replan_after_s),
            ("replan_period_s", self.replan_period_s),
        ] {
            positive(key, v)?;
        }
        if !(self.overlap > 0.0 && self.overlap <= 1.0) {
            return Err(bad_param("overlap", "a number in (0, 1]", self.overlap));
        }
        if !(1..=100).contains(&self.iterations) {
            return Err(bad_param("iterations", "an integer in [1, 100]", self.iterations));
        }
        if !(3..=10_000).contains(&self.max_bubbles) {
            return Err(bad_param("max_bubbles", "an integer in [3, 10000]", self.max_bubbles));
        }
        if !(self.rotate_in_place_deg > 0.0 && self.rotate_in_place_deg <= 180.0) {
            return Err(bad_param("rotate_in_place_deg", "a number of degrees in (0, 180]", self.rotate_in_place_deg));
        }
        Ok(())
    }
}

/// What the band is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandState {
    /// No pose or scan yet (or a non-finite pose): stopped.
    NoInput,
    /// No usable plan for the current goal: stopped, a plan requested.
    NoPlan,
    /// Following a collision-free band.
    Following,
    /// The band cannot be made collision-free: stopped, replans requested.
    Blocked,
    /// At the plan's last point: stopped.
    Arrived,
}

/// The plan the band follows: its path with cumulative lengths, and how far
/// along it the band's far end is.
#[derive(Debug, Clone)]
struct Plan {
    plan_id: u32,
    goal_id: u32,
    path: Vec<[f64; 2]>,
    cum_m: Vec<f64>,
    end_s_m: f64,
}

impl Plan {
    /// The plan of `w`, if it is a valid path of finite points.
    fn new(w: &Waypoints) -> Option<Plan> {
        if w.status != Waypoints::STATUS_OK || w.len == 0 || w.len as usize > w.xy_m.len() {
            return None;
        }
        let path: Vec<[f64; 2]> = w.as_slice().to_vec();
        if path.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return None;
        }
        let mut cum_m = vec![0.0];
        for k in 1..path.len() {
            let d = (path[k][0] - path[k - 1][0]).hypot(path[k][1] - path[k - 1][1]);
            cum_m.push(cum_m[k - 1] + d);
        }
        Some(Plan { plan_id: w.plan_id, goal_id: w.goal_id, path, cum_m, end_s_m: 0.0 })
    }

    fn length_m(&self) -> f64 {
        *self.cum_m.last().expect("a plan has a point")
    }

    fn goal(&self) -> [f64; 2] {
        *self.path.last().expect("a plan has a point")
    }

    fn point_at(&self, s: f64) -> [f64; 2] {
        for k in 1..self.path.len() {
            if s <= self.cum_m[k] {
                let d = self.cum_m[k] - self.cum_m[k - 1];
                let t = if d > 0.0 { ((s - self.cum_m[k - 1]) / d).clamp(0.0, 1.0) } else { 1.0 };
                let (a, b) = (self.path[k - 1], self.path[k]);
                return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            }
        }
        self.goal()
    }

    /// Arc length of the point of the path nearest to `p`.
    fn project(&self, p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for k in 1..self.path.len() {
            let (a, b) = (self.path[k - 1], self.path[k]);
            let e = [b[0] - a[0], b[1] - a[1]];
            let l2 = e[0] * e[0] + e[1] * e[1];
            let t = if l2 > 0.0 { (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
            let d = (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1]);
            if d < best.0 {
                best = (d, self.cum_m[k - 1] + t * l2.sqrt());
            }
        }
        best.1
    }

    /// The path's vertices strictly after `s0` up to `s1`, then the point at `s1`.
    fn points_between(&self, s0: f64, s1: f64) -> Vec<[f64; 2]> {
        let mut out: Vec<[f64; 2]> =
            (0..self.path.len()).filter(|&k| self.cum_m[k] > s0 && self.cum_m[k] < s1).map(|k| self.path[k]).collect();
        out.push(self.point_at(s1));
        out
    }
}

/// Everything the function needs, resolved from parameters and robot.
#[derive(Debug, Clone)]
struct Config {
    p: ElasticBandParams,
    band: BandConfig,
    max_speed_mps: f64,
    max_omega_radps: f64,
    decel_mps2: f64,
    keep_m: f64,
}

/// The `elastic_band` sm function.
#[derive(Debug, Clone)]
pub struct ElasticBand {
    cfg: Config,
    band: Band,
    plan: Option<Plan>,
    /// (plan_id, goal_id) of a plan that is not to be used (stale or invalid).
    ignored_plan: Option<(u32, u32)>,
    fresh_plan_needed: bool,
    memory: ObstacleMemory,
    last_scan_stamp_ns: Option<u64>,
    last_request_ns: Option<u64>,
    blocked_since_ns: Option<u64>,
    state: BandState,
}

impl ElasticBand {
    pub fn new(params: &ElasticBandParams, robot: &RobotSpec) -> Result<Self> {
        params.validate()?;
        if !(robot.radius_m.is_finite() && robot.radius_m > 0.0) {
            return Err(Error::invalid(format!(
                "\"{NAME}\": the robot's radius_m must be positive, found {}",
                robot.radius_m
            )));
        }
        let band = BandConfig {
            robot_radius_m: robot.radius_m,
            rho_max_m: params.rho_max_m,
            overlap: params.overlap,
            contraction_gain: params.contraction_gain,
            repulsion_gain: params.repulsion_gain,
            influence_m: params.influence_m,
            step_gain: params.step_gain,
            max_bubbles: params.max_bubbles,
            ..BandConfig::default()
        };
        let cfg = Config {
            p: params.clone(),
            band: band.clone(),
            max_speed_mps: params.max_speed_mps.min(robot.max_v_mps),
            max_omega_radps: robot.max_omega_radps,
            decel_mps2: 0.5 * robot.max_accel_mps2,
            keep_m: robot.laser_range_max_m + 1.0,
        };
        Ok(Self {
            cfg,
            band: Band::new(band),
            plan: None,
            ignored_plan: None,
            fresh_plan_needed: false,
            memory: ObstacleMemory::default(),
            last_scan_stamp_ns: None,
            last_request_ns: None,
            blocked_since_ns: None,
            state: BandState::NoInput,
        })
    }

    /// What the band did at the last step.
    pub fn state(&self) -> BandState {
        self.state
    }

    /// The current band (empty without a plan).
    pub fn band(&self) -> &Band {
        &self.band
    }

    /// The remembered obstacle points.
    pub fn memory(&self) -> &ObstacleMemory {
        &self.memory
    }

    fn request_plan(&mut self, io: &mut StepIo<'_>, now_ns: u64) {
        let period_ns = (self.cfg.p.replan_period_s * 1e9) as u64;
        if self.last_request_ns.is_none_or(|t| now_ns.saturating_sub(t) >= period_ns) {
            tracing::debug!(function = NAME, planner = PLANNER, state = ?self.state, "plan requested");
            io.request(PLANNER);
            self.last_request_ns = Some(now_ns);
        }
    }

    /// Takes a new plan from `w` if it differs from the band's; `false` if there is no usable plan.
    fn take_plan(&mut self, w: Option<Waypoints>, grid: &ClearanceGrid, robot: [f64; 2]) -> bool {
        let Some(w) = w else {
            self.fresh_plan_needed = false;
            self.plan = None;
            return false;
        };
        let ids = (w.plan_id, w.goal_id);
        if self.fresh_plan_needed {
            self.fresh_plan_needed = false;
            self.ignored_plan = Some(ids);
            self.plan = None;
        }
        if self.ignored_plan == Some(ids) {
            return false;
        }
        if self.plan.as_ref().is_some_and(|p| (p.plan_id, p.goal_id) == ids) {
            return true;
        }
        let Some(mut plan) = Plan::new(&w) else {
            if w.status == Waypoints::STATUS_OK {
                tracing::warn!(function = NAME, plan_id = w.plan_id, "waypoints without finite points ignored");
            }
            self.ignored_plan = Some(ids);
            self.plan = None;
            return false;
        };
        let s0 = plan.project(robot);
        plan.end_s_m = (s0 + self.cfg.p.horizon_m).min(plan.length_m());
        let mut points = vec![robot];
        points.extend(plan.points_between(s0, plan.end_s_m));
        self.band.reset(grid, &points);
        self.plan = Some(plan);
        self.blocked_since_ns = None;
        true
    }

    /// Keeps `horizon_m` of band ahead and its far end out of obstacles.
    fn extend_band(&mut self, grid: &ClearanceGrid) {
        let Some(plan) = self.plan.as_mut() else { return };
        let length = plan.length_m();
        let margin = self.cfg.p.safety_margin_m;
        let mut band_length = self.band.length_m();
        while plan.end_s_m < length {
            let end_blocked = self.band.bubbles().last().is_some_and(|b| b.rho_m < margin);
            if band_length >= self.cfg.p.horizon_m && !end_blocked {
                break;
            }
            let s1 = (plan.end_s_m + EXTEND_STEP_M).min(length);
            let points = plan.points_between(plan.end_s_m, s1);
            let before = self.band.bubbles().last().map(|b| b.center);
            self.band.extend(grid, &points);
            if let Some(a) = before {
                let mut prev = a;
                for p in &points {
                    band_length += (p[0] - prev[0]).hypot(p[1] - prev[1]);
                    prev = *p;
                }
            }
            plan.end_s_m = s1;
        }
    }

    /// The speed reference toward the band's look-ahead point; `break_m`:
    /// arc length to the band's first break, if any (beyond `stop_distance_m`).
    fn follow(&self, pose: &Pose, break_m: Option<f64>) -> (f64, f64) {
        let p = &self.cfg.p;
        let Some(target) = self.band.point_at(p.lookahead_m) else { return (0.0, 0.0) };
        let (dx, dy) = (target[0] - pose.x_m, target[1] - pose.y_m);
        let (s, c) = pose.theta_rad.sin_cos();
        let alpha = (-s * dx + c * dy).atan2(c * dx + s * dy);
        let w_max = self.cfg.max_omega_radps;
        let omega = (p.heading_gain * alpha).clamp(-w_max, w_max);
        let rotate = p.rotate_in_place_deg.to_radians();
        if alpha.abs() > rotate || (dx == 0.0 && dy == 0.0) {
            return (0.0, if dx == 0.0 && dy == 0.0 { 0.0 } else { omega });
        }
        let v_max = self.cfg.max_speed_mps;
        let v_heading = v_max * (1.0 - alpha.abs() / rotate).max(0.0);
        let near = 2.0 * p.lookahead_m.max(1.0);
        let rho = self.band.min_rho_within(near);
        let v_clear = v_max * (rho / p.clearance_full_speed_m).clamp(0.2, 1.0);
        let kappa = self.band.max_curvature_within(near);
        let v_curve = if kappa > 1e-9 { (p.lateral_accel_mps2 / kappa).sqrt() } else { f64::INFINITY };
        let at_goal = self.plan.as_ref().is_some_and(|pl| pl.end_s_m >= pl.length_m());
        let v_goal = if at_goal { (2.0 * self.cfg.decel_mps2 * self.band.length_m()).sqrt() } else { f64::INFINITY };
        let v_break =
            break_m.map_or(f64::INFINITY, |d| (2.0 * self.cfg.decel_mps2 * (d - p.stop_distance_m).max(0.0)).sqrt());
        (v_heading.min(v_clear).min(v_curve).min(v_goal).min(v_break), omega)
    }

    /// One step on the latest inputs: the new state and speed reference.
    fn run(&mut self, io: &mut StepIo<'_>) -> (BandState, f64, f64) {
        let now = io.now_ns();
        let (Some(pose), Some(scan)) = (io.latest::<PoseEstimate>(), io.latest::<LaserScan>()) else {
            return (BandState::NoInput, 0.0, 0.0);
        };
        let pose = pose.pose;
        if !(pose.x_m.is_finite() && pose.y_m.is_finite() && pose.theta_rad.is_finite()) {
            return (BandState::NoInput, 0.0, 0.0);
        }
        if self.last_scan_stamp_ns != Some(scan.stamp_ns) {
            let memory_ns = (self.cfg.p.memory_s * 1e9) as u64;
            self.memory.update(&scan, &pose, now.max(scan.stamp_ns), memory_ns, self.cfg.keep_m);
            self.last_scan_stamp_ns = Some(scan.stamp_ns);
        }
        let grid = ClearanceGrid::new(&self.memory.points(), GRID_CELL_M);
        let robot = [pose.x_m, pose.y_m];
        if !self.take_plan(io.latest::<Waypoints>(), &grid, robot) {
            self.band = Band::new(self.cfg.band.clone());
            self.request_plan(io, now);
            return (BandState::NoPlan, 0.0, 0.0);
        }
        self.band.set_start(&grid, robot);
        self.band.refresh(&grid);
        self.extend_band(&grid);
        for _ in 0..self.cfg.p.iterations {
            self.band.deform(&grid);
        }
        let plan = self.plan.as_ref().expect("a plan was taken");
        let goal = plan.goal();
        if plan.end_s_m >= plan.length_m()
            && (goal[0] - robot[0]).hypot(goal[1] - robot[1]) <= self.cfg.p.goal_tolerance_m
        {
            self.blocked_since_ns = None;
            return (BandState::Arrived, 0.0, 0.0);
        }
        let break_m = self.band.first_blocked(self.cfg.p.safety_margin_m).map(|i| self.band.arc_length_to(i));
        if break_m.is_some_and(|d| d <= self.cfg.p.stop_distance_m) {
            let since = *self.blocked_since_ns.get_or_insert(now);
            if now.saturating_sub(since) >= (self.cfg.p.replan_after_s * 1e9) as u64 {
                self.request_plan(io, now);
            }
            return (BandState::Blocked, 0.0, 0.0);
        }
        self.blocked_since_ns = None;
        let (v, w) = self.follow(&pose, break_m);
        (BandState::Following, v, w)
    }
}

/// Creates `elastic_band` from its modality parameters.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let p: ElasticBandParams = parse_params(NAME, params)?;
    Ok(Box::new(ElasticBand::new(&p, &env.robot)?))
}

impl SmFunction for ElasticBand {
    fn start(&mut self, _now_ns: u64) -> Result<()> {
        self.fresh_plan_needed = true;
        self.plan = None;
        self.band = Band::new(self.cfg.band.clone());
        self.memory.clear();
        self.last_scan_stamp_ns = None;
        self.last_request_ns = None;
        self.blocked_since_ns = None;
        self.state = BandState::NoInput;
        Ok(())
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let (state, v, w) = self.run(io);
        if state != self.state {
            tracing::debug!(function = NAME, state = ?state, bubbles = self.band.bubbles().len(), "band state");
            self.state = state;
        }
        io.publish(SpeedRef { stamp_ns: io.now_ns(), v_mps: v, omega_radps: w });
        io.publish(self.band_message(io.now_ns()));
        Ok(())
    }
}

impl ElasticBand {
    /// The band as it is after this step, for display (datum `band`).
    fn band_message(&self, now_ns: u64) -> BandMessage {
        let state = match self.state {
            BandState::NoInput => BandMessage::STATE_NO_INPUT,
            BandState::NoPlan => BandMessage::STATE_NO_PLAN,
            BandState::Following => BandMessage::STATE_FOLLOWING,
            BandState::Blocked => BandMessage::STATE_BLOCKED,
            BandState::Arrived => BandMessage::STATE_ARRIVED,
        };
        let bubbles: Vec<[f64; 3]> = self.band.bubbles().iter().map(|b| [b.center[0], b.center[1], b.rho_m]).collect();
        let plan_id = self.plan.as_ref().map_or(0, |p| p.plan_id);
        BandMessage::from_bubbles(now_ns, plan_id, state, &bubbles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::sm::motion_scene::{drive, env, Run, Scene};

    fn robot() -> RobotSpec {
        RobotSpec::default()
    }

    fn band_fn() -> ElasticBand {
        ElasticBand::new(&ElasticBandParams::default(), &robot()).unwrap()
    }

    /// `elastic_band` that records its state at every step.
    struct Recorder {
        band: ElasticBand,
        states: Vec<BandState>,
    }

    impl SmFunction for Recorder {
        fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
            self.band.step(io)?;
            self.states.push(self.band.state());
            Ok(())
        }
    }

    /// What a run with a stand-in planner recorded.
    struct BandRun {
        run: Run,
        states: Vec<BandState>,
        /// Times (s) at which a plan was requested.
        requests_s: Vec<f64>,
        band: ElasticBand,
    }

    /// Drives the band toward `goal` in `scene`. The stand-in for `m2d` knows
    /// no obstacle (they are all unmapped): on request it plans the straight
    /// line from the robot to the goal, with a new plan id.
    fn follow(scene: &Scene, start: Pose, goal: [f64; 2], seconds: f64) -> BandRun {
        let mut f = Recorder { band: band_fn(), states: Vec::new() };
        let mut io = MemoryIo::new();
        let mut requests_s = Vec::new();
        let mut plan_id = 0;
        let run = drive(&mut f, &mut io, scene, &robot(), start, seconds, |io, t_ns, pose| {
            for r in io.take_requests() {
                assert_eq!(r, PLANNER);
                requests_s.push(t_ns as f64 * 1e-9 - 0.1); // asked at the previous step
                plan_id += 1;
                let mut w = Waypoints::from_points(t_ns, plan_id, &[[pose.x_m, pose.y_m], goal]);
                w.goal_id = 7;
                io.put(w);
            }
            true
        });
        BandRun { run, states: f.states, requests_s, band: f.band }
    }

    fn describe(r: &BandRun) -> String {
        r.run
            .poses
            .iter()
            .zip(&r.states)
            .zip(&r.run.commands)
            .step_by(10)
            .map(|((p, s), c)| format!("({:.2}, {:.2}, {:.2}) v {:.2} {s:?}", p.x_m, p.y_m, p.theta_rad, c.v_mps))
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn follows_a_straight_path_in_free_space_at_near_max_speed() {
        let r = follow(&Scene::default(), Pose::new(0.0, 0.0, 0.0), [15.0, 0.0], 40.0);
        assert_eq!(r.states[0], BandState::NoPlan);
        assert_eq!(r.requests_s.len(), 1, "one plan asked for");
        assert!(r.requests_s[0].abs() < 1e-9, "at once: {:?}", r.requests_s);
        assert_eq!(r.states.last(), Some(&BandState::Arrived), "{}", describe(&r));
        assert!(r.run.last_pose().distance_to(&Pose::new(15.0, 0.0, 0.0)) < 0.3);
        assert!(r.run.poses.iter().all(|p| p.y_m.abs() < 0.02));
        let top = r.run.commands.iter().map(|c| c.v_mps).fold(0.0, f64::max);
        assert!(top >= 0.85, "near the 0.9 m/s maximum: {top}");
        let arrived = r.states.iter().position(|s| *s == BandState::Arrived).unwrap();
        let mean = 15.0 / (arrived as f64 * 0.1);
        assert!(mean > 0.7, "average speed {mean}");
    }

    #[test]
    fn deforms_around_a_small_obstacle_beside_the_path() {
        // A 0.3 m post whose surface is 0.15 m from the planned line: the robot must swerve.
        let scene = Scene::default().disc(5.0, 0.3, 0.15);
        let r = follow(&scene, Pose::new(0.0, 0.0, 0.0), [10.0, 0.0], 40.0);
        assert_eq!(r.states.last(), Some(&BandState::Arrived), "{}", describe(&r));
        assert!(r.run.min_clearance_m > 0.0, "collision: {}", r.run.min_clearance_m);
        let lowest = r.run.poses.iter().map(|p| p.y_m).fold(f64::INFINITY, f64::min);
        assert!(lowest < -0.1, "swerved away from the post: {lowest}");
        assert_eq!(r.requests_s.len(), 1, "deformation alone cleared the post: {:?}", r.requests_s);
    }

    #[test]
    fn is_blocked_by_a_wall_of_unmapped_obstacles_and_stops() {
        // Posts 0.4 m wide every 0.5 m across the way: no gap the robot fits in.
        let mut scene = Scene::default();
        for k in -8..=8 {
            scene = scene.disc(10.0, 0.5 * k as f64, 0.2);
        }
        let r = follow(&scene, Pose::new(0.0, 0.0, 0.0), [16.0, 0.0], 40.0);
        assert_eq!(r.states.last(), Some(&BandState::Blocked), "{}", describe(&r));
        let end = r.run.last_pose();
        // The break is seen from the start (8 m of band); the robot drives up to it and stops short.
        assert!(end.x_m > 7.5 && end.x_m < 9.5, "drove up to the posts, then stopped: {end:?}");
        assert!(r.run.min_clearance_m > 0.0, "collision: {}", r.run.min_clearance_m);
        let tail = &r.run.commands[r.run.commands.len() - 50..];
        assert!(tail.iter().all(|c| c.v_mps == 0.0 && c.omega_radps == 0.0));
        assert!(r.run.poses[r.run.poses.len() - 50..].iter().all(|p| p.distance_to(&end) < 1e-6), "stopped");
        // It asks for new plans, never more often than every 3 s; each one is the same line and stays blocked.
        assert!(r.requests_s.len() >= 5, "{:?}", r.requests_s);
        assert!(r.requests_s.windows(2).skip(1).all(|w| w[1] - w[0] >= 3.0 - 1e-9), "{:?}", r.requests_s);
        assert!(r.band.band().first_blocked(0.05).is_some());
    }

    /// Whether `nd` with its default parameters reaches `goal` within `seconds`.
    fn nd_reaches(scene: &Scene, start: Pose, goal: [f64; 2], seconds: f64) -> bool {
        use crate::data::Goal;
        use crate::sm::nd::{Nd, NdParams, Situation};
        let mut nd = Nd::new(&NdParams::default(), &robot()).unwrap();
        let mut io = MemoryIo::new();
        io.put(Goal { goal_id: 1, x_m: goal[0], y_m: goal[1], tolerance_m: 0.3, ..Goal::default() });
        drive(&mut nd, &mut io, scene, &robot(), start, seconds, |_, _, _| true);
        nd.situation() == Situation::GoalReached
    }

    #[test]
    fn drives_towards_a_break_far_ahead_and_passes_when_it_opens() {
        // Seen from the start, the straight band crosses the posts (broken);
        // closer, the gaps of 1.2-1.5 m appear and the band deforms through one.
        let (start, goal) = (Pose::new(0.0, 0.3, 0.0), [9.0, 0.0]);
        for shift in [0.0, 0.25, 0.5, 0.75, 1.0, 1.25] {
            let r = follow(&Scene::post_field(shift), start, goal, 60.0);
            assert!(r.run.min_clearance_m > 0.0, "shift {shift}: collision {}", r.run.min_clearance_m);
            assert_eq!(r.states.last(), Some(&BandState::Arrived), "shift {shift}\n{}", describe(&r));
        }
    }

    #[test]
    fn a_row_of_chairs_with_its_gap_off_the_plan_traps_the_band_but_not_nd() {
        let (start, goal) = (Pose::new(0.0, 0.0, 0.0), [10.0, 0.0]);
        for gap_y in [2.0, 3.0, -2.5] {
            let scene = Scene::default().chair_row(5.0, gap_y, 1.5);
            let r = follow(&scene, start, goal, 60.0);
            assert!(r.run.min_clearance_m > 0.0, "gap at {gap_y}: collision {}", r.run.min_clearance_m);
            assert_eq!(r.states.last(), Some(&BandState::Blocked), "gap at {gap_y}\n{}", describe(&r));
            let end = r.run.last_pose();
            assert!(end.x_m > 3.0, "gap at {gap_y}: drove up to the row before stopping: {end:?}");
            assert!(r.requests_s.len() >= 10, "replans that give the same blocked band: {:?}", r.requests_s);
            assert!(nd_reaches(&scene, start, goal, 90.0), "gap at {gap_y}: ND finds the gap");
        }
        let straight = Scene::default().chair_row(5.0, 0.0, 1.5);
        assert_eq!(follow(&straight, start, goal, 60.0).states.last(), Some(&BandState::Arrived), "a gap on the plan");
    }

    #[test]
    fn bad_parameters_are_errors_naming_the_function_and_key() {
        let table = |t: &str| -> toml::Table { toml::from_str(t).unwrap() };
        let err = |t: &str| create(&table(t), &mut env()).err().expect("an error").to_string();
        let e = err("max_speed = 0.9");
        assert!(e.contains("\"elastic_band\"") && e.contains("max_speed"), "{e}");
        let e = err("overlap = 1.5");
        assert!(e.contains("\"elastic_band\"") && e.contains("'overlap'") && e.contains("1.5"), "{e}");
        let e = err("horizon_m = -2.0");
        assert!(e.contains("horizon_m"), "{e}");
        let e = err("iterations = 0");
        assert!(e.contains("iterations"), "{e}");
        let e = err("memory_s = inf");
        assert!(e.contains("memory_s"), "{e}");
        assert!(create(&table("max_speed_mps = 0.9\niterations = 3"), &mut env()).is_ok());
    }

    #[test]
    fn nan_and_missing_inputs_stop_without_panicking() {
        let mut f = band_fn();
        let mut io = MemoryIo::new();
        io.step(&mut f, 0).unwrap();
        assert_eq!(f.state(), BandState::NoInput);
        let mut scan = LaserScan::default();
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = if i % 2 == 0 { f32::NAN } else { -3.0 };
        }
        io.put(scan);
        io.put(PoseEstimate::default());
        io.step(&mut f, 1).unwrap();
        assert_eq!(f.state(), BandState::NoPlan);
        assert_eq!(io.take_requests(), vec![PLANNER.to_string()]);
        let mut w = Waypoints::from_points(1, 1, &[[0.0, 0.0], [f64::NAN, 2.0]]);
        w.goal_id = 1;
        io.put(w);
        io.step(&mut f, 2).unwrap();
        assert_eq!(f.state(), BandState::NoPlan, "a path with NaN is no plan");
        io.put(Waypoints { status: Waypoints::STATUS_NO_PATH, plan_id: 2, ..Waypoints::default() });
        io.step(&mut f, 3).unwrap();
        assert_eq!(f.state(), BandState::NoPlan);
        io.put(Waypoints::from_points(4, 3, &[[0.0, 0.0], [5.0, 0.0]]));
        io.step(&mut f, 4).unwrap();
        assert_eq!(f.state(), BandState::Following);
        io.put(PoseEstimate { pose: Pose::new(0.0, f64::NAN, 0.0), ..Default::default() });
        io.step(&mut f, 5).unwrap();
        assert_eq!(f.state(), BandState::NoInput);
        let out = io.published::<SpeedRef>().unwrap();
        assert_eq!((out.stamp_ns, out.v_mps, out.omega_radps), (5, 0.0, 0.0));
    }

    #[test]
    fn after_a_restart_the_old_plan_is_stale_and_a_new_one_is_requested() {
        let mut f = band_fn();
        let mut io = MemoryIo::new();
        io.put(Scene::default().scan(&Pose::default(), 0));
        io.put(PoseEstimate::default());
        io.put(Waypoints::from_points(0, 1, &[[0.0, 0.0], [5.0, 0.0]]));
        io.step(&mut f, 0).unwrap();
        assert_eq!(f.state(), BandState::Following);
        assert!(io.take_requests().is_empty());
        f.start(1).unwrap();
        io.step(&mut f, 1).unwrap();
        assert_eq!(f.state(), BandState::NoPlan);
        assert_eq!(io.take_requests(), vec![PLANNER.to_string()]);
        io.put(Waypoints::from_points(2, 2, &[[0.0, 0.0], [5.0, 0.0]]));
        io.step(&mut f, 2).unwrap();
        assert_eq!(f.state(), BandState::Following);
    }

    /// Step cost on a 361-beam scan of a cluttered scene and a band of ~40
    /// bubbles. Run with `cargo test --release --lib step_cost -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn step_cost() {
        let mut scene = Scene::default().wall([-2.0, 0.9], [12.0, 0.9]).wall([-2.0, -0.9], [12.0, -0.9]);
        for k in 0..12 {
            scene = scene.disc(1.0 + k as f64, if k % 2 == 0 { 0.45 } else { -0.45 }, 0.1);
        }
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut io = MemoryIo::new();
        io.put(PoseEstimate { pose, ..Default::default() });
        io.put(Waypoints::from_points(0, 1, &[[0.0, 0.0], [12.0, 0.0]]));
        let mut band = band_fn();
        let n = 2000u64;
        let mut total = std::time::Duration::ZERO;
        let scan = scene.scan(&pose, 0);
        for i in 0..n {
            io.put(LaserScan { stamp_ns: i * 100_000_000, ..scan });
            let t = std::time::Instant::now();
            io.step(&mut band, i * 100_000_000).unwrap();
            total += t.elapsed();
        }
        eprintln!(
            "elastic_band: {:.1} us/step, {} bubbles, {} memory points, state {:?}",
            total.as_secs_f64() * 1e6 / n as f64,
            band.band().bubbles().len(),
            band.memory().len(),
            band.state()
        );
        let mut nd = crate::sm::nd::Nd::new(&crate::sm::nd::NdParams::default(), &robot()).unwrap();
        io.put(crate::data::Goal { x_m: 12.0, ..Default::default() });
        let scan = scene.scan(&pose, 0);
        io.put(scan);
        let t = std::time::Instant::now();
        for i in 0..n {
            io.step(&mut nd, i).unwrap();
        }
        eprintln!("nd: {:.1} us/step", t.elapsed().as_secs_f64() * 1e6 / n as f64);
    }
}
