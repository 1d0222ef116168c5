//! The held-out score of predictions issued mid-trial ([`lookahead_log_score`]): at a
//! quarter and at half of a trial, given the inputs so far, the log density of each
//! input's integrals of order 1 and 2 over the next stretch (a quarter of the trial),
//! at its half and its end. An online predictor conditions the operator's latent state
//! on what it has seen and predicts the next second or two: this scores a process on
//! exactly that, as [`super::score`] scores it on predictions from the start.
//!
//! Given the factors `f`, each correlated input's remainder is a Kalman filter (of one or
//! two states) whose state mean is affine in `f` (the filter's gains do not depend on `f`), so the past's
//! likelihood is a Gaussian function of `f`, `exp(g^T f - f^T H f / 2)`, accumulated
//! once for every prior; each prior component then has a closed-form posterior and
//! weight (a two-stage, bias-separated Kalman filter; exact; `super::posterior`).

use super::fit::ResidualTrial;
use super::posterior::{PastLikelihood, Posterior, posterior};
use super::remainder::Remainder;
use super::score::{Move, PriorComponent, TrialRows, normal_log_density, transitions};
use super::{ScaleClass, conditioned_row};
use gmm_core::linalg::log_sum_exp;

/// The rows predictions are issued at: a quarter and half of the trial (each with
/// rows before and after it).
fn issue_rows(len: usize) -> Vec<usize> {
    [len / 4, len / 2].into_iter().filter(|&k| k >= 1 && k + 2 <= len).collect()
}

/// The functionals of the stretch after row `ki`: per order `o = 1, 2` and end (half
/// and all of a quarter of the trial's rows), `w_k = dt_k (t_e - t_k)^(o-1)` for rows
/// `ki <= k < end` (`dt_k` the row's interval; the last row's is `step`).
fn window_functionals(trial: &ResidualTrial, step: f64, ki: usize) -> Vec<Vec<f64>> {
    let len = trial.times.len();
    let dt: Vec<f64> = (0..len).map(|k| if k + 1 < len { trial.times[k + 1] - trial.times[k] } else { step }).collect();
    let span = (len / 4).max(2);
    let mut out = Vec::with_capacity(4);
    for o in 1..=2 {
        for end in [ki + span.div_ceil(2), ki + span] {
            let end = end.min(len);
            let te = trial.times[end - 1] + dt[end - 1];
            out.push(
                (0..len)
                    .map(|k| if k >= ki && k < end { dt[k] * (te - trial.times[k]).powi(o - 1) } else { 0.0 })
                    .collect(),
            );
        }
    }
    out
}

/// The number of functionals [`lookahead_log_score`] scores for a trial of `len` rows
/// and `m` inputs.
pub(crate) fn lookahead_count(len: usize, m: usize) -> usize {
    issue_rows(len).len() * 4 * m
}

/// [`lookahead_log_score`] of the independent model: the stretch's inputs are drawn on
/// their own from `P(u | t_k)` whatever came before (the same Gaussian approximation
/// as `independent_integral_score`).
pub(crate) fn independent_lookahead_score(trial: &ResidualTrial, m: usize, step: f64) -> f64 {
    let mut total = 0.0;
    for ki in issue_rows(trial.times.len()) {
        for w in window_functionals(trial, step, ki) {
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
    }
    total
}

/// One correlated input's filter given `f`: the predicted state's mean `m0 - N f`
/// (`N`: 2 x `r`, row-major) and covariance `v` (2 x 2; a 1-state block uses the
/// leading entries).
#[derive(Debug, Clone)]
struct ArState {
    m0: [f64; 2],
    n: Vec<f64>,
    v: [f64; 4],
}

impl ArState {
    /// To the next row: `m0 = F m0`, `N = F N`, `v = F v F^T + Q`.
    fn advance(&mut self, (f, q): &Move, r: usize) {
        self.m0 = mat_vec2(f, self.m0);
        for x in 0..r {
            let moved = mat_vec2(f, [self.n[x], self.n[r + x]]);
            self.n[x] = moved[0];
            self.n[r + x] = moved[1];
        }
        self.v = predict2(f, &self.v, q);
    }
}

/// `a x` for a row-major 2 x 2 `a`.
fn mat_vec2(a: &[f64; 4], x: [f64; 2]) -> [f64; 2] {
    [a[0] * x[0] + a[1] * x[1], a[2] * x[0] + a[3] * x[1]]
}

/// `a b` for row-major 2 x 2 matrices.
fn mul2(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3], a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3]]
}

