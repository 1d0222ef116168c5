//! Fitting the latent process: standardised residuals, knots, the factor model's
//! parameters and start (its EM is in `factor_em`); the remainder's correlation is
//! fitted in `remainder`.

use super::trials::Trials;
use crate::condition::Conditioner;
use crate::error::GmrError;
use gmm_core::linalg::{cholesky, symmetric_eigen};

/// One trial's standardised residuals `eps_k = S(t_k)^-1 (u_k - m(t_k))`.
#[derive(Debug, Clone)]
pub(crate) struct ResidualTrial {
    pub times: Vec<f64>,
    /// `len x m`, row-major.
    pub eps: Vec<f64>,
    /// The inputs, `len x m`.
    pub u: Vec<f64>,
    /// `m(t_k)`, `len x m`, and `S(t_k)` (lower, `len x m x m`).
    pub mean: Vec<f64>,
    pub chol: Vec<f64>,
}

/// Every trial's residuals.
#[derive(Debug, Clone)]
pub(crate) struct Residuals {
    pub m: usize,
    pub trials: Vec<ResidualTrial>,
}

impl Residuals {
    /// Standardises every row by the moments of `P(u | t)`.
    pub fn new(gmr: &Conditioner, trials: &Trials) -> Result<Self, GmrError> {
        let m = trials.inputs();
        if gmr.given().len() != 1 || gmr.output().len() != m {
            return Err(GmrError::TooLittleData(format!(
                "the regression conditions on {} dimensions and gives {} outputs; the process needs time alone and {m} inputs",
                gmr.given().len(),
                gmr.output().len()
            )));
        }
        let mut l = vec![0.0; m * m];
        let out = trials
            .iter()
            .map(|trial| {
                let mut eps = Vec::with_capacity(trial.len() * m);
                let (mut means, mut chols) =
                    (Vec::with_capacity(trial.len() * m), Vec::with_capacity(trial.len() * m * m));
                for (k, &t) in trial.times.iter().enumerate() {
                    let u = &trial.inputs[k * m..(k + 1) * m];
                    let c = gmr.condition_flat(&[t])?;
                    let (mean, cov) = gmr.moments(&c);
                    if !cholesky(&cov, m, &mut l) {
                        return Err(GmrError::BadTrial {
                            trial: trial.label.to_string(),
                            line: trial.lines[k],
                            reason: "the regression's covariance at this time is singular".into(),
                        });
                    }
                    let mut e: Vec<f64> = u.iter().zip(&mean).map(|(a, b)| a - b).collect();
                    gmm_core::linalg::solve_lower_in_place(&l, m, &mut e);
                    eps.extend_from_slice(&e);
                    means.extend_from_slice(&mean);
                    chols.extend_from_slice(&l);
                }
                Ok(ResidualTrial {
                    times: trial.times.to_vec(),
                    eps,
                    u: trial.inputs.to_vec(),
                    mean: means,
                    chol: chols,
                })
            })
            .collect::<Result<Vec<_>, GmrError>>()?;
        Ok(Residuals { m, trials: out })
    }

    /// The median time between consecutive rows of a trial.
    pub fn median_step(&self) -> f64 {
        median(self.trials.iter().flat_map(|t| t.times.windows(2).map(|w| w[1] - w[0])).collect())
    }

    /// The median trial's duration, first row to last.
    pub fn median_duration(&self) -> f64 {
        median(self.trials.iter().map(|t| t.times[t.times.len() - 1] - t.times[0]).collect())
    }
}

/// The median of `v` (not empty; the upper one of an even count).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Knot times for the piecewise-linear loadings, evenly spaced over the data.
#[derive(Debug, Clone)]
pub(crate) struct Knots {
    pub times: Vec<f64>,
}

impl Knots {
    /// At most `max` knots over `[lo, hi]`, no closer than the data's own step.
    pub fn new(lo: f64, hi: f64, step: f64, max: usize) -> Self {
        let span = hi - lo;
        let fit = if step > 0.0 { (span / step).floor() as usize + 1 } else { 1 };
        let g = fit.clamp(1, max.max(1));
        if g == 1 {
            return Knots { times: vec![lo] };
        }
        Knots { times: (0..g).map(|i| lo + span * i as f64 / (g - 1) as f64).collect() }
    }

    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// `(i, w)`: weight `1 - w` on knot `i`, `w` on knot `i + 1` ([`super::hat`]).
    pub fn hat(&self, t: f64) -> (usize, f64) {
        super::hat(&self.times, t)
    }
}

/// A factor model of the residuals: `eps_k = Lambda(t_k) f + e_k`, `f ~ N(0, I_r)`,
/// `e_k ~ N(0, diag psi(t_k))` independent over rows (the remainder's correlation is
/// fitted afterwards, `super::remainder::RemainderFit`).
#[derive(Debug, Clone)]
pub(crate) struct FactorFit {
    pub r: usize,
    /// `G x m x r`.
    pub loadings: Vec<f64>,
    /// `psi` at each knot, `G x m`.
    pub variance: Vec<f64>,
    /// The fitted trials' posteriors of `f`: means (`r`) and covariances (`r x r`).
    pub post_mean: Vec<Vec<f64>>,
    pub post_cov: Vec<Vec<f64>>,
    /// `L^-1` (lower, `r x r`) of each posterior precision `L L^T`, so that
    /// `x^T cov x = |L^-1 x|^2` costs a triangle.
    pub post_inv_chol: Vec<Vec<f64>>,
}

