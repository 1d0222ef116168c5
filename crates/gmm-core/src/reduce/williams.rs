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
    greedy(&mut work, options, &mut williams_cost)?;
    Ok(work.finish())
}

/// `C(i, j)`.
pub(super) fn williams_cost(work: &mut Work, i: usize, j: usize) -> Result<f64> {
    let (wi, wj) = (work.w[i], work.w[j]);
    let (w, mh, sh) = work.merged(i, j);
    let (mi, si) = (work.mean(i).to_vec(), work.cov(i).to_vec());
    let (mj, sj) = (work.mean(j).to_vec(), work.cov(j).to_vec());
    let jii = work.log_overlap(&mi, &si, &mi, &si)?.exp();
    let jjj = work.log_overlap(&mj, &sj, &mj, &sj)?.exp();
    let jij = work.log_overlap(&mi, &si, &mj, &sj)?.exp();
    let jih = work.log_overlap(&mi, &si, &mh, &sh)?.exp();
    let jjh = work.log_overlap(&mj, &sj, &mh, &sh)?.exp();
    let jhh = work.log_overlap(&mh, &sh, &mh, &sh)?.exp();
    let c = wi * wi * jii + wj * wj * jjj + 2.0 * wi * wj * jij - 2.0 * w * (wi * jih + wj * jjh) + w * w * jhh;
    // An ISE is non-negative; rounding can leave a tiny negative value for near twins.
    Ok(c.max(0.0))
}
