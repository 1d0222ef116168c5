//! Initial parameters: k-means++ seeding, Lloyd's k-means, random samples, or given.
//!
//! All of it runs in the working coordinates (standardised by default), which is what
//! keeps a long axis such as time from deciding the clusters alone. Seeds become
//! parameters through a hard assignment of every sample to its nearest seed, followed
//! by the weights, means and covariances of those clusters (plus `reg_covar`): unlike
//! scikit-learn's `k-means++` / `random_from_data`, whose initial covariances are
//! `reg_covar` alone, the first E-step then starts from sensible shapes.

use crate::data::Dataset;
use crate::error::{EmError, Result};
use crate::estep::{CHUNK, Transform};
use crate::mstep::{Model, NK_FLOOR, constrain, is_diagonal};
use crate::params::CovarianceType;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Iterations of Lloyd's algorithm at most, for [`crate::Init::KMeans`].
pub(crate) const KMEANS_MAX_ITER: usize = 100;

/// The working-coordinate view of the data used by the initialisers.
pub(crate) struct Working<'a> {
    pub data: &'a Dataset,
    pub tf: &'a Transform,
}

impl Working<'_> {
    fn n(&self) -> usize {
        self.data.n_samples()
    }

    fn d(&self) -> usize {
        self.data.dim()
    }

    #[inline]
    fn x(&self, i: usize, j: usize) -> f64 {
        (self.data.get(i, j) - self.tf.shift[j]) * self.tf.inv_scale[j]
    }

    fn row(&self, i: usize) -> Vec<f64> {
        (0..self.d()).map(|j| self.x(i, j)).collect()
    }

    fn dist2(&self, i: usize, c: &[f64]) -> f64 {
        (0..self.d()).map(|j| (self.x(i, j) - c[j]).powi(2)).sum()
    }

    /// Index of the nearest centre (`centres` is `K x d`); ties go to the lower index.
    fn nearest(&self, i: usize, centres: &[f64]) -> usize {
        let d = self.d();
        let mut best = (f64::INFINITY, 0);
        for (c, centre) in centres.chunks_exact(d).enumerate() {
            let v = self.dist2(i, centre);
            if v < best.0 {
                best = (v, c);
            }
        }
        best.1
    }

    pub(crate) fn labels_into(&self, centres: &[f64], labels: &mut [usize]) {
        labels.par_chunks_mut(CHUNK).enumerate().for_each(|(ci, ls)| {
            for (o, l) in ls.iter_mut().enumerate() {
                *l = self.nearest(ci * CHUNK + o, centres);
            }
        });
    }
}

/// A sum with a fixed order independent of the thread count.
fn ordered_sum(v: &[f64]) -> f64 {
    let parts: Vec<f64> = v.par_chunks(CHUNK).map(|c| c.iter().sum::<f64>()).collect();
    parts.iter().sum()
}

/// Greedy k-means++ (Arthur and Vassilvitskii 2007, with scikit-learn's
/// `2 + ln K` local trials per centre): returns `K x d` centres.
pub(crate) fn kmeans_plus_plus(w: &Working<'_>, k: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = w.n();
    let mut centres = w.row(rng.random_range(0..n));
    let mut closest: Vec<f64> = (0..n).into_par_iter().map(|i| w.dist2(i, &centres)).collect();
    let trials = 2 + (k as f64).ln() as usize;
    let mut cumsum = vec![0.0; n];
    let mut trial_d2 = vec![0.0; n];
    for _ in 1..k {
        let mut acc = 0.0;
        for (c, v) in cumsum.iter_mut().zip(&closest) {
            acc += v;
            *c = acc;
        }
        let mut best: Option<(f64, Vec<f64>, Vec<f64>)> = None;
        for _ in 0..trials {
            // Duplicate points can leave nothing to sample from: then any point will do.
            let idx = if acc > 0.0 {
                let target = rng.random::<f64>() * acc;
                cumsum.partition_point(|&c| c <= target).min(n - 1)
            } else {
                rng.random_range(0..n)
            };
            let cand = w.row(idx);
            trial_d2.par_iter_mut().enumerate().for_each(|(i, o)| *o = closest[i].min(w.dist2(i, &cand)));
            let p = ordered_sum(&trial_d2);
            if best.as_ref().is_none_or(|b| p < b.0) {
                best = Some((p, cand, trial_d2.clone()));
            }
        }
        let (_, cand, d2) = best.expect("at least two trials");
        centres.extend_from_slice(&cand);
        closest = d2;
    }
    centres
}

/// `K` distinct samples chosen uniformly as centres.
pub(crate) fn random_from_data(w: &Working<'_>, k: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = w.n();
    let mut picked: Vec<usize> = Vec::with_capacity(k);
    while picked.len() < k {
        let i = rng.random_range(0..n);
        if !picked.contains(&i) {
            picked.push(i);
        }
    }
    picked.iter().flat_map(|&i| w.row(i)).collect()
}

