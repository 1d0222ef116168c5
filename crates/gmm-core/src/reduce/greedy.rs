//! Runnalls' greedy reduction: merge the cheapest pair until the target count is
//! reached, with the pair costs cached ([`Reducer`]).

use super::columns::Columns;
use super::cost::{Row, RowSource, WeightedPair, cost_row, merge_weighted, strides};
use super::options::{Merge, ReduceOptions, Reduction, flatten};
use super::range::CommonRange;
use super::table::CostTable;
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg::packed_len;
use crate::merge::{RawComponent, merge_pair_raw};

/// The relative width of the tie window: costs within `RUNNALLS_TIE W (1 + max |ln det S_k|)`
/// of the least count as equal (see [`Reducer`]'s "Tie-break"). Rounding moves a cost
/// by about `1e-16` of that scale, so `1e-12` leaves a margin of thousands of ulps, and
/// a merge chosen inside the window costs at most `1e-12` of the scale more than the
/// least. (A wider `1e-10` also absorbs the rounding, but takes more genuinely
/// different pairs by index: it moved the paper prediction by NISE 1.3e-11 where this
/// moves it by 2.3e-15.)
pub const RUNNALLS_TIE: f64 = 1e-12;

/// The tie window of components of `weights` and own terms `own` (`w ln det S` in the
/// cost space); 0 when the scale is not finite (a window that would swallow every cost).
fn tie_window(weights: &[f64], own: &[f64]) -> f64 {
    let total: f64 = weights.iter().sum();
    let log_dets = weights.iter().zip(own).filter(|(w, _)| **w > 0.0).map(|(w, e)| e / w);
    let largest = log_dets.filter(|l| l.is_finite()).fold(0.0f64, |m, l| m.max(l.abs()));
    let tie = RUNNALLS_TIE * total * (1.0 + largest);
    if tie.is_finite() { tie } else { 0.0 }
}

