//! A small deterministic random number generator (PCG-XSH-RR 64/32 with
//! SplitMix64 seeding), so that the same seed gives the same run on every
//! machine and no module depends on a generator's version.

/// Deterministic RNG; cheap to clone and to fork into independent streams.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    inc: u64,
}

impl Rng {
    /// A generator seeded from `seed`; `stream` selects an independent sequence.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut s = seed;
        let mut rng = Rng { state: 0, inc: (splitmix64(&mut s) ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15)) | 1 };
        rng.state = splitmix64(&mut s);
        rng.next_u32();
        rng
    }

    /// An independent generator derived from this one and a label.
    pub fn fork(&mut self, label: u64) -> Rng {
        Rng::new(self.next_u64(), label)
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    pub fn next_u64(&mut self) -> u64 {
        ((self.next_u32() as u64) << 32) | self.next_u32() as u64
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n); `n` must be positive.
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Standard normal sample (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = self.uniform().max(f64::MIN_POSITIVE);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Normal sample with standard deviation `sigma`.
    pub fn normal(&mut self, sigma: f64) -> f64 {
        sigma * self.gaussian()
    }
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_sequence_and_streams_differ() {
        let (mut a, mut b, mut c) = (Rng::new(7, 0), Rng::new(7, 0), Rng::new(7, 1));
        let xs: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        assert_eq!(xs, (0..8).map(|_| b.next_u64()).collect::<Vec<_>>());
        assert_ne!(xs, (0..8).map(|_| c.next_u64()).collect::<Vec<_>>());
    }

    /// The generator step is PCG-XSH-RR 64/32 exactly: seeded as the
    /// reference `pcg32_srandom(42, 54)`, it yields the reference demo's
    /// first outputs (pcg-random.org, pcg32-demo).
    #[test]
    fn step_is_the_reference_pcg32() {
        let mut r = Rng { state: 0, inc: (54 << 1) | 1 };
        r.next_u32();
        r.state = r.state.wrapping_add(42);
        r.next_u32();
        let out: Vec<u32> = (0..6).map(|_| r.next_u32()).collect();
        assert_eq!(out, [0xa15c02b7, 0x7b47f409, 0xba1d3330, 0x83d2f293, 0xbfa4784b, 0xcbed606e]);
    }

    /// Golden values: every recorded run (worlds drawn, navigations planned,
    /// noise) depends on these sequences; a change here changes every run.
    #[test]
    fn golden_values_of_the_seeding_and_draws() {
        let mut r = Rng::new(1, 0);
        let out: Vec<u32> = (0..4).map(|_| r.next_u32()).collect();
        assert_eq!(out, [0x384db351, 0x89d6e1d3, 0xbaed655a, 0x732d1985]);
        let mut r = Rng::new(42, 7);
        let out: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(out, [0x72330121b795426c, 0x43ac29580985fb40, 0xe08c415b0c9a927e]);
        let mut r = Rng::new(1, 0);
        assert_eq!(r.uniform(), 0.2199356149738736);
        assert_eq!(r.uniform(), 0.7301848741364448);
        let mut r = Rng::new(3, 1);
        let out: Vec<usize> = (0..8).map(|_| r.below(10)).collect();
        assert_eq!(out, [9, 3, 0, 4, 7, 2, 3, 5]);
    }

    #[test]
    fn uniform_and_gaussian_moments() {
        let mut r = Rng::new(1, 0);
        let n = 20_000;
        let mean_u = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        let g: Vec<f64> = (0..n).map(|_| r.gaussian()).collect();
        let mean_g = g.iter().sum::<f64>() / n as f64;
        let var_g = g.iter().map(|x| (x - mean_g).powi(2)).sum::<f64>() / n as f64;
        assert!((mean_u - 0.5).abs() < 0.01, "{mean_u}");
        assert!(mean_g.abs() < 0.03 && (var_g - 1.0).abs() < 0.05, "{mean_g} {var_g}");
        assert!((0..1000).all(|_| r.below(5) < 5));
    }
}
