//! West's reduction (West 1993, "Approximating posterior distributions by mixtures",
//! section 2.3): the component of least weight is merged with its nearest neighbour,
//! nearness measured by
//!
//! `c(i, j) = w_i w_j / (w_i + w_j) (mu_i - mu_j)^T S_i^-1 (mu_i - mu_j)`,
//!
//! `i` the lightest component, in its own covariance's metric (the form Crouse et al.
//! (2011) state). Not a symmetric pair cost, so no table: each merge scans one row.

use super::options::{ReduceOptions, Reduction};
use super::work::Work;
use crate::error::Result;

pub(super) fn reduce(mut work: Work, options: &ReduceOptions) -> Result<Reduction> {
    while work.labels().len() > options.max_components {
        let labels = work.labels();
        // The lightest, the smallest label on ties.
        let i = labels.iter().copied().fold(labels[0], |b, k| if work.w[k] < work.w[b] { k } else { b });
        let mut best = (f64::INFINITY, usize::MAX);
        // One factor of `S_i` for the whole row.
        let l = work.label_factor(i)?;
        for &k in &labels {
            if k == i {
                continue;
            }
            let c = west_cost(&mut work, &l, i, k);
            if c < best.0 || best.1 == usize::MAX {
                best = (c, k);
            }
        }
        let (c, j) = best;
        if options.threshold.is_some_and(|t| c > t) {
            break;
        }
        work.merge(i, j, c);
    }
    Ok(work.finish())
}

/// `c(i, j)`, `i` the lightest, `S_i = L L^T`.
pub(super) fn west_cost(work: &mut Work, l: &[f64], i: usize, j: usize) -> f64 {
    let (wi, wj) = (work.w[i], work.w[j]);
    wi * wj / (wi + wj) * work.label_mahalanobis(l, i, j)
}
