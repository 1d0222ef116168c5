//! Brute force: every partition of the `n` input components into at most
//! `max_components` clusters, each cluster merged moment-preservingly, and the one of
//! least ISE against the input kept (ties: the first in the enumeration, which lists
//! partitions as restricted growth strings in lexicographic order). It is the optimum
//! that every partition-merging method (Runnalls, West, Salmond, Williams, MIN-ISE,
//! GMRC) approximates, hence a bound on their ISE.
//!
//! Each subset's merge and its overlap with the input are computed once (`2^n`
//! subsets); a partition then costs the overlaps between its clusters. The number of
//! partitions grows as the Bell numbers (4,213,597 for `n = 12`), so `n` is limited to
//! [`BRUTE_FORCE_MAX`].

use super::options::{Merge, ReduceOptions, Reduction};
use super::partition::merge_clusters;
use super::work::Work;
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::merge::{RawComponent, merge_pair_raw};

/// The largest number of components [`Method::BruteForce`](crate::Method::BruteForce) reduces.
pub const BRUTE_FORCE_MAX: usize = 12;

pub(super) fn reduce(mut work: Work, options: &ReduceOptions) -> Result<Reduction> {
    let (n, k) = (work.len(), options.max_components);
    if n <= k {
        return Ok(work.finish());
    }
    if n > BRUTE_FORCE_MAX {
        return Err(GmmError::TooManyComponents { method: "brute-force", found: n, max: BRUTE_FORCE_MAX });
    }
    let weights = work.w.clone();
    let components: Vec<Gaussian> =
        (0..n).map(|i| Gaussian::from_valid(work.mean(i).to_vec(), work.cov(i).to_vec())).collect();
    let subsets = Subsets::new(&mut work)?;
    let mut search =
        Search { subsets: &subsets, work: &mut work, k, blocks: Vec::new(), best: (f64::INFINITY, Vec::new()) };
    search.extend(0)?;
    let (value, best) = search.best;
    let ise = (subsets.jff + value).max(0.0);
    let mut clusters: Vec<Vec<usize>> =
        best.iter().map(|&mask| (0..n).filter(|&i| mask >> i & 1 == 1).collect()).collect();
    clusters.sort_by_key(|m| m[0]);
    let mut r = merge_clusters(&weights, &components, &clusters, |_| ise);
    r.merges.sort_by_key(|m: &Merge| (m.i, m.j));
    Ok(r)
}

/// Every non-empty subset's merged component (weight, mean, covariance), its overlap
/// with the input `a_S = int f g_S` and with itself, by bit mask.
struct Subsets {
    d: usize,
    w: Vec<f64>,
    m: Vec<f64>,
    s: Vec<f64>,
    a: Vec<f64>,
    own: Vec<f64>,
    /// `int f^2`.
    jff: f64,
}

impl Subsets {
    fn new(work: &mut Work) -> Result<Self> {
        let (d, n) = (work.d, work.len());
        let count = 1usize << n;
        let mut sub = Subsets {
            d,
            w: vec![0.0; count],
            m: vec![0.0; count * d],
            s: vec![0.0; count * d * d],
            a: vec![0.0; count],
            own: vec![0.0; count],
            jff: 0.0,
        };
        for mask in 1..count {
            let low = mask.trailing_zeros() as usize;
            let rest = mask & (mask - 1);
            if rest == 0 {
                sub.w[mask] = work.w[low];
                sub.m[mask * d..(mask + 1) * d].copy_from_slice(work.mean(low));
                sub.s[mask * d * d..(mask + 1) * d * d].copy_from_slice(work.cov(low));
            } else {
                // A subset is its lowest member merged into the rest: pairwise merges
                // preserve the moments, so the order does not matter (up to rounding).
                let (mut mean, mut cov) = (vec![0.0; d], vec![0.0; d * d]);
                let rest_part = RawComponent { weight: sub.w[rest], mean: sub.mean(rest), cov: sub.cov(rest) };
                let low_part = RawComponent { weight: work.w[low], mean: work.mean(low), cov: work.cov(low) };
                merge_pair_raw(d, rest_part, low_part, &mut mean, &mut cov);
                sub.w[mask] = sub.w[rest] + work.w[low];
                sub.m[mask * d..(mask + 1) * d].copy_from_slice(&mean);
                sub.s[mask * d * d..(mask + 1) * d * d].copy_from_slice(&cov);
            }
        }
        for mask in 1..count {
            let (mm, sm) = (sub.mean(mask).to_vec(), sub.cov(mask).to_vec());
            sub.own[mask] = work.log_overlap(&mm, &sm, &mm, &sm)?.exp();
            let mut a = 0.0;
            for i in 0..n {
                let (mi, si) = (work.mean(i).to_vec(), work.cov(i).to_vec());
                a += work.w[i] * work.log_overlap(&mi, &si, &mm, &sm)?.exp();
            }
            sub.a[mask] = a;
        }
        for i in 0..n {
            sub.jff += work.w[i] * sub.a[1 << i];
        }
        Ok(sub)
    }

    fn mean(&self, mask: usize) -> &[f64] {
        &self.m[mask * self.d..(mask + 1) * self.d]
    }

    fn cov(&self, mask: usize) -> &[f64] {
        &self.s[mask * self.d * self.d..(mask + 1) * self.d * self.d]
    }
}

/// The depth-first enumeration of partitions into at most `k` blocks.
struct Search<'a> {
    subsets: &'a Subsets,
    work: &'a mut Work,
    k: usize,
    blocks: Vec<usize>,
    /// The least `ISE - int f^2` found and its blocks.
    best: (f64, Vec<usize>),
}

impl Search<'_> {
    /// Places element `e` (and, recursively, the later ones).
    fn extend(&mut self, e: usize) -> Result<()> {
        if e == self.work.len() {
            let v = self.value()?;
            if v < self.best.0 {
                self.best = (v, self.blocks.clone());
            }
            return Ok(());
        }
        for b in 0..self.blocks.len() {
            self.blocks[b] |= 1 << e;
            self.extend(e + 1)?;
            self.blocks[b] &= !(1 << e);
        }
        if self.blocks.len() < self.k {
            self.blocks.push(1 << e);
            self.extend(e + 1)?;
            self.blocks.pop();
        }
        Ok(())
    }

    /// `ISE - int f^2 = sum_b W_b^2 J_bb - 2 sum_b W_b a_b + 2 sum_{b < c} W_b W_c J_bc`.
    fn value(&mut self) -> Result<f64> {
        let s = self.subsets;
        let mut v = 0.0;
        for (p, &b) in self.blocks.iter().enumerate() {
            v += s.w[b] * (s.w[b] * s.own[b] - 2.0 * s.a[b]);
            for &c in &self.blocks[p + 1..] {
                let j = self.work.log_overlap(s.mean(b), s.cov(b), s.mean(c), s.cov(c))?.exp();
                v += 2.0 * s.w[b] * s.w[c] * j;
            }
        }
        Ok(v)
    }
}
