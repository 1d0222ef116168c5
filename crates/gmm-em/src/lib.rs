//! # gmm-em
//!
//! Fitting Gaussian mixtures by expectation-maximisation, built on [`gmm_core`]:
//! full, diagonal, spherical or tied covariances, computed in log space (a Cholesky factor per component,
//! log-sum-exp over components), with k-means++, k-means, random or user-given
//! initialisation, restarts, and a report with scikit-learn's BIC and AIC.
//!
//! Two things set it apart from a textbook EM:
//!
//! * **It avoids the scale trap by default.** The data are standardised internally
//!   ([`Scaling::Standardise`]) and the covariance regularisation is relative to each
//!   column's variance ([`RegCovar::Relative`]). On `[t, alpha, thrust]` data where the
//!   time column's variance dwarfs the inputs', k-means on the raw data (scikit-learn's
//!   default) splits along time only and EM stays in a poor optimum; here the
//!   initialisation sees every column on the same footing, and several k-means++
//!   starts ([`Init::Auto`], [`DEFAULT_STARTS_PER_COMPONENT`]) handle the optima that remain. Parameters and
//!   log-likelihoods are always returned in the data's own coordinates.
//! * **It scales.** The E-step and the M-step's sums are one fused pass over
//!   column-major data in fixed chunks of 4096 rows, run in parallel with rayon and
//!   combined in a fixed order: the result has the same bits for any number of threads,
//!   memory is `O(N d)` for the data plus `O(K d^2)` per thread, and the inner loops
//!   vectorise (a branch-free `exp`, runtime AVX2 dispatch).
//!
//! [`GmmParams::sklearn_like`] switches both off (absolute `reg_covar`, no
//! standardisation, k-means): from the same initial parameters the iterates then agree
//! with scikit-learn's `GaussianMixture` to rounding (tested against stored references).
//!
//! ```
//! use gmm_em::{Dataset, GmmParams};
//! use rand::SeedableRng;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // Two well separated clusters in 2-D.
//! let a = gmm_core::Gaussian::new(vec![0.0, 0.0], vec![1.0, 0.3, 0.3, 1.0])?;
//! let b = gmm_core::Gaussian::new(vec![8.0, 3.0], vec![0.5, 0.0, 0.0, 2.0])?;
//! let truth = gmm_core::Mixture::new(vec![0.3, 0.7], vec![a, b])?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let data = Dataset::from_rows(&truth.sample_n(&mut rng, 2000), 2)?;
//!
//! let fit = GmmParams::new(2).n_init(2).fit(&data)?;
//! let report = fit.report();
//! assert!(report.converged);
//! println!("mean log-likelihood {:.3}, BIC {:.1}", report.log_likelihood, report.bic);
//! let mut w = fit.mixture().weights().to_vec();
//! w.sort_by(f64::total_cmp);
//! assert!((w[0] - 0.3).abs() < 0.05);
//! # Ok(())
//! # }
//! ```
//!
//! Degenerate data is handled, not fatal: duplicate points and clusters that collapse
//! are kept finite by `reg_covar`; with diagonal or spherical covariances a constant
//! column is only centred (not scaled) and regularised by the relative `reg_covar` taken
//! in its own units, so the fit stays finite (its log-likelihood is then large: the
//! density along that column is a narrow spike). Errors ([`EmError`], naming the field):
//! NaN or infinite values, zero components, fewer samples or fewer distinct rows than
//! components, and a constant column with full or tied covariances (singular but for
//! `reg_covar`). Not converging within `max_iter` is a warning in the [`FitReport`], not
//! an error.

mod data;
mod error;
mod estep;
mod fastmath;
mod fit;
mod init;
mod mstep;
mod params;
mod report;

pub use data::Dataset;
pub use error::{EmError, Result};
pub use fit::{Em, FittedGmm, score};
pub use params::{
    CovarianceType, DEFAULT_MAX_ITER, DEFAULT_STARTS_PER_COMPONENT, DEFAULT_TOL, GmmParams, Init, RegCovar, Scaling,
    ValidGmmParams,
};
pub use report::{BicSelection, FitReport, aic, bic, n_parameters, select_by_bic};