/// `f v f^T + q`, symmetrised.
fn predict2(f: &[f64; 4], v: &[f64; 4], q: &[f64; 4]) -> [f64; 4] {
    let fv = mul2(f, v);
    let ft = [f[0], f[2], f[1], f[3]];
    let mut out = mul2(&fv, &ft);
    for (o, x) in out.iter_mut().zip(q) {
        *o += x;
    }
    let off = 0.5 * (out[1] + out[2]);
    [out[0], off, off, out[3]]
}

fn dot2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The sum, over each issue row, each functional of [`window_functionals`] and each
/// input `d`, of `ln p(sum_k w_k u_kd | eps_0, .., eps_(ki-1))` under a latent process,
/// for each of several factor priors, with the trial scale's `classes`.
///
/// Class `s` observes `eps / sqrt(s)` under the unit process: the filter's innovations
/// `nu` (linear in the observations) shrink by `sqrt(s)`, its gains and variances stay,
/// so the past's likelihood is `g / sqrt(s)`, the same `H`, and a class factor
/// `s^(-n / 2) exp(-Q / (2 s))` (`Q = sum nu^2 / S` over the `n` observations); a
/// functional's mean given the past and `f` is `sqrt(s)` times, its variance `s` times
/// the unit one's.
///
/// With a condition `interval > 0` the past is what the online filter conditions on:
/// the rows [`conditioned_row`] takes, and the row just before the issue.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lookahead_log_score(
    trial: &ResidualTrial,
    rows: &TrialRows,
    remainder: &Remainder,
    priors: &[Vec<PriorComponent>],
    classes: &[ScaleClass],
    interval: f64,
    m: usize,
    step: f64,
) -> Vec<f64> {
    let (r, len) = (rows.r, trial.times.len());
    let mut totals = vec![0.0; priors.len()];
    let issues = issue_rows(len);
    let Some(&last) = issues.last() else {
        return totals;
    };
    let moves = transitions(trial, remainder);
    let rows = Rows { trial, lam: &rows.lam, sd: &rows.sd, remainder, moves: &moves, m, r };
    let mut past = Past {
        ar: remainder.blocks.iter().map(|b| ArState { m0: [0.0; 2], n: vec![0.0; 2 * r], v: b.stationary() }).collect(),
        lik: PastLikelihood { h: vec![0.0; r * r], g: vec![0.0; r] },
        quad: 0.0,
        count: 0.0,
    };
    // With a condition interval, the past of rows taken ([`conditioned_row`]) and,
    // when the row before an issue is not one of them, a copy that also observed it.
    let (mut taken, mut latest): (Option<f64>, Option<Past>) = (None, None);
    let mut big_m = vec![0.0; r];
    for k in 0..=last {
        if issues.contains(&k) {
            let seen = latest.as_mut().unwrap_or(&mut past);
            seen.lik.mirror(r);
            let issue = Issue { ar: &seen.ar, past: &seen.lik, quad: seen.quad, count: seen.count, ki: k };
            score_issue(trial, rows.lam, rows.sd, remainder, &issue, priors, classes, m, r, step, &moves, &mut totals);
        }
        latest = None;
        if k == last {
            break;
        }
        if conditioned_row(interval, trial.times[k], taken) {
            rows.observe(k, &mut past, &mut big_m);
            taken = Some(trial.times[k]);
        } else {
            if issues.contains(&(k + 1)) {
                let mut seen = past.clone();
                rows.observe(k, &mut seen, &mut big_m);
                latest = Some(seen);
            }
            rows.pass(k, &mut past.ar);
        }
    }
    totals
}

/// What the filter knows after some rows: the remainders' states, the factors'
/// likelihood, and the class factor's `Q` and `n`.
#[derive(Debug, Clone)]
struct Past {
    ar: Vec<ArState>,
    lik: PastLikelihood,
    quad: f64,
    count: f64,
}

