//! The wheel encoder model: each wheel's reported travel is its true travel
//! scaled by a fixed calibration error (a wheel-radius mismatch: systematic
//! drift) plus random slip, a zero-mean error whose variance grows with the
//! wheel's travel and, more, with the base's rotation.

use crate::rng::Rng;

/// The encoders' imperfections, as the world file's `[encoders]` table gives them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderSpec {
    /// Relative error of the left wheel's reported travel (0.002 = reads 0.2 % long).
    pub left_scale_error: f64,
    /// Relative error of the right wheel's reported travel.
    pub right_scale_error: f64,
    /// Standard deviation of the slip after one metre of a wheel's travel, metres.
    pub slip_sigma_m_per_sqrt_m: f64,
    /// Standard deviation of each wheel's slip after one radian of base rotation, metres.
    pub turn_slip_sigma_m_per_sqrt_rad: f64,
}

impl Default for EncoderSpec {
    fn default() -> Self {
        Self {
            left_scale_error: -0.002,
            right_scale_error: 0.002,
            slip_sigma_m_per_sqrt_m: 0.003,
            turn_slip_sigma_m_per_sqrt_rad: 0.006,
        }
    }
}

/// The cumulative readings of the two encoders.
#[derive(Debug, Clone)]
pub struct Encoders {
    pub left_m: f64,
    pub right_m: f64,
    rng: Rng,
}

impl Encoders {
    pub fn new(rng: Rng) -> Encoders {
        Encoders { left_m: 0.0, right_m: 0.0, rng }
    }

    /// Accumulates one sub-step in which the base moved at (v, ω) for `dt_s`.
    pub fn accumulate(&mut self, spec: &EncoderSpec, wheel_base_m: f64, v: f64, omega: f64, dt_s: f64) {
        let half = 0.5 * wheel_base_m;
        let (dl, dr) = ((v - omega * half) * dt_s, (v + omega * half) * dt_s);
        let turn = (omega * dt_s).abs();
        let mut slip = |d: f64| {
            let var =
                spec.slip_sigma_m_per_sqrt_m.powi(2) * d.abs() + spec.turn_slip_sigma_m_per_sqrt_rad.powi(2) * turn;
            self.rng.normal(var.sqrt())
        };
        let (sl, sr) = (slip(dl), slip(dr));
        self.left_m += dl * (1.0 + spec.left_scale_error) + sl;
        self.right_m += dr * (1.0 + spec.right_scale_error) + sr;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_noiseless_pair_reads_its_scale_errors() {
        let spec = EncoderSpec {
            left_scale_error: -0.01,
            right_scale_error: 0.01,
            slip_sigma_m_per_sqrt_m: 0.0,
            turn_slip_sigma_m_per_sqrt_rad: 0.0,
        };
        let mut e = Encoders::new(Rng::new(1, 0));
        for _ in 0..100 {
            e.accumulate(&spec, 0.5, 1.0, 0.0, 0.01);
        }
        assert!((e.left_m - 0.99).abs() < 1e-9 && (e.right_m - 1.01).abs() < 1e-9);
    }

    #[test]
    fn slip_is_larger_when_turning() {
        let spec = EncoderSpec { left_scale_error: 0.0, right_scale_error: 0.0, ..EncoderSpec::default() };
        let spread = |omega: f64, v: f64| {
            let errs: Vec<f64> = (0..200)
                .map(|k| {
                    let mut e = Encoders::new(Rng::new(k, 0));
                    for _ in 0..100 {
                        e.accumulate(&spec, 0.5, v, omega, 0.01);
                    }
                    e.left_m - (v - omega * 0.25)
                })
                .collect();
            (errs.iter().map(|x| x * x).sum::<f64>() / errs.len() as f64).sqrt()
        };
        let straight = spread(0.0, 0.5);
        let turning = spread(1.5, 0.5);
        assert!(turning > 1.5 * straight, "{straight} {turning}");
    }
}
