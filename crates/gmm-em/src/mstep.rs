//! The parameters being fitted (in the working coordinates) and the M-step that
//! re-estimates them from the sufficient statistics of an E-step.

use crate::error::{EmError, Result};
use crate::params::CovarianceType;
use gmm_core::linalg::{LN_2PI, cholesky, invert_lower};

/// scikit-learn adds `10 * eps` to every component's responsibility sum, so a component
/// that lost all its samples keeps a finite mean and a covariance of `reg_covar`.
pub(crate) const NK_FLOOR: f64 = 10.0 * f64::EPSILON;

/// A full set of mixture parameters plus what the E-step needs from them.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub k: usize,
    pub d: usize,
    /// The covariance type the M-step imposes.
    pub kind: CovarianceType,
    /// Diagonal covariances (diagonal or spherical): off-diagonal entries are zero and
    /// never read. Tied covariances are stored once per component, like full ones.
    pub diag: bool,
    pub weights: Vec<f64>,
    /// `K x d`.
    pub means: Vec<f64>,
    /// `K x d x d`, row-major.
    pub covs: Vec<f64>,
    /// `K x d x d`: `L^-1` for the lower Cholesky factor `L` of each covariance, so the
    /// Mahalanobis distance is `|L^-1 (x - mu)|^2`.
    pub prec: Vec<f64>,
    /// `ln w_k - ln det(S_k) / 2 - d ln(2 pi) / 2`.
    pub log_norm: Vec<f64>,
}

/// Number of statistics per component: `n_k`, `d` first moments, and the second
/// moments (lower triangle packed by rows, or only the diagonal).
pub(crate) fn stats_per_component(d: usize, diag: bool) -> usize {
    1 + d + if diag { d } else { d * (d + 1) / 2 }
}

impl Model {
    /// A model from weights, means and covariances; fails when a covariance is not
    /// positive definite.
    pub(crate) fn new(
        weights: Vec<f64>,
        means: Vec<f64>,
        covs: Vec<f64>,
        d: usize,
        kind: CovarianceType,
        iteration: usize,
    ) -> Result<Self> {
        let k = weights.len();
        let diag = is_diagonal(kind);
        let mut m =
            Model { k, d, kind, diag, weights, means, covs, prec: vec![0.0; k * d * d], log_norm: vec![0.0; k] };
        m.refresh(iteration)?;
        Ok(m)
    }

