//! The one error type of this crate.

use thiserror::Error;

/// Everything that can stop a fit.
///
/// Non-convergence is not an error: it is reported by
/// [`FitReport::converged`](crate::FitReport::converged) and
/// [`FitReport::warnings`](crate::FitReport::warnings).
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EmError {
    /// Data with no columns, or a row length that does not divide the buffer.
    #[error("invalid data shape: {0}")]
    Shape(String),
    /// A NaN or infinite entry in the data.
    #[error("non-finite value {value} in row {row}, column {column}")]
    NonFinite {
        /// Row (sample) index, from 0.
        row: usize,
        /// Column index, from 0.
        column: usize,
        /// The value found.
        value: f64,
    },
    /// Zero components were asked for.
    #[error("the number of components must be at least 1")]
    ZeroComponents,
    /// Fewer samples than components: some component could not be given a sample.
    #[error("{n_samples} samples are fewer than the {n_components} components asked for")]
    TooFewSamples {
        /// Samples in the data.
        n_samples: usize,
        /// Components asked for.
        n_components: usize,
    },
    /// Fewer distinct rows than components: the extra components would only duplicate
    /// others (duplicated rows are fine otherwise; `reg_covar` keeps them finite).
    #[error(
        "the data has only {distinct} distinct rows, fewer than the {n_components} components asked for; \
         use at most {distinct} components"
    )]
    TooFewDistinctRows {
        /// Distinct rows in the data (counted up to `n_components`).
        distinct: usize,
        /// Components asked for.
        n_components: usize,
    },
    /// A constant column with full or tied covariances: its variance is zero, so the
    /// fitted covariances would be singular but for `reg_covar`, and the density a spike
    /// along it. With diagonal or spherical covariances `reg_covar` stands in for its
    /// variance and this is not an error.
    #[error(
        "column {column} is constant (every value is {value}): a full covariance of it would be singular; \
         drop the column, or use the diag or spherical covariance type (reg_covar then stands in for its variance)"
    )]
    ConstantColumn {
        /// Column index, from 0.
        column: usize,
        /// Its one value.
        value: f64,
    },
    /// A hyper-parameter out of its range (`tol < 0`, `max_iter == 0`, ...).
    #[error("invalid parameter: {0}")]
    InvalidParam(String),
    /// User-given initial parameters that do not fit the data or the settings.
    #[error("invalid initial parameters: {0}")]
    InvalidInit(String),
    /// A covariance that is not positive definite even after regularisation
    /// (only possible with `reg_covar` 0 or tiny against the data's scale).
    #[error(
        "covariance of component {component} is not positive definite at iteration {iteration}; \
         increase reg_covar or use fewer components"
    )]
    IllDefinedCovariance {
        /// The component.
        component: usize,
        /// The EM iteration (0: the initial parameters).
        iteration: usize,
    },
    /// The fitted parameters were rejected by `gmm-core` (should not happen for finite data).
    #[error(transparent)]
    Core(#[from] gmm_core::GmmError),
}

/// Shorthand for results of this crate.
pub type Result<T, E = EmError> = std::result::Result<T, E>;
