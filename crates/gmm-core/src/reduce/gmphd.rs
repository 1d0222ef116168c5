//! The GM-PHD filter's pruning and merging (Vo and Ma 2006, "The Gaussian mixture
//! probability hypothesis density filter", table II): components of weight at most
//! the truncation threshold `T` are dropped; then, repeatedly, the heaviest remaining
//! component `j` and every remaining `i` with
//! `(mu_i - mu_j)^T S_i^-1 (mu_i - mu_j) <= U` are merged moment-preservingly; finally
//! only the `J_max` heaviest are kept. The weights are an intensity, not a
//! probability: they are kept unnormalised (the pruned mass is lost, as in the filter).

use super::options::Reduction;
use super::partition::merge_clusters;
use super::work::Work;
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::mixture::check_components;

/// The thresholds of [`gm_phd_reduce`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GmPhdOptions {
    /// `T`: components of weight at most this are pruned (`>= 0`; Vo and Ma: `1e-5`).
    pub truncation: f64,
    /// `U`: the squared Mahalanobis distance within which components are merged
    /// (`>= 0`; Vo and Ma: `4`).
    pub merge_threshold: f64,
    /// `J_max`: at most this many components are kept (at least 1).
    pub max_components: usize,
}

impl GmPhdOptions {
    /// Vo and Ma's thresholds (`T = 1e-5`, `U = 4`) with the cap `max_components`.
    pub fn new(max_components: usize) -> Self {
        GmPhdOptions { truncation: 1e-5, merge_threshold: 4.0, max_components }
    }

    fn validate(&self) -> Result<()> {
        if !(self.truncation >= 0.0 && self.truncation.is_finite()) {
            return Err(GmmError::InvalidArgument(format!(
                "truncation must be a finite number >= 0, not {}",
                self.truncation
            )));
        }
        if !(self.merge_threshold >= 0.0 && self.merge_threshold.is_finite()) {
            return Err(GmmError::InvalidArgument(format!(
                "merge_threshold must be a finite number >= 0, not {}",
                self.merge_threshold
            )));
        }
        if self.max_components == 0 {
            return Err(GmmError::InvalidArgument("max_components must be at least 1".into()));
        }
        Ok(())
    }
}

/// Vo and Ma's pruning, merging and cap of weighted components (weights of any
/// non-negative total: an intensity). The survivors are labelled by their clusters'
/// smallest members, in ascending order; a merge's cost is the member's squared
/// Mahalanobis distance from the cluster's heaviest component. Everything pruned
/// leaves an empty reduction.
///
/// A singular `S_i` is factorised with a ridge (see [`Reducer`](crate::Reducer)'s
/// notes on singular covariances): a point mass merges only with what sits on it.
pub fn gm_phd_reduce(weights: &[f64], components: &[Gaussian], options: &GmPhdOptions) -> Result<Reduction> {
    check_components(weights, components)?;
    options.validate()?;
    let d = components[0].dim();
    let means = components.iter().flat_map(|g| g.mean().iter().copied()).collect();
    let covs = components.iter().flat_map(|g| g.covariance().iter().copied()).collect();
    let mut work = Work::new(d, weights.to_vec(), means, covs);
    let mut left: Vec<usize> = (0..weights.len()).filter(|&i| weights[i] > options.truncation).collect();
    // Each candidate's distance is in its own covariance's metric: one factor each.
    let mut factors = vec![Vec::new(); weights.len()];
    for &i in &left {
        factors[i] = work.label_factor(i)?;
    }
    let mut clusters: Vec<(Vec<usize>, Vec<f64>)> = Vec::new();
    while !left.is_empty() {
        // The heaviest, the smallest label on ties.
        let j = left.iter().copied().fold(left[0], |b, k| if weights[k] > weights[b] { k } else { b });
        let (mut members, mut costs, mut rest) = (Vec::new(), Vec::new(), Vec::new());
        for &i in &left {
            let q = if i == j { 0.0 } else { work.label_mahalanobis(&factors[i], i, j) };
            if q <= options.merge_threshold {
                members.push(i);
                costs.push(q);
            } else {
                rest.push(i);
            }
        }
        clusters.push((members, costs));
        left = rest;
    }
    // The cap: the `J_max` heaviest clusters (the earlier on ties: they were formed
    // around heavier components).
    let mass = |c: &(Vec<usize>, Vec<f64>)| c.0.iter().map(|&i| weights[i]).sum::<f64>();
    let mut order: Vec<usize> = (0..clusters.len()).collect();
    order.sort_by(|&a, &b| mass(&clusters[b]).total_cmp(&mass(&clusters[a])).then(a.cmp(&b)));
    order.truncate(options.max_components);
    let mut kept: Vec<&(Vec<usize>, Vec<f64>)> = order.iter().map(|&c| &clusters[c]).collect();
    kept.sort_by_key(|c| c.0[0]);
    let mut cost = vec![0.0; weights.len()];
    for (members, costs) in &kept {
        members.iter().zip(costs).for_each(|(&i, &q)| cost[i] = q);
    }
    let members: Vec<Vec<usize>> = kept.iter().map(|c| c.0.clone()).collect();
    Ok(merge_clusters(weights, components, &members, |j| cost[j]))
}
