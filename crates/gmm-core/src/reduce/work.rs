//! The shared machinery of the methods other than Runnalls': the components by label
//! in flat form ([`Work`]), the moment-preserving pair merge on them, and the two
//! Gaussian quantities the costs are built from (the overlap `int N_i N_j` and a
//! squared Mahalanobis distance), each through a Cholesky factor.

use super::options::{Merge, Reduction};
use super::range::COST_REGULARISATION;
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg::{cholesky, log_det_from_cholesky, solve_lower_in_place};
use crate::merge::{RawComponent, merge_pair_raw};

/// Weighted components by label (input position), with the labels still active.
#[derive(Debug, Clone)]
pub(super) struct Work {
    pub d: usize,
    pub w: Vec<f64>,
    pub m: Vec<f64>,
    pub s: Vec<f64>,
    pub active: Vec<bool>,
    pub merges: Vec<Merge>,
    /// The ridge added to a singular sum of covariances (see [`Work::log_overlap`]).
    pub delta: f64,
    scratch: Scratch,
}

/// Buffers of one `d x d` evaluation.
#[derive(Debug, Clone)]
struct Scratch {
    a: Vec<f64>,
    l: Vec<f64>,
    v: Vec<f64>,
    m: Vec<f64>,
    c: Vec<f64>,
}

impl Work {
    /// The components of a flattened input (see `options::flatten`).
    pub fn new(d: usize, w: Vec<f64>, m: Vec<f64>, s: Vec<f64>) -> Self {
        let n = w.len();
        let delta = ridge(d, &w, &m, &s);
        let scratch =
            Scratch { a: vec![0.0; d * d], l: vec![0.0; d * d], v: vec![0.0; d], m: vec![0.0; d], c: vec![0.0; d * d] };
        Work { d, w, m, s, active: vec![true; n], merges: Vec::new(), delta, scratch }
    }

    /// The number of labels (active or not).
    pub fn len(&self) -> usize {
        self.w.len()
    }

    /// The active labels in ascending order.
    pub fn labels(&self) -> Vec<usize> {
        (0..self.len()).filter(|&k| self.active[k]).collect()
    }

    /// The mean of label `k`.
    pub fn mean(&self, k: usize) -> &[f64] {
        &self.m[k * self.d..(k + 1) * self.d]
    }

    /// The covariance of label `k` (row-major).
    pub fn cov(&self, k: usize) -> &[f64] {
        &self.s[k * self.d * self.d..(k + 1) * self.d * self.d]
    }

    /// Merges `j` into `i` (moment-preserving, [`merge_pair_raw`]) and records it.
    pub fn merge(&mut self, i: usize, j: usize, cost: f64) {
        let d = self.d;
        let (lo, hi) = (i.min(j), i.max(j));
        let (mut mm, mut cc) = (std::mem::take(&mut self.scratch.m), std::mem::take(&mut self.scratch.c));
        {
            let part = |k: usize| RawComponent { weight: self.w[k], mean: self.mean(k), cov: self.cov(k) };
            merge_pair_raw(d, part(i), part(j), &mut mm, &mut cc);
        }
        (self.scratch.m, self.scratch.c) = (mm, cc);
        // The survivor is the smaller label, as in Runnalls' reducer.
        self.m[lo * d..(lo + 1) * d].copy_from_slice(&self.scratch.m);
        self.s[lo * d * d..(lo + 1) * d * d].copy_from_slice(&self.scratch.c);
        self.w[lo] += self.w[hi];
        self.w[hi] = 0.0;
        self.active[hi] = false;
        self.merges.push(Merge { i: lo, j: hi, cost });
    }

    /// `ln int N(x; m_a, S_a) N(x; m_b, S_b) dx = ln N(m_a; m_b, S_a + S_b)`.
    ///
    /// A singular `S_a + S_b` (two components confined to one subspace, as propagated
    /// point masses are) is factorised with `delta I` added, `delta` =
    /// [`COST_REGULARISATION`] of the largest diagonal entry of the components'
    /// covariances and of the mixture's total covariance: finite overlaps that rank
    /// pairs as the subspace densities do. `Err` only when even that fails.
    pub fn log_overlap(&mut self, ma: &[f64], sa: &[f64], mb: &[f64], sb: &[f64]) -> Result<f64> {
        log_overlap_in(self.d, self.delta, &mut self.scratch, [ma, sa, mb, sb])
    }

    /// [`Work::log_overlap`] of label `k` and `N(mb, sb)`, without copying `k`'s parts.
    pub fn label_log_overlap(&mut self, k: usize, mb: &[f64], sb: &[f64]) -> Result<f64> {
        let (d, dd) = (self.d, self.d * self.d);
        let (ma, sa) = (&self.m[k * d..(k + 1) * d], &self.s[k * dd..(k + 1) * dd]);
        log_overlap_in(d, self.delta, &mut self.scratch, [ma, sa, mb, sb])
    }

    /// The moment-preserving merge of labels `i` and `j`, not applied: weight, mean,
    /// covariance.
    pub fn merged(&self, i: usize, j: usize) -> (f64, Vec<f64>, Vec<f64>) {
        let d = self.d;
        let (mut mean, mut cov) = (vec![0.0; d], vec![0.0; d * d]);
        let part = |k: usize| RawComponent { weight: self.w[k], mean: self.mean(k), cov: self.cov(k) };
        merge_pair_raw(d, part(i), part(j), &mut mean, &mut cov);
        (self.w[i] + self.w[j], mean, cov)
    }