/// Greedy Runnalls reduction of weighted components (any positive total weight); the
/// method, its tie-break and its handling of singular covariances: [`Reducer`].
pub fn reduce(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Reduction> {
    let (mut w, mut means, mut covs) = flatten(weights, components, options)?;
    let mut reducer = Reducer::new(components[0].dim());
    reducer.reduce_flat(&mut w, &mut means, &mut covs, options)?;
    Ok(reducer.finish(w, &means, &covs))
}

/// Runnalls' greedy Kullback–Leibler-bound reduction, as a reusable workspace: after
/// the first use at a given size it allocates nothing, so a prediction loop can reduce
/// every step without touching the heap. [`reduce()`](crate::reduce()) and
/// [`Mixture::reduce`](crate::Mixture::reduce) run it on [`Gaussian`]s.
///
/// Runnalls (2007) bounds the KL divergence caused by merging components `i` and `j`
/// (moment-preserving, see [`merge_pair`](crate::merge_pair)) by
///
/// `B(i, j) = 1/2 [ (wi + wj) ln det S_ij - wi ln det S_i - wj ln det S_j ]`
///
/// (eq. 18 of the paper, with the factor 1/2 kept). The greedy reduction repeatedly
/// merges the pair of least cost until the target count is reached.
///
/// # Cost of the implementation
/// Pair costs are cached in a table and each row keeps its best partner; after a merge
/// only the merged component's costs are recomputed. A row whose best partner was
/// merged away, or became dearer, keeps its old best cost as a lower bound and is
/// rescanned only if that bound is ever the cheapest in the table. A reduction of `n`
/// to `m` components thus costs `O(n^2)` cost evaluations for the initial table plus
/// `O(n)` per merge. A merge that leaves the surviving component unchanged to the bit
/// in the cost space (one of negligible weight absorbed: a propagated mixture holds
/// many, an input component the pilot model no longer expects times every state
/// component) recomputes nothing: the row would be the same bits.
///
/// A cost is one `r x r` merge and `ln det`. The costs of one component against all
/// others are computed eight at a time, side by side (one component broadcast, the
/// others read from a lane-blocked copy), with the components' weighted covariances
/// `w (S + delta I)` (a merged entry is one addition and one fused multiply-add), a
/// square-root-free `L D L^T` factorisation with fused multiply-adds, and one `ln` of
/// the product of the pivots, all in vector registers (AVX2 and FMA where the CPU has
/// them). See `docs/decisions.md` ("Runnalls' cost kernel") for what this buys.
///
/// # Tie-break
/// The pair with the smallest cost is merged; costs within [`RUNNALLS_TIE`] times the scale of
/// the cost's terms (`W (1 + max |ln det S_k|)`, `W` the total weight) of the least
/// count as equal, and among them the pair `(i, j)`, `i < j`, with the smallest `i`,
/// then the smallest `j`, is merged. A cost is a difference of such terms, so its last
/// bits are rounding: mixtures with mirror-image or repeated structure (a propagated
/// mixture holds many) have pairs whose costs are equal in exact arithmetic, and
/// without the window rounding would choose among them. Indices are *labels*: input
/// positions, the merged component keeping the smaller label. The survivors are
/// returned in ascending label order.
///
/// # Singular covariances
/// A state known exactly and pushed through `x' = A x + B u` has singular covariances
/// for several steps (rank 2, 4, 5 for the paper's multi-rotor), so `ln det S = -inf`
/// and the textbook cost is `NaN`. The costs are therefore evaluated in the *common
/// range* of the components: the span of the mixture's total covariance, which
/// contains every component's covariance range and every difference of means. When
/// that covariance is numerically singular, the components are projected onto the
/// eigenvectors whose eigenvalues exceed `1e-12` of the largest, and the cost uses the
/// log pseudo-determinant there. This is exact for propagated point masses (the
/// mixture lives on an affine subspace, and KL divergences are those on the subspace).
/// Components that are still singular inside that range (a point mass among spread
/// components) would make the cost infinite or `NaN`, so every `ln det` in the cost is
/// taken of `S + delta I` with `delta = 1e-12 x` the largest diagonal entry of the
/// projected total covariance: a relative perturbation of the cost of order `1e-12`
/// for well-conditioned components, and a large finite cost for merging a point mass
/// into a spread component. The merges themselves are always exact and in the full space.
///
/// # Memory
/// Two `n x n` tables of `f64` (the pair costs and their merged `ln det`s),
/// 18 KB each for `n = 48`, 144 MB together for `n = 3000`.
#[derive(Debug, Clone)]
pub struct Reducer {
    pub(super) d: usize,
    /// The cost space (common range and regularisation) of the current reduction.
    pub(super) range: CommonRange,
    /// Cost-space means (`n x ms`) and packed weighted covariances `w (S + delta I)`
    /// (`n x cs`), by label, at the strides of [`strides`].
    pub(super) cmeans: Vec<f64>,
    pub(super) ccovs: Vec<f64>,
    /// The same components by position, laid out for the lane kernel.
    columns: Columns,
    /// Each label's own term `w ln det(S + delta I)` in the cost space.
    pub(super) own: Vec<f64>,
    /// Whether some component's weight was below half an ulp of the heaviest's when
    /// the reduction began: only then do the rows look for lane groups that leave
    /// their component unchanged (a shortcut to the same bits; a reduction where it
    /// becomes possible only later computes those costs).
    negligible: bool,
    pub(super) table: CostTable,
    /// The tie window of the current reduction (see "Tie-break").
    pub(super) tie: f64,
    merges: Vec<Merge>,
    /// One row of results by position, and the merged `ln det`s behind its costs (see
    /// [`cost_row`]).
    row: Vec<f64>,
    row_log_dets: Vec<f64>,
    scratch_p: Vec<f64>,
    scratch_m: Vec<f64>,
    pub(super) scratch_c: Vec<f64>,
    /// The merged component's [`Reducer::cost_space_values`] before its merge.
    before_merge: Vec<f64>,
    /// How many merges of the last reduction left their component's costs unchanged.
    pub(super) absorbed: usize,
}

impl Reducer {
    /// A workspace for components of dimension `d`.
    pub fn new(d: usize) -> Self {
        Reducer {
            d,
            range: CommonRange::new(d),
            cmeans: Vec::new(),
            ccovs: Vec::new(),
            columns: Columns::default(),
            own: Vec::new(),
            negligible: false,
            table: CostTable::default(),
            tie: 0.0,
            merges: Vec::new(),
            row: Vec::new(),
            row_log_dets: Vec::new(),
            scratch_p: vec![0.0; packed_len(d)],
            scratch_m: vec![0.0; d],
            scratch_c: vec![0.0; d * d],
            before_merge: Vec::new(),
            absorbed: 0,
        }
    }

    /// The merges made by the last call of [`Reducer::reduce_flat`].
    pub fn merges(&self) -> &[Merge] {
        &self.merges
    }

    /// Reduces components stored flat, in place: `weights` (n), `means` (n x d),
    /// `covs` (n x d x d, row-major). On return the vectors hold the survivors in
    /// ascending label order. The caller guarantees valid input (finite, symmetric,
    /// semi-definite, weights `>= 0` with positive total).
    pub fn reduce_flat(
        &mut self,
        weights: &mut Vec<f64>,
        means: &mut Vec<f64>,
        covs: &mut Vec<f64>,
        options: &ReduceOptions,
    ) -> Result<()> {
        options.validate()?;
        let (d, n) = (self.d, weights.len());
        if means.len() != n * d {
            return Err(GmmError::DimensionMismatch {
                what: "flat means (one mean per weight)".into(),
                expected: n * d,
                found: means.len(),
            });
        }
        if covs.len() != n * d * d {
            return Err(GmmError::DimensionMismatch {
                what: "flat covariances (one d x d matrix per weight)".into(),
                expected: n * d * d,
                found: covs.len(),
            });
        }
        self.merges.clear();
        self.absorbed = 0;
        if n <= options.max_components {
            return Ok(());
        }
        self.prepare(weights, means, covs);
        self.fill_cost_table();
        while self.table.active_count > options.max_components {
            let Some((i, j, cost, log_det)) = self.table.cheapest_within(self.tie) else { break };
            if options.threshold.is_some_and(|t| cost > t) {
                break;
            }
            if self.apply_merge(weights, means, covs, Merge { i, j, cost }, log_det) {
                self.update_after_merge(i, j);
            } else {
                self.table.absorbed(j);
                self.absorbed += 1;
            }
        }
        self.compact(weights, means, covs);
        Ok(())
    }

    /// Sets up the cost space (common range, regularisation), the columns and the
    /// cached `ln det`s.
    pub(super) fn prepare(&mut self, weights: &[f64], means: &[f64], covs: &[f64]) {
        let (d, n) = (self.d, weights.len());
        self.range.choose(weights, means, covs);
        let (r, pr, (ms, cs)) = (self.range.r, packed_len(self.range.r), strides(self.range.r));
        self.cmeans.resize(n * ms, 0.0);
        self.ccovs.resize(n * cs, 0.0);
        for k in 0..n {
            let (m, s) = (&means[k * d..(k + 1) * d], &covs[k * d * d..(k + 1) * d * d]);
            let cm = &mut self.cmeans[k * ms..k * ms + r];
            let cc = &mut self.ccovs[k * cs..k * cs + pr];
            self.range.project(m, s, cm, cc);
        }
        // Weighted: `W = w (S + delta I)` (see `cost_row`, "Arithmetic").
        let delta = self.range.delta;
        for k in 0..n {
            let cc = &mut self.ccovs[k * cs..k * cs + pr];
            for x in 0..r {
                cc[packed_len(x + 1) - 1] += delta;
            }
            for v in cc {
                *v *= weights[k];
            }
        }
        self.columns.reset(n, r + pr);
        for k in 0..n {
            self.columns.put(k, weights[k], &self.cmeans[k * ms..k * ms + r], &self.ccovs[k * cs..k * cs + pr]);
        }
        // Each component's own term through the kernel's own factorisation, so that a
        // cost compares like with like (twins merge at a cost of exactly zero).
        self.row(0, 0, Row::OwnLogDets);
        self.own.clear();
        self.own.extend_from_slice(&self.row[..n]);
        let heaviest = weights.iter().fold(0.0f64, |m, &w| m.max(w));
        self.negligible = weights.iter().any(|&w| w + heaviest == heaviest);
        self.columns.own[..n].copy_from_slice(&self.row[..n]);
        self.columns.log_dets[..n].copy_from_slice(&self.row_log_dets[..n]);
        self.tie = tie_window(weights, &self.own);
        self.table.activate(n);
        self.merges.clear();
    }

    /// [`cost_row`] of label `c` from position `from` into the row buffers.
    fn row(&mut self, c: usize, from: usize, mode: Row) {
        if self.row.len() < self.columns.stride {
            self.row.resize(self.columns.stride, 0.0);
            self.row_log_dets.resize(self.columns.stride, 0.0);
        }
        let src = RowSource {
            r: self.range.r,
            strides: strides(self.range.r),
            cmeans: &self.cmeans,
            ccovs: &self.ccovs,
            own: &self.own,
            columns: &self.columns,
            unchanged_groups: self.negligible,
        };
        cost_row(&src, c, from, mode, &mut self.row, &mut self.row_log_dets, &mut self.scratch_c);
    }

    fn fill_cost_table(&mut self) {
        let n = self.table.active.len();
        self.table.reserve_costs();
        // Row `c` against every position (positions are labels before any merge); the
        // pairs `(c, k)`, `k > c`, are the table's row `c`.
        for c in 0..n - 1 {
            self.row(c, (c + 1) / super::lanes::LANES * super::lanes::LANES, Row::Costs);
            self.table.set_row(c, &self.row[c + 1..n], &self.row_log_dets[c + 1..n]);
        }
        self.table.rescan_all();
    }

    /// Makes `merge` (`j` into `i`) in the full space and the cost space and records it.
    /// `log_det` is the merged `ln det` the merge's cost was computed with. Returns
    /// whether `i` changed in the cost space: a component of negligible weight (a
    /// propagated mixture holds many, `1e-36` of the total and less) is absorbed
    /// without changing a bit of its partner's weight, mean, covariance and own term,
    /// and then every cost of `i` is what it was.
    pub(super) fn apply_merge(
        &mut self,
        weights: &mut [f64],
        means: &mut [f64],
        covs: &mut [f64],
        merge: Merge,
        log_det: f64,
    ) -> bool {
        let (d, Merge { i, j, .. }) = (self.d, merge);
        let (wi, wj) = (weights[i], weights[j]);
        {
            let part = |k: usize| RawComponent {
                weight: weights[k],
                mean: &means[k * d..(k + 1) * d],
                cov: &covs[k * d * d..(k + 1) * d * d],
            };
            merge_pair_raw(d, part(i), part(j), &mut self.scratch_m, &mut self.scratch_c);
        }
        // Unchanged needs the weight unchanged first (`wj` below half an ulp of `wi`).
        let may_absorb = wi + wj == wi;
        let mut before = std::mem::take(&mut self.before_merge);
        before.clear();
        if may_absorb {
            before.extend(self.cost_space_values(i, wi));
        }
        means[i * d..(i + 1) * d].copy_from_slice(&self.scratch_m);
        covs[i * d * d..(i + 1) * d * d].copy_from_slice(&self.scratch_c);
        self.merge_cost_space(wi, wj, i, j, log_det);
        weights[i] = wi + wj;
        weights[j] = 0.0;
        let (r, pr, (ms, cs)) = (self.range.r, packed_len(self.range.r), strides(self.range.r));
        self.columns.put(i, weights[i], &self.cmeans[i * ms..i * ms + r], &self.ccovs[i * cs..i * cs + pr]);
        let pi = self.columns.pos[i];
        self.columns.own[pi] = self.own[i];
        self.columns.log_dets[pi] = log_det;
        self.columns.remove(j);
        self.table.remove(j);
        self.merges.push(merge);
        let same =
            may_absorb && self.cost_space_values(i, weights[i]).zip(&before).all(|(a, b)| a.to_bits() == b.to_bits());
        self.before_merge = before;
        !same
    }

    /// Label `i`'s weight `w`, own term, cost-space mean and packed weighted
    /// covariance, in that order: what its costs are computed from.
    fn cost_space_values(&self, i: usize, w: f64) -> impl Iterator<Item = f64> + '_ {
        let (r, pr, (ms, cs)) = (self.range.r, packed_len(self.range.r), strides(self.range.r));
        let (mean, cov) = (&self.cmeans[i * ms..i * ms + r], &self.ccovs[i * cs..i * cs + pr]);
        [w, self.own[i]].into_iter().chain(mean.iter().copied()).chain(cov.iter().copied())
    }

    /// The cost-space merge, with the arithmetic of the cost kernel; the merged
    /// component's own term uses exactly the `ln det` its cost used.
    fn merge_cost_space(&mut self, wi: f64, wj: f64, i: usize, j: usize, log_det: f64) {
        let (r, pr, (ms, cs)) = (self.range.r, packed_len(self.range.r), strides(self.range.r));
        let w = wi + wj;
        {
            let (mi, mj) = (&self.cmeans[i * ms..(i + 1) * ms], &self.cmeans[j * ms..(j + 1) * ms]);
            let (si, sj) = (&self.ccovs[i * cs..(i + 1) * cs], &self.ccovs[j * cs..(j + 1) * cs]);
            merge_weighted(WeightedPair { r, wi, wj, mi, mj, si, sj }, &mut self.scratch_p[..pr]);
        }
        self.ccovs[i * cs..i * cs + pr].copy_from_slice(&self.scratch_p[..pr]);
        let (a, b) = (wi / w, wj / w);
        for x in 0..r {
            self.cmeans[i * ms + x] = a * self.cmeans[i * ms + x] + b * self.cmeans[j * ms + x];
        }
        self.own[i] = w * log_det;
    }

    /// Recomputes the merged component's costs (one row over the active positions) and
    /// repairs the best-partner cache.
    fn update_after_merge(&mut self, i: usize, j: usize) {
        self.row(i, 0, Row::Costs);
        let len = self.columns.len;
        self.table.merged(i, j, &self.columns.label[..len], &self.row[..len], &self.row_log_dets[..len]);
    }

    /// Moves the survivors to the front, keeping label order.
    fn compact(&mut self, weights: &mut Vec<f64>, means: &mut Vec<f64>, covs: &mut Vec<f64>) {
        let d = self.d;
        let mut out = 0;
        for k in 0..self.table.active.len() {
            if self.table.active[k] {
                if out != k {
                    weights[out] = weights[k];
                    means.copy_within(k * d..(k + 1) * d, out * d);
                    covs.copy_within(k * d * d..(k + 1) * d * d, out * d * d);
                }
                out += 1;
            }
        }
        weights.truncate(out);
        means.truncate(out * d);
        covs.truncate(out * d * d);
    }

    /// Packages the survivors (used by the `Gaussian`-level entry points).
    pub(super) fn finish(&mut self, mut w: Vec<f64>, means: &[f64], covs: &[f64]) -> Reduction {
        let d = self.d;
        let active = &self.table.active;
        let labels: Vec<usize> =
            if active.is_empty() { (0..w.len()).collect() } else { (0..active.len()).filter(|&k| active[k]).collect() };
        let compacted = w.len() == labels.len();
        let components = labels
            .iter()
            .enumerate()
            .map(|(pos, &k)| {
                let src = if compacted { pos } else { k };
                Gaussian::from_valid(
                    means[src * d..(src + 1) * d].to_vec(),
                    covs[src * d * d..(src + 1) * d * d].to_vec(),
                )
            })
            .collect();
        if !compacted {
            w = labels.iter().map(|&k| w[k]).collect();
        }
        Reduction { weights: w, components, labels, merges: std::mem::take(&mut self.merges) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mirror-symmetric mixture in 3-D (`n` random components and their mirror
    /// images), turned by a rotation so that the mirror is no coordinate plane, and
    /// moved by `shift`: every cost is the same in exact arithmetic whatever the shift,
    /// and a mirror pair's cost is its image's.
    fn mirrored(seed: u64, n: usize, shift: [f64; 3]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (c, s) = (0.8f64, 0.6f64);
        let rot = [[c, -s, 0.0], [s * c, c * c, -s], [s * s, s * c, c]];
        let (mut w, mut means, mut covs) = (Vec::new(), Vec::new(), Vec::new());
        let base: Vec<([f64; 3], [[f64; 3]; 3], f64)> = (0..n)
            .map(|_| {
                let m = [next() * 2.0, next(), next()];
                let g: [[f64; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| next()));
                let cov = std::array::from_fn(|a| {
                    std::array::from_fn(|b| {
                        (0..3).map(|k| g[a][k] * g[b][k]).sum::<f64>() + if a == b { 0.05 } else { 0.0 }
                    })
                });
                (m, cov, 0.5 + next().abs())
            })
            .collect();
        for flip in [1.0, -1.0] {
            for (m, cov, wk) in &base {
                let f = [flip, 1.0, 1.0];
                let m: [f64; 3] = std::array::from_fn(|a| f[a] * m[a]);
                let cov: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|b| f[a] * f[b] * cov[a][b]));
                for a in 0..3 {
                    means.push((0..3).map(|k| rot[a][k] * m[k]).sum::<f64>() + shift[a]);
                }
                for a in 0..3 {
                    for b in 0..3 {
                        let v: f64 = (0..3)
                            .flat_map(|k| (0..3).map(move |l| (k, l)))
                            .map(|(k, l)| rot[a][k] * cov[k][l] * rot[b][l])
                            .sum();
                        covs.push(v);
                    }
                }
                w.push(*wk);
            }
        }
        (w, means, covs)
    }

    /// Moving a mixture changes no cost in exact arithmetic, only the rounding of the
    /// cost space: with the tie window the merges are the same. (Without it, rounding
    /// chooses among a mirror pair and its image: with `RUNNALLS_TIE = 0` this fails.)
    #[test]
    fn a_moved_mirror_symmetric_mixture_merges_the_same_pairs() {
        let mut differ = 0;
        for seed in 0..60 {
            let merges = |shift| {
                let (mut w, mut m, mut c) = mirrored(seed, 9, shift);
                let mut r = Reducer::new(3);
                r.reduce_flat(&mut w, &mut m, &mut c, &ReduceOptions::new(5)).unwrap();
                r.merges().iter().map(|g| (g.i, g.j)).collect::<Vec<_>>()
            };
            let here = merges([0.0; 3]);
            for shift in [[0.37, -1.1, 2.3], [-3.0e3, 1.7e2, 0.25]] {
                differ += usize::from(merges(shift) != here);
            }
        }
        assert_eq!(differ, 0, "{differ} of 120 moved reductions merged other pairs");
    }

    #[test]
    fn reduce_flat_names_the_buffer_of_the_wrong_length() {
        let mut r = Reducer::new(2);
        let opts = ReduceOptions::new(1);
        let e = r.reduce_flat(&mut vec![0.5, 0.5], &mut vec![0.0; 3], &mut vec![1.0; 8], &opts).unwrap_err();
        assert!(matches!(e, GmmError::DimensionMismatch { expected: 4, found: 3, .. }), "{e:?}");
        assert_eq!(e.to_string(), "dimension mismatch in flat means (one mean per weight): expected 4, found 3");
        // Means right, covariances short: the covariances' own sizes, not the means'.
        let e = r.reduce_flat(&mut vec![0.5, 0.5], &mut vec![0.0; 4], &mut vec![1.0; 7], &opts).unwrap_err();
        assert!(matches!(e, GmmError::DimensionMismatch { expected: 8, found: 7, .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "dimension mismatch in flat covariances (one d x d matrix per weight): expected 8, found 7"
        );
        let e = r.reduce_flat(&mut vec![1.0], &mut vec![0.0; 2], &mut vec![1.0; 4], &ReduceOptions::new(0));
        assert!(matches!(e, Err(GmmError::InvalidArgument(m)) if m == "max_components must be at least 1"));
    }
}
