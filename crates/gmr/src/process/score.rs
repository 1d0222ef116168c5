//! The held-out score of a trial's inputs under a process ([`integral_log_score`]):
//! the sum of the log densities of each input's running integrals of order 1, 2 and 3
//! at a quarter, half, three quarters and the end of the trial, each scored on its own.
//! A state driven by the inputs integrates them, and a prediction reports its marginal
//! at a few times: this scores a process on exactly such marginals, from the trial's
//! start. (The log density of the whole input sequence, step by step, prefers an AR(1)
//! remainder whose integrals are far too wide; see `docs/decisions.md`.)

use super::ScaleClass;
use super::fit::{FactorFit, Knots, ResidualTrial};
use super::remainder::Remainder;
use gmm_core::linalg::{LN_2PI, log_sum_exp};

/// One component of a factor prior: weight, mean (`r`) and covariance (`r x r`), with
/// what conditioning on it needs: a (semi-definite) Cholesky factor of the covariance
/// and, when it is positive definite, its precision, the precision times the mean and
/// its log-determinant.
#[derive(Debug, Clone)]
pub(crate) struct PriorComponent {
    pub weight: f64,
    pub mean: Vec<f64>,
    pub cov: Vec<f64>,
    pub chol: Vec<f64>,
    pub info: Option<PriorInformation>,
}

/// The information form of a positive-definite prior component.
#[derive(Debug, Clone)]
pub(crate) struct PriorInformation {
    pub prec: Vec<f64>,
    pub prec_mean: Vec<f64>,
    pub log_det_cov: f64,
}

impl PriorComponent {
    pub fn new(weight: f64, mean: Vec<f64>, cov: Vec<f64>) -> Self {
        let r = mean.len();
        let mut chol = vec![0.0; r * r];
        let info = if gmm_core::linalg::cholesky(&cov, r, &mut chol) {
            let mut inv_l = vec![0.0; r * r];
            gmm_core::linalg::invert_lower(&chol, r, &mut inv_l);
            // P^-1 = L^-T L^-1.
            let prec: Vec<f64> = (0..r * r)
                .map(|e| {
                    let (a, b) = (e / r, e % r);
                    (a.max(b)..r).map(|k| inv_l[k * r + a] * inv_l[k * r + b]).sum()
                })
                .collect();
            let prec_mean = (0..r).map(|a| (0..r).map(|b| prec[a * r + b] * mean[b]).sum()).collect();
            Some(PriorInformation { prec, prec_mean, log_det_cov: gmm_core::linalg::log_det_from_cholesky(&chol, r) })
        } else {
            gmm_core::linalg::semidefinite_cholesky(&cov, r, &mut chol);
            None
        };
        PriorComponent { weight, mean, cov, chol, info }
    }
}

/// Quarter points of a trial, and integral orders, of [`integral_log_score`].
const QUARTERS: usize = 4;
const ORDERS: usize = 3;

/// The functionals of [`integral_log_score`] for a trial: per (input, order, quarter)
/// the weight of each row, `w_k = dt_k (t_e - t_k)^(o-1) / (o-1)!` for rows before the
/// quarter's end `t_e` (`dt_k` the row's interval; the last row's is `step`).
fn functionals(trial: &ResidualTrial, step: f64) -> Vec<Vec<f64>> {
    let len = trial.times.len();
    let dt: Vec<f64> = (0..len).map(|k| if k + 1 < len { trial.times[k + 1] - trial.times[k] } else { step }).collect();
    let mut out = Vec::with_capacity(ORDERS * QUARTERS);
    for o in 1..=ORDERS {
        let fact: f64 = (1..o).map(|i| i as f64).product();
        for q in 1..=QUARTERS {
            let end = (len * q).div_ceil(QUARTERS).max(1);
            let te = trial.times[end - 1] + dt[end - 1];
            out.push(
                (0..len)
                    .map(|k| if k < end { dt[k] * (te - trial.times[k]).powi(o as i32 - 1) / fact } else { 0.0 })
                    .collect(),
            );
        }
    }
    out
}

