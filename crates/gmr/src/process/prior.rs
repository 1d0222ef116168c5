//! The distribution of a trial's factors ([`FactorPrior`]): what a new operator's
//! trial-level behaviour may be, before any of it is seen.
//!
//! The factor model's own prior is `N(0, I)`. The trials' fitted factors need not look
//! Gaussian (an operator who dodges left or right is two clusters), so two other priors
//! are built from them: a kernel density estimate over every training trial, and a
//! mixture of a few clusters of trials, each a Gaussian with its own spread. All three
//! keep (about) the same covariance: they differ in shape only.

use super::fit::FactorFit;
use super::score::PriorComponent;
use crate::error::GmrError;
use gmm_core::linalg::symmetric_eigen;
use gmm_core::{Gaussian, Mixture};

/// A candidate prior of the factors.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum FactorPrior {
    /// The factor model's `N(0, I)`.
    Gaussian,
    /// A kernel density estimate over the training trials' factors of bandwidth `h` in
    /// `[0, 1]`, relative to their spread: one component per trial (its posterior),
    /// with Liu and West's shrinkage, so that `h = 0` is the trials themselves and `h
    /// = 1` one Gaussian of the same covariance.
    Kernel(f64),
    /// `k` clusters of the trials' factors (k-means), each a Gaussian with the cluster's
    /// own covariance (shrunk towards the clusters' pooled one when it is small).
    Clusters(usize),
}

impl FactorPrior {
    /// `"gaussian"`, `"kde(h)"` or `"clusters(k)"`: the name reports use.
    pub fn name(&self) -> String {
        match self {
            FactorPrior::Gaussian => "gaussian".into(),
            FactorPrior::Kernel(h) => format!("kde({h})"),
            FactorPrior::Clusters(k) => format!("clusters({k})"),
        }
    }

    /// Checks the setting: a bandwidth in `[0, 1]`, at least one cluster.
    pub(crate) fn check(&self) -> Result<(), String> {
        match *self {
            FactorPrior::Kernel(h) if !(0.0..=1.0).contains(&h) => {
                Err(format!("prior bandwidth {h} is not a number in [0, 1]"))
            }
            FactorPrior::Clusters(0) => Err("a cluster prior needs at least 1 cluster".into()),
            _ => Ok(()),
        }
    }
}

/// The trials' factors: their mean and spread (covariance of the posterior means).
struct Cloud {
    mean: Vec<f64>,
    spread: Vec<f64>,
}

impl Cloud {
    fn new(points: &[Vec<f64>], r: usize) -> Self {
        let n = points.len();
        let mut mean = vec![0.0; r];
        for mu in points {
            for a in 0..r {
                mean[a] += mu[a] / n as f64;
            }
        }
        let mut spread = vec![0.0; r * r];
        for mu in points {
            for a in 0..r {
                for b in 0..r {
                    spread[a * r + b] += (mu[a] - mean[a]) * (mu[b] - mean[b]) / (n.max(2) - 1) as f64;
                }
            }
        }
        Cloud { mean, spread }
    }
}

/// The components of `prior` for a factor fit, merged down to at most `most`
/// (Runnalls) when there are more.
pub(crate) fn prior_components(
    fit: &FactorFit,
    prior: FactorPrior,
    most: Option<usize>,
) -> Result<Vec<PriorComponent>, GmrError> {
    let r = fit.r;
    if r == 0 {
        return Ok(Vec::new());
    }
    let mut mixture = match prior {
        FactorPrior::Gaussian => {
            let mut cov = vec![0.0; r * r];
            for a in 0..r {
                cov[a * r + a] = 1.0;
            }
            return Ok(vec![PriorComponent::new(1.0, vec![0.0; r], cov)]);
        }
        FactorPrior::Kernel(h) => kernels(fit, h)?,
        FactorPrior::Clusters(k) => clusters(fit, k)?,
    };
    if let Some(most) = most.filter(|&k| mixture.len() > k) {
        mixture = mixture.reduce(most)?;
    }
    Ok(mixture
        .weights()
        .iter()
        .zip(mixture.components())
        .map(|(w, g)| PriorComponent::new(*w, g.mean().to_vec(), g.covariance().to_vec()))
        .collect())
}