/// A trial's rows as the filter reads them: the factor loadings and remainder sd per
/// row and input, the remainder and its moves between rows.
struct Rows<'a> {
    trial: &'a ResidualTrial,
    lam: &'a [f64],
    sd: &'a [f64],
    remainder: &'a Remainder,
    moves: &'a [Vec<Move>],
    m: usize,
    r: usize,
}

impl Rows<'_> {
    /// Conditions `past` on row `k`'s observation of every input, then moves its
    /// remainder states to the next row.
    /// (`big_m`: `r` scratch).
    fn observe(&self, k: usize, past: &mut Past, big_m: &mut [f64]) {
        let (m, r) = (self.m, self.r);
        let share = &self.remainder.share;
        for q in 0..m {
            let lam = &self.lam[(k * m + q) * r..(k * m + q + 1) * r];
            let sd = self.sd[k * m + q];
            let eps = self.trial.eps[k * m + q];
            let (nu0, s) = if share[q] > 0.0 {
                let a = &mut past.ar[q];
                let o = self.remainder.blocks[q].observation();
                let gamma = [sd * share[q].sqrt() * o[0], sd * share[q].sqrt() * o[1]];
                let vg = mat_vec2(&a.v, gamma);
                let s = dot2(gamma, vg) + sd * sd * (1.0 - share[q]);
                let nu0 = eps - dot2(gamma, a.m0);
                for (x, mm) in big_m.iter_mut().enumerate() {
                    *mm = lam[x] - gamma[0] * a.n[x] - gamma[1] * a.n[r + x];
                }
                let gain = [vg[0] / s, vg[1] / s];
                // Update, then move to the next row.
                let m0 = [a.m0[0] + gain[0] * nu0, a.m0[1] + gain[1] * nu0];
                for x in 0..r {
                    a.n[x] += gain[0] * big_m[x];
                    a.n[r + x] += gain[1] * big_m[x];
                }
                let v = [
                    a.v[0] - gain[0] * vg[0],
                    a.v[1] - gain[0] * vg[1],
                    a.v[2] - gain[1] * vg[0],
                    a.v[3] - gain[1] * vg[1],
                ];
                a.m0 = m0;
                a.v = v;
                a.advance(&self.moves[q][k], r);
                (nu0, s)
            } else {
                big_m.copy_from_slice(lam);
                (eps, sd * sd)
            };
            past.quad += nu0 * nu0 / s;
            past.count += 1.0;
            // H's lower triangle only: its entry (y, x) adds the same terms as (x, y).
            for x in 0..r {
                past.lik.g[x] += big_m[x] * nu0 / s;
                for y in 0..=x {
                    past.lik.h[x * r + y] += big_m[x] * big_m[y] / s;
                }
            }
        }
    }

    /// Moves the remainder states past row `k` without observing it.
    fn pass(&self, k: usize, ar: &mut [ArState]) {
        for (q, a) in ar.iter_mut().enumerate() {
            if self.remainder.share[q] > 0.0 {
                a.advance(&self.moves[q][k], self.r);
            }
        }
    }
}

/// What the past says at an issue row `ki`: the remainders' filter states, the factors'
/// likelihood, and the class factor's `Q` and `n`.
struct Issue<'a> {
    ar: &'a [ArState],
    past: &'a PastLikelihood,
    quad: f64,
    count: f64,
    ki: usize,
}