    /// A model with no components (a placeholder, never used in a pass).
    pub(crate) fn empty() -> Self {
        let (weights, means, covs, prec, log_norm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        Model { k: 0, d: 0, kind: CovarianceType::Full, diag: false, weights, means, covs, prec, log_norm }
    }

    /// Recomputes `prec` and `log_norm` from the covariances and weights.
    fn refresh(&mut self, iteration: usize) -> Result<()> {
        let d = self.d;
        let mut l = vec![0.0; d * d];
        for c in 0..self.k {
            let cov = &self.covs[c * d * d..(c + 1) * d * d];
            let prec = &mut self.prec[c * d * d..(c + 1) * d * d];
            let err = || EmError::IllDefinedCovariance { component: c, iteration };
            let log_det = if self.diag {
                let mut s = 0.0;
                prec.iter_mut().for_each(|p| *p = 0.0);
                for i in 0..d {
                    let v = cov[i * d + i];
                    if !(v > 0.0) || !v.is_finite() {
                        return Err(err());
                    }
                    prec[i * d + i] = 1.0 / v.sqrt();
                    s += v.ln();
                }
                s
            } else {
                if !cholesky(cov, d, &mut l) {
                    return Err(err());
                }
                invert_lower(&l, d, prec);
                2.0 * (0..d).map(|i| l[i * d + i].ln()).sum::<f64>()
            };
            self.log_norm[c] = self.weights[c].ln() - 0.5 * log_det - 0.5 * d as f64 * LN_2PI;
        }
        Ok(())
    }

    /// The M-step: new weights, means and covariances from the statistics of an E-step
    /// that was run with `self` (first and second moments are about `self`'s means).
    ///
    /// The covariances are then constrained to the model's type and `reg` (length `d`)
    /// is added to their diagonal ([`constrain`]).
    pub(crate) fn m_step(&self, stats: &[f64], reg: &[f64], iteration: usize) -> Result<Model> {
        let (k, d, diag) = (self.k, self.d, self.diag);
        let per = stats_per_component(d, diag);
        let mut weights = vec![0.0; k];
        let mut means = vec![0.0; k * d];
        let mut covs = vec![0.0; k * d * d];
        let mut delta = vec![0.0; d];
        for c in 0..k {
            let s = &stats[c * per..(c + 1) * per];
            let nk = s[0] + NK_FLOOR;
            weights[c] = nk;
            // Moments about the previous mean: the shift is close to the new mean, so
            // `E[(x-a)(x-a)^T] - delta delta^T` does not cancel catastrophically.
            for i in 0..d {
                delta[i] = s[1 + i] / nk;
                means[c * d + i] = self.means[c * d + i] + delta[i];
            }
            let cov = &mut covs[c * d * d..(c + 1) * d * d];
            let second = &s[1 + d..];
            if diag {
                for i in 0..d {
                    cov[i * d + i] = second[i] / nk - delta[i] * delta[i];
                }
            } else {
                let mut p = 0;
                for i in 0..d {
                    for j in 0..=i {
                        let v = second[p] / nk - delta[i] * delta[j];
                        cov[i * d + j] = v;
                        cov[j * d + i] = v;
                        p += 1;
                    }
                }
            }
        }
        constrain(self.kind, &mut covs, &weights, d, reg);
        let total: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= total);
        Model::new(weights, means, covs, d, self.kind, iteration)
    }
}

/// Whether `kind` keeps only the diagonal (the E-step's cheaper kernels then apply).
pub(crate) fn is_diagonal(kind: CovarianceType) -> bool {
    matches!(kind, CovarianceType::Diagonal | CovarianceType::Spherical)
}

/// Imposes `kind` on the per-component covariances `covs` (`K x d x d`, each about its
/// component's mean, without regularisation; only the diagonal is read for the diagonal
/// types), whose responsibility sums are `nk`, and adds `reg` to the diagonal, as
/// scikit-learn's `_estimate_gaussian_covariances_*` do: spherical is the mean of the
/// regularised diagonal, tied the `nk`-weighted mean of the components' covariances
/// (the pooled within-component scatter over `sum nk`).
pub(crate) fn constrain(kind: CovarianceType, covs: &mut [f64], nk: &[f64], d: usize, reg: &[f64]) {
    let dd = d * d;
    match kind {
        CovarianceType::Full | CovarianceType::Diagonal => {
            for cov in covs.chunks_exact_mut(dd) {
                (0..d).for_each(|i| cov[i * d + i] += reg[i]);
            }
        }
        CovarianceType::Spherical => {
            for cov in covs.chunks_exact_mut(dd) {
                let v = (0..d).map(|i| cov[i * d + i] + reg[i]).sum::<f64>() / d as f64;
                cov.iter_mut().for_each(|x| *x = 0.0);
                (0..d).for_each(|i| cov[i * d + i] = v);
            }
        }
        CovarianceType::Tied => {
            let total: f64 = nk.iter().sum();
            let mut pooled = vec![0.0; dd];
            for (cov, n) in covs.chunks_exact(dd).zip(nk) {
                pooled.iter_mut().zip(cov).for_each(|(p, c)| *p += n * c);
            }
            pooled.iter_mut().for_each(|p| *p /= total);
            (0..d).for_each(|i| pooled[i * d + i] += reg[i]);
            for cov in covs.chunks_exact_mut(dd) {
                cov.copy_from_slice(&pooled);
            }
        }
    }
}
