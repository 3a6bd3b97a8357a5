//! `nd`: Nearness Diagram reactive navigation (Minguez & Montano, IEEE TRA
//! 20(1), 2004). Needs `goal`, `laser_scan`, `pose`; produces `speed_ref`.
//!
//! Each step builds the nearness diagram of the scan ([`NearnessDiagram`]),
//! brings the goal into the robot frame with the pose estimate, chooses the
//! navigable valley nearest to the goal, classifies the situation with the
//! decision tree LS1 → LS2 → HSGR → HSWR → HSNR and applies its action and
//! the speed laws ([`decide`], a pure function of scan and goal).
//!
//! The laser sees only the front 180°. Returns it saw in the last
//! `memory_s` seconds and no longer sees fill the rear of the diagram
//! ([`super::obstacle_memory`]); the rest of the rear is free, so a goal
//! behind the robot is reached by turning in place (v = 0 for a heading
//! error ≥ 90°) until it is in view. Without the memory, a robot beside a
//! row of obstacles turned toward a goal beyond it, saw the row, turned
//! away, and the row was free again. ND has no global plan: in a U-shaped
//! obstacle facing the goal it turns back and forth forever (the local
//! minimum the paper names as its weakness).
//!
//! Situations and actions, with θ_rd the bearing of the chosen valley's
//! rising discontinuity nearest to the goal, σ = ±1 the side of the valley
//! from it, D_s the security distance from the robot's boundary and
//! i = (D_s − c)/D_s the intrusion of an obstacle at clearance c:
//! - LS1 (obstacles within D_s on one side of θ_rd): θ = θ_f ∓ i·π/2 with
//!   θ_f = θ_rd + σ·min(w_wide/2, w/2), turned away from the closest obstacle.
//! - LS2 (obstacles within D_s on both sides): θ = bisector of the two
//!   closest obstacles (the one facing the valley) + (i_a − i_b)·h/2 toward
//!   the less intruding side, h the half angle between them.
//! - HSGR (goal in the valley, or the straight corridor to it free): θ = θ_goal.
//! - HSWR (valley width w ≥ w_wide): θ = θ_rd + σ·w_wide/2.
//! - HSNR: θ = θ_rd + σ·w/2 (the valley's bisector).
//!
//! Speeds: v = v_max·max(0, 1 − |θ|/(π/2)), times c_front/D_s when the
//! nearest obstacle in front of the robot (bearing within ±90°: forward
//! motion approaches it) is within D_s; reversing at `backoff_speed_mps` when
//! that obstacle is within `backoff_clearance_m` and nothing is behind;
//! and at most √(a_max·(d_goal − tolerance)) near the goal (a_max: the robot's
//! acceleration); ω = ω_max·θ/(π/2), saturated.

use std::f64::consts::{FRAC_PI_2, PI};

use serde::Deserialize;

pub mod diagram;

use super::obstacle_memory::ObstacleMemory;
use super::{parse_params, FunctionEnv};
use crate::actor::{SmFunction, StepIo};
use crate::data::Datum;
use crate::data::{Goal, LaserScan, PoseEstimate, SpeedRef};
use crate::device::RobotSpec;
use crate::error::{Error, Result};
use diagram::{wrap_angle, ChosenValley, NearnessDiagram};

/// What this function's code reads and publishes (checked against its manifest by `sm::wiring`).
pub const WIRING: crate::sm::wiring::Wiring = crate::sm::wiring::Wiring {
    reads: &[<Goal as Datum>::NAME, <LaserScan as Datum>::NAME, <PoseEstimate as Datum>::NAME],
    writes: &[<SpeedRef as Datum>::NAME],
};

/// The function's name in manifests and modality files.
pub const NAME: &str = "nd";

