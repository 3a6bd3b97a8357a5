//! A straight wall segment.

/// A segment from `a` to `b` in the map frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub a: [f64; 2],
    pub b: [f64; 2],
}

impl Segment {
    pub const fn new(a: [f64; 2], b: [f64; 2]) -> Self {
        Self { a, b }
    }

    pub fn length_m(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }

    /// Distance from a point to the segment, metres.
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 { (((x - self.a[0]) * dx + (y - self.a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (x - self.a[0] - t * dx).hypot(y - self.a[1] - t * dy)
    }

    /// Distance along the ray from `origin` in unit direction `dir` to the segment, if it hits it.
    pub fn ray_hit(&self, origin: [f64; 2], dir: [f64; 2]) -> Option<f64> {
        let (ex, ey) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let denom = dir[0] * ey - dir[1] * ex;
        if denom.abs() < 1e-12 {
            return None;
        }
        let (wx, wy) = (self.a[0] - origin[0], self.a[1] - origin[1]);
        let t = (wx * ey - wy * ex) / denom; // along the ray
        let u = (wx * dir[1] - wy * dir[0]) / denom; // along the segment
        (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
    }

    /// The infinite line through the segment in Hessian normal form
    /// (α, r): x cos α + y sin α = r, with r ≥ 0.
    pub fn line_alpha_r(&self) -> (f64, f64) {
        let (dx, dy) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let mut alpha = dy.atan2(dx) + std::f64::consts::FRAC_PI_2;
        let mut r = self.a[0] * alpha.cos() + self.a[1] * alpha.sin();
        if r < 0.0 {
            r = -r;
            alpha += std::f64::consts::PI;
        }
        (normalize_angle(alpha), r)
    }
}

/// Wraps an angle into (-π, π].
pub fn normalize_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut a = a % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hessian_form_of_a_horizontal_wall() {
        let s = Segment::new([0.0, 2.0], [5.0, 2.0]);
        let (alpha, r) = s.line_alpha_r();
        assert!((r - 2.0).abs() < 1e-12);
        assert!((alpha - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((s.distance_to(2.0, 0.0) - 2.0).abs() < 1e-12);
        assert!((s.distance_to(7.0, 2.0) - 2.0).abs() < 1e-12);
    }
}