/// [`integral_log_score`] of the independent model: each step's input drawn on its own
/// from `P(u | t_k)`, so a weighted sum of many of them is close to Gaussian with the
/// summed means and variances (the score uses that approximation).
pub(crate) fn independent_integral_score(trial: &ResidualTrial, m: usize, step: f64) -> f64 {
    let mut total = 0.0;
    for w in functionals(trial, step) {
        for d in 0..m {
            let (mut mean, mut var, mut obs) = (0.0, 0.0, 0.0);
            for (k, wk) in w.iter().enumerate().filter(|(_, w)| **w != 0.0) {
                mean += wk * trial.mean[k * m + d];
                let s = &trial.chol[k * m * m + d * m..k * m * m + (d + 1) * m];
                var += wk * wk * s.iter().map(|v| v * v).sum::<f64>();
                obs += wk * trial.u[k * m + d];
            }
            total += normal_log_density(obs - mean, var);
        }
    }
    total
}

pub(crate) fn normal_log_density(x: f64, var: f64) -> f64 {
    -0.5 * (x * x / var + LN_2PI + var.ln())
}

/// One test trial's rows under a factor fit, shared by its held-out scores: every row's
/// loadings `Lambda(t_k)` (`lam`, `len x m x r`) and remainder standard deviations
/// `sd(t_k)` (`len x m`).
pub(crate) struct TrialRows {
    pub r: usize,
    pub lam: Vec<f64>,
    pub sd: Vec<f64>,
}

/// [`TrialRows`] of `trial` under `fit`.
pub(crate) fn trial_rows(trial: &ResidualTrial, knots: &Knots, fit: &FactorFit, m: usize) -> TrialRows {
    let (r, len) = (fit.r, trial.times.len());
    let (mut lam, mut psi) = (vec![0.0; m * r], vec![0.0; m]);
    let mut rows_lam = vec![0.0; len * m * r];
    let mut rows_sd = vec![0.0; len * m];
    for (k, &t) in trial.times.iter().enumerate() {
        fit.at(knots, m, t, &mut lam, &mut psi);
        rows_lam[k * m * r..(k + 1) * m * r].copy_from_slice(&lam);
        for (sd, v) in rows_sd[k * m..(k + 1) * m].iter_mut().zip(&psi) {
            *sd = v.sqrt();
        }
    }
    TrialRows { r, lam: rows_lam, sd: rows_sd }
}

/// A remainder block's `F` and `Q` over one interval.
pub(crate) type Move = ([f64; 4], [f64; 4]);

/// Per input, the remainder block's move over each row's interval to the next (empty
/// for a white input).
pub(crate) fn transitions(trial: &ResidualTrial, remainder: &Remainder) -> Vec<Vec<Move>> {
    let times = &trial.times;
    remainder
        .share
        .iter()
        .zip(&remainder.blocks)
        .map(
            |(&share, block)| {
                if share > 0.0 { times.windows(2).map(|w| block.transition(w[1] - w[0])).collect() } else { Vec::new() }
            },
        )
        .collect()
}

/// `P c` of a remainder block (`cov(h, y)`).
pub(crate) fn stationary_times_c(block: &super::remainder::RemainderBlock) -> [f64; 2] {
    let (p, c) = (block.stationary(), block.observation());
    [p[0] * c[0] + p[1] * c[1], p[2] * c[0] + p[3] * c[1]]
}