/// Parameters of `nd` (`[parameters.nd]` of a modality file).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NdParams {
    /// Largest linear speed, m/s; capped by the robot's `max_v_mps`.
    pub max_speed_mps: f64,
    /// Largest angular speed, rad/s; the robot's `max_omega_radps` when absent (and a cap).
    pub max_omega_radps: Option<f64>,
    /// Number of sectors of the diagram over the full circle (144: 2.5° each).
    pub sectors: usize,
    /// Security distance D_s from the robot's boundary, m: closer obstacles mean low safety.
    pub security_distance_m: f64,
    /// Width from which a valley is wide (HSWR rather than HSNR), degrees.
    pub wide_valley_deg: f64,
    /// Distance at which the goal counts as reached when the goal gives no tolerance, m.
    pub goal_tolerance_m: f64,
    /// How long returns the laser no longer sees (behind the robot) are
    /// remembered, s; 0: none, the diagram is the current scan's alone.
    pub memory_s: f64,
    /// Remembered returns farther than this from the robot are forgotten, m.
    pub memory_radius_m: f64,
    /// With an obstacle this close in front (from the robot's boundary, m)
    /// and none behind, ND reverses at `backoff_speed_mps` (0: never).
    pub backoff_clearance_m: f64,
    pub backoff_speed_mps: f64,
}

impl Default for NdParams {
    fn default() -> Self {
        Self {
            max_speed_mps: 0.5,
            max_omega_radps: None,
            sectors: 144,
            security_distance_m: 0.4,
            wide_valley_deg: 90.0,
            goal_tolerance_m: 0.3,
            memory_s: 4.0,
            memory_radius_m: 3.0,
            backoff_clearance_m: 0.03,
            backoff_speed_mps: 0.1,
        }
    }
}

/// The ND situation of a step (the decision tree's leaf), or why it could not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Situation {
    /// No goal, scan or pose yet, or a non-finite one: stopped.
    NoInput,
    /// Within the goal tolerance: stopped.
    GoalReached,
    /// No navigable valley: stopped.
    NoValley,
    /// Low safety, obstacles within the security distance on one side.
    Ls1,
    /// Low safety, obstacles within the security distance on both sides.
    Ls2,
    /// High safety, goal in the chosen valley.
    Hsgr,
    /// High safety, wide valley.
    Hswr,
    /// High safety, narrow valley.
    Hsnr,
}

/// Everything [`decide`] needs, resolved from the parameters and the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct NdConfig {
    pub robot_radius_m: f64,
    pub max_speed_mps: f64,
    pub max_omega_radps: f64,
    /// Deceleration used to slow down before the goal, m/s².
    pub decel_mps2: f64,
    pub sectors: usize,
    pub security_distance_m: f64,
    pub wide_valley_rad: f64,
    pub goal_tolerance_m: f64,
    pub backoff_clearance_m: f64,
    pub backoff_speed_mps: f64,
}

impl NdConfig {
    /// Checks `params` and combines them with the robot's limits; errors name the function and key.
    pub fn new(params: &NdParams, robot: &RobotSpec) -> Result<Self> {
        positive("max_speed_mps", params.max_speed_mps)?;
        positive("security_distance_m", params.security_distance_m)?;
        positive("goal_tolerance_m", params.goal_tolerance_m)?;
        if !(params.memory_s.is_finite() && params.memory_s >= 0.0) {
            return Err(bad_param("memory_s", "a number of seconds ≥ 0", params.memory_s));
        }
        positive("memory_radius_m", params.memory_radius_m)?;
        for (key, value) in
            [("backoff_clearance_m", params.backoff_clearance_m), ("backoff_speed_mps", params.backoff_speed_mps)]
        {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad_param(key, "a number ≥ 0", value));
            }
        }
        if let Some(w) = params.max_omega_radps {
            positive("max_omega_radps", w)?;
        }
        if !(params.wide_valley_deg.is_finite() && params.wide_valley_deg > 0.0 && params.wide_valley_deg <= 360.0) {
            return Err(bad_param("wide_valley_deg", "a number of degrees in (0, 360]", params.wide_valley_deg));
        }
        if !(8..=1440).contains(&params.sectors) {
            return Err(bad_param("sectors", "an integer in [8, 1440]", params.sectors));
        }
        if !(robot.radius_m.is_finite() && robot.radius_m > 0.0) {
            return Err(Error::invalid(format!(
                "\"{NAME}\": the robot's radius_m must be positive, found {}",
                robot.radius_m
            )));
        }
        let omega = params.max_omega_radps.unwrap_or(robot.max_omega_radps).min(robot.max_omega_radps);
        Ok(Self {
            robot_radius_m: robot.radius_m,
            max_speed_mps: params.max_speed_mps.min(robot.max_v_mps),
            max_omega_radps: omega,
            decel_mps2: 0.5 * robot.max_accel_mps2,
            sectors: params.sectors,
            security_distance_m: params.security_distance_m,
            wide_valley_rad: params.wide_valley_deg.to_radians(),
            goal_tolerance_m: params.goal_tolerance_m,
            backoff_clearance_m: params.backoff_clearance_m,
            backoff_speed_mps: params.backoff_speed_mps.min(params.max_speed_mps),
        })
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

