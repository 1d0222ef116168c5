//! Moment-preserving merges of weighted Gaussian components.

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::mixture::check_components;

/// Merges `(wi, gi)` and `(wj, gj)` into one component of weight `wi + wj`.
///
/// Merging replaces components by one Gaussian with the same total weight, mean and
/// covariance (law of total covariance), so any statistic that depends only on the
/// first two moments of the mixture is left unchanged. This is the merge of Runnalls
/// (2007), eq. (17) of the paper.
///
/// `mu = (wi mu_i + wj mu_j) / w`,
/// `S = (wi S_i + wj S_j) / w + (wi wj / w^2) (mu_i - mu_j)(mu_i - mu_j)^T`.
/// Weights need not sum to 1 (an unnormalised intensity keeps its mass).
pub fn merge_pair(wi: f64, gi: &Gaussian, wj: f64, gj: &Gaussian) -> Result<(f64, Gaussian)> {
    check_components(&[wi, wj], &[gi.clone(), gj.clone()])?;
    let w = wi + wj;
    if !(w > 0.0) {
        return Err(GmmError::ZeroTotalWeight);
    }
    let d = gi.dim();
    let mut mean = vec![0.0; d];
    let mut cov = vec![0.0; d * d];
    merge_pair_raw(d, RawComponent::of(wi, gi), RawComponent::of(wj, gj), &mut mean, &mut cov);
    Ok((w, Gaussian::from_valid(mean, cov)))
}

/// A weighted component's raw parts, borrowed: what the flat merge kernels read.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawComponent<'a> {
    /// The weight (any non-negative value; the pair's total must be positive).
    pub weight: f64,
    /// The mean, length `d`.
    pub mean: &'a [f64],
    /// The covariance, row-major `d x d`.
    pub cov: &'a [f64],
}

impl<'a> RawComponent<'a> {
    /// The parts of `g` with weight `weight`.
    fn of(weight: f64, g: &'a Gaussian) -> Self {
        RawComponent { weight, mean: g.mean(), cov: g.covariance() }
    }
}

/// The arithmetic of [`merge_pair`] on raw row-major slices, writing into `mean`/`cov`
/// (which may not alias the inputs). The covariance is symmetric by construction.
pub(crate) fn merge_pair_raw(d: usize, ci: RawComponent<'_>, cj: RawComponent<'_>, mean: &mut [f64], cov: &mut [f64]) {
    let RawComponent { weight: wi, mean: mi, cov: si } = ci;
    let RawComponent { weight: wj, mean: mj, cov: sj } = cj;
    let w = wi + wj;
    let (a, b) = (wi / w, wj / w);
    let ab = a * b;
    for r in 0..d {
        mean[r] = a * mi[r] + b * mj[r];
    }
    for r in 0..d {
        let dr = mi[r] - mj[r];
        for c in 0..=r {
            let dc = mi[c] - mj[c];
            let v = a * si[r * d + c] + b * sj[r * d + c] + ab * dr * dc;
            cov[r * d + c] = v;
            cov[c * d + r] = v;
        }
    }
}

/// Merges a whole set of weighted components into one, preserving the set's total
/// weight, mean and covariance. Accumulates about the heaviest component's mean for
/// accuracy.
pub fn merge_set(weights: &[f64], components: &[Gaussian]) -> Result<(f64, Gaussian)> {
    check_components(weights, components)?;
    let total: f64 = weights.iter().sum();
    if !(total > 0.0) {
        return Err(GmmError::ZeroTotalWeight);
    }
    let (mean, cov) = set_moments(weights, components, total);
    Ok((total, Gaussian::from_valid(mean, cov)))
}

/// The mean of weighted components already checked (non-empty, one dimension, weights
/// `>= 0`) whose weights sum to `total > 0`: exactly [`merge_set`]'s mean, without a
/// covariance or its factorisation.
pub(crate) fn set_mean(weights: &[f64], components: &[Gaussian], total: f64) -> Vec<f64> {
    let (origin, shift) = origin_and_shift(weights, components, total);
    origin.iter().zip(&shift).map(|(o, s)| o + s).collect()
}

/// The mean and covariance (row-major) of checked weighted components summing to
/// `total > 0`: exactly [`merge_set`]'s, without the factorisation a [`Gaussian`] does.
pub(crate) fn set_moments(weights: &[f64], components: &[Gaussian], total: f64) -> (Vec<f64>, Vec<f64>) {
    let d = components[0].dim();
    let (origin, shift) = origin_and_shift(weights, components, total);
    let mut cov = vec![0.0; d * d];
    for (w, g) in weights.iter().zip(components) {
        let p = w / total;
        let (m, s) = (g.mean(), g.covariance());
        for r in 0..d {
            let dr = m[r] - origin[r] - shift[r];
            for c in 0..=r {
                let dc = m[c] - origin[c] - shift[c];
                cov[r * d + c] += p * (s[r * d + c] + dr * dc);
            }
        }
    }
    for r in 0..d {
        for c in 0..r {
            cov[c * d + r] = cov[r * d + c];
        }
    }
    let mean = origin.iter().zip(&shift).map(|(o, s)| o + s).collect();
    (mean, cov)
}

/// The heaviest component's mean (the origin) and the set's mean relative to it.
///
/// Centring on the heaviest mean makes the covariance's outer products ones of small
/// differences rather than of large absolute coordinates (no cancellation).
fn origin_and_shift(weights: &[f64], components: &[Gaussian], total: f64) -> (Vec<f64>, Vec<f64>) {
    let d = components[0].dim();
    let heaviest = (0..weights.len()).max_by(|&a, &b| weights[a].total_cmp(&weights[b])).unwrap_or(0);
    let origin = components[heaviest].mean().to_vec();
    let mut shift = vec![0.0; d];
    for (w, g) in weights.iter().zip(components) {
        for r in 0..d {
            shift[r] += w / total * (g.mean()[r] - origin[r]);
        }
    }
    (origin, shift)
}
