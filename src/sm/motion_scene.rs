//! Test scenes for the motion generators: simple shapes ray-cast into
//! synthetic laser scans, and a kinematic loop that integrates the published
//! speed reference (with the robot's acceleration limits) while feeding the
//! function its inputs. Test-only.

use crate::actor::{MemoryIo, SmFunction};
use crate::data::{LaserScan, Pose, PoseEstimate, SpeedRef, LASER_BEAMS};
use crate::device::RobotSpec;

/// An obstacle shape in the map frame, metres.
#[derive(Debug, Clone, Copy)]
pub enum Shape {
    Disc { c: [f64; 2], r: f64 },
    Segment { a: [f64; 2], b: [f64; 2] },
}

/// A set of obstacles.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub shapes: Vec<Shape>,
}

impl Scene {
    pub fn disc(mut self, x: f64, y: f64, r: f64) -> Self {
        self.shapes.push(Shape::Disc { c: [x, y], r });
        self
    }

    pub fn wall(mut self, a: [f64; 2], b: [f64; 2]) -> Self {
        self.shapes.push(Shape::Segment { a, b });
        self
    }

    /// An axis-aligned rectangle from its corners.
    pub fn rect(self, x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        self.wall([x0, y0], [x1, y0]).wall([x1, y0], [x1, y1]).wall([x1, y1], [x0, y1]).wall([x0, y1], [x0, y0])
    }

    /// A row of 0.5 m chairs across the x axis at `x`, from y = -6 to 6 m,
    /// 0.1 m apart (too close for the robot), but for one gap of `gap_m`
    /// centred at y = `gap_y`.
    pub fn chair_row(mut self, x: f64, gap_y: f64, gap_m: f64) -> Self {
        let half = 0.25;
        let mut y = -6.0;
        while y <= 6.0 {
            if (y - gap_y).abs() >= 0.5 * gap_m + half {
                self = self.rect(x - half, y - half, x + half, y + half);
            }
            y += 0.6;
        }
        self
    }

    /// Three staggered rows of 0.3 m posts across the x axis at x = 2.5,
    /// 4.5, 6.5; centre spacing 1.5, 1.65, 1.8 m leaves gaps of 1.2-1.5 m.
    /// `shift_m` slides the rows along y.
    pub fn post_field(shift_m: f64) -> Self {
        let mut scene = Scene::default();
        for (row, x) in [2.5, 4.5, 6.5].into_iter().enumerate() {
            let pitch = 1.5 + 0.15 * row as f64;
            let offset = if row % 2 == 0 { 0.0 } else { 0.5 * pitch } + shift_m;
            for k in -4..=4 {
                scene = scene.disc(x, offset + k as f64 * pitch, 0.15);
            }
        }
        scene
    }

    /// Distance along the ray from `o` in unit direction `u` to the first shape, if any.
    pub fn cast(&self, o: [f64; 2], u: [f64; 2]) -> Option<f64> {
        self.shapes.iter().filter_map(|s| ray_hit(s, o, u)).reduce(f64::min)
    }

    /// The scan a laser at `pose` sees (no return beyond `range_max_m`).
    pub fn scan(&self, pose: &Pose, stamp_ns: u64) -> LaserScan {
        let mut s = LaserScan { stamp_ns, ..LaserScan::default() };
        let mut valid = 0;
        for i in 0..LASER_BEAMS {
            let a = pose.theta_rad + s.angle_rad(i);
            let r = self.cast([pose.x_m, pose.y_m], [a.cos(), a.sin()]);
            s.ranges_m[i] = match r {
                Some(r) if r <= s.range_max_m as f64 => {
                    valid += 1;
                    r as f32
                }
                _ => f32::INFINITY,
            };
        }
        s.valid_beams = valid;
        s
    }

    /// Distance from a point to the nearest shape surface (negative inside a disc).
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        self.shapes.iter().map(|s| surface_distance(s, p)).fold(f64::INFINITY, f64::min)
    }
}