/// One step's decision: the situation, the chosen heading and the speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NdCommand {
    pub situation: Situation,
    /// Direction of motion chosen by the situation's action, robot frame, rad.
    pub heading_rad: f64,
    pub v_mps: f64,
    pub omega_radps: f64,
}

impl NdCommand {
    fn stop(situation: Situation) -> Self {
        Self { situation, heading_rad: 0.0, v_mps: 0.0, omega_radps: 0.0 }
    }
}

/// An obstacle within the security distance: its bearing and clearance.
#[derive(Debug, Clone, Copy)]
struct Intruder {
    bearing_rad: f64,
    clearance_m: f64,
}

/// The ND decision for a scan, obstacle points remembered outside its view
/// (robot frame) and a goal in the robot frame (x forward, y left, m) with a
/// goal tolerance in m.
pub fn decide(
    cfg: &NdConfig,
    scan: &LaserScan,
    remembered_m: &[[f64; 2]],
    goal_m: [f64; 2],
    tolerance_m: f64,
) -> NdCommand {
    let d_goal = goal_m[0].hypot(goal_m[1]);
    if !d_goal.is_finite() {
        return NdCommand::stop(Situation::NoInput);
    }
    if d_goal <= tolerance_m {
        return NdCommand::stop(Situation::GoalReached);
    }
    let nd = NearnessDiagram::from_scan_and_memory(scan, remembered_m, cfg.sectors, cfg.robot_radius_m);
    let goal_bearing = goal_m[1].atan2(goal_m[0]);
    let Some(valley) = nd.choose_valley(goal_bearing) else {
        return NdCommand::stop(Situation::NoValley);
    };
    let (ccw, cw) = intruders(cfg, &nd, &valley);
    let (situation, heading) = match (ccw, cw) {
        (Some(a), None) | (None, Some(a)) => (Situation::Ls1, ls1_heading(cfg, &valley, a)),
        (Some(a), Some(b)) => (Situation::Ls2, ls2_heading(cfg, &valley, a, b)),
        (None, None) => high_safety(cfg, &nd, &valley, goal_m, goal_bearing),
    };
    let heading = wrap_angle(heading);
    let mut v = cfg.max_speed_mps * (1.0 - heading.abs() / FRAC_PI_2).max(0.0);
    // Low safety slows the robot down as it nears an obstacle in front of it
    // (forward motion approaches it); one behind (|bearing| ≥ 90°) is left by
    // driving on, and must not hold a robot that touches it at v = 0 for ever.
    let (front, rear) = (nd.clearance_m_where(|b| b.abs() < FRAC_PI_2), nd.clearance_m_where(|b| b.abs() >= FRAC_PI_2));
    if front < cfg.security_distance_m {
        v *= (front / cfg.security_distance_m).clamp(0.0, 1.0);
    }
    // Touching in front (pushed there, or a noisy range let it creep in):
    // back off while turning, if nothing is behind.
    if front < cfg.backoff_clearance_m && rear > cfg.backoff_clearance_m {
        v = -cfg.backoff_speed_mps;
    }
    v = v.min((cfg.decel_mps2 * (d_goal - tolerance_m).max(0.0) * 2.0).sqrt());

    let omega = (cfg.max_omega_radps * heading / FRAC_PI_2).clamp(-cfg.max_omega_radps, cfg.max_omega_radps);
    NdCommand { situation, heading_rad: heading, v_mps: v, omega_radps: omega }
}

