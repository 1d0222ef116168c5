//! COWA, constrained optimised weight adaptation (Chen, Chang and Smith 2010,
//! "Constrained optimized weight adaptation for Gaussian mixture reduction"): after
//! each merge (the pair of least ISE increase, as MIN-ISE), every weight is re-chosen
//! to minimise the ISE between the input `f` and the reduced mixture `g`,
//!
//! `min_v  v^T G v - 2 a^T v   subject to   v >= 0,  sum v = W`,
//!
//! `G_kl = int g_k g_l`, `a_k = int f g_k`, `W` the input's total weight. The
//! unconstrained minimiser is the least-squares `v = G^-1 a`; the constraints are kept
//! by a primal active-set method started from the merged weights (feasible), each step
//! an equality-constrained solve through a Cholesky factor of `G` on the free set.
//! A component whose weight reaches zero is dropped. The weights change, so the
//! reduction keeps the total weight but not the mean or covariance.

use super::min_ise::IseState;
use super::options::{ReduceOptions, Reduction};
use super::work::Work;
use crate::error::Result;
use crate::linalg::{cholesky, solve_lower_in_place, solve_lower_transpose_in_place};

pub(super) fn reduce(work: Work, options: &ReduceOptions) -> Result<Reduction> {
    // Every weight changes after each merge: no pair cache.
    let mut ise = IseState::new(work, false)?;
    let total: f64 = ise.work.w.iter().sum();
    while ise.work.labels().len() > options.max_components {
        let Some((i, j, c)) = ise.cheapest()? else { break };
        if options.threshold.is_some_and(|t| c > t) {
            break;
        }
        ise.merge(i, j, c)?;
        reweight(&mut ise, total);
    }
    Ok(ise.work.finish())
}

/// Replaces the active weights by the constrained ISE-optimal ones; drops the zeros.
fn reweight(ise: &mut IseState, total: f64) {
    let labels = ise.work.labels();
    let (n, m) = (ise.work.len(), labels.len());
    let g: Vec<f64> =
        labels.iter().flat_map(|&k| labels.iter().map(move |&l| (k, l))).map(|(k, l)| ise.g[k * n + l]).collect();
    let a: Vec<f64> = labels.iter().map(|&k| ise.a[k]).collect();
    let x0: Vec<f64> = labels.iter().map(|&k| ise.work.w[k]).collect();
    let v = optimal_weights(&g, &a, total, x0);
    for (p, &k) in labels.iter().enumerate().take(m) {
        ise.work.w[k] = v[p];
        if v[p] == 0.0 {
            ise.work.active[k] = false;
        }
    }
}

