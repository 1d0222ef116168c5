//! The one error type of this crate.

use thiserror::Error;

/// What can go wrong in a prediction or a Monte-Carlo run.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PredictError {
    /// An error from the mixture layer.
    #[error(transparent)]
    Mixture(#[from] gmm_core::GmmError),
    /// An error from the regression layer (including the input process).
    #[error(transparent)]
    Regression(#[from] gmr::GmrError),
    /// An error from the dynamics layer (system, scenario, time grid).
    #[error(transparent)]
    Dynamics(#[from] hilcps_dynamics::DynamicsError),
    /// Sizes that do not fit together (system, model, initial state).
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A NaN or infinite number where a finite one is required.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// An invalid setting (horizon, component cap, danger zone, sample count).
    #[error("invalid configuration: {0}")]
    Config(String),
}