/// The closest obstacle within the security distance on each side of the
/// rising discontinuity (counter-clockwise side, clockwise side).
fn intruders(cfg: &NdConfig, nd: &NearnessDiagram, valley: &ChosenValley) -> (Option<Intruder>, Option<Intruder>) {
    let (mut ccw, mut cw): (Option<Intruder>, Option<Intruder>) = (None, None);
    for k in 0..nd.sectors() {
        let c = nd.clearance_m(k);
        if c.is_nan() || c >= cfg.security_distance_m {
            continue;
        }
        let bearing_rad = nd.bisector_rad(k);
        let side = if wrap_angle(bearing_rad - valley.rd_bearing_rad) > 0.0 { &mut ccw } else { &mut cw };
        if side.is_none_or(|s| c < s.clearance_m) {
            *side = Some(Intruder { bearing_rad, clearance_m: c.max(0.0) });
        }
    }
    (ccw, cw)
}

fn intrusion(cfg: &NdConfig, i: &Intruder) -> f64 {
    ((cfg.security_distance_m - i.clearance_m) / cfg.security_distance_m).clamp(0.0, 1.0)
}

/// The direction into the valley from its rising discontinuity: half the wide
/// threshold, or the bisector of a narrower valley.
fn free_heading(cfg: &NdConfig, valley: &ChosenValley) -> f64 {
    valley.rd_bearing_rad + valley.into_valley * (0.5 * cfg.wide_valley_rad).min(0.5 * valley.width_rad)
}

fn ls1_heading(cfg: &NdConfig, valley: &ChosenValley, obstacle: Intruder) -> f64 {
    let free = free_heading(cfg, valley);
    let side = wrap_angle(obstacle.bearing_rad - free);
    let away = if side > 0.0 { -1.0 } else { 1.0 };
    free + away * intrusion(cfg, &obstacle) * FRAC_PI_2
}

fn ls2_heading(cfg: &NdConfig, valley: &ChosenValley, a: Intruder, b: Intruder) -> f64 {
    let free = free_heading(cfg, valley);
    let half = 0.5 * wrap_angle(b.bearing_rad - a.bearing_rad);
    let mut bisector = wrap_angle(a.bearing_rad + half);
    if wrap_angle(bisector - free).abs() > FRAC_PI_2 {
        bisector = wrap_angle(bisector + PI);
    }
    let h = wrap_angle(a.bearing_rad - bisector).abs();
    let (ia, ib) = (intrusion(cfg, &a), intrusion(cfg, &b));
    // Rotate toward the obstacle that intrudes less.
    let toward = if ia >= ib { b } else { a };
    let sign = if wrap_angle(toward.bearing_rad - bisector) >= 0.0 { 1.0 } else { -1.0 };
    bisector + sign * (ia - ib).abs() * 0.5 * h
}

fn high_safety(
    cfg: &NdConfig,
    nd: &NearnessDiagram,
    valley: &ChosenValley,
    goal_m: [f64; 2],
    goal_bearing: f64,
) -> (Situation, f64) {
    if valley.contains_goal || nd.straight_path_is_free(goal_m) {
        (Situation::Hsgr, goal_bearing)
    } else if valley.width_rad >= cfg.wide_valley_rad {
        (Situation::Hswr, valley.rd_bearing_rad + valley.into_valley * 0.5 * cfg.wide_valley_rad)
    } else {
        (Situation::Hsnr, valley.rd_bearing_rad + valley.into_valley * 0.5 * valley.width_rad)
    }
}

/// The goal in the robot frame seen from `pose` (map frame).
pub fn goal_in_robot_frame(pose: &PoseEstimate, goal: &Goal) -> [f64; 2] {
    let (dx, dy) = (goal.x_m - pose.pose.x_m, goal.y_m - pose.pose.y_m);
    let (s, c) = pose.pose.theta_rad.sin_cos();
    [c * dx + s * dy, -s * dx + c * dy]
}

/// The `nd` sm function: its configuration, its memory of obstacles out of
/// the laser's view and the last decision.
#[derive(Debug, Clone)]
pub struct Nd {
    cfg: NdConfig,
    memory: ObstacleMemory,
    memory_ns: u64,
    memory_radius_m: f64,
    last: NdCommand,
}

impl Nd {
    pub fn new(params: &NdParams, robot: &RobotSpec) -> Result<Self> {
        Ok(Self {
            cfg: NdConfig::new(params, robot)?,
            memory: ObstacleMemory::default(),
            memory_ns: (params.memory_s * 1e9) as u64,
            memory_radius_m: params.memory_radius_m,
            last: NdCommand::stop(Situation::NoInput),
        })
    }

