//! # gmr
//!
//! Gaussian mixture regression (GMR): conditioning a joint Gaussian mixture over
//! `[x, y]` on `x` gives the conditional `P(y | x)`, again a mixture (eqs. 6-10 of
//! Choi, Byeon & Hwang; Calinon 2016). For component `k` with blocks
//! `mu = [mu_x, mu_y]`, `S = [[S_xx, S_xy], [S_yx, S_yy]]`:
//!
//! - weight `w_k(x) ∝ pi_k N(x; mu_x,k, S_xx,k)`, normalised **in log space**;
//! - mean `mu_y,k + A_k (x - mu_x,k)` with the regression matrix
//!   `A_k = S_yx,k S_xx,k^-1`, found by a Cholesky solve (never an explicit inverse);
//! - covariance `S_yy,k - A_k S_xy,k`, constant in `x`, symmetrised.
//!
//! Each component's affine map `x -> b_k + A_k x` is computed once when the
//! [`Conditioner`] is built, so conditioning at many values costs a few dot products a
//! value.
//!
//! ## Far from the data
//! Naive `exp`-then-normalise weights underflow to `0 / 0 = NaN` a few dozen standard
//! deviations away from every component (at `t >= 30` s on the paper's human model);
//! the log-space normalisation always gives finite weights summing to 1, which tend to
//! the component of slowest-decaying density. Each component's mean is linear in `x`,
//! so outside the training range the regression *extrapolates linearly*. When that is
//! not wanted, [`Conditioner::with_clamp`] clamps the conditioning value to a range,
//! for example the `data_range` recorded in a fitted model file.
//!
//! ```
//! use gmm_core::{Gaussian, Mixture};
//! use gmr::Conditioner;
//!
//! # fn main() -> Result<(), gmr::GmrError> {
//! // A joint model over [t, u] whose u-mean rises with t.
//! let joint = Mixture::single(Gaussian::new(vec![1.0, 0.5], vec![1.0, 0.3, 0.3, 0.2])?);
//! let gmr = Conditioner::new(&joint, &[0])?;
//! let u_given_t = gmr.condition(&[2.0])?;
//! // Textbook formula: mean 0.5 + 0.3 / 1.0 * (2 - 1), variance 0.2 - 0.3^2 / 1.0.
//! assert!((u_given_t.mean()[0] - 0.8).abs() < 1e-15);
//! assert!((u_given_t.covariance()[0] - 0.11).abs() < 1e-15);
//! // Far outside the data the weights stay finite.
//! assert!(gmr.condition(&[1e6])?.weights().iter().all(|w| w.is_finite()));
//! # Ok(())
//! # }
//! ```

mod bands;
mod condition;
mod error;
mod process;

pub use bands::{Band, bands};
pub use condition::{Conditional, Conditioner};
pub use error::GmrError;
pub use process::{
    Candidate, FactorPrior, FittedProcess, InputProcess, LatentProcess, LatentProcessParts, MIN_TRIAL_ROWS,
    ProcessParams, ProcessReport, RemainderKind, ScaleClass, Trial, TrialRow, Trials, ValidProcessParams,
};
