//! A factor prior component's posterior given a trial's past ([`posterior`]), for the
//! look-ahead score (`super::lookahead`), and the projections of its functionals.

use super::score::PriorComponent;
use gmm_core::linalg::{cholesky, log_det_from_cholesky, solve_lower_in_place, solve_lower_transpose_in_place};

/// The past's likelihood as a function of `f`: `exp(g^T f - f^T H f / 2)` up to a
/// factor common to every prior component.
#[derive(Debug, Clone)]
pub(super) struct PastLikelihood {
    pub h: Vec<f64>,
    pub g: Vec<f64>,
}

impl PastLikelihood {
    /// Copies `H`'s lower triangle (where it is summed) into its upper one.
    pub fn mirror(&mut self, r: usize) {
        for x in 0..r {
            for y in 0..x {
                self.h[y * r + x] = self.h[x * r + y];
            }
        }
    }
}

/// The posterior of one prior component given the past: its log weight (unnormalised),
/// its mean, and a factor `F` of its covariance (`cov = F F^T`) as the lower Cholesky
/// factor `la` of a matrix and an optional left factor: `cov = Lambda^-1` with
/// `Lambda = la la^T` (information form), or `cov = L A^-1 L^T` with `A = la la^T`.
pub(super) struct Posterior<'a> {
    pub log_w: f64,
    mean: Vec<f64>,
    la: Vec<f64>,
    left: Option<&'a [f64]>,
}

impl Posterior<'_> {
    /// The posterior of a model without factors.
    pub fn none() -> Self {
        Posterior { log_w: 0.0, mean: vec![], la: vec![], left: None }
    }

    /// `beta_c^T mean` and `beta_c^T cov beta_c` of `nc` vectors `beta_c` side by side
    /// (`betas`: `r x nc`, row `a` holding entry `a` of each; `scratch`: as long), each
    /// entry summed in the order of the plain dot products and substitution.
    pub fn project(&self, betas: &[f64], r: usize, nc: usize, scratch: &mut [f64]) -> (Vec<f64>, Vec<f64>) {
        let mut mean = vec![-0.0; nc];
        for (&mu, row) in self.mean.iter().zip(betas.chunks_exact(nc)) {
            for (out, b) in mean.iter_mut().zip(row) {
                *out += b * mu;
            }
        }
        match self.left {
            // cov = L A^-1 L^T: |la^-1 L^T beta|^2.
            Some(l) => {
                scratch[..r * nc].fill(-0.0);
                for (a, out) in scratch.chunks_exact_mut(nc).take(r).enumerate() {
                    for (x, row) in betas.chunks_exact(nc).enumerate() {
                        let lxa = l[x * r + a];
                        for (o, b) in out.iter_mut().zip(row) {
                            *o += lxa * b;
                        }
                    }
                }
            }
            // cov = Lambda^-1: |la^-1 beta|^2.
            None => scratch[..r * nc].copy_from_slice(&betas[..r * nc]),
        }
        solve_lower_side_by_side(&self.la, r, nc, scratch);
        let mut spread = vec![-0.0; nc];
        for row in scratch.chunks_exact(nc).take(r) {
            for (out, v) in spread.iter_mut().zip(row) {
                *out += v * v;
            }
        }
        (mean, spread)
    }
}

/// `solve_lower_in_place` for `nc` right-hand sides side by side (`b`: `r x nc`, row `i`
/// holding entry `i` of each): every entry takes the same steps in the same order.
fn solve_lower_side_by_side(l: &[f64], r: usize, nc: usize, b: &mut [f64]) {
    for i in 0..r {
        let (done, rest) = b.split_at_mut(i * nc);
        let row = &mut rest[..nc];
        for (k, bk) in done.chunks_exact(nc).enumerate() {
            let lik = l[i * r + k];
            for (x, v) in row.iter_mut().zip(bk) {
                *x -= lik * v;
            }
        }
        let pivot = l[i * r + i];
        for x in row.iter_mut() {
            *x /= pivot;
        }
    }
}

