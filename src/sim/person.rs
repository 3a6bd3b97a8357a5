//! People walking in the world: unmapped moving obstacles, discs that walk
//! back and forth along a path of points, pausing at each end, and that wait
//! while the robot stands in their way (they never walk into it). One who
//! has waited [`GIVE_WAY_S`] turns back: a person and a robot that both wait
//! for the other in a narrow passage would otherwise stand there for ever.

/// A person as the world file describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonSpec {
    /// The points the person walks through, and back (at least one).
    pub path: Vec<[f64; 2]>,
    pub speed_mps: f64,
    pub radius_m: f64,
    /// Time spent standing at each end of the path, seconds.
    pub pause_s: f64,
    /// Where along the path (metres from its first point) the walk starts.
    pub start_m: f64,
}

/// Distance a person keeps between its disc and the robot's before waiting, metres.
pub const YIELD_GAP_M: f64 = 0.2;

/// How long a person waits for the robot before turning back, seconds.
pub const GIVE_WAY_S: f64 = 4.0;

/// Where a person is on its walk.
#[derive(Debug, Clone, PartialEq)]
pub struct Walker {
    /// Arc length from the first point, metres, in [0, total length].
    along_m: f64,
    /// +1 walking towards the last point, -1 back.
    direction: f64,
    pause_left_s: f64,
    length_m: f64,
    /// How long the person has been waiting for the robot, seconds.
    waited_s: f64,
}

impl Walker {
    pub fn new(spec: &PersonSpec) -> Walker {
        let length_m = path_length(&spec.path);
        Walker {
            along_m: spec.start_m.clamp(0.0, length_m),
            direction: 1.0,
            pause_left_s: 0.0,
            length_m,
            waited_s: 0.0,
        }
    }

    /// The person's centre.
    pub fn position(&self, spec: &PersonSpec) -> [f64; 2] {
        point_at(&spec.path, self.along_m)
    }

    /// Walks for `dt_s` unless the next position would come within
    /// [`YIELD_GAP_M`] of the robot's disc (`robot` centre, `robot_radius_m`).
    pub fn walk(&mut self, spec: &PersonSpec, dt_s: f64, robot: [f64; 2], robot_radius_m: f64) {
        if self.length_m <= 0.0 {
            return;
        }
        if self.pause_left_s > 0.0 {
            self.pause_left_s -= dt_s;
            return;
        }
        let mut next = self.along_m + self.direction * spec.speed_mps * dt_s;
        let mut turn = false;
        if next >= self.length_m || next <= 0.0 {
            next = next.clamp(0.0, self.length_m);
            turn = true;
        }
        let p = point_at(&spec.path, next);
        let now = self.position(spec);
        let keep = spec.radius_m + robot_radius_m + YIELD_GAP_M;
        let gap_next = (p[0] - robot[0]).hypot(p[1] - robot[1]);
        let gap_now = (now[0] - robot[0]).hypot(now[1] - robot[1]);
        if gap_next < keep && gap_next < gap_now {
            self.waited_s += dt_s;
            if self.waited_s >= GIVE_WAY_S {
                self.direction = -self.direction;
                self.waited_s = 0.0;
            }
            return;
        }
        self.waited_s = 0.0;
        self.along_m = next;
        if turn {
            self.direction = -self.direction;
            self.pause_left_s = spec.pause_s;
        }
    }
}

fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
}

/// The point at arc length `s` along a path (clamped to its ends).
fn point_at(path: &[[f64; 2]], s: f64) -> [f64; 2] {
    let mut left = s.max(0.0);
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if left <= l && l > 0.0 {
            let t = left / l;
            return [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])];
        }
        left -= l;
    }
    *path.last().unwrap_or(&[0.0, 0.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> PersonSpec {
        PersonSpec { path: vec![[0.0, 0.0], [4.0, 0.0]], speed_mps: 1.0, radius_m: 0.25, pause_s: 1.0, start_m: 0.0 }
    }

    #[test]
    fn walks_to_the_end_pauses_and_comes_back() {
        let s = spec();
        let mut w = Walker::new(&s);
        let far = [100.0, 100.0];
        for _ in 0..400 {
            w.walk(&s, 0.01, far, 0.3);
        }
        assert!((w.position(&s)[0] - 4.0).abs() < 1e-9);
        for _ in 0..200 {
            w.walk(&s, 0.01, far, 0.3);
        }
        // one second of pause, then one second back
        assert!((w.position(&s)[0] - 3.0).abs() < 0.02, "{:?}", w.position(&s));
    }

    #[test]
    fn waits_for_the_robot() {
        let s = spec();
        let mut w = Walker::new(&s);
        for _ in 0..400 {
            w.walk(&s, 0.01, [2.0, 0.0], 0.3);
        }
        let x = w.position(&s)[0];
        assert!(x < 2.0 - 0.75 + 0.02 && x > 1.0, "{x}");
    }

    #[test]
    fn turns_back_after_waiting_for_a_robot_that_does_not_move() {
        let s = spec();
        let mut w = Walker::new(&s);
        let robot = [2.0, 0.0];
        for _ in 0..125 + (GIVE_WAY_S * 100.0) as usize {
            w.walk(&s, 0.01, robot, 0.3);
        }
        let waiting_at = w.position(&s)[0];
        for _ in 0..100 {
            w.walk(&s, 0.01, robot, 0.3);
        }
        let x = w.position(&s)[0];
        assert!(x < waiting_at - 0.9, "walked back 1 s: from {waiting_at} to {x}");
    }
}