/// The scores of the stretch after issue row `ki`, added to `totals`.
#[allow(clippy::too_many_arguments)]
fn score_issue(
    trial: &ResidualTrial,
    rows_lam: &[f64],
    rows_sd: &[f64],
    remainder: &Remainder,
    issue: &Issue<'_>,
    priors: &[Vec<PriorComponent>],
    classes: &[ScaleClass],
    m: usize,
    r: usize,
    step: f64,
    moves: &[Vec<Move>],
    totals: &mut [f64],
) {
    // Per class: its log factor, root scale and the past's likelihood of the factors.
    // The factor's `exp(-Q / 2)`, common to every class, is left out: the weights are
    // normalised, and a lone unit class's factor is exactly 1.
    let scaled: Vec<(f64, f64, PastLikelihood)> = classes
        .iter()
        .map(|c| {
            let root = c.scale.sqrt();
            let log_factor =
                c.weight.ln() - 0.5 * issue.count * c.scale.ln() - 0.5 * issue.quad * (1.0 / c.scale - 1.0);
            let g = issue.past.g.iter().map(|g| g / root).collect();
            (log_factor, root, PastLikelihood { h: issue.past.h.clone(), g })
        })
        .collect();
    // posteriors[prior][class * comps + comp].
    let posteriors: Vec<Vec<Posterior<'_>>> = priors
        .iter()
        .map(|prior| {
            scaled
                .iter()
                .flat_map(|(log_factor, _, past)| {
                    let mut post: Vec<Posterior<'_>> = if r == 0 || prior.is_empty() {
                        vec![Posterior::none()]
                    } else {
                        prior.iter().map(|c| posterior(c, past, r)).collect()
                    };
                    for p in &mut post {
                        p.log_w += log_factor;
                    }
                    post
                })
                .collect()
        })
        .collect();
    let per_class = posteriors.iter().map(|post| post.len() / classes.len()).collect::<Vec<_>>();
    let norms: Vec<f64> =
        posteriors.iter().map(|post| log_sum_exp(&post.iter().map(|p| p.log_w).collect::<Vec<_>>())).collect();
    // Every functional's and input's sums first, so that each posterior projects all
    // of their coefficients at once; then the scores, in the same order.
    let mut cases = Vec::new();
    for w in window_functionals(trial, step, issue.ki) {
        for d in 0..m {
            cases.push(stretch_sums(trial, rows_lam, rows_sd, remainder, issue.ar, moves, &w, m, r, issue.ki, d));
        }
    }
    let nc = cases.len();
    let mut betas = vec![0.0; r * nc];
    for (c, case) in cases.iter().enumerate() {
        for (a, &b) in case.beta.iter().enumerate() {
            betas[a * nc + c] = b;
        }
    }
    let mut scratch = vec![0.0; r * nc];
    let projected: Vec<Vec<(Vec<f64>, Vec<f64>)>> =
        posteriors.iter().map(|post| post.iter().map(|p| p.project(&betas, r, nc, &mut scratch)).collect()).collect();
    let mut terms = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        for ((((total, post), norm), proj), &each) in
            totals.iter_mut().zip(&posteriors).zip(&norms).zip(&projected).zip(&per_class)
        {
            terms.clear();
            // At scale 1 the products by the root and the scale are exact: the unit
            // class's terms are the unscaled ones, bit for bit.
            for (i, (p, (mean, spread))) in post.iter().zip(proj).enumerate() {
                let (root, scale) = (scaled[i / each].1, classes[i / each].scale);
                let density = normal_log_density(case.x - root * mean[c], scale * (case.var + spread[c]));
                terms.push(p.log_w - norm + density);
            }
            *total += log_sum_exp(&terms);
        }
    }
}

/// One functional's sums for one input after issue row `ki`: the observed value less
/// its mean given the remainder's state (`x`), its variance given the factors, and its
/// coefficients on the factors.
struct StretchSums {
    x: f64,
    var: f64,
    beta: Vec<f64>,
}

