//! The static geometry of a world in parry2d form: every segment (mapped
//! walls and furniture, unmapped obstacles) in one BVH-backed `Polyline`
//! for ray casts and clearance queries, and the solid outlines for
//! inside tests. This is the only place that converts between the crate's
//! f64 arrays and parry2d's glam vectors.

use parry2d::math::Vector;
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::Polyline;

use super::shape::{bounds_of, Shape};

/// Radius of the disc the laser sees at a wall's free end, metres. Walls
/// are segments without thickness: seen edge-on (from inside a doorway)
/// their end would be invisible to every beam that misses the exact
/// endpoint, though the robot collides with it. A real wall has an end face.
pub const WALL_END_RADIUS_M: f64 = 0.02;

/// The static geometry, built once per world.
pub struct Scene {
    /// All static segments; `None` when the world has none.
    polyline: Option<Polyline>,
    /// Segment ends no other segment shares (door posts, the end of a wall).
    free_ends: Vec<[f64; 2]>,
    /// Solid shapes with their bounds, for inside tests.
    solids: Vec<([f64; 4], Shape)>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("segments", &self.polyline.as_ref().map_or(0, |p| p.num_segments()))
            .field("solids", &self.solids.len())
            .finish()
    }
}

fn vector(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

impl Scene {
    /// The scene of a set of shapes.
    pub fn new<'a>(shapes: impl IntoIterator<Item = &'a Shape>) -> Scene {
        let mut vertices = Vec::new();
        let mut indices = Vec::new();
        let mut solids = Vec::new();
        for shape in shapes {
            for (a, b) in shape.segments() {
                let i = vertices.len() as u32;
                vertices.push(vector(a));
                vertices.push(vector(b));
                indices.push([i, i + 1]);
            }
            if shape.is_solid() {
                solids.push((bounds_of(&shape.outline()), shape.clone()));
            }
        }
        let free_ends = free_ends(&vertices);
        let polyline = (!indices.is_empty()).then(|| Polyline::new(vertices, Some(indices)));
        Scene { polyline, free_ends, solids }
    }

    /// The free wall ends within `range_m` of `p`.
    pub fn free_ends_near(&self, p: [f64; 2], range_m: f64) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.free_ends.iter().copied().filter(move |e| (e[0] - p[0]).hypot(e[1] - p[1]) <= range_m + WALL_END_RADIUS_M)
    }

    /// Number of segments in the scene.
    pub fn segment_count(&self) -> usize {
        self.polyline.as_ref().map_or(0, |p| p.num_segments())
    }

    /// Distance along the ray from `origin` in the unit direction `dir` to
    /// the first segment, if one is hit within `max_m`.
    pub fn cast_ray(&self, origin: [f64; 2], dir: [f64; 2], max_m: f64) -> Option<f64> {
        let polyline = self.polyline.as_ref()?;
        let ray = Ray::new(vector(origin), vector(dir));
        polyline.cast_local_ray(&ray, max_m as f32, true).map(f64::from)
    }

    /// Distance from a point to the nearest segment, metres (infinite when there is none).
    pub fn clearance_m(&self, p: [f64; 2]) -> f64 {
        self.polyline.as_ref().map_or(f64::INFINITY, |pl| f64::from(pl.distance_to_local_point(vector(p), true)))
    }

    /// Whether a point lies inside a solid shape.
    pub fn inside_solid(&self, p: [f64; 2]) -> bool {
        self.solids
            .iter()
            .any(|(b, s)| p[0] >= b[0] && p[0] <= b[2] && p[1] >= b[1] && p[1] <= b[3] && s.contains(p[0], p[1]))
    }
}

/// The vertices (segment endpoints, two per segment in order) that occur once.
fn free_ends(vertices: &[Vector]) -> Vec<[f64; 2]> {
    let mut counts: std::collections::BTreeMap<(u32, u32), (usize, [f64; 2])> = Default::default();
    for v in vertices {
        let entry = counts.entry((v.x.to_bits(), v.y.to_bits())).or_insert((0, [v.x as f64, v.y as f64]));
        entry.0 += 1;
    }
    counts.into_values().filter(|(n, _)| *n == 1).map(|(_, p)| p).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> Scene {
        let walls = Shape::Polyline(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]]);
        let pillar = Shape::rectangle([5.0, 5.0], [1.0, 1.0], 0.0);
        Scene::new([&walls, &pillar])
    }

    #[test]
    fn rays_hit_the_nearest_segment_or_nothing_in_range() {
        let s = room();
        assert_eq!(s.segment_count(), 8);
        let d = s.cast_ray([1.0, 5.0], [1.0, 0.0], 20.0).unwrap();
        assert!((d - 3.5).abs() < 1e-5, "{d}");
        let d = s.cast_ray([1.0, 1.0], [0.0, -1.0], 20.0).unwrap();
        assert!((d - 1.0).abs() < 1e-5, "{d}");
        assert!(s.cast_ray([1.0, 5.0], [1.0, 0.0], 3.0).is_none());
    }

    #[test]
    fn clearance_and_inside() {
        let s = room();
        assert!((s.clearance_m([1.0, 2.0]) - 1.0).abs() < 1e-5);
        assert!((s.clearance_m([5.0, 6.5]) - 1.0).abs() < 1e-5);
        assert!(s.inside_solid([5.2, 4.8]) && !s.inside_solid([2.0, 2.0]));
        assert_eq!(Scene::new([]).clearance_m([0.0, 0.0]), f64::INFINITY);
    }
}