/// The sum, over each input `d` and each functional `w` of [`functionals`], of
/// `ln p(sum_k w_k u_kd)` under a latent process, for each of several remainders (the
/// outer index) and factor priors (the inner one).
///
/// `u_kd = m_kd + sum_q S_k[d][q] eps_kq` and `eps_kq = Lambda_k[q] f + sd_kq e_kq`
/// with `e` the unit correlated-plus-white remainder, so the functional is
/// `base + g^T f + R` with `R` Gaussian: its variance is summed per residual input
/// with the remainder's covariance in one pass over the rows. Each prior component then
/// gives a Gaussian; the score is the log of their mixture. Only `R`'s variance depends
/// on the remainder: `g`, the white part and each prior component's projection are
/// computed once for all remainders. With the trial scale's `classes`, class `s` has
/// `sqrt(s)` times the mean and `s` times the variance of each component.
pub(crate) fn integral_log_score(
    trial: &ResidualTrial,
    rows: &TrialRows,
    remainders: &[Remainder],
    priors: &[Vec<PriorComponent>],
    classes: &[ScaleClass],
    m: usize,
    step: f64,
) -> Vec<Vec<f64>> {
    let (r, kinds) = (rows.r, remainders.len());
    let moves: Vec<Vec<Vec<Move>>> = remainders.iter().map(|rem| transitions(trial, rem)).collect();
    let mut sums = FunctionalSums::new(r, trial.times.len(), kinds);
    // Every functional's and input's sums first (case c: x, each remainder's variance,
    // and g as column c of `gs`), so that each prior component projects all of them at
    // once; then the scores, in the same order.
    let ws = functionals(trial, step);
    let nc = ws.len() * m;
    let (mut xs, mut rem_vars, mut gs) = (Vec::with_capacity(nc), Vec::with_capacity(nc * kinds), vec![0.0; r * nc]);
    for w in &ws {
        for d in 0..m {
            let c = xs.len();
            xs.push(sums.compute(trial, rows, remainders, &moves, w, d, m));
            rem_vars.extend_from_slice(&sums.rem_var);
            for (a, &g) in sums.g.iter().enumerate() {
                gs[a * nc + c] = g;
            }
        }
    }
    let mut scratch = vec![0.0; r * nc];
    let projected: Vec<Vec<Projected>> = priors
        .iter()
        .map(|prior| {
            let mut one = |comp: &PriorComponent| {
                let (mean, spread) = project(comp, &gs, nc, &mut scratch);
                (comp.weight.ln(), mean, spread)
            };
            prior.iter().map(&mut one).collect()
        })
        .collect();
    let mut totals = vec![vec![0.0; priors.len()]; kinds];
    let mut terms = Vec::new();
    // At scale 1 the products by the root and the scale are exact and the class's log
    // weight is 0: a lone unit class's terms are the unscaled ones, bit for bit.
    let scaled: Vec<(f64, f64, f64)> = classes.iter().map(|c| (c.weight.ln(), c.scale.sqrt(), c.scale)).collect();
    for (c, &x) in xs.iter().enumerate() {
        for (kind_totals, &rem_var) in totals.iter_mut().zip(&rem_vars[c * kinds..(c + 1) * kinds]) {
            for (total, proj) in kind_totals.iter_mut().zip(&projected) {
                terms.clear();
                for &(lc, root, scale) in &scaled {
                    if r == 0 || proj.is_empty() {
                        terms.push(lc + normal_log_density(x, scale * rem_var));
                        continue;
                    }
                    terms.extend(proj.iter().map(|(lw, mean, spread)| {
                        lc + lw + normal_log_density(x - root * mean[c], scale * (spread[c] + rem_var))
                    }));
                }
                *total += log_sum_exp(&terms);
            }
        }
    }
    totals
}

/// A prior component's log weight, and its means and variances of each case's `g^T f`.
type Projected = (f64, Vec<f64>, Vec<f64>);

/// A prior component's mean and variance of `g_c^T f` for `nc` vectors `g_c` side by
/// side (`gs`: `r x nc`, row `a` holding entry `a` of each; `scratch`: as long), each
/// entry summed in the order of the plain dot products `sum_a g_a mu_a` and `sum_a g_a
/// (sum_b P_ab g_b)`.
fn project(c: &PriorComponent, gs: &[f64], nc: usize, scratch: &mut [f64]) -> (Vec<f64>, Vec<f64>) {
    let r = c.mean.len();
    let mut mean = vec![-0.0; nc];
    for (&mu, row) in c.mean.iter().zip(gs.chunks_exact(nc)) {
        for (out, g) in mean.iter_mut().zip(row) {
            *out += g * mu;
        }
    }
    // scratch row a: sum_b P_ab g_b.
    scratch[..r * nc].fill(-0.0);
    for (a, out) in scratch.chunks_exact_mut(nc).take(r).enumerate() {
        for (&p, row) in c.cov[a * r..(a + 1) * r].iter().zip(gs.chunks_exact(nc)) {
            for (o, g) in out.iter_mut().zip(row) {
                *o += p * g;
            }
        }
    }
    let mut spread = vec![-0.0; nc];
    for (row, pg) in gs.chunks_exact(nc).zip(scratch.chunks_exact(nc)).take(r) {
        for ((out, g), v) in spread.iter_mut().zip(row).zip(pg) {
            *out += g * v;
        }
    }
    (mean, spread)
}

/// One functional's sums for one input in [`integral_log_score`]: the factors'
/// coefficients `g` and, per remainder, the variance of `R`.
struct FunctionalSums {
    g: Vec<f64>,
    beta: Vec<f64>,
    rem_var: Vec<f64>,
}

