//! Salmond's joining algorithm (Salmond 1990, "Mixture reduction algorithms for target
//! tracking in clutter"): greedy on
//!
//! `D(i, j) = w_i w_j / (w_i + w_j) (mu_i - mu_j)^T P^-1 (mu_i - mu_j)`,
//!
//! `P` the mixture's total covariance. Merges preserve `P`, so it is computed once.
//! `D` is the increase of the within-cluster scatter `sum w (mu - mu_c)(..)^T` a merge
//! causes, measured in `P`'s metric; it looks at the means only.

use super::options::{ReduceOptions, Reduction};
use super::pairwise::greedy;
use super::work::Work;
use crate::error::Result;

pub(super) fn reduce(mut work: Work, options: &ReduceOptions) -> Result<Reduction> {
    let l = work.factor(&total_covariance(&work))?;
    greedy(&mut work, options, &mut |work, i, j| Ok(salmond_cost(work, &l, i, j)))?;
    Ok(work.finish())
}

/// `D(i, j)` with `P = L L^T`.
pub(super) fn salmond_cost(work: &mut Work, l: &[f64], i: usize, j: usize) -> f64 {
    let (wi, wj) = (work.w[i], work.w[j]);
    wi * wj / (wi + wj) * work.label_mahalanobis(l, i, j)
}

/// The total covariance of the components (weights of any positive total).
pub(super) fn total_covariance(work: &Work) -> Vec<f64> {
    let d = work.d;
    let labels = work.labels();
    let total: f64 = labels.iter().map(|&k| work.w[k]).sum();
    let mut mean = vec![0.0; d];
    for &k in &labels {
        for (x, m) in mean.iter_mut().zip(work.mean(k)) {
            *x += work.w[k] / total * m;
        }
    }
    let mut p = vec![0.0; d * d];
    for &k in &labels {
        let (a, m, s) = (work.w[k] / total, work.mean(k), work.cov(k));
        for r in 0..d {
            for c in 0..d {
                p[r * d + c] += a * (s[r * d + c] + (m[r] - mean[r]) * (m[c] - mean[c]));
            }
        }
    }
    p
}
