//! The one error type of this crate.

use thiserror::Error;

/// Everything that can go wrong when building a system or reading a scenario.
///
/// Every variant names the offending field (a JSON path such as `system.A` or
/// `danger_zone.lower`, or an argument name such as `A` for [`crate::LinearSystem::new`]),
/// so that a user editing a scenario file can find the bad value.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// The text is not valid JSON (the message has the line and column).
    #[error("scenario is not valid JSON: {message}")]
    Json {
        /// The parser's message.
        message: String,
    },
    /// A required field is absent.
    #[error("missing required field `{field}`")]
    MissingField {
        /// The field's name.
        field: &'static str,
    },
    /// A field this version does not know (often a typo: `danger-zone` for `danger_zone`).
    #[error("unknown field `{field}` (expected one of: {expected})")]
    UnknownField {
        /// The field as written.
        field: String,
        /// The accepted names, comma-separated.
        expected: String,
    },
    /// A field of the wrong JSON type (a string where a number belongs, `null`, ...).
    #[error("field `{field}`: {message}")]
    InvalidField {
        /// The field's path.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// `system` is neither `{"multirotor": {...}}` nor `{"A": [[..]], "B": [[..]]}`.
    #[error(
        "field `system`: unknown system kind {found}; expected {{\"multirotor\": {{...}}}} or {{\"A\": [[...]], \"B\": [[...]]}}"
    )]
    UnknownSystemKind {
        /// The keys (or the JSON type) found instead.
        found: String,
    },
    /// A matrix or vector of the wrong size.
    #[error("field `{field}`: wrong shape: expected {expected}, found {found}")]
    Shape {
        /// The field's path.
        field: String,
        /// The required size (for example `"6 x 6"` or `"2 entries"`).
        expected: String,
        /// The size given.
        found: String,
    },
    /// A NaN or infinite number.
    #[error("field `{field}`: non-finite value at {index}")]
    NonFinite {
        /// The field's path.
        field: String,
        /// Where in the field (for example `"row 2, column 3"`).
        index: String,
    },
    /// A value out of its allowed range (a non-positive `dt`, `lower > upper`, ...).
    #[error("field `{field}`: {reason}")]
    InvalidValue {
        /// The field's path.
        field: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// The initial mixture (or another mixture field) is not a valid mixture.
    #[error("field `{field}`: {source}")]
    Mixture {
        /// The field's path.
        field: String,
        /// The mixture library's error.
        source: gmm_core::GmmError,
    },
    /// An operation needs the paper's multi-rotor but the scenario has a general system.
    #[error("{what} needs the multi-rotor system (`\"system\": {{\"multirotor\": {{...}}}}`)")]
    NotMultirotor {
        /// What was attempted.
        what: &'static str,
    },
    /// A CSV file (a pilot log, a table of points or samples) that cannot be read.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = DynamicsError> = std::result::Result<T, E>;