impl FunctionalSums {
    fn new(r: usize, len: usize, kinds: usize) -> Self {
        FunctionalSums { g: vec![0.0; r], beta: vec![0.0; len], rem_var: vec![0.0; kinds] }
    }

    /// Fills `g` and `rem_var` for functional `w` of input `d`; returns `obs - base`.
    #[allow(clippy::too_many_arguments)]
    fn compute(
        &mut self,
        trial: &ResidualTrial,
        TrialRows { lam: rows_lam, sd: rows_sd, .. }: &TrialRows,
        remainders: &[Remainder],
        moves: &[Vec<Vec<Move>>],
        w: &[f64],
        d: usize,
        m: usize,
    ) -> f64 {
        let (r, len) = (self.g.len(), trial.times.len());
        let (mut base, mut obs) = (0.0, 0.0);
        for k in 0..len {
            base += w[k] * trial.mean[k * m + d];
            obs += w[k] * trial.u[k * m + d];
        }
        self.g.fill(0.0);
        self.rem_var.fill(0.0);
        let (g, beta) = (&mut self.g, &mut self.beta);
        for q in 0..=d {
            let mut white = 0.0;
            for k in 0..len {
                let b = w[k] * trial.chol[k * m * m + d * m + q];
                for a in 0..r {
                    g[a] += b * rows_lam[(k * m + q) * r + a];
                }
                beta[k] = b * rows_sd[k * m + q];
                white += beta[k] * beta[k];
            }
            for ((rem_var, remainder), moves) in self.rem_var.iter_mut().zip(remainders).zip(moves) {
                let share = remainder.share[q];
                let ar =
                    if share > 0.0 { correlated_variance(beta, white, &remainder.blocks[q], &moves[q]) } else { white };
                *rem_var += (1.0 - share) * white + share * ar;
            }
        }
        obs - base
    }
}

