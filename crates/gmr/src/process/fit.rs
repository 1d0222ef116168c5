//! Fitting the latent process: standardised residuals, the factor model by EM, the
//! remainder's AR(1) by moments, and the factors' priors.

use super::trials::Trials;
use crate::condition::Conditioner;
use crate::error::GmrError;
use gmm_core::linalg::{cholesky, invert_lower, solve_block_tridiagonal, symmetric_eigen};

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

    /// `(i, w)`: weight `1 - w` on knot `i`, `w` on knot `i + 1` (clamped at the ends;
    /// the same rule as [`super::LatentProcess`]'s).
    pub fn hat(&self, t: f64) -> (usize, f64) {
        let k = &self.times;
        let g = k.len();
        if g == 1 || !(t > k[0]) {
            return (0, 0.0);
        }
        if t >= k[g - 1] {
            return (g - 2, 1.0);
        }
        let i = k.partition_point(|&x| x <= t) - 1;
        (i, (t - k[i]) / (k[i + 1] - k[i]))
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
const MIN_VARIANCE: f64 = 1e-8;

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
    fn loadings(&self, r: usize) -> Vec<f64> {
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

/// Every fitted row's `Lambda(t_k)` (`m x r`) and `psi(t_k)` (`m`), computed once per
/// EM half-step and shared by the steps that read them.
struct RowModel {
    lam: Vec<f64>,
    psi: Vec<f64>,
}

impl RowModel {
    fn new(rows: usize, m: usize, r: usize) -> Self {
        RowModel { lam: vec![0.0; rows * m * r], psi: vec![0.0; rows * m] }
    }

    fn update(&mut self, fit: &FactorFit, hats: &[(usize, f64)], m: usize, g: usize) {
        let r = fit.r;
        for (k, &h) in hats.iter().enumerate() {
            let (lam, psi) = (&mut self.lam[k * m * r..(k + 1) * m * r], &mut self.psi[k * m..(k + 1) * m]);
            at_row(fit, m, h, g, lam, psi);
        }
    }

    /// Only `psi(t_k)`, when the loadings have not changed.
    fn update_variance(&mut self, fit: &FactorFit, hats: &[(usize, f64)], m: usize, g: usize) {
        for (psi, &(i, w)) in self.psi.chunks_exact_mut(m).zip(hats) {
            let j = (i + 1).min(g - 1);
            let (va, vb) = (&fit.variance[i * m..(i + 1) * m], &fit.variance[j * m..(j + 1) * m]);
            for ((out, a), b) in psi.iter_mut().zip(va).zip(vb) {
                *out = ((1.0 - w) * a + w * b).max(MIN_VARIANCE);
            }
        }
    }
}

/// Fits the factor model with `r` factors to the trials `subset` by `iterations` EM
/// steps, from the principal-component `start` of the same trials (deterministic).
pub(crate) fn fit_factors(
    res: &Residuals,
    subset: &[usize],
    knots: &Knots,
    r: usize,
    iterations: usize,
    start: &PrincipalStart,
) -> Result<FactorFit, GmrError> {
    let (m, g) = (res.m, knots.len());
    // All fitted rows in order, and where each trial's rows begin.
    let mut hats = Vec::new();
    let mut first = Vec::with_capacity(subset.len() + 1);
    for &j in subset {
        first.push(hats.len());
        hats.extend(res.trials[j].times.iter().map(|&t| knots.hat(t)));
    }
    first.push(hats.len());
    let mut fit = FactorFit {
        r,
        loadings: start.loadings(r),
        variance: vec![1.0; g * m],
        post_mean: vec![vec![0.0; r]; subset.len()],
        post_cov: vec![vec![0.0; r * r]; subset.len()],
        post_inv_chol: vec![vec![0.0; r * r]; subset.len()],
    };
    let em = Em { res, subset, hats: &hats, first: &first, m, g };
    let mut rows = RowModel::new(hats.len(), m, r);
    rows.update(&fit, &hats, m, g);
    em.update_variance(&mut fit, true);
    for _ in 0..iterations {
        // The loadings are as the last update left them; only the variance moved.
        rows.update_variance(&fit, &hats, m, g);
        em.posteriors(&rows, &mut fit)?;
        if r > 0 {
            em.update_loadings(&rows, &mut fit)?;
            rows.update(&fit, &hats, m, g);
        }
        em.update_variance(&mut fit, false);
    }
    rows.update_variance(&fit, &hats, m, g);
    em.posteriors(&rows, &mut fit)?;
    Ok(fit)
}

/// The fixed inputs of the EM steps.
struct Em<'a> {
    res: &'a Residuals,
    subset: &'a [usize],
    /// Every fitted row's hat weights, trial after trial.
    hats: &'a [(usize, f64)],
    /// Trial `s`'s rows are `first[s]..first[s + 1]`.
    first: &'a [usize],
    m: usize,
    g: usize,
}

impl Em<'_> {
    /// Trial `s` of the subset, and the index of its first row.
    fn trial(&self, s: usize) -> (&ResidualTrial, usize) {
        (&self.res.trials[self.subset[s]], self.first[s])
    }

    /// E-step: each trial's posterior of `f`, `N((I + H)^-1 g, (I + H)^-1)`.
    fn posteriors(&self, rows: &RowModel, fit: &mut FactorFit) -> Result<(), GmrError> {
        let (m, r) = (self.m, fit.r);
        if r == 0 {
            return Ok(());
        }
        let (mut prec, mut l) = (vec![0.0; r * r], vec![0.0; r * r]);
        let mut rhs = vec![0.0; r];
        for s in 0..self.subset.len() {
            let (trial, base) = self.trial(s);
            prec.fill(0.0);
            rhs.fill(0.0);
            for a in 0..r {
                prec[a * r + a] = 1.0;
            }
            let len = trial.times.len();
            let lams = rows.lam[base * m * r..(base + len) * m * r].chunks_exact(r);
            let rest = rows.psi[base * m..(base + len) * m].iter().zip(&trial.eps[..len * m]);
            for (lam, (psi, eps)) in lams.zip(rest) {
                let inv = 1.0 / psi;
                let e = eps * inv;
                for (a, &l) in lam.iter().enumerate() {
                    rhs[a] += l * e;
                    let la = l * inv;
                    for (p, &lb) in prec[a * r..=a * r + a].iter_mut().zip(&lam[..=a]) {
                        *p += la * lb;
                    }
                }
            }
            for a in 0..r {
                for b in 0..a {
                    prec[b * r + a] = prec[a * r + b];
                }
            }
            if !cholesky(&prec, r, &mut l) {
                return Err(GmrError::TooLittleData("the factor posterior is not positive definite".into()));
            }
            let inv_l = &mut fit.post_inv_chol[s];
            invert_lower(&l, r, inv_l);
            let cov = &mut fit.post_cov[s];
            for a in 0..r {
                for b in 0..r {
                    cov[a * r + b] = (a.max(b)..r).map(|k| inv_l[k * r + a] * inv_l[k * r + b]).sum();
                }
            }
            let mean = &mut fit.post_mean[s];
            for a in 0..r {
                mean[a] = (0..r).map(|b| cov[a * r + b] * rhs[b]).sum();
            }
        }
        Ok(())
    }

    /// M-step for the loadings: per input, the normal equations in the knots' loadings
    /// are block-tridiagonal (a row touches two neighbouring knots).
    fn update_loadings(&self, rows: &RowModel, fit: &mut FactorFit) -> Result<(), GmrError> {
        let (m, g, r) = (self.m, self.g, fit.r);
        let rr = r * r;
        let mut diag = vec![0.0; m * g * rr];
        let mut lower = vec![0.0; m * g.saturating_sub(1) * rr];
        let mut rhs = vec![0.0; m * g * r];
        // Per trial: the scalar sums of w_i w_j / psi for each knot pair, then times E[f f^T].
        let mut sd = vec![0.0; m * g];
        let mut sl = vec![0.0; m * g];
        let mut eff = vec![0.0; rr];
        let tri_index: Vec<(usize, usize)> = (0..r).flat_map(|a| (0..=a).map(move |b| (a, b))).collect();
        let nt = tri_index.len();
        let mut tri = vec![0.0; nt];
        let mut diag_tri = vec![0.0; m * g * nt];
        let mut lower_tri = vec![0.0; m * g.saturating_sub(1) * nt];
        for s in 0..self.subset.len() {
            let (trial, base) = self.trial(s);
            sd.fill(0.0);
            sl.fill(0.0);
            let mu = &fit.post_mean[s];
            for k in 0..trial.times.len() {
                let (i, w) = self.hats[base + k];
                let i1 = (i + 1).min(g - 1);
                for d in 0..m {
                    let inv = 1.0 / rows.psi[(base + k) * m + d];
                    let e = trial.eps[k * m + d] * inv;
                    let (wa, wb) = (1.0 - w, w);
                    if i1 != i {
                        sd[d * g + i] += wa * wa * inv;
                        sd[d * g + i1] += wb * wb * inv;
                        sl[d * g + i] += wa * wb * inv;
                        for a in 0..r {
                            rhs[(d * g + i) * r + a] += wa * e * mu[a];
                            rhs[(d * g + i1) * r + a] += wb * e * mu[a];
                        }
                    } else {
                        sd[d * g + i] += inv;
                        for a in 0..r {
                            rhs[(d * g + i) * r + a] += e * mu[a];
                        }
                    }
                }
            }
            let cov = &fit.post_cov[s];
            for a in 0..r {
                for b in 0..r {
                    eff[a * r + b] = cov[a * r + b] + mu[a] * mu[b];
                }
            }
            // E[f f^T] is symmetric, and so is every block it is summed into: the lower
            // triangles (packed in `tri`) carry all of it.
            for (t, (a, b)) in tri.iter_mut().zip(tri_index.iter()) {
                *t = eff[a * r + b];
            }
            for d in 0..m {
                for i in 0..g {
                    let (vd, vl) = (sd[d * g + i], sl[d * g + i]);
                    if vd != 0.0 {
                        let block = &mut diag_tri[(d * g + i) * nt..(d * g + i + 1) * nt];
                        for (out, t) in block.iter_mut().zip(&tri) {
                            *out += vd * t;
                        }
                    }
                    if vl != 0.0 {
                        let block = &mut lower_tri[(d * (g - 1) + i) * nt..(d * (g - 1) + i + 1) * nt];
                        for (out, t) in block.iter_mut().zip(&tri) {
                            *out += vl * t;
                        }
                    }
                }
            }
        }
        unpack_symmetric(&diag_tri, &tri_index, r, &mut diag);
        unpack_symmetric(&lower_tri, &tri_index, r, &mut lower);
        for d in 0..m {
            // A ridge keeps knots without data (outside a fold's time range) solvable:
            // their loadings go to zero.
            let dg = &mut diag[d * g * rr..(d + 1) * g * rr];
            let scale = (0..g).map(|i| (0..r).map(|a| dg[i * rr + a * r + a]).fold(0.0, f64::max)).fold(0.0, f64::max);
            for i in 0..g {
                for a in 0..r {
                    dg[i * rr + a * r + a] += 1e-9 * scale.max(1.0);
                }
            }
            let lw = &mut lower[d * g.saturating_sub(1) * rr..(d + 1) * g.saturating_sub(1) * rr];
            let b = &mut rhs[d * g * r..(d + 1) * g * r];
            if !solve_block_tridiagonal(dg, lw, r, g, b) {
                return Err(GmrError::TooLittleData("the loadings' normal equations are singular".into()));
            }
            for i in 0..g {
                for a in 0..r {
                    fit.loadings[(i * m + d) * r + a] = b[i * r + a];
                }
            }
        }
        Ok(())
    }

    /// M-step for the remainder variance at each knot: the hat-weighted mean of the
    /// expected squared residual. With `raw`, of the residuals themselves (the start).
    fn update_variance(&self, fit: &mut FactorFit, raw: bool) {
        let (m, g, r) = (self.m, self.g, fit.r);
        let mut num = vec![0.0; g * m];
        let mut den = vec![0.0; g];
        // Per knot and input: Lambda_i^T mu, and L^-1 Lambda_i; per knot pair (i, i + 1)
        // the inner products of the latter. A row's loadings interpolate two knots', so
        // its fitted value and spread lam^T cov lam = |L^-1 lam|^2 follow from these.
        let mut forms = KnotForms::new(g, m, r);
        for s in 0..self.subset.len() {
            let (trial, base) = self.trial(s);
            let len = trial.times.len();
            let use_model = !raw && r > 0;
            if use_model {
                let (lo, hi) = (self.hats[base].0, (self.hats[base + len - 1].0 + 1).min(g - 1));
                forms.update(fit, m, s, lo..=hi);
            }
            for k in 0..len {
                let (i, w) = self.hats[base + k];
                let i1 = (i + 1).min(g - 1);
                let (wa, wb) = (1.0 - w, w);
                den[i] += wa;
                den[i1] += wb;
                for d in 0..m {
                    let eps = trial.eps[k * m + d];
                    let e2 = if use_model {
                        let (a, b) = (i * m + d, i1 * m + d);
                        let spread =
                            wa * wa * forms.q_self[a] + 2.0 * wa * wb * forms.q_next[a] + wb * wb * forms.q_self[b];
                        (eps - (wa * forms.fitted[a] + wb * forms.fitted[b])).powi(2) + spread
                    } else {
                        eps * eps
                    };
                    num[i * m + d] += wa * e2;
                    num[i1 * m + d] += wb * e2;
                }
            }
        }
        // Knots without data take the nearest knot's variance that has some.
        let with_data: Vec<usize> = (0..g).filter(|&i| den[i] > 0.0).collect();
        for i in 0..g {
            let src = *with_data.iter().min_by_key(|&&k| k.abs_diff(i)).expect("the trials have rows");
            for d in 0..m {
                fit.variance[i * m + d] = (num[src * m + d] / den[src]).max(MIN_VARIANCE);
            }
        }
    }
}

