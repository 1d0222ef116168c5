//! A reduction that merges the clusters of a partition as a whole (brute force, GMRC,
//! the GM-PHD merge): each cluster's moment-preserving merge, labelled by its smallest
//! member.

use super::options::{Merge, Reduction};
use crate::gaussian::Gaussian;
use crate::merge::set_moments;

/// The reduction merging each of `clusters` (members in ascending order, clusters in
/// ascending order of their first member). `cost(j)` is the cost recorded for member
/// `j`'s merge into its cluster's first member.
pub(super) fn merge_clusters(
    weights: &[f64],
    components: &[Gaussian],
    clusters: &[Vec<usize>],
    mut cost: impl FnMut(usize) -> f64,
) -> Reduction {
    let mut out = Reduction { weights: Vec::new(), components: Vec::new(), labels: Vec::new(), merges: Vec::new() };
    for members in clusters {
        let w: Vec<f64> = members.iter().map(|&k| weights[k]).collect();
        let g: Vec<Gaussian> = members.iter().map(|&k| components[k].clone()).collect();
        let total: f64 = w.iter().sum();
        let component = if members.len() == 1 {
            components[members[0]].clone()
        } else {
            let (mean, cov) = set_moments(&w, &g, total);
            Gaussian::from_valid(mean, cov)
        };
        out.weights.push(total);
        out.components.push(component);
        out.labels.push(members[0]);
        for &j in &members[1..] {
            out.merges.push(Merge { i: members[0], j, cost: cost(j) });
        }
    }
    out
}