/// `Var(sum beta_k y_k)` for the unit remainder `y = c^T h` of `block`: `sum beta_k^2`
/// (`white`) `+ 2 sum beta_k c^T D_k`, `D_k = cov(h_k, sum_{j<k} beta_j y_j) = F
/// (D_(k-1) + beta_(k-1) P c)`.
fn correlated_variance(beta: &[f64], white: f64, block: &super::remainder::RemainderBlock, moves: &[Move]) -> f64 {
    let (c, pc) = (block.observation(), stationary_times_c(block));
    let mut dd = [0.0; 2];
    let mut ar = white;
    for k in 1..beta.len() {
        let f = &moves[k - 1].0;
        let x = [dd[0] + beta[k - 1] * pc[0], dd[1] + beta[k - 1] * pc[1]];
        dd = [f[0] * x[0] + f[1] * x[1], f[2] * x[0] + f[3] * x[1]];
        ar += 2.0 * beta[k] * (c[0] * dd[0] + c[1] * dd[1]);
    }
    ar
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::process::remainder::RemainderBlock;

    /// The integral score against the dense Gaussian of one functional: one input, one
    /// factor, a white, AR(1) or increments remainder (its closed-form correlation),
    /// all scored in one call; the functional's mean and variance written out.
    #[test]
    fn the_integral_score_equals_the_dense_functionals() {
        let remainders = [
            (0.0, RemainderBlock { rate: 1.0, slow: 0.0 }),
            (0.7, RemainderBlock { rate: 2.0, slow: 0.0 }),
            (0.7, RemainderBlock { rate: 6.0, slow: 0.8 }),
            (0.4, RemainderBlock { rate: 6.0, slow: 0.8 }),
        ];
        let two = [ScaleClass { weight: 0.3, scale: 0.4 }, ScaleClass { weight: 0.7, scale: 1.7 }];
        for classes in [&[ScaleClass::ONE][..], &two] {
            let got = integral_scores(&remainders, classes);
            for (&(share, block), got) in remainders.iter().zip(&got) {
                let want = dense_integral_score(share, block, classes);
                assert!((got - want).abs() < 1e-10 * want.abs().max(1.0), "{got} vs {want}");
            }
            // Each remainder's score is its own, whatever is scored beside it.
            for (i, rem) in remainders.iter().enumerate() {
                assert_eq!(integral_scores(std::slice::from_ref(rem), classes)[0], got[i]);
            }
        }
    }

    /// Projections side by side are each vector's own dot products, bit for bit.
    #[test]
    fn projections_side_by_side_are_one_at_a_time() {
        let r = 3;
        let comp =
            PriorComponent::new(0.4, vec![0.3, -0.8, 0.1], vec![1.0, 0.2, -0.1, 0.2, 0.7, 0.05, -0.1, 0.05, 1.3]);
        let vectors = [[0.3, -1.2, 0.7], [2.0, 0.1, -0.4], [-0.6, 0.9, 1.3]];
        let nc = vectors.len();
        let gs: Vec<f64> = (0..r * nc).map(|e| vectors[e % nc][e / nc]).collect();
        let (means, spreads) = project(&comp, &gs, nc, &mut vec![0.0; r * nc]);
        for (c, g) in vectors.iter().enumerate() {
            let mean: f64 = (0..r).map(|a| g[a] * comp.mean[a]).sum();
            let spread: f64 = (0..r).map(|a| g[a] * (0..r).map(|b| comp.cov[a * r + b] * g[b]).sum::<f64>()).sum();
            assert_eq!((means[c].to_bits(), spreads[c].to_bits()), (mean.to_bits(), spread.to_bits()));
        }
    }

    /// The test trial, its fit and the one-component prior of the integral test.
    fn integral_case() -> (ResidualTrial, Knots, FactorFit, Vec<PriorComponent>, f64) {
        let (knots, fit) = crate::process::fit::one_factor_fit();
        let times = vec![0.0, 0.2, 0.3, 0.7, 1.0, 1.1, 1.3, 1.6];
        let n = times.len();
        let u: Vec<f64> = (0..n).map(|k| 0.3 * k as f64 - 0.5).collect();
        let mean: Vec<f64> = (0..n).map(|k| 0.1 * k as f64).collect();
        let chol: Vec<f64> = (0..n).map(|k| 0.8 + 0.05 * k as f64).collect();
        let trial = ResidualTrial { times, eps: vec![0.0; n], u, mean, chol };
        let prior = vec![PriorComponent::new(1.0, vec![0.2], vec![1.5])];
        (trial, knots, fit, prior, 0.3)
    }

    /// The integral scores of one-input remainders `(share, block)`, in one call.
    fn integral_scores(remainders: &[(f64, RemainderBlock)], classes: &[ScaleClass]) -> Vec<f64> {
        let (trial, knots, fit, prior, step) = integral_case();
        let rems: Vec<Remainder> =
            remainders.iter().map(|&(share, block)| Remainder { share: vec![share], blocks: vec![block] }).collect();
        let rows = trial_rows(&trial, &knots, &fit, 1);
        let got = integral_log_score(&trial, &rows, &rems, std::slice::from_ref(&prior), classes, 1, step);
        got.iter().map(|per_prior| per_prior[0]).collect()
    }

    /// The integral score of the dense Gaussian of each functional (class `s`: `sqrt(s)`
    /// times its mean, `s` times its variance).
    fn dense_integral_score(share: f64, block: RemainderBlock, classes: &[ScaleClass]) -> f64 {
        let (trial, knots, fit, _, step) = integral_case();
        let (times, u, mean, chol) = (&trial.times, &trial.u, &trial.mean, &trial.chol);
        let n = times.len();
        let (mut lam, mut psi) = (vec![0.0], vec![0.0]);
        let mut want = 0.0;
        for w in functionals(&trial, step) {
            let (mut base, mut obs, mut g) = (0.0, 0.0, 0.0);
            let mut beta = vec![0.0; n];
            for k in 0..n {
                fit.at(&knots, 1, times[k], &mut lam, &mut psi);
                base += w[k] * mean[k];
                obs += w[k] * u[k];
                g += w[k] * chol[k] * lam[0];
                beta[k] = w[k] * chol[k] * psi[0].sqrt();
            }
            let mut var = g * 1.5 * g;
            for i in 0..n {
                for j in 0..n {
                    let white = if i == j { 1.0 - share } else { 0.0 };
                    let c = share * block.correlation((times[i] - times[j]).abs()) + white;
                    var += beta[i] * c * beta[j];
                }
            }
            let terms: Vec<f64> = classes
                .iter()
                .map(|c| c.weight.ln() + normal_log_density(obs - base - c.scale.sqrt() * g * 0.2, c.scale * var))
                .collect();
            want += log_sum_exp(&terms);
        }
        assert_eq!(functionals(&trial, step).len(), 12);
        want
    }
}
