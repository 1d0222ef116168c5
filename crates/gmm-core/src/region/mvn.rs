//! Multivariate normal boxes by quasi-Monte-Carlo (method: the parent module's docs).

use super::normal::{norm_cdf, norm_interval, norm_quantile, norm_sf};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Relative size below which a Cholesky pivot counts as zero.
const ZERO_PIVOT: f64 = 1e-14;

/// Estimate `P(lower < X < upper)` for `X ~ N(0, L L^T)` by randomised
/// lattice quasi-Monte-Carlo with Genz's separation of variables.
///
/// * `lower`, `upper`: bounds of length `d` (infinite allowed), mean already
///   subtracted.
/// * `chol_lower`: the lower-triangular Cholesky factor `L` of the covariance,
///   row-major `d * d` (entries above the diagonal are ignored).
/// * `n_points`: lattice points per shift (each evaluated with its antithetic
///   partner, so `2 * n_points` integrand evaluations per shift).
/// * `n_shifts`: independent random shifts (at least 2 for an error estimate).
/// * `seed`: seeds `ChaCha8Rng`; the result is deterministic for a fixed seed.
///
/// Returns `(estimate, error)` where `error` is three standard errors of the
/// mean over the shifts (`f64::INFINITY` if `n_shifts < 2`).
///
/// **Singular covariance**: a zero (or relatively negligible, below 1e-14 of
/// the row's scale) pivot `L_ii` means `X_i = sum_{j<i} L_ij Z_j` is a
/// deterministic function of the earlier variables. The constraint
/// `lower_i < X_i < upper_i` is then an indicator (weight 1 or 0) and `Z_i`
/// is set to 0 (it does not affect `X`). This is exact, but the indicator
/// makes the integrand discontinuous, so convergence is closer to plain
/// Monte Carlo; the error estimate remains valid.
///
/// **Invalid input** (lengths inconsistent with `d`): callers are expected to
/// validate; such input returns `(0.0, f64::INFINITY)`, an estimate flagged as
/// worthless, in every build (the same answer in tests as in release). An empty box
/// returns `(0.0, 0.0)`, `d = 0` returns `(1.0, 0.0)`.
pub fn mvn_rect_qmc(
    lower: &[f64],
    upper: &[f64],
    chol_lower: &[f64],
    n_points: usize,
    n_shifts: usize,
    seed: u64,
) -> (f64, f64) {
    let d = lower.len();
    if upper.len() != d || chol_lower.len() != d * d {
        return (0.0, f64::INFINITY);
    }
    if d == 0 {
        return (1.0, 0.0);
    }
    if lower.iter().zip(upper).any(|(l, u)| u.partial_cmp(l) != Some(std::cmp::Ordering::Greater)) {
        return (0.0, 0.0);
    }
    let integrand = Sov::new(lower, upper, chol_lower);
    let lattice: Vec<f64> = first_primes(d - 1).iter().map(|&p| (p as f64).sqrt().fract()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n_points = n_points.max(1);
    let n_shifts = n_shifts.max(1);
    let mut means = Vec::with_capacity(n_shifts);
    let mut w = vec![0.0; d - 1];
    let mut y = vec![0.0; d];
    for _ in 0..n_shifts {
        let shift: Vec<f64> = (0..d - 1).map(|_| rng.random::<f64>()).collect();
        let mut sum = 0.0;
        for k in 1..=n_points {
            let kf = k as f64;
            for j in 0..d - 1 {
                // Baker's transform |2x - 1| makes the rule exact for
                // periodic-like smoothness; 1 - t is its antithetic partner.
                w[j] = (2.0 * (kf * lattice[j] + shift[j]).fract() - 1.0).abs();
            }
            sum += integrand.eval(&w, &mut y);
            w.iter_mut().for_each(|t| *t = 1.0 - *t);
            sum += integrand.eval(&w, &mut y);
        }
        means.push(sum / (2.0 * n_points as f64));
    }
    summarise(&means)
}

/// Mean over shifts and three standard errors of it.
fn summarise(means: &[f64]) -> (f64, f64) {
    let n = means.len() as f64;
    let mean = means.iter().sum::<f64>() / n;
    if means.len() < 2 {
        return (mean, f64::INFINITY);
    }
    let var = means.iter().map(|m| (m - mean) * (m - mean)).sum::<f64>() / (n - 1.0);
    (mean, 3.0 * (var / n).sqrt())
}

/// The separation-of-variables integrand.
struct Sov<'a> {
    lower: &'a [f64],
    upper: &'a [f64],
    l: &'a [f64],
    d: usize,
    /// Whether row `i` has a usable (non-zero) pivot.
    pivot_ok: Vec<bool>,
}

impl<'a> Sov<'a> {
    fn new(lower: &'a [f64], upper: &'a [f64], l: &'a [f64]) -> Self {
        let d = lower.len();
        let pivot_ok = (0..d)
            .map(|i| {
                let row = &l[i * d..i * d + i + 1];
                let scale = row.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                l[i * d + i].abs() > ZERO_PIVOT * scale
            })
            .collect();
        Sov { lower, upper, l, d, pivot_ok }
    }

    /// `prod_i e_i(w)`; `y` is scratch space of length `d`.
    fn eval(&self, w: &[f64], y: &mut [f64]) -> f64 {
        let d = self.d;
        let mut prod = 1.0;
        for i in 0..d {
            let row = &self.l[i * d..i * d + i];
            let s: f64 = row.iter().zip(&y[..i]).map(|(a, b)| a * b).sum();
            if !self.pivot_ok[i] {
                // Deterministic coordinate: an indicator, and Z_i is irrelevant.
                if !(self.lower[i] < s && s < self.upper[i]) {
                    return 0.0;
                }
                y[i] = 0.0;
                continue;
            }
            let lii = self.l[i * d + i];
            let (mut a, mut b) = ((self.lower[i] - s) / lii, (self.upper[i] - s) / lii);
            if lii < 0.0 {
                std::mem::swap(&mut a, &mut b);
            }
            let p = norm_interval(a, b);
            prod *= p;
            if prod == 0.0 {
                return 0.0;
            }
            if i + 1 < d {
                y[i] = truncated_quantile(a, b, p, w[i]);
            }
        }
        prod
    }
}

