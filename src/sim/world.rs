//! A simulated world: the robot's map (walls, mapped furniture, topological
//! cells and edges) plus what the robot does not know — obstacles absent
//! from the map and people walking — and the robot's physical description
//! and sensor imperfections. Loaded from a TOML world file (docs/world.md).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::device::RobotSpec;
use crate::error::{read_file, Result};
use crate::map::Map;
use crate::rng::Rng;

use super::encoders::EncoderSpec;
use super::laser::LaserSpec;
use super::person::PersonSpec;
use super::scene::Scene;
use super::shape::{polygon_area, polygon_contains, Shape};

/// An obstacle absent from the robot's map.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// What it stands for ("chair", "pole", ...), for plots; may be empty.
    pub label: String,
    pub shape: Shape,
}

/// Number of candidate points [`World::random_free_point`] draws before it
/// settles for the most cleared one.
pub const FREE_POINT_ATTEMPTS: usize = 10_000;

/// A world: the map the robot knows and the rest it does not. The fields
/// are the world as loaded; the query geometry ([`World::scene`]) is built
/// from them at load, so a different world is a different file.
#[derive(Debug, Clone)]
pub struct World {
    pub name: String,
    /// The file the world was read from.
    pub source: PathBuf,
    /// What the robot knows: its wall segments come from `mapped`.
    pub map: Map,
    pub robot: RobotSpec,
    pub laser: LaserSpec,
    pub encoders: EncoderSpec,
    /// The mapped shapes (walls, pillars, furniture) as written in the file.
    pub mapped: Vec<Shape>,
    /// Static obstacles absent from the map.
    pub obstacles: Vec<Obstacle>,
    /// Moving obstacles absent from the map.
    pub people: Vec<PersonSpec>,
    /// Mapped and unmapped static geometry, for queries.
    scene: Arc<Scene>,
}

impl World {
    /// Reads and validates a world file; errors name the file, line and column, key and what was expected.
    pub fn load(path: &Path) -> Result<World> {
        let text = read_file(path)?;
        Self::parse(path, &text)
    }

    /// Parses world-file text; `path` names it in errors and anchors a relative `base`.
    pub fn parse(path: &Path, text: &str) -> Result<World> {
        super::world_file::parse(path, text, 0)
    }

    /// Assembles a world from its parts (the map must be built from `mapped`).
    pub(super) fn assemble(
        name: String,
        source: PathBuf,
        map: Map,
        settings: (RobotSpec, LaserSpec, EncoderSpec),
        mapped: Vec<Shape>,
        obstacles: Vec<Obstacle>,
        people: Vec<PersonSpec>,
    ) -> World {
        let scene = Arc::new(Scene::new(mapped.iter().chain(obstacles.iter().map(|o| &o.shape))));
        let (robot, laser, encoders) = settings;
        World { name, source, map, robot, laser, encoders, mapped, obstacles, people, scene }
    }

    /// The static geometry (mapped and unmapped) in parry2d form.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Number of static obstacles absent from the map (people not counted).
    pub fn unmapped_obstacle_count(&self) -> usize {
        self.obstacles.len()
    }

    /// Distance from a point to the nearest static surface, mapped or not, metres.
    pub fn clearance_m(&self, p: [f64; 2]) -> f64 {
        self.scene.clearance_m(p)
    }

    /// Whether a point is free space: inside some cell, outside every solid,
    /// at least `clearance_m` from every static surface (mapped or not).
    pub fn is_free(&self, p: [f64; 2], clearance_m: f64) -> bool {
        self.map.cell_at(p[0], p[1]).is_some()
            && !self.scene.inside_solid(p)
            && self.scene.clearance_m(p) >= clearance_m
    }

    /// The start pose a robot daemon and `robel sim serve` draw from `seed`
    /// when none is given (the same rule, so both agree without being told):
    /// a free point with half a metre of clearance, heading 0.
    pub fn seeded_start(&self, seed: u64) -> crate::data::Pose {
        let p = self.random_free_point(&mut Rng::new(seed, 0x5747), self.robot.radius_m + 0.5);
        crate::data::Pose::new(p[0], p[1], 0.0)
    }

    /// A point drawn uniformly over the cells' area that is free with
    /// `clearance_m` (walls and unmapped obstacles; people ignored). If none of
    /// [`FREE_POINT_ATTEMPTS`] candidates qualifies, the candidate inside a cell
    /// and outside solids with the largest clearance is returned.
    pub fn random_free_point(&self, rng: &mut Rng, clearance_m: f64) -> [f64; 2] {
        let cells = &self.map.topology.cells;
        let areas: Vec<f64> = cells.iter().map(|c| polygon_area(&c.polygon).abs()).collect();
        let total: f64 = areas.iter().sum();
        let mut best: Option<([f64; 2], f64)> = None;
        for _ in 0..FREE_POINT_ATTEMPTS {
            let mut pick = rng.uniform() * total;
            let mut k = 0;
            while k + 1 < areas.len() && pick >= areas[k] {
                pick -= areas[k];
                k += 1;
            }
            let Some(cell) = cells.get(k) else { break };
            let b = super::shape::bounds_of(&cell.polygon);
            let p = [rng.range(b[0], b[2]), rng.range(b[1], b[3])];
            if !polygon_contains(&cell.polygon, p[0], p[1]) || self.scene.inside_solid(p) {
                continue;
            }
            let c = self.scene.clearance_m(p);
            if c >= clearance_m && self.map.cell_at(p[0], p[1]).is_some() {
                return p;
            }
            if best.is_none_or(|(_, bc)| c > bc) {
                best = Some((p, c));
            }
        }
        best.map_or_else(|| cells.first().map_or([0.0, 0.0], |c| c.centre()), |(p, _)| p)
    }
}
