//! The one error type of this crate.

use thiserror::Error;

/// What can go wrong when conditioning a mixture.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum GmrError {
    /// An error from the mixture layer (invalid mixture, dimensions).
    #[error(transparent)]
    Mixture(#[from] gmm_core::GmmError),
    /// A conditioning dimension is not a dimension of the joint model.
    #[error("conditioning dimension {index} is out of range (the model has {dim} dimensions)")]
    DimensionOutOfRange {
        /// The index given.
        index: usize,
        /// The model's dimension.
        dim: usize,
    },
    /// The same dimension was given twice.
    #[error("conditioning dimension {0} given twice")]
    RepeatedDimension(usize),
    /// No dimension to condition on.
    #[error("no conditioning dimension given")]
    NothingGiven,
    /// Every dimension is conditioned on: nothing is left to predict.
    #[error("cannot condition on every dimension ({dim}): no output dimension is left")]
    NoOutput {
        /// The model's dimension.
        dim: usize,
    },
    /// A component's covariance over the conditioning dimensions is singular, so its
    /// marginal density (and the regression) is undefined.
    #[error("component {component}: covariance over the conditioning dimensions is singular")]
    SingularGiven {
        /// The component.
        component: usize,
    },
    /// A conditioning value of the wrong length.
    #[error("conditioning value has {found} entries, expected {expected}")]
    WrongLength {
        /// Number of conditioning dimensions.
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// A batch of conditioning values whose length is not a whole number of values.
    #[error(
        "a batch of conditioning values has {found} entries, not a multiple of the {given} conditioning dimensions"
    )]
    BatchLength {
        /// Number of conditioning dimensions (entries per value).
        given: usize,
        /// Entries given.
        found: usize,
    },
    /// A NaN or infinite entry of a conditioning value.
    #[error("entry {index} of the conditioning value is not finite: {value}")]
    NonFinite {
        /// Which entry (0-based, in the order of the conditioning dimensions).
        index: usize,
        /// The entry.
        value: f64,
    },
    /// A clamping range that is not `min <= max` and finite, or of the wrong length.
    #[error("invalid clamping range: {0}")]
    InvalidClamp(String),
    /// An input process whose parts do not fit together or are out of range.
    #[error("input process, field `{field}`: {reason}")]
    InvalidProcess {
        /// The part (`knots`, `loadings`, ...).
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A trial's rows cannot be used to fit an input process.
    #[error("trial {trial}, line {line}: {reason}")]
    BadTrial {
        /// The trial's label.
        trial: String,
        /// The line (or row number) given with the row.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// Too little data to fit or choose an input process.
    #[error("cannot fit an input process: {0}")]
    TooLittleData(String),
    /// Invalid settings of the process fit.
    #[error("invalid process settings: {0}")]
    InvalidParams(String),
}
