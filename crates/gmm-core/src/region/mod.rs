//! Probability mass of axis-aligned boxes, accurate in relative terms deep in the tails:
//! the standard-normal kernels in one, two and more dimensions, and the raw form of
//! [`Gaussian::box_probability`](crate::Gaussian::box_probability).
//!
//! A collision probability is the predicted mass in a danger-zone rectangle, and users
//! compare it with thresholds of `1e-6` and below, so it must be right in *relative*
//! terms. The kernels:
//!
//! * [`norm_cdf`], [`norm_sf`], [`log_norm_cdf`], [`norm_interval`], ...: the standard
//!   normal in 1-D (`Phi`, `ln Phi`, interval probabilities), from W. J. Cody's rational
//!   approximations of `erfc`, accurate in both tails and for intervals much narrower
//!   than one standard deviation.
//! * [`bvn_rect`], [`log_bvn_rect`], [`bvn_upper`]: standard bivariate normal
//!   rectangles by Genz's method (Drezner–Wesolowsky with Gauss–Legendre; Genz 2004),
//!   switching to a log-space integral of `phi(x) [Phi(b(x)) - Phi(a(x))]` where the
//!   four-term inclusion–exclusion cancels (tails, strong correlation across the ridge,
//!   tiny boxes). Exact to `1e-15` absolute and `1e-10` relative wherever
//!   `P >= 1e-300` (checked against 60-digit mpmath references in `fixtures/region`).
//! * [`mvn_rect_qmc`]: three and more dimensions by Genz's randomised lattice
//!   quasi-Monte-Carlo, with an error estimate: **approximate**.
//!
//! [`BoxRegion`](crate::BoxRegion) names the dimensions and bounds; [`Gaussian::box_probability`](crate::Gaussian::box_probability) and
//! [`Mixture::box_probability`](crate::Mixture::box_probability) standardise and dispatch ([`box_probability_raw`] and
//! [`mixture_box_probability_raw`] do the same on a caller's raw means and covariances). Singular covariances are
//! handled exactly in 1-D and 2-D (a coordinate with zero variance is a point: its
//! constraint is an indicator, with the bounds inclusive), and through zero pivots in
//! the quasi-Monte-Carlo factor above.
//!
//! This module is a namespace for these kernels (its files are private; every item has
//! one path, `gmm_core::region::...`); [`BoxRegion`](crate::BoxRegion) and [`BoxProbability`](crate::BoxProbability) live at the
//! crate root.
//!
//! # One dimension
//!
//! Everything is built on W. J. Cody's rational Chebyshev approximations to
//! `erf`, `erfc` and the scaled `erfcx(x) = exp(x^2) erfc(x)` (Cody 1969,
//! "Rational Chebyshev approximations for the error function", Math. Comp.
//! 23:631-637; the coefficients are those of `CALERF` in ACM TOMS Algorithm
//! 715, Cody 1993), which are accurate to about 1e-16 relative.
//!
//! The key to tail accuracy is never to evaluate `erfc(x / sqrt 2)` directly:
//! rounding `x / sqrt 2` perturbs the argument by one ulp, which the steep
//! factor `exp(-x^2/2)` amplifies into a relative error of about `x^2 * 1e-16`
//! (1.6e-13 at x = 38). Instead the upper tail is factored as
//! `Q(x) = 0.5 * exp(-x^2/2) * erfcx(x / sqrt 2)`: `erfcx` is flat (relative
//! condition number about 1), and `exp(-x^2/2)` is evaluated with `x` split
//! into a short head and a tail so that the large part of the exponent is
//! exact (the same trick Cody uses with `AINT(16 x) / 16`).
//!
//! ## Inputs
//! These are pure functions on `f64`. Callers are expected to pass non-NaN
//! arguments (the region code validates its inputs); NaN inputs are not
//! diagnosed beyond `debug_assert!`, and the outputs for them are unspecified.
//! Infinite arguments are fully supported.
//!
//! # Two dimensions
//!
//! Standard bivariate normal probabilities (unit variances, correlation
//! `rho`), accurate in relative terms far into the tails.
//!
//! Two algorithms:
//!
//! * **Fast path**: A. Genz's `BVND` (Genz 2004, "Numerical computation of
//!   rectangular bivariate and trivariate normal and t probabilities",
//!   Statistics and Computing 14:251-260), i.e. the Drezner & Wesolowsky
//!   (1989) integral over the correlation with 6/12/20-point Gauss-Legendre
//!   rules, plus Genz's asymptotic expansion for `|rho| >= 0.925`. Its
//!   absolute error is about 1e-16, so a rectangle obtained by four-term
//!   inclusion-exclusion is accurate in *relative* terms only when it is not
//!   small. It is used when the result is at least `1e-4`, or at any size when
//!   the caller needs only an absolute error of [`BVN_FAST_ABS_ERROR`]
//!   ([`bvn_rect_within`]): a mixture's sum asks that of its smaller terms, whose
//!   relative error reaches the sum scaled down by their share
//!   ([`mixture_box_probability_raw`]).
//! * **Robust path**: the rectangle as a one-dimensional integral of the
//!   conditional probability,
//!   `P = int_{l1}^{u1} phi(x) [Phi((u2 - rho x)/s) - Phi((l2 - rho x)/s)] dx`
//!   with `s = sqrt(1 - rho^2)`, where the bracket is computed by
//!   [`log_norm_interval`] (no cancellation in either tail, nor for narrow
//!   intervals). The integrand is log-concave (it is a marginal of a
//!   log-concave density restricted to a convex set), so it is integrated in
//!   log space relative to its maximum: find the mode by golden-section
//!   search, truncate where the log integrand has dropped by about 50 (a
//!   relative truncation, valid at any scale of the mass), and apply adaptive
//!   Gauss-Kronrod (7/15) subdivision to a relative tolerance of 1e-13.
//!
//! Exact special cases: `rho = 0` is a product of 1-D intervals and
//! `rho = ±1` puts all mass on the line `y = ±x`.
//!
//! ## Inputs
//! Bounds may be infinite; `rho` is clamped to `[-1, 1]`. An empty box
//! (`upper <= lower` in any coordinate) has probability 0. Callers validate
//! that no argument is NaN (checked only by `debug_assert!`).
//!
//! # Three and more dimensions
//!
//! Multivariate normal box probabilities (any dimension, meant for `d >= 3`)
//! by randomised quasi-Monte-Carlo.
//!
//! Method: A. Genz's separation-of-variables transformation (Genz 1992,
//! "Numerical computation of multivariate normal probabilities", J. Comput.
//! Graph. Stat. 1:141-149). With `X = L Z` (`L` lower Cholesky), the box
//! probability becomes an integral over the unit cube `[0,1]^{d-1}`:
//!
//! ```text
//! e_i(w) = P(a_i < Z_i < b_i),  a_i = (lower_i - sum_{j<i} L_ij y_j) / L_ii  (b_i likewise)
//! y_i    = the w_i-quantile of Z_i restricted to (a_i, b_i)
//! P      = E_w[ prod_i e_i(w) ]
//! ```
//!
//! The expectation is estimated with a Richtmyer (Kronecker) rank-1 rule
//! `w_k = frac(k sqrt(p_j) + u_j)` (`p_j` the `j`-th prime), periodised by
//! the baker's (tent) transform with antithetic pairs, and randomised by
//! `n_shifts` independent uniform shifts `u` drawn from `ChaCha8Rng` — the
//! scheme of Genz's `QSIMVN`. The shifts give an unbiased estimate and an
//! honest standard error.
//!
//! The per-step probabilities use the tail-accurate [`norm_interval`], and
//! the conditional quantile is taken in whichever tail the interval lies,
//! so boxes away from the centre keep their relative accuracy.
//!
//! No variable reordering is done (it would need a new Cholesky factor);
//! callers wanting Genz's variance-reducing reordering should permute the
//! variables (most constrained first) before factorising.

pub(crate) mod boxes;
mod bvn;
mod mvn;
mod normal;

pub use boxes::{MIXTURE_BOX_RTOL, box_probability_bound_raw, box_probability_raw, mixture_box_probability_raw};
pub use bvn::{BVN_FAST_ABS_ERROR, bvn_rect, bvn_rect_within, bvn_upper, log_bvn_rect};
pub use mvn::mvn_rect_qmc;
pub use normal::{
    log_norm_cdf, log_norm_interval, log_norm_pdf, norm_cdf, norm_interval, norm_pdf, norm_quantile, norm_sf,
};

/// Lattice points a shift of the quasi-Monte-Carlo estimate (d >= 3).
pub const QMC_POINTS: usize = 4096;
/// Random shifts of the quasi-Monte-Carlo estimate (its error estimate is 3 standard
/// errors over the shifts).
pub const QMC_SHIFTS: usize = 16;
/// Seed of the quasi-Monte-Carlo shifts: results are deterministic.
pub const QMC_SEED: u64 = 0x5eed_b0c5;

/// A deterministic stream of uniform numbers in `[0, 1)` (xorshift), for the kernels'
/// randomised tests.
#[cfg(test)]
fn uniform(mut state: u64) -> impl FnMut() -> f64 {
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}