    /// `int N_a N_b` of labels `a` and `b`.
    pub fn overlap(&mut self, a: usize, b: usize) -> Result<f64> {
        let (d, dd) = (self.d, self.d * self.d);
        let (ma, sa) = (&self.m[a * d..(a + 1) * d], &self.s[a * dd..(a + 1) * dd]);
        let (mb, sb) = (&self.m[b * d..(b + 1) * d], &self.s[b * dd..(b + 1) * dd]);
        Ok(log_overlap_in(d, self.delta, &mut self.scratch, [ma, sa, mb, sb])?.exp())
    }

    /// The lower Cholesky factor of `s` for [`Work::label_mahalanobis`]; a singular `s`
    /// is factorised with `delta I` added (see [`Work::log_overlap`]).
    pub fn factor(&mut self, s: &[f64]) -> Result<Vec<f64>> {
        self.scratch.a[..self.d * self.d].copy_from_slice(s);
        self.factor_scratch()
    }

    /// [`Work::factor`] of label `k`'s covariance.
    pub fn label_factor(&mut self, k: usize) -> Result<Vec<f64>> {
        let dd = self.d * self.d;
        self.scratch.a[..dd].copy_from_slice(&self.s[k * dd..(k + 1) * dd]);
        self.factor_scratch()
    }

    /// The factor of the matrix in `scratch.a`.
    fn factor_scratch(&mut self) -> Result<Vec<f64>> {
        let d = self.d;
        let Scratch { a, l, .. } = &mut self.scratch;
        if !cholesky(a, d, l) {
            for k in 0..d {
                a[k * d + k] += self.delta;
            }
            if !cholesky(a, d, l) {
                return Err(GmmError::SingularCovariance {
                    what: "a component".into(),
                    operation: "a Mahalanobis distance",
                });
            }
        }
        Ok(l.clone())
    }

    /// `(mu_i - mu_j)^T S^-1 (mu_i - mu_j)` of labels `i`, `j`, `S = L L^T`.
    pub fn label_mahalanobis(&mut self, l: &[f64], i: usize, j: usize) -> f64 {
        let d = self.d;
        let (x, y) = (&self.m[i * d..(i + 1) * d], &self.m[j * d..(j + 1) * d]);
        mahalanobis_in(d, l, &mut self.scratch.v, x, y)
    }

    /// The survivors, in ascending label order, and the merges made.
    pub fn finish(self) -> Reduction {
        let labels = self.labels();
        let components =
            labels.iter().map(|&k| Gaussian::from_valid(self.mean(k).to_vec(), self.cov(k).to_vec())).collect();
        let weights = labels.iter().map(|&k| self.w[k]).collect();
        Reduction { weights, components, labels, merges: self.merges }
    }
}

/// The ridge of singular sums: [`COST_REGULARISATION`] of the largest diagonal entry
/// of any component's covariance and of the total covariance (the spread of the
/// means); zero only when every component is the same point mass.
fn ridge(d: usize, w: &[f64], m: &[f64], s: &[f64]) -> f64 {
    let n = w.len();
    let total = Some(w.iter().sum::<f64>()).filter(|t| *t > 0.0).unwrap_or(1.0);
    let mut largest = 0.0f64;
    for x in 0..d {
        let mean: f64 = (0..n).map(|k| w[k] * m[k * d + x]).sum::<f64>() / total;
        let mut var = 0.0;
        for k in 0..n {
            let sk = s[k * d * d + x * d + x];
            largest = largest.max(sk);
            var += w[k] * (sk + (m[k * d + x] - mean).powi(2));
        }
        largest = largest.max(var / total);
    }
    COST_REGULARISATION * largest
}

/// `ln N(m_a; m_b, S_a + S_b)` of `parts = [m_a, S_a, m_b, S_b]` (see
/// [`Work::log_overlap`]), in `scratch`.
fn log_overlap_in(d: usize, delta: f64, scratch: &mut Scratch, parts: [&[f64]; 4]) -> Result<f64> {
    let Scratch { a, l, v, .. } = scratch;
    let [ma, sa, mb, sb] = parts;
    for k in 0..d * d {
        a[k] = sa[k] + sb[k];
    }
    if !cholesky(a, d, l) {
        for k in 0..d {
            a[k * d + k] += delta;
        }
        if !cholesky(a, d, l) {
            return Err(GmmError::SingularCovariance {
                what: "a pair of components".into(),
                operation: "the overlap int N_i N_j (S_i + S_j is singular)",
            });
        }
    }
    for k in 0..d {
        v[k] = ma[k] - mb[k];
    }
    solve_lower_in_place(l, d, v);
    let q: f64 = v.iter().map(|x| x * x).sum();
    Ok(-0.5 * (d as f64 * (2.0 * std::f64::consts::PI).ln() + log_det_from_cholesky(l, d) + q))
}

/// `(x - y)^T (L L^T)^-1 (x - y)` = `|L^-1 (x - y)|^2`, in `v`.
fn mahalanobis_in(d: usize, l: &[f64], v: &mut [f64], x: &[f64], y: &[f64]) -> f64 {
    for k in 0..d {
        v[k] = x[k] - y[k];
    }
    solve_lower_in_place(l, d, v);
    v.iter().map(|x| x * x).sum()
}
