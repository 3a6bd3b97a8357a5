//! Planned navigations: a fixed list of (start pose, goal, simulator seed)
//! drawn from a seed before any robot moves, so every policy compared on a
//! seed drives exactly the same navigations. Each navigation starts a fresh
//! simulated robot at its start pose with its own simulator seed, so the
//! people in the world are at the same phases for every policy, and where
//! one navigation ended never changes where the next begins.

use serde::Serialize;

use crate::data::Pose;
use crate::rng::Rng;
use crate::sim::{draw, World};

/// One navigation of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlannedNavigation {
    /// x, y (m) and heading (rad) of the robot at the start.
    pub start: [f64; 3],
    pub goal: [f64; 2],
    /// Seeds the simulator (people, sensor noise) of this navigation.
    pub sim_seed: u64,
}

impl PlannedNavigation {
    pub fn start_pose(&self) -> Pose {
        Pose::new(self.start[0], self.start[1], self.start[2])
    }
}

/// Which list a plan is: the navigations a policy is tested on, or those
/// it learns on first (held out from the test list).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStream {
    Test,
    Learning,
}

/// Start and goal at least this far apart in a straight line, metres (as the paper's experiment).
pub const MIN_GOAL_DISTANCE_M: f64 = 8.0;

/// `n` navigations in `world` for `seed`: starts and goals in free space
/// (the robot's radius plus 0.5 m from anything), goals at least
/// [`MIN_GOAL_DISTANCE_M`] from their start, random headings.
pub fn plan(world: &World, seed: u64, stream: PlanStream, n: usize) -> Vec<PlannedNavigation> {
    let stream_id = match stream {
        PlanStream::Test => 0x7E57,
        PlanStream::Learning => 0x1EA2,
    };
    let mut rng = Rng::new(seed, stream_id);
    (0..n)
        .map(|_| {
            let s = world.random_free_point(&mut rng, draw::clearance_m(world));
            let heading = draw::heading(&mut rng);
            let goal = draw::goal_from(world, &mut rng, s, MIN_GOAL_DISTANCE_M);
            PlannedNavigation { start: [s[0], s[1], heading], goal, sim_seed: rng.next_u64() }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_depends_on_its_seed_and_stream_only() {
        let world = World::load(std::path::Path::new("config/worlds/building.toml")).unwrap();
        let a = plan(&world, 3, PlanStream::Test, 12);
        assert_eq!(a, plan(&world, 3, PlanStream::Test, 12), "the same list every time it is drawn");
        assert_eq!(&a[..5], &plan(&world, 3, PlanStream::Test, 5)[..], "a longer list extends a shorter one");
        assert_ne!(a, plan(&world, 4, PlanStream::Test, 12));
        let held_out = plan(&world, 3, PlanStream::Learning, 12);
        assert!(a.iter().all(|t| !held_out.contains(t)), "learning navigations are not test navigations");
        for n in &a {
            assert!(world.is_free([n.start[0], n.start[1]], world.robot.radius_m + 0.5));
            assert!(world.is_free(n.goal, world.robot.radius_m + 0.5));
            assert!((n.goal[0] - n.start[0]).hypot(n.goal[1] - n.start[1]) >= MIN_GOAL_DISTANCE_M);
        }
    }
}
