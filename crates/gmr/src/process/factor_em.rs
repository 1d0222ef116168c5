//! The factor model's EM: each trial's posterior of its factors (E-step), then the
//! knots' loadings (block-tridiagonal normal equations) and remainder variances.

use super::blocks;
use super::estep;
use super::fit::{FactorFit, Knots, MIN_VARIANCE, PrincipalStart, ResidualTrial, Residuals};
use super::knot_forms::KnotForms;
use crate::error::GmrError;
use gmm_core::linalg::{cholesky, invert_lower, solve_block_tridiagonal};

/// Every fitted row's `1 / psi(t_k)` and `eps_k / psi(t_k)` (`m` each), computed once per
/// EM half-step and shared by the steps that read them.
struct RowModel {
    inv: Vec<f64>,
    e: Vec<f64>,
}

impl RowModel {
    fn new(rows: usize, m: usize) -> Self {
        RowModel { inv: vec![0.0; rows * m], e: vec![0.0; rows * m] }
    }

    /// After the variance has changed (`eps`: every fitted row's residuals).
    fn update_variance(&mut self, fit: &FactorFit, hats: &[(usize, f64)], eps: &[f64], m: usize, g: usize) {
        let rows = self.inv.chunks_exact_mut(m).zip(self.e.chunks_exact_mut(m)).zip(eps.chunks_exact(m));
        for (((inv, e), eps), &(i, w)) in rows.zip(hats) {
            let j = (i + 1).min(g - 1);
            let (va, vb) = (&fit.variance[i * m..(i + 1) * m], &fit.variance[j * m..(j + 1) * m]);
            for d in 0..m {
                inv[d] = 1.0 / ((1.0 - w) * va[d] + w * vb[d]).max(MIN_VARIANCE);
                e[d] = eps[d] * inv[d];
            }
        }
    }
}

