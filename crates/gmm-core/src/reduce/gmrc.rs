//! GMRC, Gaussian mixture reduction via clustering (Schieferdecker and Huber 2009):
//! Runnalls' greedy reduction chooses the initial clusters, then k-means refines them:
//! each input component `i` joins the cluster whose Gaussian `g_c` is nearest in the
//! KL divergence `KL(f_i || g_c)`, and each cluster's Gaussian becomes the
//! moment-preserving merge of its members, which is the minimiser of
//! `sum_i w_i KL(f_i || g)` over Gaussians `g`. Both steps lower
//! `sum_i w_i KL(f_i || g_c(i))`, so the iteration ends (a component moves only when
//! another cluster is strictly nearer); it is capped at [`GMRC_MAX_ITERATIONS`]. A
//! cluster left empty is dropped.

use super::greedy;
use super::options::{ReduceOptions, Reduction};
use super::partition::merge_clusters;
use super::work::Work;
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg::{cholesky, log_det_from_cholesky, solve_lower_in_place};
use crate::merge::set_moments;

/// The most k-means iterations GMRC makes.
pub const GMRC_MAX_ITERATIONS: usize = 100;

pub(super) fn reduce(
    weights: &[f64],
    components: &[Gaussian],
    work: Work,
    options: &ReduceOptions,
) -> Result<Reduction> {
    let n = weights.len();
    let start = greedy::reduce(weights, components, options)?;
    if n <= options.max_components {
        return Ok(start);
    }
    // The Runnalls clusters: each merge sends `j` (and what it holds) into `i`.
    let mut owner: Vec<usize> = (0..n).collect();
    for m in &start.merges {
        for o in owner.iter_mut() {
            if *o == m.j {
                *o = m.i;
            }
        }
    }
    let mut assign: Vec<usize> = owner.iter().map(|o| start.labels.iter().position(|l| l == o).unwrap_or(0)).collect();
    let k = start.labels.len();
    // Zero only when every component is the same point mass: nothing to refine.
    if work.delta == 0.0 {
        return Ok(start);
    }
    for _ in 0..GMRC_MAX_ITERATIONS {
        let centres = centres(weights, components, &assign, k, work.delta)?;
        let mut moved = false;
        for (i, a) in assign.iter_mut().enumerate() {
            let kl = |c: &Option<Factored>| c.as_ref().map_or(f64::INFINITY, |c| c.kl_part(&components[i]));
            let mut best = (kl(&centres[*a]), *a);
            for (c, centre) in centres.iter().enumerate() {
                let v = kl(centre);
                if v < best.0 {
                    best = (v, c);
                }
            }
            moved |= best.1 != *a;
            *a = best.1;
        }
        if !moved {
            break;
        }
    }
    let mut clusters: Vec<Vec<usize>> =
        (0..k).map(|c| (0..n).filter(|&i| assign[i] == c).collect::<Vec<_>>()).filter(|m| !m.is_empty()).collect();
    clusters.sort_by_key(|m| m[0]);
    let centres: Vec<Option<Factored>> = {
        let mut by_cluster = vec![0; n];
        for (c, m) in clusters.iter().enumerate() {
            m.iter().for_each(|&i| by_cluster[i] = c);
        }
        assign = by_cluster;
        centres(weights, components, &assign, clusters.len(), work.delta)?
    };
    let kl = |j: usize| {
        let c = centres[assign[j]].as_ref();
        c.map_or(Ok(f64::INFINITY), |c| c.kl(&components[j], work.delta))
    };
    let costs: Vec<f64> = (0..n).map(kl).collect::<Result<_>>()?;
    Ok(merge_clusters(weights, components, &clusters, |j| costs[j]))
}

/// Each cluster's Gaussian, factorised; `None` for an empty cluster.
fn centres(
    weights: &[f64],
    components: &[Gaussian],
    assign: &[usize],
    k: usize,
    delta: f64,
) -> Result<Vec<Option<Factored>>> {
    (0..k)
        .map(|c| {
            let members: Vec<usize> = (0..assign.len()).filter(|&i| assign[i] == c).collect();
            let w: Vec<f64> = members.iter().map(|&i| weights[i]).collect();
            let total: f64 = w.iter().sum();
            if !(total > 0.0) {
                return Ok(None);
            }
            let g: Vec<Gaussian> = members.iter().map(|&i| components[i].clone()).collect();
            let (mean, cov) = set_moments(&w, &g, total);
            Factored::new(mean, &cov, delta).map(Some)
        })
        .collect()
}

/// A cluster's Gaussian with the Cholesky factor of its covariance (`+ delta I` when
/// singular, `delta` the ridge of [`Work`]).
struct Factored {
    mean: Vec<f64>,
    l: Vec<f64>,
    log_det: f64,
}

impl Factored {
    fn new(mean: Vec<f64>, cov: &[f64], delta: f64) -> Result<Self> {
        let (l, log_det) = factor(cov, mean.len(), delta)?;
        Ok(Factored { mean, l, log_det })
    }

    /// `2 KL(f || g) + ln det S_f + d`: the part of the divergence that depends on `g`,
    /// `tr(S_g^-1 S_f) + (mu_f - mu_g)^T S_g^-1 (mu_f - mu_g) + ln det S_g`.
    fn kl_part(&self, f: &Gaussian) -> f64 {
        let d = self.mean.len();
        // tr(S_g^-1 S_f) = |L^-1 F|_F^2 with F F^T = S_f (F exists for singular S_f too).
        let (factor, mut col) = (f.factor(), vec![0.0; d]);
        let mut total = 0.0;
        for c in 0..d {
            for r in 0..d {
                col[r] = factor[r * d + c];
            }
            solve_lower_in_place(&self.l, d, &mut col);
            total += col.iter().map(|x| x * x).sum::<f64>();
        }
        let mut v: Vec<f64> = f.mean().iter().zip(&self.mean).map(|(a, b)| a - b).collect();
        solve_lower_in_place(&self.l, d, &mut v);
        total + v.iter().map(|x| x * x).sum::<f64>() + self.log_det
    }

    /// `KL(f || g)`, with `ln det S_f` regularised as the cluster's.
    fn kl(&self, f: &Gaussian, delta: f64) -> Result<f64> {
        let d = self.mean.len();
        let (_, log_det_f) = factor(f.covariance(), d, delta)?;
        Ok((0.5 * (self.kl_part(f) - log_det_f - d as f64)).max(0.0))
    }
}

/// The Cholesky factor of `cov` and its `ln det`, with `delta I` added when singular.
fn factor(cov: &[f64], d: usize, delta: f64) -> Result<(Vec<f64>, f64)> {
    let mut l = vec![0.0; d * d];
    if !cholesky(cov, d, &mut l) {
        let mut a = cov.to_vec();
        for k in 0..d {
            a[k * d + k] += delta;
        }
        if !cholesky(&a, d, &mut l) {
            return Err(GmmError::SingularCovariance { what: "a GMRC cluster".into(), operation: "the KL divergence" });
        }
    }
    let log_det = log_det_from_cholesky(&l, d);
    Ok((l, log_det))
}
