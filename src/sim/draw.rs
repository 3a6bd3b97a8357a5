//! Drawing navigations: a free start, a goal far enough from it, a random
//! heading. Every command and experiment draws from these three, each in
//! its own order of draws (the order is part of what a seed means: changing
//! it changes every recorded run of that command).

use super::World;
use crate::data::Pose;
use crate::rng::Rng;

/// How far from any surface a drawn start or goal is: the robot's radius plus half a metre.
pub fn clearance_m(world: &World) -> f64 {
    world.robot.radius_m + 0.5
}

/// A heading uniform in [-π, π).
pub fn heading(rng: &mut Rng) -> f64 {
    rng.range(-std::f64::consts::PI, std::f64::consts::PI)
}

/// A free point at least `min_gap_m` in a straight line from `from`.
pub fn goal_from(world: &World, rng: &mut Rng, from: [f64; 2], min_gap_m: f64) -> [f64; 2] {
    loop {
        let g = world.random_free_point(rng, clearance_m(world));
        if (g[0] - from[0]).hypot(g[1] - from[1]) >= min_gap_m {
            return g;
        }
    }
}

/// The start pose and goal of `robel sim`, `robel evaluate` and the benches
/// for `seed`, each drawn unless given: a free start, a goal at least a third
/// of the world's diagonal away (at most 25 m), then the heading.
pub fn start_and_goal(world: &World, seed: u64, start: Option<[f64; 2]>, goal: Option<[f64; 2]>) -> (Pose, [f64; 2]) {
    let mut rng = Rng::new(seed, 0x5747);
    let b = world.map.bounds_m;
    let min_gap = ((b[2] - b[0]).hypot(b[3] - b[1]) / 3.0).min(25.0);
    let s = start.unwrap_or_else(|| world.random_free_point(&mut rng, clearance_m(world)));
    let g = goal.unwrap_or_else(|| goal_from(world, &mut rng, s, min_gap));
    (Pose::new(s[0], s[1], heading(&mut rng)), g)
}