/// The smallest remainder variance kept (the residuals are in standard units).
pub(super) const MIN_VARIANCE: f64 = 1e-8;

/// `Lambda(t)` (`m x r`) and `psi(t)` (`m`) at a row with hat weights `(i, w)`.
fn at_row(fit: &FactorFit, m: usize, (i, w): (usize, f64), g: usize, lam: &mut [f64], psi: &mut [f64]) {
    let r = fit.r;
    let j = (i + 1).min(g - 1);
    let (wa, wb) = (1.0 - w, w);
    let (la, lb) = (&fit.loadings[i * m * r..(i + 1) * m * r], &fit.loadings[j * m * r..(j + 1) * m * r]);
    for ((out, a), b) in lam[..m * r].iter_mut().zip(la).zip(lb) {
        *out = wa * a + wb * b;
    }
    let (va, vb) = (&fit.variance[i * m..(i + 1) * m], &fit.variance[j * m..(j + 1) * m]);
    for ((out, a), b) in psi[..m].iter_mut().zip(va).zip(vb) {
        *out = (wa * a + wb * b).max(MIN_VARIANCE);
    }
}

impl FactorFit {
    /// The loadings and variance at time `t`.
    pub fn at(&self, knots: &Knots, m: usize, t: f64, lam: &mut [f64], psi: &mut [f64]) {
        at_row(self, m, knots.hat(t), knots.len(), lam, psi);
    }
}

/// The principal components of the trials' residuals averaged into the cells of the
/// nearest knot: the EM's start for every factor count (computed once per set of
/// trials).
#[derive(Debug, Clone)]
pub(crate) struct PrincipalStart {
    dim: usize,
    /// Eigenvalues, largest first, and their eigenvectors (columns, `dim x dim`).
    values: Vec<f64>,
    vectors: Vec<f64>,
}

impl PrincipalStart {
    pub fn new(res: &Residuals, subset: &[usize], knots: &Knots) -> Self {
        let (m, g) = (res.m, knots.len());
        let dim = g * m;
        let mut cov = vec![0.0; dim * dim];
        let mut z = vec![0.0; dim];
        let mut count = vec![0usize; g];
        for &j in subset {
            let trial = &res.trials[j];
            z.fill(0.0);
            count.fill(0);
            for (k, &t) in trial.times.iter().enumerate() {
                let (i, w) = knots.hat(t);
                let cell = if w >= 0.5 { (i + 1).min(g - 1) } else { i };
                count[cell] += 1;
                for d in 0..m {
                    z[cell * m + d] += trial.eps[k * m + d];
                }
            }
            for c in 0..g {
                if count[c] > 0 {
                    for d in 0..m {
                        z[c * m + d] /= count[c] as f64;
                    }
                }
            }
            for a in 0..dim {
                for b in 0..=a {
                    cov[a * dim + b] += z[a] * z[b] / subset.len() as f64;
                }
            }
        }
        for a in 0..dim {
            for b in 0..a {
                cov[b * dim + a] = cov[a * dim + b];
            }
        }
        let mut raw = vec![0.0; dim * dim];
        let raw_values = symmetric_eigen(&cov, dim, &mut raw);
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| raw_values[b].total_cmp(&raw_values[a]).then(a.cmp(&b)));
        let values = order.iter().map(|&e| raw_values[e]).collect();
        let mut vectors = vec![0.0; dim * dim];
        for (col, &e) in order.iter().enumerate() {
            for a in 0..dim {
                vectors[a * dim + col] = raw[a * dim + e];
            }
        }
        PrincipalStart { dim, values, vectors }
    }

    /// Loadings from the top `r` components (`G x m x r`).
    pub(super) fn loadings(&self, r: usize) -> Vec<f64> {
        let mut lam = vec![0.0; self.dim * r];
        for f in 0..r.min(self.dim) {
            let s = self.values[f].max(0.0).sqrt();
            for a in 0..self.dim {
                lam[a * r + f] = self.vectors[a * self.dim + f] * s;
            }
        }
        lam
    }
}

/// The score tests' factor fit: one input, one factor, two knots at 0 and 1.
#[cfg(test)]
pub(crate) fn one_factor_fit() -> (Knots, FactorFit) {
    let knots = Knots { times: vec![0.0, 1.0] };
    let fit = FactorFit {
        r: 1,
        loadings: vec![0.5, 1.5],
        variance: vec![0.4, 0.9],
        post_mean: vec![],
        post_cov: vec![],
        post_inv_chol: vec![],
    };
    (knots, fit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knots_span_the_data_no_closer_than_its_step() {
        let k = Knots::new(0.0, 4.48, 0.04, 40);
        assert_eq!(k.len(), 40);
        assert_eq!((k.times[0], k.times[39]), (0.0, 4.48));
        let few = Knots::new(0.0, 0.2, 0.04, 40);
        assert_eq!(few.len(), 6);
        assert_eq!(Knots::new(1.0, 1.0, 0.04, 40).times, vec![1.0]);
        assert_eq!(k.hat(-1.0), (0, 0.0));
        assert_eq!(k.hat(5.0), (38, 1.0));
    }
}