fn ray_hit(s: &Shape, o: [f64; 2], u: [f64; 2]) -> Option<f64> {
    match *s {
        Shape::Disc { c, r } => {
            let w = [o[0] - c[0], o[1] - c[1]];
            let b = w[0] * u[0] + w[1] * u[1];
            let cc = w[0] * w[0] + w[1] * w[1] - r * r;
            let disc = b * b - cc;
            if disc < 0.0 {
                return None;
            }
            let t = -b - disc.sqrt();
            (t >= 0.0).then_some(t)
        }
        Shape::Segment { a, b } => {
            let e = [b[0] - a[0], b[1] - a[1]];
            let den = u[0] * e[1] - u[1] * e[0];
            if den.abs() < 1e-12 {
                return None;
            }
            let w = [a[0] - o[0], a[1] - o[1]];
            let t = (w[0] * e[1] - w[1] * e[0]) / den;
            let s = (w[0] * u[1] - w[1] * u[0]) / den;
            (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
        }
    }
}

fn surface_distance(s: &Shape, p: [f64; 2]) -> f64 {
    match *s {
        Shape::Disc { c, r } => (p[0] - c[0]).hypot(p[1] - c[1]) - r,
        Shape::Segment { a, b } => {
            let e = [b[0] - a[0], b[1] - a[1]];
            let l2 = e[0] * e[0] + e[1] * e[1];
            let t = if l2 > 0.0 { (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
            (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1])
        }
    }
}

/// What a kinematic run recorded, one entry per 0.1 s step.
#[derive(Debug, Clone, Default)]
pub struct Run {
    pub poses: Vec<Pose>,
    pub commands: Vec<SpeedRef>,
    /// Smallest distance between the robot's boundary and an obstacle surface, m.
    pub min_clearance_m: f64,
}

impl Run {
    pub fn last_pose(&self) -> Pose {
        *self.poses.last().expect("at least one step")
    }
}

/// A function environment with an empty map and the default robot.
pub fn env() -> crate::sm::FunctionEnv {
    crate::sm::FunctionEnv {
        map: std::sync::Arc::new(crate::map::Map::default()),
        robot: RobotSpec::default(),
        devices: Default::default(),
        seed: 0,
    }
}

/// Runs `f` at 10 Hz for up to `seconds` from `start`: each step gives it the
/// true pose and the scan, lets `feed` add its other inputs (it returns
/// `false` to end the run), steps it and integrates its speed reference with
/// the robot's acceleration limits.
pub fn drive(
    f: &mut dyn SmFunction,
    io: &mut MemoryIo,
    scene: &Scene,
    robot: &RobotSpec,
    start: Pose,
    seconds: f64,
    mut feed: impl FnMut(&mut MemoryIo, u64, &Pose) -> bool,
) -> Run {
    let dt = 0.1;
    let mut pose = start;
    let (mut v, mut w) = (0.0f64, 0.0f64);
    let mut run = Run { min_clearance_m: f64::INFINITY, ..Run::default() };
    let steps = (seconds / dt).round() as u64;
    for n in 0..steps {
        let t_ns = n * 100_000_000;
        io.put(PoseEstimate { stamp_ns: t_ns, pose, confidence: 1.0, ..PoseEstimate::default() });
        io.put(scene.scan(&pose, t_ns));
        if !feed(io, t_ns, &pose) {
            break;
        }
        io.step(f, t_ns).expect("step");
        let cmd = io.published::<SpeedRef>().unwrap_or_default();
        run.commands.push(cmd);
        let sub = 10;
        let h = dt / sub as f64;
        for _ in 0..sub {
            v += (cmd.v_mps - v).clamp(-robot.max_accel_mps2 * h, robot.max_accel_mps2 * h);
            w += (cmd.omega_radps - w).clamp(-robot.max_angular_accel_radps2 * h, robot.max_angular_accel_radps2 * h);
            let mid = pose.theta_rad + 0.5 * w * h;
            pose.x_m += v * h * mid.cos();
            pose.y_m += v * h * mid.sin();
            pose.theta_rad = crate::sm::nd::diagram::wrap_angle(pose.theta_rad + w * h);
            run.min_clearance_m = run.min_clearance_m.min(scene.clearance([pose.x_m, pose.y_m]) - robot.radius_m);
        }
        run.poses.push(pose);
    }
    run
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_casts_hit_discs_and_segments_at_the_right_range() {
        let scene = Scene::default().disc(3.0, 0.0, 0.5).wall([1.0, -0.5], [1.0, -3.0]);
        assert!((scene.cast([0.0, 0.0], [1.0, 0.0]).unwrap() - 2.5).abs() < 1e-9);
        let u = [(-1.0f64).atan2(1.0).cos(), (-1.0f64).atan2(1.0).sin()];
        assert!((scene.cast([0.0, 0.0], u).unwrap() - 2f64.sqrt()).abs() < 1e-9);
        assert!(scene.cast([0.0, 0.0], [-1.0, 0.0]).is_none());
        let scan = scene.scan(&Pose::new(0.0, 0.0, 0.0), 0);
        assert!((scan.ranges_m[180] - 2.5).abs() < 1e-5);
        assert!((scene.clearance([3.0, 1.0]) - 0.5).abs() < 1e-12);
    }
}