/// `argmin v^T G v - 2 a^T v` over `v >= 0`, `sum v = total`, from the feasible `x`
/// (primal active set: Nocedal and Wright, algorithm 16.3). At most `20 m + 20`
/// iterations (each one frees or fixes one weight; degenerate cycling is the only way
/// to reach the bound, and then the last feasible point is returned).
pub(super) fn optimal_weights(g: &[f64], a: &[f64], total: f64, mut x: Vec<f64>) -> Vec<f64> {
    let m = a.len();
    let mut free: Vec<bool> = x.iter().map(|&v| v > 0.0).collect();
    for _ in 0..20 * m + 20 {
        let idx: Vec<usize> = (0..m).filter(|&k| free[k]).collect();
        let y = equality_solution(g, a, total, &idx, m);
        let blocking = idx
            .iter()
            .zip(&y)
            .filter(|&(&k, &yk)| yk < 0.0 && x[k] > yk)
            .map(|(&k, &yk)| (x[k] / (x[k] - yk), k))
            .fold(None, |b: Option<(f64, usize)>, c| if b.is_none_or(|b| c.0 < b.0) { Some(c) } else { b });
        match blocking {
            Some((alpha, k)) if alpha < 1.0 => {
                for (&p, &yp) in idx.iter().zip(&y) {
                    x[p] += alpha * (yp - x[p]);
                }
                (x[k], free[k]) = (0.0, false);
            }
            _ => {
                for (&p, &yp) in idx.iter().zip(&y) {
                    x[p] = yp.max(0.0);
                }
                // The multipliers of the fixed weights: `2 (G x - a)_k - lambda`, with
                // `lambda` the free weights' common gradient. A negative one means
                // freeing that weight lowers the ISE.
                let grad: Vec<f64> =
                    (0..m).map(|k| 2.0 * ((0..m).map(|l| g[k * m + l] * x[l]).sum::<f64>() - a[k])).collect();
                let lambda = idx.iter().map(|&k| grad[k]).sum::<f64>() / idx.len().max(1) as f64;
                // Multipliers within rounding of zero (relative to the gradient) are
                // zero: freeing such a weight would only cycle.
                let tol = -1e-12 * grad.iter().fold(lambda.abs(), |s, g| s.max(g.abs()));
                let release = (0..m)
                    .filter(|&k| !free[k])
                    .map(|k| (grad[k] - lambda, k))
                    .fold(None, |b: Option<(f64, usize)>, c| if c.0 < b.map_or(tol, |b| b.0) { Some(c) } else { b });
                match release {
                    Some((_, k)) => free[k] = true,
                    None => return x,
                }
            }
        }
    }
    x
}

/// The minimiser on the free set `idx` with `sum v = total`: `y = u + mu e`,
/// `u = G_FF^-1 a_F`, `e = G_FF^-1 1`, `mu = (total - 1.u) / (1.e)`. A numerically
/// singular `G_FF` (near-twin components) gets a ridge of `1e-12` of its largest
/// diagonal entry.
fn equality_solution(g: &[f64], a: &[f64], total: f64, idx: &[usize], m: usize) -> Vec<f64> {
    let f = idx.len();
    if f == 0 {
        return Vec::new();
    }
    let mut gf: Vec<f64> = idx.iter().flat_map(|&k| idx.iter().map(move |&l| g[k * m + l])).collect();
    let mut l = vec![0.0; f * f];
    if !cholesky(&gf, f, &mut l) {
        let ridge = 1e-12 * (0..f).map(|k| gf[k * f + k]).fold(0.0, f64::max);
        for k in 0..f {
            gf[k * f + k] += ridge;
        }
        if !cholesky(&gf, f, &mut l) {
            // Still singular: the weights stay where they are, spread evenly.
            return vec![total / f as f64; f];
        }
    }
    let solve = |mut b: Vec<f64>| {
        solve_lower_in_place(&l, f, &mut b);
        solve_lower_transpose_in_place(&l, f, &mut b);
        b
    };
    let u = solve(idx.iter().map(|&k| a[k]).collect());
    let e = solve(vec![1.0; f]);
    let mu = (total - u.iter().sum::<f64>()) / e.iter().sum::<f64>();
    u.iter().zip(&e).map(|(u, e)| u + mu * e).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optimal_weights_solve_a_small_qp_exactly() {
        // G = I: min |v|^2 - 2 a.v on the simplex of total 1 is the projection of `a`
        // onto it: a = (0.9, 0.5, -1) -> (0.7, 0.3, 0).
        let g = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let v = optimal_weights(&g, &[0.9, 0.5, -1.0], 1.0, vec![1.0 / 3.0; 3]);
        let want = [0.7, 0.3, 0.0];
        for (x, y) in v.iter().zip(want) {
            assert!((x - y).abs() < 1e-15, "{v:?}");
        }
        // An interior optimum: a = (0.5, 0.3, 0.2) is on the simplex already.
        let v = optimal_weights(&g, &[0.5, 0.3, 0.2], 1.0, vec![0.0, 0.0, 1.0]);
        for (x, y) in v.iter().zip([0.5, 0.3, 0.2]) {
            assert!((x - y).abs() < 1e-15, "{v:?}");
        }
    }
}
