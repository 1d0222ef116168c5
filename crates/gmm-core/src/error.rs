//! The one error type of this crate.

use thiserror::Error;

/// Everything that can go wrong when building or using a Gaussian mixture.
///
/// Messages name the offending component, field or index so that a caller
/// (a CLI, a loader) can point the user at the bad value.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum GmmError {
    /// A dimension of zero was asked for: a Gaussian needs at least one coordinate.
    #[error("dimension must be at least 1")]
    ZeroDimension,
    /// Two things that must agree in size do not.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being checked (for example `"mean of component 2"`).
        what: String,
        /// The size that was required.
        expected: usize,
        /// The size that was given.
        found: usize,
    },
    /// A flat buffer of points whose length is not a whole number of points.
    #[error("{what} has {found} entries, not a multiple of the dimension {dim}")]
    NotWholePoints {
        /// Which buffer.
        what: &'static str,
        /// The dimension of a point.
        dim: usize,
        /// The number of entries given.
        found: usize,
    },
    /// A NaN or infinite number where a finite one is required.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where the value was found.
        what: String,
    },
    /// A covariance matrix whose (i, j) and (j, i) entries differ by more than rounding.
    #[error("covariance {what} is not symmetric: entry ({row}, {col}) differs from ({col}, {row})")]
    NotSymmetric {
        /// Which covariance.
        what: String,
        /// Row of the offending entry.
        row: usize,
        /// Column of the offending entry.
        col: usize,
    },
    /// A covariance matrix with a negative eigenvalue beyond rounding.
    #[error("covariance {what} is not positive semi-definite (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositiveSemiDefinite {
        /// Which covariance.
        what: String,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// The operation needs a positive-definite covariance but this one is singular
    /// (a point mass, or a distribution confined to a subspace).
    #[error("covariance of {what} is singular: {operation} is undefined")]
    SingularCovariance {
        /// Which Gaussian.
        what: String,
        /// What was attempted (for example `"density"`).
        operation: &'static str,
    },
    /// A mixture weight below zero (or not finite).
    #[error("weight {index} is negative or not finite: {value}")]
    NegativeWeight {
        /// Index of the component.
        index: usize,
        /// The weight given.
        value: f64,
    },
    /// Mixture weights that do not sum to 1 within 1e-9.
    #[error("mixture weights sum to {sum}, not 1 (within 1e-9); use Mixture::normalised to rescale")]
    WeightsNotNormalised {
        /// The sum found.
        sum: f64,
    },
    /// The total weight is zero, so nothing can be normalised or merged.
    #[error("total weight is zero")]
    ZeroTotalWeight,
    /// A mixture (or a set of components) with no components.
    #[error("a mixture needs at least one component")]
    EmptyMixture,
    /// An index (of a dimension, a component) out of range.
    #[error("{what} index {index} is out of range (0..{len})")]
    IndexOutOfRange {
        /// What kind of index.
        what: &'static str,
        /// The index given.
        index: usize,
        /// The number of valid indices.
        len: usize,
    },
    /// A method that enumerates (brute force) was given more components than it takes.
    #[error("the {method} reduction takes at most {max} components, not {found}")]
    TooManyComponents {
        /// The method's name.
        method: &'static str,
        /// The number of components given.
        found: usize,
        /// The most it takes.
        max: usize,
    },
    /// An argument that is invalid for a reason not covered above.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A file or byte string that could not be parsed as a mixture.
    #[error("cannot parse mixture {format}: {message}")]
    Parse {
        /// `"JSON"` or `"postcard"`.
        format: &'static str,
        /// The parser's message (with line and column for JSON).
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = GmmError> = std::result::Result<T, E>;
