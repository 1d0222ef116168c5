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
//!
//! Each candidate's merge `h`, `a_h`, `J(h, h)` and the overlaps `J(g_k, h)` are
//! cached (for at most [`PAIR_CACHE_MAX`] components: `n^3` numbers): a merge into `a`
//! then costs one new overlap `J(g_a, h)` per other pair and a full evaluation only for
//! the pairs of `a`, so a merge is `O(n^2 + n (n_f + n))` overlaps instead of
//! `O(n^2 (n_f + n))`. The cached and the uncached evaluations do the same arithmetic
//! (same bits). COWA, whose weights all change after each merge, does not cache.

use super::options::{ReduceOptions, Reduction};
use super::work::Work;
use crate::error::Result;

pub(super) fn reduce(work: Work, options: &ReduceOptions) -> Result<Reduction> {
    let mut ise = IseState::new(work, true)?;
    while ise.work.labels().len() > options.max_components {
        let Some((i, j, c)) = ise.cheapest()? else { break };
        if options.threshold.is_some_and(|t| c > t) {
            break;
        }
        ise.merge(i, j, c)?;
    }
    Ok(ise.work.finish())
}

/// The most components for which MIN-ISE and COWA cache each pair's overlaps.
const PAIR_CACHE_MAX: usize = 128;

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
    /// Each pair's candidate merge, by `i n + j` (`i < j`), when cached.
    pairs: Vec<Option<Pair>>,
    cache: bool,
}

/// What the increase of merging `i < j` needs besides the current weights.
#[derive(Debug, Clone)]
struct Pair {
    vh: f64,
    mh: Vec<f64>,
    sh: Vec<f64>,
    /// `J(f, h)` and `J(h, h)`.
    ah: f64,
    jhh: f64,
    /// `J(g_k, h)` by label (meaningful for the active labels).
    t: Vec<f64>,
}

impl IseState {
    /// `g = f` to start with; `cache`: keep each pair's overlaps (when `n` is at most
    /// [`PAIR_CACHE_MAX`]; useless when every weight changes after each merge, as COWA's).
    pub fn new(work: Work, cache: bool) -> Result<Self> {
        let n = work.len();
        let (fw, fm, fs) = (work.w.clone(), work.m.clone(), work.s.clone());
        let cache = cache && n <= PAIR_CACHE_MAX;
        let pairs = if cache { vec![None; n * n] } else { Vec::new() };
        let mut st = IseState { work, fw, fm, fs, a: vec![0.0; n], g: vec![0.0; n * n], pairs, cache };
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

    /// `J(g_k, N(mean, cov))` of the active label `k`.
    fn overlap_label(&mut self, k: usize, mean: &[f64], cov: &[f64]) -> Result<f64> {
        Ok(self.work.label_log_overlap(k, mean, cov)?.exp())
    }

    /// `J(g_k, N(mean, cov))` for every active label `k` (zero for the others).
    fn overlap_current(&mut self, mean: &[f64], cov: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.work.len()];
        for k in self.work.labels() {
            out[k] = self.overlap_label(k, mean, cov)?;
        }
        Ok(out)
    }

    /// The candidate merge of `i < j`, evaluated afresh.
    fn evaluate(&mut self, i: usize, j: usize) -> Result<Pair> {
        let (vh, mh, sh) = self.work.merged(i, j);
        let ah = self.overlap_input(&mh, &sh)?;
        let t = self.overlap_current(&mh, &sh)?;
        let jhh = self.work.log_overlap(&mh, &sh, &mh, &sh)?.exp();
        Ok(Pair { vh, mh, sh, ah, jhh, t })
    }

    /// The increase of merging `i < j` (see the module's documentation); `r = G v`.
    fn increase_with(&self, p: &Pair, i: usize, j: usize, r: &[f64], labels: &[usize]) -> f64 {
        let (n, v, vh) = (self.work.len(), &self.work.w, p.vh);
        let rest: f64 = labels.iter().filter(|&&k| k != i && k != j).map(|&k| v[k] * p.t[k]).sum();
        let (gii, gij, gjj) = (self.g[i * n + i], self.g[i * n + j], self.g[j * n + j]);
        let d_gg = -2.0 * v[i] * r[i] - 2.0 * v[j] * r[j]
            + v[i] * v[i] * gii
            + 2.0 * v[i] * v[j] * gij
            + v[j] * v[j] * gjj
            + 2.0 * vh * rest
            + vh * vh * p.jhh;
        -2.0 * (vh * p.ah - v[i] * self.a[i] - v[j] * self.a[j]) + d_gg
    }