/// Per knot `i` and input `d`, for one trial's posterior `N(mu, cov)`, `cov = L^-T L^-1`:
/// `fitted = Lambda_id^T mu`, `v = L^-1 Lambda_id`, `q_self = |v_id|^2` and `q_next =
/// v_id . v_(i+1)d` (the last knot pairs with itself). A row's loadings interpolate two
/// knots', so its fitted value and spread `lam^T cov lam = |L^-1 lam|^2` follow from these
/// at a fraction of the cost of forming them row by row.
struct KnotForms {
    fitted: Vec<f64>,
    v: Vec<f64>,
    q_self: Vec<f64>,
    q_next: Vec<f64>,
}

impl KnotForms {
    fn new(g: usize, m: usize, r: usize) -> Self {
        KnotForms {
            fitted: vec![0.0; g * m],
            v: vec![0.0; g * m * r],
            q_self: vec![0.0; g * m],
            q_next: vec![0.0; g * m],
        }
    }

    /// The forms of trial `s` at the knots `range` (the others keep stale values).
    fn update(&mut self, fit: &FactorFit, m: usize, s: usize, range: std::ops::RangeInclusive<usize>) {
        let r = fit.r;
        let (mu, inv_l) = (&fit.post_mean[s], &fit.post_inv_chol[s]);
        for i in range.clone() {
            for d in 0..m {
                let at = i * m + d;
                let lam = &fit.loadings[at * r..(at + 1) * r];
                self.fitted[at] = lam.iter().zip(mu).map(|(l, u)| l * u).sum();
                let out = &mut self.v[at * r..(at + 1) * r];
                for (a, (o, row)) in out.iter_mut().zip(inv_l.chunks_exact(r)).enumerate() {
                    *o = row[..=a].iter().zip(lam).map(|(x, y)| x * y).sum();
                }
                self.q_self[at] = out.iter().map(|x| x * x).sum();
            }
        }
        let (lo, hi) = (*range.start(), *range.end());
        for i in lo..=hi {
            let j = if i < hi { i + 1 } else { i };
            for d in 0..m {
                let (a, b) = (i * m + d, j * m + d);
                let (va, vb) = (&self.v[a * r..(a + 1) * r], &self.v[b * r..(b + 1) * r]);
                self.q_next[a] = va.iter().zip(vb).map(|(x, y)| x * y).sum();
            }
        }
    }
}

/// Writes the packed lower triangles `tri` (`nt` entries each, in `index` order) out
/// as full symmetric `r x r` blocks into `full`.
fn unpack_symmetric(tri: &[f64], index: &[(usize, usize)], r: usize, full: &mut [f64]) {
    for (packed, block) in tri.chunks_exact(index.len().max(1)).zip(full.chunks_exact_mut((r * r).max(1))) {
        for (&v, &(a, b)) in packed.iter().zip(index) {
            block[a * r + b] = v;
            block[b * r + a] = v;
        }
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