/// The kernel density estimate: each trial's posterior, its mean drawn towards the
/// trials' mean by `1 - sqrt(1 - h^2)` and widened by `h^2` times their spread (Liu and
/// West's shrinkage keeps the covariance).
fn kernels(fit: &FactorFit, h: f64) -> Result<Mixture, GmrError> {
    let cloud = Cloud::new(&fit.post_mean, fit.r);
    let shrink = (1.0 - h * h).max(0.0).sqrt();
    let comps = fit
        .post_mean
        .iter()
        .zip(&fit.post_cov)
        .map(|(mu, cov)| {
            let centre = mu.iter().zip(&cloud.mean).map(|(x, c)| c + shrink * (x - c)).collect();
            Gaussian::new(centre, cov.iter().zip(&cloud.spread).map(|(c, s)| c + h * h * s).collect())
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = comps.len();
    Ok(Mixture::new(vec![1.0 / n as f64; n], comps)?)
}

/// Lloyd iterations of the cluster prior's k-means.
const LLOYD_ITERATIONS: usize = 50;

fn distance2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

/// Lloyd's k-means from `centres`: the labels and the within-cluster sum of squares.
fn lloyd(points: &[Vec<f64>], centres: &mut [Vec<f64>]) -> (Vec<usize>, f64) {
    let n = points.len();
    // The first centre of the least distance (as `min_by` picks), each distance once.
    let nearest = |p: &[f64], centres: &[Vec<f64>]| {
        let mut best = (0, f64::NAN);
        for (c, centre) in centres.iter().enumerate() {
            let d = distance2(p, centre);
            if c == 0 || d.total_cmp(&best.1).is_lt() {
                best = (c, d);
            }
        }
        best.0
    };
    let mut label = vec![usize::MAX; n];
    for _ in 0..LLOYD_ITERATIONS {
        let mut moved = false;
        for (i, p) in points.iter().enumerate() {
            let best = nearest(p, centres);
            moved |= best != label[i];
            label[i] = best;
        }
        if !moved {
            break;
        }
        for (c, centre) in centres.iter_mut().enumerate() {
            let members: Vec<&Vec<f64>> = (0..n).filter(|&i| label[i] == c).map(|i| &points[i]).collect();
            if !members.is_empty() {
                for (a, x) in centre.iter_mut().enumerate() {
                    *x = members.iter().map(|m| m[a]).sum::<f64>() / members.len() as f64;
                }
            }
        }
    }
    let sse = points.iter().zip(&label).map(|(p, &c)| distance2(p, &centres[c])).sum();
    (label, sse)
}

/// `k` equal groups of `points` along `axis`: their means.
fn split_along(points: &[Vec<f64>], axis: &[f64], k: usize) -> Vec<Vec<f64>> {
    let (n, r) = (points.len(), axis.len());
    let project = |p: &[f64]| p.iter().zip(axis).map(|(x, a)| x * a).sum::<f64>();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| project(&points[i]).total_cmp(&project(&points[j])).then(i.cmp(&j)));
    (0..k)
        .map(|c| {
            let group = &order[c * n / k..(c + 1) * n / k];
            (0..r).map(|a| group.iter().map(|&i| points[i][a]).sum::<f64>() / group.len() as f64).collect()
        })
        .collect()
}

/// `k` clusters of the trials' posterior means by k-means, the best of the starts from
/// `k` equal groups along each eigenvector of their spread and each factor's axis (the
/// factors' second moments do not single out a bimodal direction, so every axis is
/// tried; deterministic). Each cluster is a Gaussian of weight `n_k / n` at its mean,
/// with covariance its members' scatter shrunk towards the pooled within-cluster
/// scatter with `r + 1` pseudo-trials, plus their mean posterior covariance.
fn clusters(fit: &FactorFit, k: usize) -> Result<Mixture, GmrError> {
    let (r, points) = (fit.r, &fit.post_mean);
    let n = points.len();
    let k = k.min(n).max(1);
    let cloud = Cloud::new(points, r);
    let mut vectors = vec![0.0; r * r];
    symmetric_eigen(&cloud.spread, r, &mut vectors);
    let axes = (0..r)
        .map(|e| (0..r).map(|a| vectors[a * r + e]).collect::<Vec<f64>>())
        .chain((0..r).map(|f| (0..r).map(|a| if a == f { 1.0 } else { 0.0 }).collect()));
    let mut best: Option<(f64, Vec<usize>, Vec<Vec<f64>>)> = None;
    for axis in axes {
        let mut centres = split_along(points, &axis, k);
        let (label, sse) = lloyd(points, &mut centres);
        if best.as_ref().is_none_or(|b| sse < b.0) {
            best = Some((sse, label, centres));
        }
    }
    let Some((_, label, centres)) = best else {
        return Err(GmrError::TooLittleData("no trials to cluster".into()));
    };
    // The pooled within-cluster scatter: what a small cluster's own is shrunk towards
    // (the whole spread would carry the clusters' separation into each).
    let mut within = vec![0.0; r * r];
    for (p, &c) in points.iter().zip(&label) {
        for a in 0..r {
            for b in 0..r {
                within[a * r + b] += (p[a] - centres[c][a]) * (p[b] - centres[c][b]) / (n - k).max(1) as f64;
            }
        }
    }
    let pseudo = (r + 1) as f64;
    let (mut weights, mut comps) = (Vec::new(), Vec::new());
    for (c, centre) in centres.iter().enumerate() {
        let members: Vec<usize> = (0..n).filter(|&i| label[i] == c).collect();
        if members.is_empty() {
            continue;
        }
        let nk = members.len() as f64;
        let mut cov: Vec<f64> = within.iter().map(|w| pseudo * w / (nk + pseudo)).collect();
        for &i in &members {
            for a in 0..r {
                for b in 0..r {
                    let scatter = (points[i][a] - centre[a]) * (points[i][b] - centre[b]);
                    cov[a * r + b] += scatter / (nk + pseudo) + fit.post_cov[i][a * r + b] / nk;
                }
            }
        }
        weights.push(nk / n as f64);
        comps.push(Gaussian::new(centre.clone(), cov)?);
    }
    Ok(Mixture::normalised(weights, comps)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A factor fit whose trials' factors are two clouds in 3-D, apart along factor 1
    /// (not the first), with the same small posterior covariance each.
    fn two_clouds() -> FactorFit {
        let r = 3;
        let post_mean: Vec<Vec<f64>> = (0..40)
            .map(|i| {
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let wobble = |k: usize| ((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5;
                vec![0.6 * wobble(0), side + 0.2 * wobble(1), 0.6 * wobble(2)]
            })
            .collect();
        let cov = vec![0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01];
        FactorFit { r, loadings: vec![], variance: vec![], post_cov: vec![cov; 40], post_inv_chol: vec![], post_mean }
    }

    /// Two clusters split the two clouds, whatever the order of the axes, and their
    /// within covariance is small along the split.
    #[test]
    fn two_clusters_find_the_two_clouds() {
        let fit = two_clouds();
        let comps = prior_components(&fit, FactorPrior::Clusters(2), None).unwrap();
        assert_eq!(comps.len(), 2);
        let mut sides: Vec<f64> = comps.iter().map(|c| c.mean[1]).collect();
        sides.sort_by(f64::total_cmp);
        assert!((sides[0] + 1.0).abs() < 0.1 && (sides[1] - 1.0).abs() < 0.1, "{sides:?}");
        for c in &comps {
            assert!((c.weight - 0.5).abs() < 1e-12);
            assert!(c.cov[4] < 0.05, "the split axis stays narrow: {}", c.cov[4]);
            assert!(c.cov[0] > 0.02, "the other axes keep their spread: {}", c.cov[0]);
        }
        // Deterministic.
        let again = prior_components(&fit, FactorPrior::Clusters(2), None).unwrap();
        assert_eq!(
            comps.iter().map(|c| c.mean.clone()).collect::<Vec<_>>(),
            again.iter().map(|c| c.mean.clone()).collect::<Vec<_>>()
        );
    }

    /// Liu and West's shrinkage keeps the kernel estimate's covariance: the kernels'
    /// spread is the unbiased one, so it grows by exactly `h^2 / n` times it.
    #[test]
    fn the_kernel_prior_keeps_its_covariance() {
        let fit = two_clouds();
        let n = fit.post_mean.len() as f64;
        let spread = Cloud::new(&fit.post_mean, fit.r).spread;
        let base = kernels(&fit, 0.0).unwrap().covariance();
        for h in [0.25, 0.5, 1.0] {
            let c = kernels(&fit, h).unwrap().covariance();
            for ((a, b), s) in c.iter().zip(&base).zip(&spread) {
                assert!((a - b - h * h / n * s).abs() < 1e-12, "h {h}: {a} vs {b}");
            }
        }
        let one = kernels(&fit, 1.0).unwrap();
        let mean = one.mean();
        assert!(one.components().iter().all(|g| g.mean().iter().zip(&mean).all(|(x, m)| (x - m).abs() < 1e-12)));
        assert!(FactorPrior::Kernel(1.5).check().is_err() && FactorPrior::Clusters(0).check().is_err());
    }
}