    /// `r_x = sum_k v_k G_xk` for every label (zero for the inactive).
    fn r(&self, labels: &[usize]) -> Vec<f64> {
        let n = self.work.len();
        let v = &self.work.w;
        let mut r = vec![0.0; n];
        for &x in labels {
            r[x] = labels.iter().map(|&k| v[k] * self.g[x * n + k]).sum::<f64>();
        }
        r
    }

    /// The pair of least increase, `i < j` (ties: the smallest `i`, then `j`), and
    /// the increase; `None` with fewer than two components.
    pub fn cheapest(&mut self) -> Result<Option<(usize, usize, f64)>> {
        let (n, labels) = (self.work.len(), self.work.labels());
        let r = self.r(&labels);
        let mut best: Option<(usize, usize, f64)> = None;
        for (q, &i) in labels.iter().enumerate() {
            for &j in &labels[q + 1..] {
                let c = if self.cache {
                    if self.pairs[i * n + j].is_none() {
                        self.pairs[i * n + j] = Some(self.evaluate(i, j)?);
                    }
                    let p = self.pairs[i * n + j].as_ref().expect("just filled");
                    self.increase_with(p, i, j, &r, &labels)
                } else {
                    let p = self.evaluate(i, j)?;
                    self.increase_with(&p, i, j, &r, &labels)
                };
                if best.is_none_or(|(_, _, b)| c < b) {
                    best = Some((i, j, c));
                }
            }
        }
        Ok(best)
    }

    /// Merges `j` into `i` and updates the cached overlaps: `i`'s own, and each other
    /// pair's overlap with the new `i` (the pairs of `i` and `j` are evaluated afresh).
    pub fn merge(&mut self, i: usize, j: usize, cost: f64) -> Result<()> {
        let n = self.work.len();
        self.work.merge(i, j, cost);
        let (mi, si) = (self.work.mean(i).to_vec(), self.work.cov(i).to_vec());
        self.a[i] = self.overlap_input(&mi, &si)?;
        let row = self.overlap_current(&mi, &si)?;
        for k in 0..n {
            (self.g[i * n + k], self.g[k * n + i]) = (row[k], row[k]);
        }
        if self.cache {
            let mut pairs = std::mem::take(&mut self.pairs);
            for (idx, slot) in pairs.iter_mut().enumerate() {
                let (p, q) = (idx / n, idx % n);
                if p == i || q == i || p == j || q == j {
                    *slot = None;
                } else if let Some(pair) = slot {
                    pair.t[i] = self.work.log_overlap(&mi, &si, &pair.mh, &pair.sh)?.exp();
                }
            }
            self.pairs = pairs;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reduce::options::flatten;

    #[test]
    fn the_pair_cache_changes_no_bit() {
        let d = 2;
        let n = 9;
        let w: Vec<f64> = (0..n).map(|k| 0.05 + 0.1 * ((k * 7) % 5) as f64).collect();
        let comps: Vec<crate::Gaussian> = (0..n)
            .map(|k| {
                let (x, y) = ((k as f64 * 1.3).sin() * 2.0, (k as f64 * 0.7).cos());
                let v = 0.1 + 0.05 * (k % 3) as f64;
                crate::Gaussian::new(vec![x, y], vec![v, 0.02, 0.02, 2.0 * v]).unwrap()
            })
            .collect();
        let opts = ReduceOptions::new(3);
        let (fw, fm, fs) = flatten(&w, &comps, &opts).unwrap();
        let run = |cached: bool| {
            let mut st = IseState::new(Work::new(d, fw.clone(), fm.clone(), fs.clone()), cached).unwrap();
            while st.work.labels().len() > 3 {
                let (i, j, c) = st.cheapest().unwrap().unwrap();
                st.merge(i, j, c).unwrap();
            }
            st.work.finish()
        };
        let (a, b) = (run(true), run(false));
        assert_eq!(a, b);
        assert_eq!(a.merges.len(), n - 3);
    }
}
