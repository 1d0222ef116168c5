//! MIN-ISE: greedy on the exact increase of the integrated squared error between the
//! input mixture `f` and the reduced one `g`, `ISE(f, g) = J_ff - 2 J_fg + J_gg` with
//! `J_ab = int a b`. Unlike Williams' cost, merging `i` and `j` into `h` changes `J_fg`
//! and `J_gg` through every other component, so each candidate pair costs
//! `O(n_f + n_g)` Gaussian overlaps and a merge `O(n_g^2 (n_f + n_g))`: for small and
//! moderate mixtures (48 -> 16 in 6-D is a fraction of a second).
//!
//! With `v` the current weights, `a_k = J(f, g_k)` and `G_kl = J(g_k, g_l)` cached, the
//! increase caused by replacing `i, j` by `h` (weight `v_h = v_i + v_j`) is
//!
//! `dISE = -2 (v_h a_h - v_i a_i - v_j a_j) + dJ_gg`,
//! `dJ_gg = -2 v_i r_i - 2 v_j r_j + v_i^2 G_ii + 2 v_i v_j G_ij + v_j^2 G_jj`
//! `        + 2 v_h sum_{k != i, j} v_k J(g_k, h) + v_h^2 J(h, h)`,
//!
//! `r_i = sum_k v_k G_ik`: no difference of two large totals is formed.

use super::options::{ReduceOptions, Reduction};
use super::work::Work;
use crate::error::Result;

pub(super) fn reduce(work: Work, options: &ReduceOptions) -> Result<Reduction> {
    let mut ise = IseState::new(work)?;
    while ise.work.labels().len() > options.max_components {
        let Some((i, j, c)) = ise.cheapest()? else { break };
        if options.threshold.is_some_and(|t| c > t) {
            break;
        }
        ise.merge(i, j, c)?;
    }
    Ok(ise.work.finish())
}

/// The reduced mixture and the overlaps its ISE against the input is built from.
#[derive(Debug, Clone)]
pub(super) struct IseState {
    pub work: Work,
    /// The input: weights, means, covariances (flat).
    fw: Vec<f64>,
    fm: Vec<f64>,
    fs: Vec<f64>,
    /// `a_k = J(f, g_k)` by label.
    pub a: Vec<f64>,
    /// `G_kl = J(g_k, g_l)` by labels, `n x n`.
    pub g: Vec<f64>,
}

impl IseState {
    /// `g = f` to start with.
    pub fn new(work: Work) -> Result<Self> {
        let n = work.len();
        let (fw, fm, fs) = (work.w.clone(), work.m.clone(), work.s.clone());
        let mut st = IseState { work, fw, fm, fs, a: vec![0.0; n], g: vec![0.0; n * n] };
        for i in 0..n {
            for k in i..n {
                let v = st.work.overlap(i, k)?;
                (st.g[i * n + k], st.g[k * n + i]) = (v, v);
            }
        }
        for i in 0..n {
            st.a[i] = (0..n).map(|k| st.fw[k] * st.g[i * n + k]).sum();
        }
        Ok(st)
    }

    /// `J(f, N(mean, cov))`.
    fn overlap_input(&mut self, mean: &[f64], cov: &[f64]) -> Result<f64> {
        let (d, n) = (self.work.d, self.fw.len());
        let mut total = 0.0;
        for k in 0..n {
            let (mk, sk) = (&self.fm[k * d..(k + 1) * d], &self.fs[k * d * d..(k + 1) * d * d]);
            total += self.fw[k] * self.work.log_overlap(mk, sk, mean, cov)?.exp();
        }
        Ok(total)
    }

    /// `J(g_k, N(mean, cov))` for every active label `k` (zero for the others).
    fn overlap_current(&mut self, mean: &[f64], cov: &[f64]) -> Result<Vec<f64>> {
        let n = self.work.len();
        let mut out = vec![0.0; n];
        for k in self.work.labels() {
            let (mk, sk) = (self.work.mean(k).to_vec(), self.work.cov(k).to_vec());
            out[k] = self.work.log_overlap(&mk, &sk, mean, cov)?.exp();
        }
        Ok(out)
    }

    /// The ISE increase of merging `i` and `j` (see the module's documentation).
    pub fn increase(&mut self, i: usize, j: usize) -> Result<f64> {
        let n = self.work.len();
        let labels = self.work.labels();
        let v = self.work.w.clone();
        let (vh, mh, sh) = self.work.merged(i, j);
        let ah = self.overlap_input(&mh, &sh)?;
        let jh = self.overlap_current(&mh, &sh)?;
        let jhh = self.work.log_overlap(&mh, &sh, &mh, &sh)?.exp();
        let r = |x: usize| labels.iter().map(|&k| v[k] * self.g[x * n + k]).sum::<f64>();
        let rest: f64 = labels.iter().filter(|&&k| k != i && k != j).map(|&k| v[k] * jh[k]).sum();
        let (gii, gij, gjj) = (self.g[i * n + i], self.g[i * n + j], self.g[j * n + j]);
        let d_gg = -2.0 * v[i] * r(i) - 2.0 * v[j] * r(j)
            + v[i] * v[i] * gii
            + 2.0 * v[i] * v[j] * gij
            + v[j] * v[j] * gjj
            + 2.0 * vh * rest
            + vh * vh * jhh;
        Ok(-2.0 * (vh * ah - v[i] * self.a[i] - v[j] * self.a[j]) + d_gg)
    }

    /// The pair of least increase, `i < j` (ties: the smallest `i`, then `j`), and
    /// the increase; `None` with fewer than two components.
    pub fn cheapest(&mut self) -> Result<Option<(usize, usize, f64)>> {
        let labels = self.work.labels();
        let mut best: Option<(usize, usize, f64)> = None;
        for (p, &i) in labels.iter().enumerate() {
            for &j in &labels[p + 1..] {
                let c = self.increase(i, j)?;
                if best.is_none_or(|(_, _, b)| c < b) {
                    best = Some((i, j, c));
                }
            }
        }
        Ok(best)
    }

    /// Merges `j` into `i` and updates the cached overlaps of `i`.
    pub fn merge(&mut self, i: usize, j: usize, cost: f64) -> Result<()> {
        let n = self.work.len();
        self.work.merge(i, j, cost);
        let (mi, si) = (self.work.mean(i).to_vec(), self.work.cov(i).to_vec());
        self.a[i] = self.overlap_input(&mi, &si)?;
        let row = self.overlap_current(&mi, &si)?;
        for k in 0..n {
            (self.g[i * n + k], self.g[k * n + i]) = (row[k], row[k]);
        }
        Ok(())
    }
}