    /// The situation of the last step.
    pub fn situation(&self) -> Situation {
        self.last.situation
    }

    /// The last step's decision.
    pub fn last_command(&self) -> NdCommand {
        self.last
    }

    /// One decision from the latest inputs (none: stop).
    fn command(
        &mut self,
        now_ns: u64,
        goal: Option<Goal>,
        scan: Option<LaserScan>,
        pose: Option<PoseEstimate>,
    ) -> NdCommand {
        let (Some(goal), Some(scan), Some(pose)) = (goal, scan, pose) else {
            return NdCommand::stop(Situation::NoInput);
        };
        let p = pose.pose;
        if !(p.x_m.is_finite() && p.y_m.is_finite() && p.theta_rad.is_finite()) {
            return NdCommand::stop(Situation::NoInput);
        }
        let tolerance = if goal.tolerance_m.is_finite() && goal.tolerance_m > 0.0 {
            goal.tolerance_m
        } else {
            self.cfg.goal_tolerance_m
        };
        let remembered = if self.memory_ns == 0 {
            Vec::new()
        } else {
            self.memory.update_outside_view(&scan, &p, now_ns, self.memory_ns, self.memory_radius_m)
        };
        decide(&self.cfg, &scan, &remembered, goal_in_robot_frame(&pose, &goal), tolerance)
    }
}