/// The maximal runs of consecutive rows in the same knot interval: `(i, rows)`. A
/// trial's times increase, so each interval is one run, and sums into a knot's
/// accumulator can be carried in a register along a run (adding the same terms in the
/// same order).
fn interval_runs(hats: &[(usize, f64)]) -> impl Iterator<Item = (usize, std::ops::Range<usize>)> + '_ {
    let mut start = 0;
    std::iter::from_fn(move || {
        let i = hats.get(start)?.0;
        let end = start + hats[start..].iter().take_while(|h| h.0 == i).count();
        let run = (i, start..end);
        start = end;
        Some(run)
    })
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
    let eps: Vec<f64> = subset.iter().flat_map(|&j| res.trials[j].eps.iter().copied()).collect();
    let mut fit = FactorFit {
        r,
        loadings: start.loadings(r),
        variance: vec![1.0; g * m],
        post_mean: vec![vec![0.0; r]; subset.len()],
        post_cov: vec![vec![0.0; r * r]; subset.len()],
        post_inv_chol: vec![vec![0.0; r * r]; subset.len()],
    };
    let den = knot_weights(&hats, g);
    let em = Em { res, subset, hats: &hats, first: &first, den: &den, m, g };
    let mut rows = RowModel::new(hats.len(), m);
    em.update_variance(&mut fit, true);
    for _ in 0..iterations {
        // The loadings are as the last update left them; only the variance moved.
        rows.update_variance(&fit, &hats, &eps, m, g);
        em.posteriors(&rows, &mut fit)?;
        if r > 0 {
            em.update_loadings(&rows, &mut fit)?;
        }
        em.update_variance(&mut fit, false);
    }
    rows.update_variance(&fit, &hats, &eps, m, g);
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
    /// Each knot's total hat weight over the rows ([`knot_weights`]).
    den: &'a [f64],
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
        let (w, mut prec, mut l) = (estep::padded(r), vec![0.0; r * r], vec![0.0; r * r]);
        let mut rhs = vec![0.0; w];
        let mut lam = Vec::new();
        for s in 0..self.subset.len() {
            let (trial, base) = self.trial(s);
            prec.fill(0.0);
            rhs.fill(0.0);
            for a in 0..r {
                prec[a * r + a] = 1.0;
            }
            let len = trial.times.len();
            // The padding of `lam` is never written: it stays zero whatever the trial.
            lam.resize(len * m * w, 0.0);
            let rows = estep::TrialRows {
                loadings: &fit.loadings,
                hats: &self.hats[base..base + len],
                inv_psi: &rows.inv[base * m..(base + len) * m],
                e: &rows.e[base * m..(base + len) * m],
                m,
                g: self.g,
                r,
            };
            rows.sums(&mut lam, &mut rhs, &mut prec);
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
            estep::covariance_from_inverse_factor(inv_l, r, cov);
            estep::times_symmetric(cov, &rhs[..r], &mut fit.post_mean[s]);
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
        // Per trial: the scalar sums of w_i w_j / psi for each knot (sd) and knot pair
        // (sl, the last knot's unused), and E[f f^T]; the blocks are their products
        // summed over the trials.
        let n = self.subset.len();
        let mut sd = vec![0.0; n * m * g];
        let mut sl = vec![0.0; n * m * g];
        let mut eff = vec![0.0; rr];
        let tri_index: Vec<(usize, usize)> = (0..r).flat_map(|a| (0..=a).map(move |b| (a, b))).collect();
        let nt = blocks::padded(tri_index.len());
        let mut tri = vec![0.0; n * nt];
        for s in 0..n {
            let (trial, base) = self.trial(s);
            let (sd, sl) = (&mut sd[s * m * g..(s + 1) * m * g], &mut sl[s * m * g..(s + 1) * m * g]);
            let mu = &fit.post_mean[s];
            let len = trial.times.len();
            let hats = &self.hats[base..base + len];
            let (inv, e) = (&rows.inv[base * m..(base + len) * m], &rows.e[base * m..(base + len) * m]);
            for (i, run) in interval_runs(hats) {
                let i1 = (i + 1).min(g - 1);
                for d in 0..m {
                    let block = |k: usize| (d * g + k) * r..(d * g + k + 1) * r;
                    if i1 == i {
                        for k in run.clone() {
                            sd[d * g + i] += inv[k * m + d];
                            add_scaled(&mut rhs[block(i)], e[k * m + d], mu);
                        }
                        continue;
                    }
                    let (mut da, mut db, mut dl) = (sd[d * g + i], sd[d * g + i1], sl[d * g + i]);
                    for k in run.clone() {
                        let (wa, wb, inv, e) = (1.0 - hats[k].1, hats[k].1, inv[k * m + d], e[k * m + d]);
                        da += wa * wa * inv;
                        db += wb * wb * inv;
                        dl += wa * wb * inv;
                        add_scaled(&mut rhs[block(i)], wa * e, mu);
                        add_scaled(&mut rhs[block(i1)], wb * e, mu);
                    }
                    (sd[d * g + i], sd[d * g + i1], sl[d * g + i]) = (da, db, dl);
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
            for (t, (a, b)) in tri[s * nt..].iter_mut().zip(tri_index.iter()) {
                *t = eff[a * r + b];
            }
        }
        let (mut diag_tri, mut lower_tri) = (vec![0.0; m * g * nt], vec![0.0; m * g * nt]);
        blocks::weighted_sums(&sd, &sl, &tri, nt, &mut diag_tri, &mut lower_tri);
        unpack_symmetric(&diag_tri, nt, &tri_index, r, &mut diag);
        // The pair blocks of each input's last knot are not used.
        let pairs = lower_tri.chunks_exact(g * nt).flat_map(|input| input[..g.saturating_sub(1) * nt].iter().copied());
        let lower_tri: Vec<f64> = pairs.collect();
        unpack_symmetric(&lower_tri, nt, &tri_index, r, &mut lower);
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
        let (mut num, den) = (vec![0.0; g * m], self.den);
        // Per knot and input: Lambda_i^T mu, and L^-1 Lambda_i; per knot pair (i, i + 1)
        // the inner products of the latter. A row's loadings interpolate two knots', so
        // its fitted value and spread lam^T cov lam = |L^-1 lam|^2 follow from these.
        let mut forms = KnotForms::new(fit, g, m);
        for s in 0..self.subset.len() {
            let (trial, base) = self.trial(s);
            let len = trial.times.len();
            let hats = &self.hats[base..base + len];
            let use_model = !raw && r > 0;
            if use_model {
                let (lo, hi) = (hats[0].0, (hats[len - 1].0 + 1).min(g - 1));
                forms.update(fit, m, s, lo..=hi);
            }
            for (i, run) in interval_runs(hats) {
                let i1 = (i + 1).min(g - 1);
                for d in 0..m {
                    // The expected squared residual of row k.
                    let e2 = |k: usize| {
                        let eps = trial.eps[k * m + d];
                        if !use_model {
                            return eps * eps;
                        }
                        let (wa, wb, a, b) = (1.0 - hats[k].1, hats[k].1, i * m + d, i1 * m + d);
                        let spread =
                            wa * wa * forms.q_self[a] + 2.0 * wa * wb * forms.q_next[a] + wb * wb * forms.q_self[b];
                        (eps - (wa * forms.fitted[a] + wb * forms.fitted[b])).powi(2) + spread
                    };
                    let (mut na, mut nb) = (num[i * m + d], num[i1 * m + d]);
                    for k in run.clone() {
                        let (w, v) = (hats[k].1, e2(k));
                        na += (1.0 - w) * v;
                        // One knot: both weights go to the same sum, in turn.
                        if i1 == i {
                            na += w * v;
                        } else {
                            nb += w * v;
                        }
                    }
                    num[i * m + d] = na;
                    if i1 != i {
                        num[i1 * m + d] = nb;
                    }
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

/// Each knot's total hat weight over the rows `hats`, summed row by row.
fn knot_weights(hats: &[(usize, f64)], g: usize) -> Vec<f64> {
    let mut den = vec![0.0; g];
    for &(i, w) in hats {
        den[i] += 1.0 - w;
        den[(i + 1).min(g - 1)] += w;
    }
    den
}

/// `out += c x`, entry by entry (each term `c * x_a`).
fn add_scaled(out: &mut [f64], c: f64, x: &[f64]) {
    for (o, v) in out.iter_mut().zip(x) {
        *o += c * v;
    }
}

/// Writes the packed lower triangles `tri` (`index.len()` entries each, in `index` order,
/// `stride` apart) out as full symmetric `r x r` blocks into `full`.
fn unpack_symmetric(tri: &[f64], stride: usize, index: &[(usize, usize)], r: usize, full: &mut [f64]) {
    for (packed, block) in tri.chunks_exact(stride.max(1)).zip(full.chunks_exact_mut((r * r).max(1))) {
        for (&v, &(a, b)) in packed.iter().zip(index) {
            block[a * r + b] = v;
            block[b * r + a] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The runs cover every row once, in order, each in one interval and as long as it
    /// can be.
    #[test]
    fn interval_runs_split_rows_where_the_interval_changes() {
        let hats = [(0, 0.1), (0, 0.5), (1, 0.2), (3, 0.0), (3, 0.9), (3, 0.95), (1, 0.3)];
        let runs: Vec<(usize, std::ops::Range<usize>)> = interval_runs(&hats).collect();
        assert_eq!(runs, vec![(0, 0..2), (1, 2..3), (3, 3..6), (1, 6..7)]);
        assert_eq!(interval_runs(&[]).count(), 0);
        let den = knot_weights(&hats, 5);
        assert_eq!(den.len(), 5);
        assert!((den.iter().sum::<f64>() - hats.len() as f64).abs() < 1e-12, "each row's weights sum to 1");
        assert!((den[2] - 0.5).abs() < 1e-15, "knot 2 only from interval 1's rows: {}", den[2]);
    }
}
