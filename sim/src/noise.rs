//! Seeded noise: a PCG generator and Gaussian samples (Marsaglia's polar form of Box–Muller,
//! both samples of each pair used).

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// A seeded source of standard normal samples: the same seed gives the same stream on every
/// machine.
#[derive(Debug, Clone)]
pub struct Gaussian {
    rng: Pcg64Mcg,
    spare: Option<f64>,
}

impl Gaussian {
    /// A source seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Pcg64Mcg::seed_from_u64(seed),
            spare: None,
        }
    }

    /// A uniform sample in [−1, 1).
    fn uniform_pm1(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }

    /// A standard normal sample.
    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        loop {
            let (u, v) = (self.uniform_pm1(), self.uniform_pm1());
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let k = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * k);
                return u * k;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_moments_and_tails() {
        let mut g = Gaussian::new(1);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        // P(|x| > 2) = 4.55 %.
        let tail = xs.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!((tail - 0.0455).abs() < 0.002, "tail {tail}");
        assert!(xs.iter().all(|x| x.is_finite()));
        // Reproducible.
        let mut h = Gaussian::new(1);
        assert!(xs.iter().take(1000).all(|&x| x == h.sample()));
    }
}
