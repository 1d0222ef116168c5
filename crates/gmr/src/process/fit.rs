//! Fitting the latent process: standardised residuals, knots, the factor model's
//! parameters and start (its EM is in `factor_em`), and the remainder's AR(1) by moments.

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
        let mut d: Vec<f64> = self.trials.iter().flat_map(|t| t.times.windows(2).map(|w| w[1] - w[0])).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    }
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
/// fitted afterwards, [`remainder_ar`]).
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
pub(super) fn at_row(fit: &FactorFit, m: usize, (i, w): (usize, f64), g: usize, lam: &mut [f64], psi: &mut [f64]) {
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

/// The remainder's AR(1) per input, from the lag-1 and lag-2 autocorrelations of the
/// standardised remainder `(eps - Lambda mu) / sqrt(psi)` over consecutive rows:
/// `corr(L) = c rho^L` gives `rho = r2 / r1`, `c = r1^2 / r2`. Returns `(rate, share)`
/// per input, the rate per second for rows `step` apart; a remainder with no positive
/// lag-1 correlation is white (share 0).
pub(crate) fn remainder_ar(
    res: &Residuals,
    subset: &[usize],
    knots: &Knots,
    fit: &FactorFit,
    step: f64,
) -> (Vec<f64>, Vec<f64>) {
    let (m, r) = (res.m, fit.r);
    let (mut lam, mut psi) = (vec![0.0; m * r], vec![0.0; m]);
    let (mut s0, mut s1, mut s2) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let (mut n0, mut n1, mut n2) = (0.0, 0.0, 0.0);
    let mut z = Vec::new();
    for (s, &j) in subset.iter().enumerate() {
        let trial = &res.trials[j];
        let len = trial.times.len();
        z.clear();
        for (k, &t) in trial.times.iter().enumerate() {
            fit.at(knots, m, t, &mut lam, &mut psi);
            for d in 0..m {
                let fitted: f64 = (0..r).map(|a| lam[d * r + a] * fit.post_mean[s][a]).sum();
                z.push((trial.eps[k * m + d] - fitted) / psi[d].sqrt());
            }
        }
        for k in 0..len {
            for d in 0..m {
                s0[d] += z[k * m + d] * z[k * m + d];
                if k + 1 < len {
                    s1[d] += z[k * m + d] * z[(k + 1) * m + d];
                }
                if k + 2 < len {
                    s2[d] += z[k * m + d] * z[(k + 2) * m + d];
                }
            }
        }
        n0 += len as f64;
        n1 += (len - 1) as f64;
        n2 += (len - 2) as f64;
    }
    let mut rate = vec![1.0 / step; m];
    let mut share = vec![0.0; m];
    for d in 0..m {
        let v = s0[d] / n0;
        let (c1, c2) = (s1[d] / n1 / v, s2[d] / n2 / v);
        if !(c1 > 0.0) || !(c2 > 0.0) {
            continue;
        }
        let rho = (c2 / c1).clamp(1e-3, 0.999);
        share[d] = (c1 / rho).clamp(0.0, 1.0);
        rate[d] = -rho.ln() / step;
    }
    (rate, share)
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
