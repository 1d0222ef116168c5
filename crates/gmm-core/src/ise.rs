//! Closed-form integrated squared error between two mixtures.

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::mixture::Mixture;

/// `int f(x) g(x) dx` for two mixtures of one dimension.
pub fn overlap(f: &Mixture, g: &Mixture) -> Result<f64> {
    if f.dim() != g.dim() {
        return Err(GmmError::DimensionMismatch { what: "ISE".into(), expected: f.dim(), found: g.dim() });
    }
    let mut total = 0.0;
    for (wi, gi) in f.weights().iter().zip(f.components()) {
        for (vj, gj) in g.weights().iter().zip(g.components()) {
            let sum = Gaussian::from_valid(
                gj.mean().to_vec(),
                gi.covariance().iter().zip(gj.covariance()).map(|(a, b)| a + b).collect(),
            );
            let lp = sum.log_pdf(gi.mean()).map_err(|_| GmmError::SingularCovariance {
                what: "a pair of components".into(),
                operation: "integrated squared error (S_i + T_j is singular)",
            })?;
            total += wi * vj * lp.exp();
        }
    }
    Ok(total)
}

/// The integrated squared error `int (f - g)^2`.
///
/// For Gaussians, `int N(x; a, A) N(x; b, B) dx = N(a; b, A + B)`, so for mixtures
/// `f = sum_i w_i N_i` and `g = sum_j v_j M_j`,
/// `ISE(f, g) = int (f - g)^2 = J(f, f) - 2 J(f, g) + J(g, g)` with
/// `J(f, g) = sum_ij w_i v_j N(mu_i; nu_j, S_i + T_j)`.
/// The normalised ISE, `ISE / (J(f, f) + J(g, g))`, lies in `[0, 1]`.
pub fn ise(f: &Mixture, g: &Mixture) -> Result<f64> {
    let (ff, fg, gg) = (overlap(f, f)?, overlap(f, g)?, overlap(g, g)?);
    Ok((ff - 2.0 * fg + gg).max(0.0))
}

/// The normalised integrated squared error, `ISE / (int f^2 + int g^2)`, in `[0, 1]`.
pub fn normalised_ise(f: &Mixture, g: &Mixture) -> Result<f64> {
    let (ff, fg, gg) = (overlap(f, f)?, overlap(f, g)?, overlap(g, g)?);
    Ok(((ff - 2.0 * fg + gg) / (ff + gg)).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn univariate_closed_form() {
        // Two unit Gaussians at distance 1: int f^2 = 1 / (2 sqrt(pi)), int f g = exp(-1/4) / (2 sqrt(pi)).
        let f = Mixture::single(Gaussian::new(vec![0.0], vec![1.0]).unwrap());
        let g = Mixture::single(Gaussian::new(vec![1.0], vec![1.0]).unwrap());
        let c = 1.0 / (2.0 * std::f64::consts::PI.sqrt());
        let want = 2.0 * c - 2.0 * c * (-0.25f64).exp();
        assert!((ise(&f, &g).unwrap() - want).abs() < 1e-15);
        assert!((normalised_ise(&f, &g).unwrap() - want / (2.0 * c)).abs() < 1e-15);
        assert_eq!(ise(&f, &f).unwrap(), 0.0);
    }
}
