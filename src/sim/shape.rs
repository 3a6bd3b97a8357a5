//! The geometric shapes a world is built from: thin polylines (walls),
//! solid polygons (pillars, furniture, boxes, chairs) and solid circles
//! (poles). Shapes are plain f64 geometry; [`super::scene`] turns them into
//! parry2d structures for queries.

use std::f64::consts::PI;

/// Number of sides of the polygon that stands for a circle in the segment
/// geometry (map walls, ray casts, plots).
pub const CIRCLE_SIDES: usize = 16;

/// One shape of the world, map frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// An open chain of segments; closed when its last point equals its first.
    /// Thin: it has no inside.
    Polyline(Vec<[f64; 2]>),
    /// A solid polygon (vertices in order, either orientation, not repeated).
    Polygon(Vec<[f64; 2]>),
    /// A solid disc.
    Circle { centre: [f64; 2], radius_m: f64 },
}

impl Shape {
    /// A solid rectangle of `size` (length along its axis, width) centred at
    /// `centre`, its axis turned by `angle_rad` from the x axis.
    pub fn rectangle(centre: [f64; 2], size: [f64; 2], angle_rad: f64) -> Shape {
        let (c, s) = (angle_rad.cos(), angle_rad.sin());
        let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
        let corner = |dx: f64, dy: f64| [centre[0] + c * dx - s * dy, centre[1] + s * dx + c * dy];
        Shape::Polygon(vec![corner(-hx, -hy), corner(hx, -hy), corner(hx, hy), corner(-hx, hy)])
    }

    /// Whether the shape has an inside (a point there is not free space).
    pub fn is_solid(&self) -> bool {
        !matches!(self, Shape::Polyline(_))
    }

    /// The outline as a point chain: closed shapes repeat their first point at the end.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        match self {
            Shape::Polyline(p) => p.clone(),
            Shape::Polygon(p) => {
                let mut v = p.clone();
                if let Some(&first) = p.first() {
                    v.push(first);
                }
                v
            }
            Shape::Circle { centre, radius_m } => (0..=CIRCLE_SIDES)
                .map(|k| {
                    let a = 2.0 * PI * (k % CIRCLE_SIDES) as f64 / CIRCLE_SIDES as f64;
                    [centre[0] + radius_m * a.cos(), centre[1] + radius_m * a.sin()]
                })
                .collect(),
        }
    }

    /// The outline's segments, as point pairs.
    pub fn segments(&self) -> Vec<([f64; 2], [f64; 2])> {
        self.outline().windows(2).filter(|w| w[0] != w[1]).map(|w| (w[0], w[1])).collect()
    }

    /// Whether a point lies inside the solid (always false for a polyline).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Polyline(_) => false,
            Shape::Polygon(p) => polygon_contains(p, x, y),
            Shape::Circle { centre, radius_m } => (x - centre[0]).hypot(y - centre[1]) < *radius_m,
        }
    }

    /// Axis-aligned bounds (min x, min y, max x, max y).
    pub fn bounds(&self) -> [f64; 4] {
        bounds_of(&self.outline())
    }
}

pub use crate::map::polygon_contains;

/// Signed area of a polygon (positive when counter-clockwise), m².
pub fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1]).sum::<f64>()
}

/// Area centroid of a simple polygon (the vertex mean if it is degenerate).
pub fn polygon_centroid(p: &[[f64; 2]]) -> [f64; 2] {
    let n = p.len();
    let a = polygon_area(p);
    if a.abs() < 1e-12 || n == 0 {
        let k = n.max(1) as f64;
        return [p.iter().map(|v| v[0]).sum::<f64>() / k, p.iter().map(|v| v[1]).sum::<f64>() / k];
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (a0, a1) = (p[i], p[(i + 1) % n]);
        let cross = a0[0] * a1[1] - a1[0] * a0[1];
        cx += (a0[0] + a1[0]) * cross;
        cy += (a0[1] + a1[1]) * cross;
    }
    [cx / (6.0 * a), cy / (6.0 * a)]
}

/// Axis-aligned bounds of points (min x, min y, max x, max y); inverted infinities when empty.
pub fn bounds_of(points: &[[f64; 2]]) -> [f64; 4] {
    points.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| {
        [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_turned_a_quarter_contains_its_long_axis() {
        let r = Shape::rectangle([1.0, 1.0], [2.0, 0.4], PI / 2.0);
        assert!(r.contains(1.0, 1.9) && !r.contains(1.9, 1.0));
        assert!(
            (polygon_area(match &r {
                Shape::Polygon(p) => p,
                _ => unreachable!(),
            })
            .abs()
                - 0.8)
                .abs()
                < 1e-12
        );
    }

    #[test]
    fn outlines_close_solids_and_circles() {
        let c = Shape::Circle { centre: [0.0, 0.0], radius_m: 1.0 };
        assert_eq!(c.segments().len(), CIRCLE_SIDES);
        assert!(c.contains(0.5, 0.5) && !c.contains(0.8, 0.8));
        let sq = Shape::Polygon(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        assert_eq!(sq.segments().len(), 4);
        let wall = Shape::Polyline(vec![[0.0, 0.0], [1.0, 0.0]]);
        assert_eq!(wall.segments().len(), 1);
        assert!(!wall.is_solid() && !wall.contains(0.5, 0.0));
    }

    #[test]
    fn centroid_of_an_l_shape() {
        let l = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        let c = polygon_centroid(&l);
        assert!((c[0] - 5.0 / 6.0).abs() < 1e-12 && (c[1] - 5.0 / 6.0).abs() < 1e-12, "{c:?}");
    }
}
