//! Helpers shared by the property tests: random weighted components and their moments.

use gmm_core::{Gaussian, merge_set};
use proptest::prelude::*;

/// A random SPD covariance `G G^T / d + eps I` from entries `g` (d x d).
pub fn spd(g: &[f64], d: usize, eps: f64) -> Vec<f64> {
    let mut c = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            c[i * d + j] = (0..d).map(|k| g[i * d + k] * g[j * d + k]).sum::<f64>() / d as f64;
        }
        c[i * d + i] += eps;
    }
    c
}

/// Strategy: `n` weighted components of dimension `d` (weights of any positive total).
pub fn components(n: std::ops::Range<usize>, d: usize) -> impl Strategy<Value = (Vec<f64>, Vec<Gaussian>)> {
    n.prop_flat_map(move |n| {
        (
            prop::collection::vec(0.05f64..2.0, n),
            prop::collection::vec(prop::collection::vec(-3.0f64..3.0, d), n),
            prop::collection::vec(prop::collection::vec(-1.5f64..1.5, d * d), n),
        )
    })
    .prop_map(move |(w, means, gs)| {
        let comps = means.into_iter().zip(gs).map(|(m, g)| Gaussian::new(m, spd(&g, d, 0.05)).unwrap()).collect();
        (w, comps)
    })
}

pub fn moments(w: &[f64], c: &[Gaussian]) -> (f64, Vec<f64>, Vec<f64>) {
    let (t, g) = merge_set(w, c).unwrap();
    (t, g.mean().to_vec(), g.covariance().to_vec())
}
