//! What a fit reports, information criteria, and the choice of `K` by BIC.

use crate::data::Dataset;
use crate::error::{EmError, Result};
use crate::fit::FittedGmm;
use crate::params::{CovarianceType, GmmParams};

/// The outcome of a fit (of the best initialisation).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct FitReport {
    /// Mean log-likelihood per sample of the returned parameters (scikit-learn's
    /// `score(X)`), in the data's coordinates.
    pub log_likelihood: f64,
    /// Number of samples fitted.
    pub n_samples: usize,
    /// Number of free parameters (see [`n_parameters`]).
    pub n_parameters: usize,
    /// EM iterations (M-steps) performed.
    pub n_iter: usize,
    /// Whether the change of the mean log-likelihood fell below `tol`. A fit that did not
    /// converge is still returned; see [`FitReport::warnings`].
    pub converged: bool,
    /// The mean log-likelihood of the parameters entering each M-step (scikit-learn's
    /// `lower_bounds_`), in the data's coordinates.
    pub history: Vec<f64>,
    /// Bayesian information criterion, `-2 n score + p ln n` (scikit-learn's `bic`).
    pub bic: f64,
    /// Akaike information criterion, `-2 n score + 2 p` (scikit-learn's `aic`).
    pub aic: f64,
    /// Which initialisation was kept (0-based).
    pub best_init: usize,
    /// The final mean log-likelihood of every initialisation (for [`crate::Init::Auto`],
    /// at the point where the successive halving stopped it).
    pub init_log_likelihoods: Vec<f64>,
    /// Non-fatal problems, such as an initialisation that did not converge.
    pub warnings: Vec<String>,
}

/// What a fit measured: a [`FitReport`] without the information criteria, which
/// [`FitReport::new`] derives from it so that they always agree with the score.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FitReportParts {
    pub log_likelihood: f64,
    pub n_samples: usize,
    pub n_parameters: usize,
    pub n_iter: usize,
    pub converged: bool,
    pub history: Vec<f64>,
    pub best_init: usize,
    pub init_log_likelihoods: Vec<f64>,
    pub warnings: Vec<String>,
}

impl FitReport {
    /// The report of `parts`, with its BIC and AIC.
    pub(crate) fn new(parts: FitReportParts) -> Self {
        let FitReportParts {
            log_likelihood,
            n_samples,
            n_parameters,
            n_iter,
            converged,
            history,
            best_init,
            init_log_likelihoods,
            warnings,
        } = parts;
        FitReport {
            log_likelihood,
            n_samples,
            n_parameters,
            n_iter,
            converged,
            history,
            bic: bic(log_likelihood, n_samples, n_parameters),
            aic: aic(log_likelihood, n_samples, n_parameters),
            best_init,
            init_log_likelihoods,
            warnings,
        }
    }
}

/// Free parameters of a `K`-component mixture in `d` dimensions, as scikit-learn counts
/// them: covariances `K d (d + 1) / 2` (full), `K d` (diagonal), `K` (spherical) or
/// `d (d + 1) / 2` (tied), means `K d`, weights `K - 1`.
pub fn n_parameters(k: usize, d: usize, covariance_type: CovarianceType) -> usize {
    let cov = match covariance_type {
        CovarianceType::Full => k * d * (d + 1) / 2,
        CovarianceType::Diagonal => k * d,
        CovarianceType::Spherical => k,
        CovarianceType::Tied => d * (d + 1) / 2,
    };
    cov + k * d + k - 1
}

/// `-2 n score + p ln n`, for the mean log-likelihood `score` of `n` samples.
pub fn bic(score: f64, n: usize, n_parameters: usize) -> f64 {
    -2.0 * score * n as f64 + n_parameters as f64 * (n as f64).ln()
}

/// `-2 n score + 2 p`.
pub fn aic(score: f64, n: usize, n_parameters: usize) -> f64 {
    -2.0 * score * n as f64 + 2.0 * n_parameters as f64
}

/// The fits for every candidate `K`, and which one has the smallest BIC.
#[derive(Debug, Clone)]
pub struct BicSelection {
    /// One fit per candidate, in the order given.
    pub fits: Vec<FittedGmm>,
    /// Index into `fits` of the smallest BIC (the first among equals).
    pub best: usize,
}

impl BicSelection {
    /// The chosen fit.
    pub fn best_fit(&self) -> &FittedGmm {
        &self.fits[self.best]
    }

    /// `(K, BIC)` for every candidate.
    pub fn table(&self) -> Vec<(usize, f64)> {
        self.fits.iter().map(|f| (f.mixture().len(), f.report().bic)).collect()
    }
}

/// Fits `params` with each number of components in `candidates` and picks the smallest BIC.
///
/// A warm start ([`crate::Init::Params`]) fixes `K` and is rejected here.
pub fn select_by_bic(
    params: &GmmParams,
    data: &Dataset,
    candidates: impl IntoIterator<Item = usize>,
) -> Result<BicSelection> {
    if matches!(params.init, crate::Init::Params(_)) {
        return Err(EmError::InvalidParam("BIC selection needs an initialisation that works for any K".into()));
    }
    let mut fits = Vec::new();
    for k in candidates {
        fits.push(params.clone().n_components(k).fit(data)?);
    }
    if fits.is_empty() {
        return Err(EmError::InvalidParam("no candidate numbers of components".into()));
    }
    let best = (0..fits.len()).fold(0, |b, i| if fits[i].report().bic < fits[b].report().bic { i } else { b });
    Ok(BicSelection { fits, best })
}