/// Lloyd's iterations from `centres` until no label changes (at most
/// [`KMEANS_MAX_ITER`]); returns the final labels. An emptied cluster keeps its centre.
pub(crate) fn lloyd(w: &Working<'_>, mut centres: Vec<f64>, labels: &mut [usize]) {
    let (n, d) = (w.n(), w.d());
    let k = centres.len() / d;
    w.labels_into(&centres, labels);
    for _ in 0..KMEANS_MAX_ITER {
        let parts: Vec<Vec<f64>> = labels
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(ci, ls)| {
                let mut s = vec![0.0; k * (d + 1)];
                for (o, &l) in ls.iter().enumerate() {
                    let i = ci * CHUNK + o;
                    s[l * (d + 1)] += 1.0;
                    for j in 0..d {
                        s[l * (d + 1) + 1 + j] += w.x(i, j);
                    }
                }
                s
            })
            .collect();
        let mut s = vec![0.0; k * (d + 1)];
        for p in &parts {
            s.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        for c in 0..k {
            let cnt = s[c * (d + 1)];
            if cnt > 0.0 {
                for j in 0..d {
                    centres[c * d + j] = s[c * (d + 1) + 1 + j] / cnt;
                }
            }
        }
        let old = labels.to_vec();
        w.labels_into(&centres, labels);
        if old == labels {
            break;
        }
    }
    debug_assert_eq!(labels.len(), n);
}

/// Weights, means and covariances of the clusters `labels`, as scikit-learn's
/// `_estimate_gaussian_parameters` with one-hot responsibilities, plus `reg`.
pub(crate) fn model_from_labels(
    w: &Working<'_>,
    labels: &[usize],
    k: usize,
    kind: CovarianceType,
    reg: &[f64],
) -> Result<Model> {
    let d = w.d();
    let sum_parts = |f: &(dyn Fn(usize, usize, &mut [f64]) + Sync), len: usize| -> Vec<f64> {
        let parts: Vec<Vec<f64>> = labels
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(ci, ls)| {
                let mut s = vec![0.0; len];
                for (o, &l) in ls.iter().enumerate() {
                    f(ci * CHUNK + o, l, &mut s);
                }
                s
            })
            .collect();
        let mut s = vec![0.0; len];
        for p in &parts {
            s.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        s
    };
    let first = sum_parts(
        &|i, l, s| {
            s[l * (d + 1)] += 1.0;
            for j in 0..d {
                s[l * (d + 1) + 1 + j] += w.x(i, j);
            }
        },
        k * (d + 1),
    );
    let mut nk = vec![0.0; k];
    let mut means = vec![0.0; k * d];
    for c in 0..k {
        nk[c] = first[c * (d + 1)] + NK_FLOOR;
        for j in 0..d {
            means[c * d + j] = first[c * (d + 1) + 1 + j] / nk[c];
        }
    }
    // Second pass about the means: no cancellation however far the data is from 0.
    let second = sum_parts(
        &|i, l, s| {
            let mu = &means[l * d..(l + 1) * d];
            let base = l * d * d;
            for a in 0..d {
                let da = w.x(i, a) - mu[a];
                for b in 0..=a {
                    s[base + a * d + b] += da * (w.x(i, b) - mu[b]);
                }
            }
        },
        k * d * d,
    );
    let mut covs = vec![0.0; k * d * d];
    for c in 0..k {
        for a in 0..d {
            for b in 0..=a {
                let v = second[c * d * d + a * d + b] / nk[c];
                covs[c * d * d + a * d + b] = v;
                covs[c * d * d + b * d + a] = v;
            }
        }
    }
    constrain(kind, &mut covs, &nk, d, reg);
    let total: f64 = nk.iter().sum();
    let weights = nk.iter().map(|v| v / total).collect();
    Model::new(weights, means, covs, d, kind, 0)
}

/// A user-given mixture (original coordinates) mapped into the working coordinates.
/// The diagonal types read only the diagonal of the given covariances.
pub(crate) fn model_from_mixture(
    m: &gmm_core::Mixture,
    tf: &Transform,
    k: usize,
    kind: CovarianceType,
) -> Result<Model> {
    let d = tf.shift.len();
    let diag = is_diagonal(kind);
    if m.len() != k {
        return Err(EmError::InvalidInit(format!("{} components given, {k} asked for", m.len())));
    }
    if m.dim() != d {
        return Err(EmError::InvalidInit(format!("dimension {} given, the data has {d} columns", m.dim())));
    }
    let mut means = Vec::with_capacity(k * d);
    let mut covs = vec![0.0; k * d * d];
    for (c, g) in m.components().iter().enumerate() {
        for j in 0..d {
            means.push((g.mean()[j] - tf.shift[j]) * tf.inv_scale[j]);
        }
        for a in 0..d {
            for b in 0..d {
                if !diag || a == b {
                    covs[c * d * d + a * d + b] = g.cov_entry(a, b) * tf.inv_scale[a] * tf.inv_scale[b];
                }
            }
        }
    }
    Model::new(m.weights().to_vec(), means, covs, d, kind, 0)
        .map_err(|_| EmError::InvalidInit("a given covariance is not positive definite".into()))
}