/// [`StretchSums`] of functional `w` and input `d`.
#[allow(clippy::too_many_arguments)]
fn stretch_sums(
    trial: &ResidualTrial,
    rows_lam: &[f64],
    rows_sd: &[f64],
    remainder: &Remainder,
    ar: &[ArState],
    moves: &[Vec<Move>],
    w: &[f64],
    m: usize,
    r: usize,
    ki: usize,
    d: usize,
) -> StretchSums {
    let (len, share) = (trial.times.len(), &remainder.share);
    let (mut base, mut obs) = (0.0, 0.0);
    for k in ki..len {
        base += w[k] * trial.mean[k * m + d];
        obs += w[k] * trial.u[k * m + d];
    }
    let mut beta = vec![0.0; r];
    let mut var = 0.0;
    for q in 0..=d {
        let c = share[q];
        let o = remainder.blocks[q].observation();
        // e: the functional's coefficients on the remainder state at ki; its
        // innovations after ki by the recursion of the block started at 0:
        // vz = cov(z_k), cz = cov(z_k, sum_{j<k} b_j c^T z_j), phi = F^(k - ki).
        let (mut e, mut phi) = ([0.0; 2], [1.0, 0.0, 0.0, 1.0]);
        let (mut vz, mut cz, mut var_run) = ([0.0; 4], [0.0; 2], 0.0);
        for k in ki..len {
            if w[k] == 0.0 {
                continue;
            }
            let b = w[k] * trial.chol[k * m * m + d * m + q];
            let sd = rows_sd[k * m + q];
            for (x, l) in beta.iter_mut().zip(&rows_lam[(k * m + q) * r..(k * m + q + 1) * r]) {
                *x += b * l;
            }
            var += b * b * sd * sd * (1.0 - c);
            if c > 0.0 {
                let bk = b * sd * c.sqrt();
                e[0] += bk * (phi[0] * o[0] + phi[2] * o[1]);
                e[1] += bk * (phi[1] * o[0] + phi[3] * o[1]);
                var_run += bk * bk * dot2(o, mat_vec2(&vz, o)) + 2.0 * bk * dot2(o, cz);
                if k + 1 < len {
                    let (f, qq) = &moves[q][k];
                    let vzo = mat_vec2(&vz, o);
                    cz = mat_vec2(f, [cz[0] + bk * vzo[0], cz[1] + bk * vzo[1]]);
                    vz = predict2(f, &vz, qq);
                    phi = mul2(f, &phi);
                }
            }
        }
        if c > 0.0 {
            base += dot2(e, ar[q].m0);
            for (x, bx) in beta.iter_mut().enumerate() {
                *bx -= e[0] * ar[q].n[x] + e[1] * ar[q].n[r + x];
            }
            var += dot2(e, mat_vec2(&ar[q].v, e)) + var_run;
        }
    }
    StretchSums { x: obs - base, var, beta }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::process::remainder::RemainderBlock;
    use crate::process::score::trial_rows;
    use gmm_core::linalg::{cholesky, log_det_from_cholesky, solve_lower_in_place};

    /// The look-ahead score against the dense Gaussian of the past and each
    /// functional, conditioned by hand: one input, one factor with a two-component
    /// prior (one of them a point mass), an AR(1) or increments remainder (its
    /// closed-form correlation).
    #[test]
    fn the_lookahead_score_equals_dense_conditioning() {
        let two = [ScaleClass { weight: 0.3, scale: 0.4 }, ScaleClass { weight: 0.7, scale: 1.7 }];
        for block in [RemainderBlock { rate: 2.0, slow: 0.0 }, RemainderBlock { rate: 6.0, slow: 0.8 }] {
            for interval in [0.0, 0.25] {
                lookahead_matches_dense(block, &[ScaleClass::ONE], interval);
                lookahead_matches_dense(block, &two, interval);
            }
        }
    }

    /// With `classes`, the dense Gaussian of class `s` has `sqrt(s)` times the mean and
    /// `s` times the covariance of the unit one's past and functionals. With a condition
    /// `interval` the past is the rows it takes and the one before the issue (0.25 on
    /// these times: rows 0 and 2 before the first issue, 0, 3 and 5 before the second).
    fn lookahead_matches_dense(block: RemainderBlock, classes: &[ScaleClass], interval: f64) {
        let (knots, fit) = crate::process::fit::one_factor_fit();
        let times: Vec<f64> = (0..12).map(|k| 0.1 * k as f64 + if k % 3 == 0 { 0.03 } else { 0.0 }).collect();
        let n = times.len();
        let u: Vec<f64> = (0..n).map(|k| (0.7 * k as f64).sin()).collect();
        let mean: Vec<f64> = (0..n).map(|k| 0.1 * k as f64).collect();
        let chol: Vec<f64> = (0..n).map(|k| 0.8 + 0.05 * k as f64).collect();
        let eps: Vec<f64> = (0..n).map(|k| (u[k] - mean[k]) / chol[k]).collect();
        let trial = ResidualTrial {
            times: times.clone(),
            eps: eps.clone(),
            u: u.clone(),
            mean: mean.clone(),
            chol: chol.clone(),
        };
        let c = 0.7;
        let rem = Remainder { share: vec![c], blocks: vec![block] };
        let prior =
            vec![PriorComponent::new(0.4, vec![0.2], vec![1.5]), PriorComponent::new(0.6, vec![-0.5], vec![0.0])];
        let step = 0.1;
        let rows = trial_rows(&trial, &knots, &fit, 1);
        let got = lookahead_log_score(&trial, &rows, &rem, std::slice::from_ref(&prior), classes, interval, 1, step)[0];

        let (mut lam, mut psi) = (vec![0.0], vec![0.0]);
        let (mut l_k, mut sd_k) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            fit.at(&knots, 1, times[k], &mut lam, &mut psi);
            l_k[k] = lam[0];
            sd_k[k] = psi[0].sqrt();
        }
        let ar = |i: usize, j: usize| c * sd_k[i] * sd_k[j] * block.correlation((times[i] - times[j]).abs());
        let mut want = 0.0;
        let mut count = 0;
        for ki in issue_rows(n) {
            let mut seen: Vec<usize> = Vec::new();
            for j in 0..ki {
                if crate::process::conditioned_row(interval, times[j], seen.last().map(|&i| times[i])) || j + 1 == ki {
                    seen.push(j);
                }
            }
            if interval > 0.0 {
                assert!(seen.len() < ki, "the interval leaves rows out");
            }
            let nk = seen.len();
            for w in window_functionals(&trial, step, ki) {
                count += 1;
                let b: Vec<f64> = (0..n).map(|k| w[k] * chol[k]).collect();
                let (base, obs): (f64, f64) =
                    ((ki..n).map(|k| w[k] * mean[k]).sum(), (ki..n).map(|k| w[k] * u[k]).sum());
                let g: f64 = (ki..n).map(|k| b[k] * l_k[k]).sum();
                let mut logs = Vec::new();
                for (class, comp) in classes.iter().flat_map(|c| prior.iter().map(move |p| (c, p))) {
                    let (scale, root) = (class.scale, class.scale.sqrt());
                    let (mu, p) = (comp.mean[0], comp.cov[0]);
                    let mut cov = vec![0.0; nk * nk];
                    for (a, &i) in seen.iter().enumerate() {
                        for (e, &j) in seen.iter().enumerate() {
                            cov[a * nk + e] = l_k[i] * p * l_k[j]
                                + ar(i, j)
                                + if i == j { (1.0 - c) * sd_k[i] * sd_k[i] } else { 0.0 };
                        }
                    }
                    let cross: Vec<f64> =
                        seen.iter().map(|&j| g * p * l_k[j] + (ki..n).map(|k| b[k] * ar(k, j)).sum::<f64>()).collect();
                    let var_y: f64 = g * p * g
                        + (ki..n).map(|i| (ki..n).map(|j| b[i] * b[j] * ar(i, j)).sum::<f64>()).sum::<f64>()
                        + (ki..n).map(|k| b[k] * b[k] * (1.0 - c) * sd_k[k] * sd_k[k]).sum::<f64>();
                    let mut l = vec![0.0; nk * nk];
                    assert!(cholesky(&cov, nk, &mut l));
                    let mut resid: Vec<f64> = seen.iter().map(|&j| eps[j] - root * l_k[j] * mu).collect();
                    solve_lower_in_place(&l, nk, &mut resid);
                    let mut cr = cross.clone();
                    solve_lower_in_place(&l, nk, &mut cr);
                    // The class's past covariance is `s cov`, its cross-covariance `s cross`.
                    let log_past = -0.5 * resid.iter().map(|v| v * v).sum::<f64>() / scale
                        - 0.5 * log_det_from_cholesky(&l, nk)
                        - 0.5 * nk as f64 * scale.ln();
                    let cond_mean = base + root * g * mu + cr.iter().zip(&resid).map(|(a, b)| a * b).sum::<f64>();
                    let cond_var = scale * (var_y - cr.iter().map(|v| v * v).sum::<f64>());
                    let log_w = class.weight.ln() + comp.weight.ln() + log_past;
                    logs.push((log_w, normal_log_density(obs - cond_mean, cond_var)));
                }
                let norm = log_sum_exp(&logs.iter().map(|l| l.0).collect::<Vec<_>>());
                want += log_sum_exp(&logs.iter().map(|l| l.0 - norm + l.1).collect::<Vec<_>>());
            }
        }
        assert_eq!(count, lookahead_count(n, 1));
        assert!((got - want).abs() < 1e-9 * want.abs().max(1.0), "{got} vs {want}");
    }
}
