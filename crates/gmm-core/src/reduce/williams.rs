//! Williams and Maybeck's greedy ISE reduction (Williams & Maybeck 2003, "Cost-function-
//! based Gaussian mixture reduction for target tracking"): merge the pair whose
//! replacement by its moment-preserving merge `h` changes the current mixture least in
//! integrated squared error,
//!
//! `C(i, j) = int (w_i N_i + w_j N_j - (w_i + w_j) N_h)^2`
//! `        = w_i^2 J_ii + w_j^2 J_jj + 2 w_i w_j J_ij - 2 w (w_i J_ih + w_j J_jh) + w^2 J_hh`,
//!
//! `J_ab = int N_a N_b`. The rest of the mixture cancels in the difference, so the cost
//! is pairwise (against the *current* mixture, not the input: that is MIN-ISE).

use super::options::{ReduceOptions, Reduction};
use super::pairwise::greedy;
use super::work::Work;
use crate::error::Result;

pub(super) fn reduce(mut work: Work, options: &ReduceOptions) -> Result<Reduction> {
    let mut own = OwnOverlaps(vec![(f64::NAN, 0.0); work.len()]);
    greedy(&mut work, options, &mut |work, i, j| williams_cost(work, &mut own, i, j))?;
    Ok(work.finish())
}

/// Each label's `J_kk`, with the weight it was computed at: a merge into `k` changes
/// its weight (a zero-weight partner changes nothing, its moments included), so a
/// changed weight means a stale value.
pub(super) struct OwnOverlaps(Vec<(f64, f64)>);

impl OwnOverlaps {
    fn get(&mut self, work: &mut Work, k: usize) -> Result<f64> {
        let (w, v) = self.0[k];
        if w == work.w[k] {
            return Ok(v);
        }
        let (d, dd) = (work.d, work.d * work.d);
        let (m, s) = (work.m[k * d..(k + 1) * d].to_vec(), work.s[k * dd..(k + 1) * dd].to_vec());
        let v = work.label_log_overlap(k, &m, &s)?.exp();
        self.0[k] = (work.w[k], v);
        Ok(v)
    }
}

/// `C(i, j)`.
pub(super) fn williams_cost(work: &mut Work, own: &mut OwnOverlaps, i: usize, j: usize) -> Result<f64> {
    let (wi, wj) = (work.w[i], work.w[j]);
    let (w, mh, sh) = work.merged(i, j);
    let (jii, jjj) = (own.get(work, i)?, own.get(work, j)?);
    let (mj, sj) = (work.mean(j).to_vec(), work.cov(j).to_vec());
    let jij = work.label_log_overlap(i, &mj, &sj)?.exp();
    let jih = work.label_log_overlap(i, &mh, &sh)?.exp();
    let jjh = work.label_log_overlap(j, &mh, &sh)?.exp();
    let jhh = work.log_overlap(&mh, &sh, &mh, &sh)?.exp();
    let c = wi * wi * jii + wj * wj * jjj + 2.0 * wi * wj * jij - 2.0 * w * (wi * jih + wj * jjh) + w * w * jhh;
    // An ISE is non-negative; rounding can leave a tiny negative value for near twins.
    Ok(c.max(0.0))
}
