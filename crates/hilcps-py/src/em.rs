//! The EM fit behind `hilcps.GaussianMixture` (gmm-em's [`GmmParams`]).
//!
//! The scikit-learn-compatible estimator itself is Python (`hilcps/_gaussian_mixture.py`):
//! it keeps its constructor arguments as given, which `sklearn.base.clone` checks, and
//! calls [`fit_gmm`] with them mapped to gmm-em's settings.

use crate::convert::{F64Array, array1, value_error};
use crate::mixture::{PyMixture, count};
use gmm_em::{CovarianceType, Dataset, GmmParams, Init, RegCovar, Scaling};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The covariance types gmm-em fits, by scikit-learn's names.
pub const COVARIANCE_TYPES: [&str; 4] = ["full", "diag", "spherical", "tied"];

/// The initialisations gmm-em has, by scikit-learn's names.
pub const INIT_PARAMS: [&str; 3] = ["kmeans", "k-means++", "random_from_data"];

fn covariance_type(name: &str) -> PyResult<CovarianceType> {
    match name {
        "full" => Ok(CovarianceType::Full),
        "diag" => Ok(CovarianceType::Diagonal),
        "spherical" => Ok(CovarianceType::Spherical),
        "tied" => Ok(CovarianceType::Tied),
        other => Err(PyValueError::new_err(format!(
            "covariance_type {other:?} is not supported: gmm-em fits {} covariances",
            COVARIANCE_TYPES.map(|s| format!("{s:?}")).join(", ")
        ))),
    }
}

fn init(name: &str) -> PyResult<Init> {
    match name {
        "kmeans" => Ok(Init::KMeans),
        "k-means++" => Ok(Init::KMeansPlusPlus),
        "random_from_data" => Ok(Init::RandomFromData),
        "random" => Err(PyValueError::new_err(
            "init_params \"random\" (random responsibilities) is not supported: gmm-em initialises from seeds; \
             use \"kmeans\", \"k-means++\" or \"random_from_data\"",
        )),
        other => Err(PyValueError::new_err(format!(
            "init_params {other:?} is not supported: use one of {}",
            INIT_PARAMS.map(|s| format!("{s:?}")).join(", ")
        ))),
    }
}

/// The data as gmm-em's [`Dataset`] (one copy, into column-major storage).
pub fn dataset(py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Dataset> {
    let a = F64Array::new(x, "X")?;
    a.expect_ndim(2, "(n_samples, n_features)")?;
    let d = a.shape()[1];
    let values = a.slice()?;
    py.detach(|| Dataset::from_rows(values, d)).map_err(value_error)
}

/// _fit_gmm(X, n_components, *, covariance_type, tol, max_iter, n_init, init_params,
///          reg_covar, standardize, random_state, init_mixture=None) -> dict
///
/// One EM fit by gmm-em (the GIL is released while it runs). Returns the fitted
/// Mixture and the report: converged, n_iter, lower_bound (the mean log-likelihood of the
/// parameters entering the last M-step, scikit-learn's lower_bound_), lower_bounds (every
/// iteration's), log_likelihood (of the returned parameters), best_init,
/// init_log_likelihoods and warnings.
#[pyfunction]
#[pyo3(name = "_fit_gmm")]
#[pyo3(signature = (
    x, n_components, *, covariance_type, tol, max_iter, n_init, init_params, reg_covar, standardize,
    random_state, init_mixture = None
))]
#[allow(clippy::too_many_arguments)] // scikit-learn's keyword arguments, one to one
pub fn fit_gmm<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    n_components: i64,
    covariance_type: &str,
    tol: f64,
    max_iter: i64,
    n_init: i64,
    init_params: &str,
    reg_covar: f64,
    standardize: bool,
    random_state: u64,
    init_mixture: Option<PyRef<'py, PyMixture>>,
) -> PyResult<Bound<'py, PyDict>> {
    let ct = self::covariance_type(covariance_type)?;
    let start = match init_mixture {
        Some(m) => Init::Params(m.inner.clone()),
        None => init(init_params)?,
    };
    let params = GmmParams::new(count(n_components, 1, "n_components")?)
        .covariance_type(ct)
        .tol(tol)
        .max_iter(count(max_iter, 1, "max_iter")?)
        .n_init(count(n_init, 1, "n_init")?)
        .init(start)
        .reg_covar(if standardize { RegCovar::Relative(reg_covar) } else { RegCovar::Absolute(reg_covar) })
        .scaling(if standardize { Scaling::Standardise } else { Scaling::None })
        .seed(random_state)
        .check()
        .map_err(value_error)?;
    let data = dataset(py, x)?;
    let fit = py.detach(|| params.fit(&data)).map_err(value_error)?;
    let report = fit.report().clone();
    let out = PyDict::new(py);
    out.set_item("mixture", PyMixture::wrap(fit.into_mixture()))?;
    out.set_item("converged", report.converged)?;
    out.set_item("n_iter", report.n_iter)?;
    out.set_item("lower_bound", report.history.last().copied().unwrap_or(f64::NEG_INFINITY))?;
    out.set_item("lower_bounds", array1(py, report.history))?;
    out.set_item("log_likelihood", report.log_likelihood)?;
    out.set_item("best_init", report.best_init)?;
    out.set_item("init_log_likelihoods", array1(py, report.init_log_likelihoods))?;
    out.set_item("warnings", report.warnings)?;
    Ok(out)
}

/// _score(mixture, X, covariance_type) -> float
///
/// The mean log-likelihood per sample with gmm-em's chunked kernel (the one the fit's
/// log_likelihood comes from).
#[pyfunction]
#[pyo3(name = "_score")]
pub fn score(py: Python<'_>, mixture: &PyMixture, x: &Bound<'_, PyAny>, covariance_type: &str) -> PyResult<f64> {
    let ct = self::covariance_type(covariance_type)?;
    let data = dataset(py, x)?;
    py.detach(|| gmm_em::score(&mixture.inner, ct, &data)).map_err(value_error)
}

/// _n_parameters(n_components, n_features, covariance_type) -> int
///
/// Free parameters as scikit-learn counts them (for bic and aic).
#[pyfunction]
#[pyo3(name = "_n_parameters")]
pub fn n_parameters(n_components: i64, n_features: i64, covariance_type: &str) -> PyResult<usize> {
    let ct = self::covariance_type(covariance_type)?;
    Ok(gmm_em::n_parameters(count(n_components, 1, "n_components")?, count(n_features, 1, "n_features")?, ct))
}