/// The `w`-quantile of a standard normal truncated to `(a, b)` with mass `p`,
/// computed from the tail on the interval's side so that it stays accurate
/// when the interval is far from 0.
fn truncated_quantile(a: f64, b: f64, p: f64, w: f64) -> f64 {
    let y = if a.is_finite() && (b == f64::INFINITY || a + b > 0.0) {
        // Upper side: Q(y) = Q(a) - w p.
        -norm_quantile((norm_sf(a) - w * p).max(0.0))
    } else {
        // Lower side: Phi(y) = Phi(a) + w p.
        norm_quantile((norm_cdf(a) + w * p).min(1.0))
    };
    y.clamp(a, b)
}

/// The first `n` primes (trial division; `n` is a dimension, so small).
fn first_primes(n: usize) -> Vec<u64> {
    let mut out = Vec::with_capacity(n);
    let mut c = 2u64;
    while out.len() < n {
        if out.iter().take_while(|&&p| p * p <= c).all(|&p| !c.is_multiple_of(p)) {
            out.push(c);
        }
        c += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn chol3(c: [[f64; 3]; 3]) -> Vec<f64> {
        let mut l = vec![0.0; 9];
        for i in 0..3 {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                l[i * 3 + j] = if i == j { (c[i][i] - s).sqrt() } else { (c[i][j] - s) / l[j * 3 + j] };
            }
        }
        l
    }

    #[test]
    fn primes() {
        assert_eq!(first_primes(6), vec![2, 3, 5, 7, 11, 13]);
    }

    #[test]
    fn orthant_within_error_estimate() {
        let c = [[1.0, 0.3, 0.5], [0.3, 1.0, -0.2], [0.5, -0.2, 1.0]];
        let exact = 0.125 + (0.3f64.asin() + 0.5f64.asin() + (-0.2f64).asin()) / (4.0 * PI);
        let (p, e) = mvn_rect_qmc(&[0.0; 3], &[f64::INFINITY; 3], &chol3(c), 2000, 10, 7);
        assert!(e > 0.0 && e < 1e-3, "error estimate {e}");
        assert!((p - exact).abs() <= e, "p={p} exact={exact} e={e}");
    }

    #[test]
    fn deterministic_for_fixed_seed() {
        let l = chol3([[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]);
        let a = mvn_rect_qmc(&[-1.0; 3], &[1.0; 3], &l, 500, 5, 42);
        let b = mvn_rect_qmc(&[-1.0; 3], &[1.0; 3], &l, 500, 5, 42);
        let c = mvn_rect_qmc(&[-1.0; 3], &[1.0; 3], &l, 500, 5, 43);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn singular_covariance_duplicate_variable() {
        // X3 = X1 exactly (cov rank 2): P(X1>0, X2>0, X3>0) = P(X1>0, X2>0).
        let r = 0.4_f64;
        let c = [[1.0, r, 1.0], [r, 1.0, r], [1.0, r, 1.0]];
        let l = [1.0, 0.0, 0.0, r, (1.0 - r * r).sqrt(), 0.0, 1.0, 0.0, 0.0];
        // `l` is a factor of `c` with a zero third pivot: the case under test.
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((s - c[i][j]).abs() < 1e-15, "({i}, {j}): {s} vs {}", c[i][j]);
            }
        }
        assert_eq!(l[8], 0.0);
        let exact = 0.25 + r.asin() / (2.0 * PI);
        let (p, e) = mvn_rect_qmc(&[0.0; 3], &[f64::INFINITY; 3], &l, 4000, 10, 1);
        assert!(e.is_finite() && (p - exact).abs() <= e.max(1e-12), "p={p} exact={exact} e={e}");
    }

    #[test]
    fn independent_box_is_product() {
        let l = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let (lo, hi) = ([-1.0, 0.0, 7.0], [2.0, 0.5, 8.0]);
        let exact: f64 = (0..3).map(|i| norm_interval(lo[i], hi[i])).product();
        let (p, e) = mvn_rect_qmc(&lo, &hi, &l, 100, 4, 3);
        // With L = I every point gives the exact product.
        assert!(((p - exact) / exact).abs() < 1e-13 && e < 1e-13 * exact, "{p} {exact} {e}");
    }

    #[test]
    fn inconsistent_lengths_are_flagged_not_panicking() {
        let l = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        // Upper bounds too short, too long; a factor of the wrong size.
        assert_eq!(mvn_rect_qmc(&[0.0; 3], &[1.0; 2], &l, 10, 2, 0), (0.0, f64::INFINITY));
        assert_eq!(mvn_rect_qmc(&[0.0; 3], &[1.0; 4], &l, 10, 2, 0), (0.0, f64::INFINITY));
        assert_eq!(mvn_rect_qmc(&[0.0; 3], &[1.0; 3], &l[..8], 10, 2, 0), (0.0, f64::INFINITY));
        // The same box with consistent lengths is a real estimate (with L = I, exact).
        let (p, e) = mvn_rect_qmc(&[0.0; 3], &[1.0; 3], &l, 10, 2, 0);
        let want = norm_interval(0.0, 1.0).powi(3);
        assert!((p - want).abs() < 1e-15 * want && e.is_finite(), "{p} vs {want} (+- {e})");
    }
}
