//! The cost of measuring progress along the route: building a goal's
//! wavefront ([`GoalDistanceField`]) and reading it, beside one A* plan
//! between the same points over a grid of the same map (the work M1's
//! planner does at each plan).

use std::time::Instant;

use serde::Serialize;

use crate::rng::Rng;
use crate::sim::World;
use crate::sm::m2d::grid::{AStar, OccupancyGrid};
use crate::stats::p50_p99_us;
use crate::supervisor::GoalDistanceField;

/// The results for one world.
#[derive(Debug, Serialize)]
pub struct RouteDistanceReport {
    pub world: String,
    pub goals: usize,
    /// The map's grid, built once per robot.
    pub grid_build_us: f64,
    /// One goal's wavefront over it.
    pub field_build_p50_us: f64,
    pub field_build_p99_us: f64,
    /// One read of the field at a random free point.
    pub read_p50_us: f64,
    pub read_p99_us: f64,
    /// Baseline: one A* plan from a random free point to the goal, 0.1 m cells.
    pub astar_p50_us: f64,
    pub astar_p99_us: f64,
}

pub fn run(world: &World, goals: usize) -> RouteDistanceReport {
    let mut rng = Rng::new(1, 0xD157);
    let clearance = world.robot.radius_m + 0.5;
    let grid = OccupancyGrid::from_walls(&world.map.walls, world.map.bounds_m, 0.1, world.robot.radius_m);
    let mut astar = AStar::new();
    let t = Instant::now();
    let shared = std::sync::Arc::new(GoalDistanceField::grid(&world.map, world.robot.radius_m));
    let grid_build_us = t.elapsed().as_nanos() as f64 / 1e3;
    let (mut build, mut read, mut plan) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..goals {
        let goal = world.random_free_point(&mut rng, clearance);
        let start = world.random_free_point(&mut rng, clearance);
        let t = Instant::now();
        let field = GoalDistanceField::on_grid(shared.clone(), goal);
        build.push(t.elapsed().as_nanos() as u64);
        for _ in 0..100 {
            let p = world.random_free_point(&mut rng, clearance);
            let t = Instant::now();
            std::hint::black_box(field.distance_m(p));
            read.push(t.elapsed().as_nanos() as u64);
        }
        let t = Instant::now();
        std::hint::black_box(astar.plan(&grid, start, goal));
        plan.push(t.elapsed().as_nanos() as u64);
    }
    let (build_p50, build_p99) = p50_p99_us(&mut build);
    let (read_p50, read_p99) = p50_p99_us(&mut read);
    let (astar_p50, astar_p99) = p50_p99_us(&mut plan);
    RouteDistanceReport {
        world: world.name.clone(),
        goals,
        grid_build_us,
        field_build_p50_us: build_p50,
        field_build_p99_us: build_p99,
        read_p50_us: read_p50,
        read_p99_us: read_p99,
        astar_p50_us: astar_p50,
        astar_p99_us: astar_p99,
    }
}