/// `c`'s posterior under the past's likelihood `exp(g^T f - f^T H f / 2)`.
///
/// With a positive-definite prior, in information form: `Lambda = P^-1 + H`, `eta =
/// P^-1 mu + g`, mean `Lambda^-1 eta`, weight `w exp(eta^T Lambda^-1 eta / 2 - mu^T P^-1
/// mu / 2) / sqrt(det P det Lambda)`. Otherwise (a singular prior, `P = L L^T`, `f = mu
/// + L z`): `A = I + L^T H L`, `b = L^T (g - H mu)`, weight `w exp(g^T mu - mu^T H mu / 2
/// + b^T A^-1 b / 2) / sqrt(det A)`, mean `mu + L A^-1 b`, covariance `L A^-1 L^T`. Both
/// weights are the same integral, `w E_prior[exp(g^T f - f^T H f / 2)]`.
pub(super) fn posterior<'a>(c: &'a PriorComponent, past: &PastLikelihood, r: usize) -> Posterior<'a> {
    let mut la = vec![0.0; r * r];
    if let Some(info) = &c.info {
        let lambda: Vec<f64> = info.prec.iter().zip(&past.h).map(|(p, h)| p + h).collect();
        // Lambda >= P^-1 is positive definite.
        let _ = cholesky(&lambda, r, &mut la);
        let eta: Vec<f64> = info.prec_mean.iter().zip(&past.g).map(|(a, b)| a + b).collect();
        let mut y = eta.clone();
        solve_lower_in_place(&la, r, &mut y);
        let quad: f64 = y.iter().map(|v| v * v).sum();
        let mut mean = y;
        solve_lower_transpose_in_place(&la, r, &mut mean);
        let mu_p_mu: f64 = c.mean.iter().zip(&info.prec_mean).map(|(a, b)| a * b).sum();
        let log_w =
            c.weight.ln() + 0.5 * quad - 0.5 * mu_p_mu - 0.5 * info.log_det_cov - 0.5 * log_det_from_cholesky(&la, r);
        return Posterior { log_w, mean, la, left: None };
    }
    let l = &c.chol;
    let hmu: Vec<f64> = (0..r).map(|a| (0..r).map(|b| past.h[a * r + b] * c.mean[b]).sum()).collect();
    let resid: Vec<f64> = (0..r).map(|a| past.g[a] - hmu[a]).collect();
    let b: Vec<f64> = (0..r).map(|a| (0..r).map(|x| l[x * r + a] * resid[x]).sum()).collect();
    let mut hl = vec![0.0; r * r];
    for x in 0..r {
        for a in 0..r {
            hl[x * r + a] = (0..r).map(|y| past.h[x * r + y] * l[y * r + a]).sum();
        }
    }
    let mut big_a = vec![0.0; r * r];
    for a in 0..r {
        for bb in 0..=a {
            let v: f64 = (0..r).map(|x| l[x * r + a] * hl[x * r + bb]).sum::<f64>() + if a == bb { 1.0 } else { 0.0 };
            big_a[a * r + bb] = v;
            big_a[bb * r + a] = v;
        }
    }
    // A >= I is positive definite.
    let _ = cholesky(&big_a, r, &mut la);
    let mut y = b;
    solve_lower_in_place(&la, r, &mut y);
    let quad: f64 = y.iter().map(|v| v * v).sum();
    let mut ainv_b = y;
    solve_lower_transpose_in_place(&la, r, &mut ainv_b);
    let mean: Vec<f64> = (0..r).map(|a| c.mean[a] + (0..r).map(|x| l[a * r + x] * ainv_b[x]).sum::<f64>()).collect();
    let g_mu: f64 = (0..r).map(|a| past.g[a] * c.mean[a]).sum();
    let mu_h_mu: f64 = (0..r).map(|a| c.mean[a] * hmu[a]).sum();
    let log_w = c.weight.ln() + g_mu - 0.5 * mu_h_mu + 0.5 * quad - 0.5 * log_det_from_cholesky(&la, r);
    Posterior { log_w, mean, la, left: Some(l) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Projections side by side are each vector's own dot products and substitution,
    /// bit for bit, for a positive-definite and a singular prior component.
    #[test]
    fn projections_side_by_side_are_one_at_a_time() {
        let r = 3;
        let past = PastLikelihood { h: vec![2.0, 0.3, 0.1, 0.3, 1.5, -0.2, 0.1, -0.2, 0.8], g: vec![0.4, -0.7, 0.2] };
        let full = PriorComponent::new(0.3, vec![0.1, -0.2, 0.5], vec![1.0, 0.2, 0.0, 0.2, 0.9, 0.1, 0.0, 0.1, 0.7]);
        let singular =
            PriorComponent::new(0.7, vec![0.3, 0.0, -0.1], vec![1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.5]);
        assert!(full.info.is_some() && singular.info.is_none());
        let vectors = [[0.3, -1.2, 0.7], [2.0, 0.1, -0.4], [-0.6, 0.9, 1.3], [0.0, 0.5, -2.1]];
        let nc = vectors.len();
        let mut betas = vec![0.0; r * nc];
        for (c, v) in vectors.iter().enumerate() {
            for a in 0..r {
                betas[a * nc + c] = v[a];
            }
        }
        for comp in [&full, &singular] {
            let p = posterior(comp, &past, r);
            let (means, spreads) = p.project(&betas, r, nc, &mut vec![0.0; r * nc]);
            for (c, beta) in vectors.iter().enumerate() {
                let mean: f64 = beta.iter().zip(&p.mean).map(|(a, b)| a * b).sum();
                let mut z: Vec<f64> = match p.left {
                    Some(l) => (0..r).map(|a| (0..r).map(|x| l[x * r + a] * beta[x]).sum()).collect(),
                    None => beta.to_vec(),
                };
                solve_lower_in_place(&p.la, r, &mut z);
                let spread: f64 = z.iter().map(|v| v * v).sum();
                assert_eq!((means[c].to_bits(), spreads[c].to_bits()), (mean.to_bits(), spread.to_bits()));
            }
        }
    }
}
