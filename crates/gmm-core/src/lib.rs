//! # gmm-core
//!
//! Gaussian mixtures of any dimension, and the operations a mixture-based predictor
//! needs: densities in log space, sampling, marginals, affine maps, the convolution of
//! independent mixtures, moment-preserving merges, Runnalls' KL-bound reduction,
//! box probabilities accurate deep in the tails, closed-form integrated squared error,
//! and JSON / postcard files.
//!
//! The idea: propagating a mixture through `x' = A x + B u` with a mixture-distributed
//! input multiplies the component count every step. Runnalls (2007) keeps it bounded by
//! repeatedly merging the pair of components whose moment-preserving merge has the
//! smallest upper bound on the Kullback–Leibler divergence it causes. Because merges
//! preserve the mixture's weight, mean and covariance exactly, those moments stay exact
//! however often the mixture is reduced; only the shape is approximated.
//!
//! ```
//! use gmm_core::{Gaussian, Mixture};
//!
//! # fn main() -> Result<(), gmm_core::GmmError> {
//! let a = Gaussian::new(vec![0.0, 0.0], vec![1.0, 0.0, 0.0, 1.0])?;
//! let b = Gaussian::new(vec![0.1, 0.0], vec![1.0, 0.2, 0.2, 1.0])?;
//! let c = Gaussian::new(vec![5.0, 5.0], vec![0.5, 0.0, 0.0, 0.5])?;
//! let mix = Mixture::new(vec![0.4, 0.4, 0.2], vec![a, b, c])?;
//!
//! let reduced = mix.reduce(2)?; // merges the two nearly identical components
//! assert_eq!(reduced.len(), 2);
//! // Moments are preserved exactly (up to rounding).
//! for (x, y) in mix.mean().iter().zip(reduced.mean()) {
//!     assert!((x - y).abs() < 1e-12);
//! }
//! let density = reduced.pdf(&[0.0, 0.0])?;
//! assert!(density > 0.0);
//! # Ok(())
//! # }
//! ```
//!
//! Matrices are row-major `Vec<f64>`; small ones go through the allocation-free
//! kernels of [`linalg`] (see `docs/decisions.md`). Weights of a [`Mixture`] sum to 1;
//! merging and reduction also accept weighted components of any positive total
//! ([`merge_set`], [`reduce()`]).
//!
//! Every item has one path: the types and functions at the crate root, the small
//! dense kernels in [`linalg`] and the standard-normal box kernels in [`region`], two
//! namespaces of free functions that would crowd the root.
//!
//! # Files
//!
//! With the `serde` feature (on by default), [`Mixture::from_json_str`] and friends read
//! and write JSON: `{"weights": [..], "means": [[..], ..], "covariances": [[[..], ..], ..]}`.
//! The names `weights_`, `means_` and `covariances_` (a `GaussianMixture` dumped from
//! scikit-learn) are accepted too, unknown fields are ignored, and covariances may be
//! given full (`K x d x d`), diagonal (`K x d`) or spherical (`K`), as scikit-learn's
//! `covariance_type` allows; `tied` is not accepted, since a `d x d` array cannot be told
//! from a `diag` one when `K == d`. Covariances are always written full.
//!
//! Postcard ([`Mixture::to_postcard`], `.postcard` files): the same structure (weights,
//! means, full covariances) in postcard's compact binary encoding. See
//! `docs/decisions.md` for why postcard.

mod error;
mod gaussian;
#[cfg(feature = "serde")]
mod io;
mod ise;
pub mod linalg;
mod merge;
mod mixture;
mod reduce;
pub mod region;

pub use error::{GmmError, Result};
pub use gaussian::Gaussian;
pub use ise::{ise, normalised_ise, overlap};
pub use merge::{merge_pair, merge_set};
pub use mixture::{Mixture, WEIGHT_SUM_TOL};
pub use reduce::{
    BRUTE_FORCE_MAX, COST_REGULARISATION, GMRC_MAX_ITERATIONS, GmPhdOptions, Merge, Method, RANGE_RTOL, RUNNALLS_TIE,
    ReduceOptions, Reducer, Reduction, gm_phd_reduce, reduce, reduce_by, reduce_flat_by, runnalls_cost,
};
pub use region::boxes::{BoxProbability, BoxRegion};
