//! Data generators shared by the integration tests.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The scale trap: `[t, alpha, thrust]` with `t ~ U(0, 4.5)` (variance ~1.7) and
/// inputs of variance ~0.01 whose regime depends on `t` piecewise: hover, evade left,
/// hover, evade right, hover. k-means on the raw data cuts `t` into slices and ignores
/// the inputs.
pub fn scale_trap(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let edges = [0.0, 0.7, 1.6, 2.2, 3.3, 4.5];
    let regime = [0usize, 1, 0, 2, 0];
    let mut rows = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let t: f64 = 4.5 * rng.random::<f64>();
        let seg = (0..5).rev().find(|&s| t >= edges[s]).unwrap_or(0);
        let r = regime[seg];
        let z1: f64 = StandardNormal.sample(&mut rng);
        let z2: f64 = StandardNormal.sample(&mut rng);
        let alpha = [0.0, 0.15, -0.15][r] + 0.02 * z1;
        let thrust = [0.0, 0.1, 0.1][r] + 0.02 * z2 + if r == 0 { 0.02 * (t - 2.25) } else { 0.0 };
        rows.extend_from_slice(&[t, alpha, thrust]);
    }
    rows
}

/// `n` draws from `mixture`.
pub fn sample(mixture: &gmm_core::Mixture, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    mixture.sample_n(&mut rng, n)
}

/// A random `k`-component `d`-dimensional mixture with well-separated means.
pub fn random_mixture(k: usize, d: usize, seed: u64) -> gmm_core::Mixture {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut comps = Vec::new();
    let mut weights = Vec::new();
    for _ in 0..k {
        weights.push(0.5 + rng.random::<f64>());
        let mean: Vec<f64> = (0..d).map(|_| 6.0 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
        let g: Vec<f64> = (0..d * d).map(|_| StandardNormal.sample(&mut rng)).collect();
        let mut c = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                c[i * d + j] = (0..d).map(|p| g[i * d + p] * g[j * d + p]).sum::<f64>() / d as f64;
            }
            c[i * d + i] += 0.2;
        }
        comps.push(gmm_core::Gaussian::new(mean, c).unwrap());
    }
    gmm_core::Mixture::normalised(weights, comps).unwrap()
}