/// Creates `nd` from its modality parameters.
pub fn create(params: &toml::Table, env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> {
    let p: NdParams = parse_params(NAME, params)?;
    Ok(Box::new(Nd::new(&p, &env.robot)?))
}

impl SmFunction for Nd {
    fn start(&mut self, _now_ns: u64) -> Result<()> {
        self.last = NdCommand::stop(Situation::NoInput);
        self.memory.clear();
        Ok(())
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let cmd = self.command(io.now_ns(), io.latest::<Goal>(), io.latest::<LaserScan>(), io.latest::<PoseEstimate>());
        if cmd.situation != self.last.situation {
            tracing::debug!(function = NAME, situation = ?cmd.situation, heading_rad = cmd.heading_rad,
                v_mps = cmd.v_mps, omega_radps = cmd.omega_radps, "nd situation");
        }
        self.last = cmd;
        io.publish(SpeedRef { stamp_ns: io.now_ns(), v_mps: cmd.v_mps, omega_radps: cmd.omega_radps });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::data::Pose;
    use crate::sm::motion_scene::{drive, env, Run, Scene};

    fn robot() -> RobotSpec {
        RobotSpec::default()
    }

    fn nd() -> Nd {
        Nd::new(&NdParams::default(), &robot()).unwrap()
    }

    fn goal(x: f64, y: f64) -> Goal {
        Goal { goal_id: 1, x_m: x, y_m: y, tolerance_m: 0.3, ..Goal::default() }
    }

    /// `nd` that records its situation at every step.
    struct Recorder {
        nd: Nd,
        situations: Vec<Situation>,
    }

    impl SmFunction for Recorder {
        fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
            self.nd.step(io)?;
            self.situations.push(self.nd.situation());
            Ok(())
        }
    }

    /// Drives `nd` toward `g` in `scene` until it reports the goal reached.
    fn navigate(scene: &Scene, start: Pose, g: Goal, seconds: f64) -> (Run, Vec<Situation>) {
        let mut f = Recorder { nd: nd(), situations: Vec::new() };
        let mut io = MemoryIo::new();
        io.put(g);
        let mut done = false;
        let run = drive(&mut f, &mut io, scene, &robot(), start, seconds, |_, _, _| !std::mem::take(&mut done));
        (run, f.situations)
    }

    fn describe(run: &Run, situations: &[Situation]) -> String {
        run.poses
            .iter()
            .zip(situations)
            .step_by(10)
            .map(|(p, s)| format!("({:.2}, {:.2}, {:.2}) {s:?}", p.x_m, p.y_m, p.theta_rad))
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn drives_through_a_1_2_m_gap_and_reaches_the_goal_behind_it() {
        // A wall 0.2 m thick across the way at x = 3 with a 1.2 m gap at y in (-0.2, 1.0).
        let scene = Scene::default().rect(3.0, -4.0, 3.2, -0.2).rect(3.0, 1.0, 3.2, 4.0);
        let (run, sit) = navigate(&scene, Pose::new(0.0, 0.0, 0.0), goal(6.0, 0.0), 60.0);
        let end = run.last_pose();
        assert_eq!(sit.last(), Some(&Situation::GoalReached), "{}", describe(&run, &sit));
        assert!(end.distance_to(&Pose::new(6.0, 0.0, 0.0)) <= 0.35);
        assert!(run.min_clearance_m > 0.0, "collision: {}", run.min_clearance_m);
        let crossing = run.poses.iter().find(|p| p.x_m > 3.1).unwrap();
        assert!(crossing.y_m > -0.2 && crossing.y_m < 1.0, "through the gap: {crossing:?}");
        assert!(sit.contains(&Situation::Hsgr) && (sit.contains(&Situation::Ls1) || sit.contains(&Situation::Ls2)));
    }

    #[test]
    fn threads_fields_of_posts_with_1_2_to_1_5_m_gaps() {
        for shift in [0.0, 0.25, 0.5, 0.75, 1.0, 1.25] {
            let (run, sit) = navigate(&Scene::post_field(shift), Pose::new(0.0, 0.3, 0.0), goal(9.0, 0.0), 90.0);
            assert_eq!(sit.last(), Some(&Situation::GoalReached), "shift {shift}: {}", describe(&run, &sit));
            assert!(run.min_clearance_m > 0.0, "shift {shift}: collision {}", run.min_clearance_m);
        }
    }

    #[test]
    fn is_trapped_in_a_u_shape_facing_the_goal() {
        // A U open toward -x, the robot inside facing its bottom, the goal beyond it.
        let scene = Scene::default()
            .wall([2.0, -1.2], [2.0, 1.2])
            .wall([-1.5, 1.2], [2.0, 1.2])
            .wall([-1.5, -1.2], [2.0, -1.2]);
        let g = goal(5.0, 0.0);
        let (run, sit) = navigate(&scene, Pose::new(0.0, 0.0, 0.0), g, 120.0);
        assert_ne!(sit.last(), Some(&Situation::GoalReached));
        let closest = run.poses.iter().map(|p| (p.x_m - g.x_m).hypot(p.y_m - g.y_m)).fold(f64::INFINITY, f64::min);
        assert!(closest > 3.0 - 0.3, "never past the bottom of the U: {closest}");
        let inside = |p: &Pose| p.x_m > -1.5 && p.x_m < 2.0 && p.y_m.abs() < 1.2;
        assert!(run.poses.iter().all(inside), "stays in the U (a local minimum): {}", describe(&run, &sit));
        assert!(run.min_clearance_m > 0.0, "collision: {}", run.min_clearance_m);
    }

    #[test]
    fn turns_in_place_toward_a_goal_behind_it() {
        let (run, sit) = navigate(&Scene::default(), Pose::new(0.0, 0.0, 0.0), goal(-3.0, 0.5), 30.0);
        assert_eq!(run.commands[0].v_mps, 0.0);
        assert!(run.commands[0].omega_radps > 0.0, "turns left toward the goal at bearing ≈ 170°");
        assert_eq!(sit.last(), Some(&Situation::GoalReached), "{}", describe(&run, &sit));
    }

    fn decide_in(scene: &Scene, g: [f64; 2]) -> NdCommand {
        let cfg = NdConfig::new(&NdParams::default(), &robot()).unwrap();
        decide(&cfg, &scene.scan(&Pose::new(0.0, 0.0, 0.0), 0), &[], g, 0.3)
    }

    #[test]
    fn the_decision_tree_picks_each_situation() {
        let free = decide_in(&Scene::default(), [5.0, 1.0]);
        assert_eq!(free.situation, Situation::Hsgr);
        assert!((free.heading_rad - 0.2f64.atan()).abs() < 1e-9);
        assert!((free.v_mps - 0.5 * (1.0 - free.heading_rad / FRAC_PI_2)).abs() < 1e-9);
        assert!(free.omega_radps > 0.0);

        let wide = decide_in(&Scene::default().wall([2.0, -3.0], [2.0, 3.0]), [5.0, 0.0]);
        assert_eq!(wide.situation, Situation::Hswr);
        assert!(wide.heading_rad.abs() > 1.5f64.atan(), "past the wall's end: {wide:?}");

        let gap = Scene::default().wall([2.0, -3.0], [2.0, 1.0]).wall([2.0, 2.2], [2.0, 3.0]);
        let narrow = decide_in(&gap, [5.0, 0.0]);
        assert_eq!(narrow.situation, Situation::Hsnr);
        let bisector = 0.5 * (0.5f64.atan() + 1.1f64.atan());
        assert!((narrow.heading_rad - bisector).abs() < 0.06, "{narrow:?} vs {bisector}");

        let one_side = decide_in(&Scene::default().disc(0.55, 0.35, 0.1), [5.0, 0.0]);
        assert_eq!(one_side.situation, Situation::Ls1);
        assert!(one_side.heading_rad < 0.0 && one_side.v_mps < 0.5, "turns right, slower: {one_side:?}");

        let corridor = Scene::default().wall([-1.0, 0.6], [3.0, 0.6]).wall([-1.0, -0.6], [3.0, -0.6]);
        let both = decide_in(&corridor, [5.0, 0.0]);
        assert_eq!(both.situation, Situation::Ls2);
        assert!(both.heading_rad.abs() < 0.1 && both.v_mps > 0.2, "{both:?}");
        let off_centre = Scene::default().wall([-1.0, 0.5], [3.0, 0.5]).wall([-1.0, -0.7], [3.0, -0.7]);
        let pushed = decide_in(&off_centre, [5.0, 0.0]);
        assert_eq!(pushed.situation, Situation::Ls2);
        assert!(pushed.heading_rad < -0.05, "away from the nearer left wall: {pushed:?}");

        assert_eq!(decide_in(&Scene::default(), [0.1, 0.1]).situation, Situation::GoalReached);
    }

    #[test]
    fn bad_parameters_are_errors_naming_the_function_and_key() {
        let table = |t: &str| -> toml::Table { toml::from_str(t).unwrap() };
        let err = |t: &str| create(&table(t), &mut env()).err().expect("an error").to_string();
        let e = err("max_speed = 0.5");
        assert!(e.contains("\"nd\"") && e.contains("max_speed"), "{e}");
        let e = err("security_distance_m = -0.1");
        assert!(e.contains("\"nd\"") && e.contains("security_distance_m") && e.contains("-0.1"), "{e}");
        let e = err("sectors = 3");
        assert!(e.contains("sectors"), "{e}");
        let e = err("wide_valley_deg = nan");
        assert!(e.contains("wide_valley_deg"), "{e}");
        for key in ["memory_s", "memory_radius_m", "backoff_clearance_m", "backoff_speed_mps"] {
            let e = err(&format!("{key} = -1.0"));
            assert!(e.contains("\"nd\"") && e.contains(key) && e.contains("-1"), "{e}");
        }
        assert!(create(&table("memory_s = 0.0\nbackoff_speed_mps = 0.0"), &mut env()).is_ok());
        assert!(create(&table("max_speed_mps = 0.4\nsectors = 72"), &mut env()).is_ok());
        let capped = Nd::new(&NdParams { max_speed_mps: 3.0, ..NdParams::default() }, &robot()).unwrap();
        assert_eq!(capped.cfg.max_speed_mps, robot().max_v_mps);
    }

    #[test]
    fn nan_and_missing_inputs_stop_without_panicking() {
        let mut f = nd();
        let mut io = MemoryIo::new();
        io.step(&mut f, 1).unwrap();
        assert_eq!(f.situation(), Situation::NoInput);
        assert_eq!(io.published::<SpeedRef>().unwrap(), SpeedRef { stamp_ns: 1, v_mps: 0.0, omega_radps: 0.0 });

        let mut scan = LaserScan::default();
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = match i % 4 {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => -1.0,
                _ => 0.0,
            };
        }
        io.put(scan);
        io.put(PoseEstimate::default());
        io.put(goal(3.0, 0.0));
        io.step(&mut f, 2).unwrap();
        assert_eq!(f.situation(), Situation::Hsgr, "invalid beams carry no obstacle");
        let all_nan = LaserScan { ranges_m: [f32::NAN; crate::data::LASER_BEAMS], ..LaserScan::default() };
        io.put(all_nan);
        io.step(&mut f, 3).unwrap();
        assert!(io.published::<SpeedRef>().unwrap().v_mps.is_finite());

        io.put(PoseEstimate { pose: Pose::new(f64::NAN, 0.0, 0.0), ..Default::default() });
        io.step(&mut f, 4).unwrap();
        assert_eq!(f.situation(), Situation::NoInput);
        io.put(PoseEstimate::default());
        io.put(Goal { x_m: f64::NAN, ..goal(0.0, 0.0) });
        io.step(&mut f, 5).unwrap();
        assert_eq!(f.situation(), Situation::NoInput);
        let out = io.published::<SpeedRef>().unwrap();
        assert_eq!((out.v_mps, out.omega_radps), (0.0, 0.0));
    }

    #[test]
    fn backs_off_a_row_it_touches_and_reaches_the_goal_behind_it() {
        // Chairs with faces at x = 0.75 and a 1.4 m gap at y = 3; the robot's
        // boundary is 2 cm into them (pushed there by another modality), the
        // row on its right. The low-safety speed law used to hold it at v = 0
        // for ever: the chair touched is behind the motion that leaves it.
        let scene = Scene::default().chair_row(1.0, 3.0, 1.4);
        let (run, sit) = navigate(&scene, Pose::new(0.47, 0.0, 1.2), goal(6.0, 0.0), 60.0);
        assert!(sit.contains(&Situation::GoalReached), "{}", describe(&run, &sit));
    }

    #[test]
    fn remembers_a_row_behind_it_instead_of_turning_back_into_it() {
        // The robot has just turned away from a row of chairs 0.2 m behind it;
        // the goal is beyond the row. Its laser sees open space only.
        let scene = Scene::default().chair_row(1.0, 3.0, 1.4);
        let (facing_row, turned) = (Pose::new(0.25, 0.0, 0.0), Pose::new(0.25, 0.0, PI));
        let cfg = NdConfig::new(&NdParams::default(), &robot()).unwrap();
        let goal_m = goal_in_robot_frame(&PoseEstimate { pose: turned, ..PoseEstimate::default() }, &goal(6.0, 0.0));
        let now = scene.scan(&turned, 0);
        let forgetful = decide(&cfg, &now, &[], goal_m, 0.3);
        assert_eq!(forgetful.situation, Situation::Hsgr, "without memory the rear is free: {forgetful:?}");

        let mut memory = ObstacleMemory::default();
        memory.update_outside_view(&scene.scan(&facing_row, 0), &facing_row, 0, 4_000_000_000, 3.0);
        let behind = memory.update_outside_view(&now, &turned, 500_000_000, 4_000_000_000, 3.0);
        assert!(behind.len() > 20, "the row is remembered: {} points", behind.len());
        let mindful = decide(&cfg, &now, &behind, goal_m, 0.3);
        assert!(matches!(mindful.situation, Situation::Ls1 | Situation::Ls2), "the row is within D_s: {mindful:?}");
    }

    #[test]
    fn backs_off_an_obstacle_it_touches_in_front_unless_something_is_behind() {
        // A wall 1 cm in front of the robot's boundary, the goal beyond it.
        let scene = Scene::default().wall([0.31, -2.0], [0.31, 2.0]);
        let cfg = NdConfig::new(&NdParams::default(), &robot()).unwrap();
        let scan = scene.scan(&Pose::new(0.0, 0.0, 0.0), 0);
        let free_behind = decide(&cfg, &scan, &[], [5.0, 0.5], 0.3);
        assert!(free_behind.v_mps < 0.0, "{free_behind:?}");
        let box_behind = [[-0.32, 0.0], [-0.32, 0.1], [-0.32, -0.1]];
        let boxed_in = decide(&cfg, &scan, &box_behind, [5.0, 0.5], 0.3);
        assert_eq!(boxed_in.v_mps, 0.0, "{boxed_in:?}");
        let never = NdConfig::new(&NdParams { backoff_speed_mps: 0.0, ..NdParams::default() }, &robot()).unwrap();
        assert!(decide(&never, &scan, &[], [5.0, 0.5], 0.3).v_mps.abs() < 1e-9);
    }
}
