//! Runnalls' greedy Kullback–Leibler-bound mixture reduction.
//!
//! Runnalls (2007) bounds the KL divergence caused by merging components `i` and `j`
//! (moment-preserving, see [`crate::merge`]) by
//!
//! `B(i, j) = 1/2 [ (wi + wj) ln det S_ij - wi ln det S_i - wj ln det S_j ]`
//!
//! (eq. 18 of the paper, with the factor 1/2 kept). The greedy reduction repeatedly
//! merges the pair of least cost until the target count is reached.
//!
//! # Cost of the implementation
//! Pair costs are cached in a packed triangle and each row keeps its best partner;
//! after a merge only the merged component's costs are recomputed (and the rows whose
//! best partner was one of the merged pair are rescanned). `ln det` of every component
//! is cached. A reduction of `n` to `m` components thus costs `O(n^2)` cost evaluations
//! for the initial table plus `O(n)` per merge, each a `d x d` Cholesky.
//!
//! # Tie-break
//! The pair with the smallest cost is merged; among exactly equal costs, the pair
//! `(i, j)`, `i < j`, with the smallest `i`, then the smallest `j`. Indices are
//! *labels*: input positions, the merged component keeping the smaller label. The
//! survivors are returned in ascending label order.
//!
//! # Singular covariances
//! A state known exactly and pushed through `x' = A x + B u` has singular covariances
//! for several steps (rank 2, 4, 5 for the paper's multi-rotor), so `ln det S = -inf`
//! and the textbook cost is `NaN`. The costs are therefore evaluated in the *common
//! range* of the components: the span of the mixture's total covariance, which
//! contains every component's covariance range and every difference of means. When
//! that covariance is numerically singular, the components are projected onto the
//! eigenvectors whose eigenvalues exceed `1e-12` of the largest, and the cost uses the
//! log pseudo-determinant there. This is exact for propagated point masses (the
//! mixture lives on an affine subspace, and KL divergences are those on the subspace).
//! Components that are still singular inside that range (a point mass among spread
//! components) would make the cost infinite or `NaN`, so every `ln det` in the cost is
//! taken of `S + delta I` with `delta = 1e-12 x` the largest diagonal entry of the
//! projected total covariance: a relative perturbation of the cost of order `1e-12`
//! for well-conditioned components, and a large finite cost for merging a point mass
//! into a spread component. The merges themselves are always exact and in the full space.

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg::{self, packed_index, packed_len};
use crate::merge::merge_pair_raw;
use crate::mixture::{Mixture, check_components};

/// Eigenvalues below this fraction of the largest are the null space (see module docs).
pub const RANGE_RTOL: f64 = 1e-12;
/// `delta = COST_REGULARISATION x` the largest diagonal entry of the projected total covariance.
pub const COST_REGULARISATION: f64 = 1e-12;

/// Options of a reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReduceOptions {
    /// Reduce to at most this many components (at least 1).
    pub max_components: usize,
    /// Optional early stop: merging ends as soon as the cheapest merge would cost more
    /// than this, even if more than `max_components` components remain.
    pub threshold: Option<f64>,
}

impl ReduceOptions {
    /// Reduce to `max_components`, no threshold.
    pub fn new(max_components: usize) -> Self {
        ReduceOptions { max_components, threshold: None }
    }

    /// Also stop as soon as the cheapest merge would cost more than `threshold`
    /// (the result may then keep more than `max_components` components).
    pub fn with_threshold(mut self, threshold: f64) -> Self {
        self.threshold = Some(threshold);
        self
    }

    fn validate(&self) -> Result<()> {
        if self.max_components == 0 {
            return Err(GmmError::InvalidArgument("max_components must be at least 1".into()));
        }
        if let Some(t) = self.threshold
            && t.is_nan()
        {
            return Err(GmmError::InvalidArgument("threshold is NaN".into()));
        }
        Ok(())
    }
}

/// One merge of a reduction: labels `i < j` merged into `i` at `cost`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Merge {
    /// The surviving label.
    pub i: usize,
    /// The label merged away.
    pub j: usize,
    /// Runnalls' cost `B(i, j)` of this merge (as evaluated, see the module docs).
    pub cost: f64,
}

/// The result of a reduction.
#[derive(Debug, Clone, PartialEq)]
pub struct Reduction {
    /// Weights of the survivors (same total as the input).
    pub weights: Vec<f64>,
    /// The survivors, in ascending label order.
    pub components: Vec<Gaussian>,
    /// The label (input position) of each survivor.
    pub labels: Vec<usize>,
    /// The merges in the order made.
    pub merges: Vec<Merge>,
}

impl Reduction {
    /// The survivors as a mixture (weights are kept as they are: an input mixture's
    /// weights summed to 1 and merging preserves the total).
    pub fn into_mixture(self) -> Mixture {
        Mixture::from_valid(self.weights, self.components)
    }
}

/// Runnalls' cost `B(i, j)` of merging two positive-definite components, exactly as
/// defined (no projection, no regularisation). Weights may be unnormalised.
pub fn runnalls_cost(wi: f64, gi: &Gaussian, wj: f64, gj: &Gaussian) -> Result<f64> {
    let (w, merged) = crate::merge::merge_pair(wi, gi, wj, gj)?;
    let lij = merged.log_det()?;
    Ok(0.5 * (w * lij - wi * gi.log_det()? - wj * gj.log_det()?))
}

/// Validated weighted components in the reducer's flat form: weights, means, covariances.
type Flat = (Vec<f64>, Vec<f64>, Vec<f64>);

fn flatten(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Flat> {
    check_components(weights, components)?;
    options.validate()?;
    let means = components.iter().flat_map(|g| g.mean().iter().copied()).collect();
    let covs = components.iter().flat_map(|g| g.covariance().iter().copied()).collect();
    Ok((weights.to_vec(), means, covs))
}

/// Greedy Runnalls reduction of weighted components (any positive total weight).
pub fn reduce(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Reduction> {
    let (mut w, mut means, mut covs) = flatten(weights, components, options)?;
    let mut reducer = Reducer::new(components[0].dim());
    reducer.reduce_flat(&mut w, &mut means, &mut covs, options)?;
    Ok(reducer.finish(w, &means, &covs))
}

/// Reference reduction that recomputes every pair cost before every merge: `O(n^3)`
/// cost evaluations. Same costs, same tie-break, no cache; for testing [`reduce`].
pub fn reduce_reference(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Reduction> {
    let (mut w, mut means, mut covs) = flatten(weights, components, options)?;
    let mut r = Reducer::new(components[0].dim());
    let n = w.len();
    r.prepare(&w, &means, &covs);
    while r.active_count > options.max_components {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..n {
            for j in i + 1..n {
                if r.active[i] && r.active[j] {
                    let c = r.pair_cost(&w, i, j);
                    if best.is_none_or(|(bc, _, _)| c < bc) {
                        best = Some((c, i, j));
                    }
                }
            }
        }
        let Some((cost, i, j)) = best else { break };
        if options.threshold.is_some_and(|t| cost > t) {
            break;
        }
        r.apply_merge(&mut w, &mut means, &mut covs, i, j, cost);
    }
    Ok(r.finish(w, &means, &covs))
}

/// A reusable reduction workspace: after the first use at a given size it allocates
/// nothing, so a prediction loop can reduce every step without touching the heap.
#[derive(Debug, Clone)]
pub struct Reducer {
    d: usize,
    /// Dimension of the cost space (the common range), `r <= d`.
    r: usize,
    /// Projection onto the common range, `r x d` row-major; unused when `projected` is false.
    basis: Vec<f64>,
    projected: bool,
    delta: f64,
    /// Cost-space means (`n x r`) and packed covariances (`n x packed(r)`).
    cmeans: Vec<f64>,
    ccovs: Vec<f64>,
    log_dets: Vec<f64>,
    /// Strictly-lower packed pair costs: `(i, j)`, `i < j`, at `j (j - 1) / 2 + i`.
    costs: Vec<f64>,
    best_cost: Vec<f64>,
    best_j: Vec<usize>,
    active: Vec<bool>,
    active_count: usize,
    merges: Vec<Merge>,
    /// Pairs whose costs are due, and their costs (batched evaluation).
    pairs: Vec<(usize, usize)>,
    pair_costs: Vec<f64>,
    scratch_p: Vec<f64>,
    scratch_m: Vec<f64>,
    scratch_c: Vec<f64>,
    scratch: Scratch,
}

/// Buffers for finding the cost space, kept so that a reduction allocates nothing.
#[derive(Debug, Clone)]
struct Scratch {
    shift: Vec<f64>,
    total_cov: Vec<f64>,
    factor: Vec<f64>,
    vectors: Vec<f64>,
    values: Vec<f64>,
}

const NONE: usize = usize::MAX;

impl Reducer {
    /// A workspace for components of dimension `d`.
    pub fn new(d: usize) -> Self {
        Reducer {
            d,
            r: d,
            basis: Vec::new(),
            projected: false,
            delta: 0.0,
            cmeans: Vec::new(),
            ccovs: Vec::new(),
            log_dets: Vec::new(),
            costs: Vec::new(),
            best_cost: Vec::new(),
            best_j: Vec::new(),
            active: Vec::new(),
            active_count: 0,
            merges: Vec::new(),
            pairs: Vec::new(),
            pair_costs: Vec::new(),
            scratch_p: vec![0.0; packed_len(d)],
            scratch_m: vec![0.0; d],
            scratch_c: vec![0.0; d * d],
            scratch: Scratch {
                shift: vec![0.0; d],
                total_cov: vec![0.0; d * d],
                factor: vec![0.0; d * d],
                vectors: vec![0.0; d * d],
                values: vec![0.0; d],
            },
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
        if means.len() != n * d || covs.len() != n * d * d {
            return Err(GmmError::DimensionMismatch {
                what: "flat components".into(),
                expected: n * d,
                found: means.len(),
            });
        }
        self.merges.clear();
        if n <= options.max_components {
            return Ok(());
        }
        self.prepare(weights, means, covs);
        self.fill_cost_table(weights);
        while self.active_count > options.max_components {
            let Some(i) = self.cheapest_row() else { break };
            let (cost, j) = (self.best_cost[i], self.best_j[i]);
            if options.threshold.is_some_and(|t| cost > t) {
                break;
            }
            self.apply_merge(weights, means, covs, i, j, cost);
            self.update_after_merge(weights, i, j);
        }
        self.compact(weights, means, covs);
        Ok(())
    }

    /// Sets up the cost space (common range, regularisation) and cached `ln det`s.
    fn prepare(&mut self, weights: &[f64], means: &[f64], covs: &[f64]) {
        let (d, n) = (self.d, weights.len());
        self.choose_cost_space(weights, means, covs);
        let (pr, (ms, cs)) = (packed_len(self.r), self.strides());
        self.cmeans.resize(n * ms, 0.0);
        self.ccovs.resize(n * cs, 0.0);
        for k in 0..n {
            let (m, s) = (&means[k * d..(k + 1) * d], &covs[k * d * d..(k + 1) * d * d]);
            self.project(m, s, k);
        }
        self.log_dets.resize(n, 0.0);
        for k in 0..n {
            self.scratch_p[..pr].copy_from_slice(&self.ccovs[k * cs..k * cs + pr]);
            self.log_dets[k] = self.regularised_log_det();
        }
        self.active.clear();
        self.active.resize(n, true);
        self.active_count = n;
        self.merges.clear();
    }

    /// Finds the common range of the components and the cost regularisation.
    fn choose_cost_space(&mut self, weights: &[f64], means: &[f64], covs: &[f64]) {
        let (d, n) = (self.d, weights.len());
        let total: f64 = weights.iter().sum();
        let Scratch { shift, total_cov: tc, factor, vectors, values } = &mut self.scratch;
        // Total (law of total covariance) about the first mean, to avoid cancellation.
        shift.fill(0.0);
        for k in 0..n {
            for a in 0..d {
                shift[a] += weights[k] / total * (means[k * d + a] - means[a]);
            }
        }
        tc.fill(0.0);
        for k in 0..n {
            let p = weights[k] / total;
            for a in 0..d {
                let da = means[k * d + a] - means[a] - shift[a];
                for b in 0..d {
                    let db = means[k * d + b] - means[b] - shift[b];
                    tc[a * d + b] += p * (covs[k * d * d + a * d + b] + da * db);
                }
            }
        }
        if linalg::cholesky(tc, d, factor) {
            self.projected = false;
            self.r = d;
            let max_diag = (0..d).map(|a| tc[a * d + a]).fold(0.0f64, f64::max);
            self.delta = COST_REGULARISATION * max_diag;
            return;
        }
        linalg::symmetric_eigen_into(tc, d, factor, vectors, values);
        let max = values.iter().copied().fold(0.0f64, f64::max);
        self.projected = true;
        self.basis.clear();
        let mut max_kept = 0.0f64;
        for k in (0..d).filter(|&k| values[k] > RANGE_RTOL * max) {
            self.basis.extend((0..d).map(|a| vectors[a * d + k]));
            max_kept = max_kept.max(values[k]);
        }
        self.r = self.basis.len() / d;
        self.delta = COST_REGULARISATION * max_kept;
    }

    /// Storage strides of the cost-space means and packed covariances: padded to the
    /// largest fixed kernel size, so the kernel sees fixed-length arrays (no bounds
    /// checks, full unrolling).
    fn strides(&self) -> (usize, usize) {
        if self.r <= MAX_FIXED { (MAX_FIXED, packed_len(MAX_FIXED)) } else { (self.r, packed_len(self.r)) }
    }

    /// Writes component `k`'s cost-space mean and packed covariance.
    fn project(&mut self, m: &[f64], s: &[f64], k: usize) {
        let (d, r, pr, (ms, cstride)) = (self.d, self.r, packed_len(self.r), self.strides());
        let cm = &mut self.cmeans[k * ms..k * ms + r];
        let cs = &mut self.ccovs[k * cstride..k * cstride + pr];
        if !self.projected {
            cm.copy_from_slice(m);
            for a in 0..d {
                for b in 0..=a {
                    cs[packed_index(a, b)] = s[a * d + b];
                }
            }
            return;
        }
        let u = &self.basis;
        for a in 0..r {
            cm[a] = (0..d).map(|x| u[a * d + x] * m[x]).sum();
        }
        // U S U^T, with U S accumulated row by row into the scratch.
        let us = &mut self.scratch_c;
        for a in 0..r {
            for y in 0..d {
                us[a * d + y] = (0..d).map(|x| u[a * d + x] * s[x * d + y]).sum();
            }
        }
        for a in 0..r {
            for b in 0..=a {
                cs[packed_index(a, b)] = (0..d).map(|y| us[a * d + y] * u[b * d + y]).sum();
            }
        }
    }

    /// `ln det(P + delta I)` of the packed matrix in `scratch_p` (destroyed); `-inf`
    /// never occurs since `delta > 0` unless the whole cost space is a point, `+inf`
    /// marks a failed factorisation (the pair is then merged last).
    fn regularised_log_det(&mut self) -> f64 {
        let r = self.r;
        for a in 0..r {
            self.scratch_p[packed_index(a, a)] += self.delta;
        }
        linalg::log_det_packed_in_place(&mut self.scratch_p[..packed_len(r)], r).unwrap_or(f64::INFINITY)
    }

    /// The cost of merging active components `i` and `j` in the cost space.
    fn pair_cost(&mut self, weights: &[f64], i: usize, j: usize) -> f64 {
        let (wi, wj) = (weights[i], weights[j]);
        let lij = self.merged_log_det(wi, wj, i, j);
        self.cost_from(wi, wj, lij, i, j)
    }

    /// `ln det(S_ij + delta I)` of the cost-space merge of `i` and `j`; the merged packed
    /// covariance (without `delta`) is left in `scratch_p` for [`Reducer::merge_cost_space`].
    fn merged_log_det(&mut self, wi: f64, wj: f64, i: usize, j: usize) -> f64 {
        let (r, pr, (ms, cs)) = (self.r, packed_len(self.r), self.strides());
        let w = wi + wj;
        let (a, b) = (wi / w, wj / w);
        let (mi, mj) = (&self.cmeans[i * ms..(i + 1) * ms], &self.cmeans[j * ms..(j + 1) * ms]);
        let (si, sj) = (&self.ccovs[i * cs..(i + 1) * cs], &self.ccovs[j * cs..(j + 1) * cs]);
        merged_packed(r, a, b, mi, mj, si, sj, &mut self.scratch_p[..pr]);
        let delta = self.delta;
        macro_rules! one {
            ($r:literal, $p:literal) => {
                merged_log_det_lanes::<$r, $p, 1>([a], [b], [fixed(mi)], [fixed(mj)], [fixed(si)], [fixed(sj)], delta)
                    [0]
            };
        }
        match r {
            1 => one!(1, 1),
            2 => one!(2, 3),
            3 => one!(3, 6),
            4 => one!(4, 10),
            5 => one!(5, 15),
            6 => one!(6, 21),
            7 => one!(7, 28),
            8 => one!(8, 36),
            _ => merged_log_det_dyn(r, a, b, mi, mj, si, sj, delta, &mut self.scratch_c),
        }
    }

    /// Costs of the pairs in `self.pairs`, into `self.pair_costs`, four at a time, under
    /// `pulp`'s runtime CPU dispatch (the lanes compile for AVX2 where the CPU has it;
    /// the IEEE operations, and so the bits, are the same on every path).
    fn batch_costs(&mut self, weights: &[f64]) {
        let n_pairs = self.pairs.len();
        self.pair_costs.resize(n_pairs, 0.0);
        let full = if (1..=MAX_FIXED).contains(&self.r) { n_pairs / LANES * LANES } else { 0 };
        let mut costs = std::mem::take(&mut self.pair_costs);
        pulp::Arch::new().dispatch(BatchOp { reducer: self, weights, out: &mut costs[..full] });
        self.pair_costs = costs;
        for k in full..n_pairs {
            let (i, j) = self.pairs[k];
            self.pair_costs[k] = self.pair_cost(weights, i, j);
        }
    }

    /// One group of [`LANES`] pair costs (`pairs[start..start + LANES]`).
    #[inline(always)]
    fn lane_group(&self, weights: &[f64], start: usize, out: &mut [f64]) {
        let (r, (ms, cs)) = (self.r, self.strides());
        let pairs: [(usize, usize); LANES] = std::array::from_fn(|l| self.pairs[start + l]);
        let w: [(f64, f64); LANES] = pairs.map(|(i, j)| (weights[i], weights[j]));
        let a = w.map(|(wi, wj)| wi / (wi + wj));
        let b = w.map(|(wi, wj)| wj / (wi + wj));
        let mi = pairs.map(|(i, _)| fixed(&self.cmeans[i * ms..(i + 1) * ms]));
        let mj = pairs.map(|(_, j)| fixed(&self.cmeans[j * ms..(j + 1) * ms]));
        let si = pairs.map(|(i, _)| fixed(&self.ccovs[i * cs..(i + 1) * cs]));
        let sj = pairs.map(|(_, j)| fixed(&self.ccovs[j * cs..(j + 1) * cs]));
        let delta = self.delta;
        macro_rules! lanes {
            ($r:literal, $p:literal) => {
                merged_log_det_lanes::<$r, $p, LANES>(a, b, mi, mj, si, sj, delta)
            };
        }
        let lij = match r {
            1 => lanes!(1, 1),
            2 => lanes!(2, 3),
            3 => lanes!(3, 6),
            4 => lanes!(4, 10),
            5 => lanes!(5, 15),
            6 => lanes!(6, 21),
            7 => lanes!(7, 28),
            _ => lanes!(8, 36),
        };
        for l in 0..LANES {
            let (i, j) = pairs[l];
            let (wi, wj) = w[l];
            out[l] = self.cost_from(wi, wj, lij[l], i, j);
        }
    }

    /// `B(i, j)` from the merged `ln det`.
    #[inline(always)]
    fn cost_from(&self, wi: f64, wj: f64, lij: f64, i: usize, j: usize) -> f64 {
        let c = 0.5 * ((wi + wj) * lij - wi * self.log_dets[i] - wj * self.log_dets[j]);
        if c.is_nan() { f64::INFINITY } else { c }
    }

    #[inline]
    fn cost_index(i: usize, j: usize) -> usize {
        debug_assert!(i < j);
        j * (j - 1) / 2 + i
    }

    fn fill_cost_table(&mut self, weights: &[f64]) {
        let n = weights.len();
        self.costs.resize(n * (n - 1) / 2, 0.0);
        // Pairs in cost-table order, so the batch output is the table itself.
        self.pairs.clear();
        for j in 1..n {
            for i in 0..j {
                self.pairs.push((i, j));
            }
        }
        self.batch_costs(weights);
        self.costs.copy_from_slice(&self.pair_costs);
        self.best_cost.resize(n, f64::INFINITY);
        self.best_j.resize(n, NONE);
        for i in 0..n {
            self.rescan_row(i);
        }
    }

    /// Best partner `j > i` of row `i` among the active components.
    fn rescan_row(&mut self, i: usize) {
        let n = self.active.len();
        let (mut bc, mut bj) = (f64::INFINITY, NONE);
        for j in i + 1..n {
            if self.active[j] {
                let c = self.costs[Self::cost_index(i, j)];
                if bj == NONE || c < bc {
                    bc = c;
                    bj = j;
                }
            }
        }
        self.best_cost[i] = bc;
        self.best_j[i] = bj;
    }

    /// The active row holding the globally cheapest pair (smallest row on ties).
    fn cheapest_row(&self) -> Option<usize> {
        let mut best: Option<usize> = None;
        for i in 0..self.active.len() {
            if self.active[i] && self.best_j[i] != NONE && best.is_none_or(|b| self.best_cost[i] < self.best_cost[b]) {
                best = Some(i);
            }
        }
        best
    }

    /// Merges `j` into `i` in the full space and the cost space; records the merge.
    fn apply_merge(&mut self, weights: &mut [f64], means: &mut [f64], covs: &mut [f64], i: usize, j: usize, cost: f64) {
        let d = self.d;
        let (wi, wj) = (weights[i], weights[j]);
        {
            let (mi, mj) = (&means[i * d..(i + 1) * d], &means[j * d..(j + 1) * d]);
            let (si, sj) = (&covs[i * d * d..(i + 1) * d * d], &covs[j * d * d..(j + 1) * d * d]);
            merge_pair_raw(d, wi, mi, si, wj, mj, sj, &mut self.scratch_m, &mut self.scratch_c);
        }
        means[i * d..(i + 1) * d].copy_from_slice(&self.scratch_m);
        covs[i * d * d..(i + 1) * d * d].copy_from_slice(&self.scratch_c);
        self.merge_cost_space(wi, wj, i, j);
        weights[i] = wi + wj;
        weights[j] = 0.0;
        self.active[j] = false;
        self.active_count -= 1;
        self.merges.push(Merge { i, j, cost });
    }

    /// The cost-space merge, through the same kernel as [`Reducer::pair_cost`], so the
    /// cached `ln det` of the merged component is exactly the one its cost used.
    fn merge_cost_space(&mut self, wi: f64, wj: f64, i: usize, j: usize) {
        let (r, pr, (ms, cs)) = (self.r, packed_len(self.r), self.strides());
        let log_det = self.merged_log_det(wi, wj, i, j);
        self.ccovs[i * cs..i * cs + pr].copy_from_slice(&self.scratch_p[..pr]);
        let w = wi + wj;
        let (a, b) = (wi / w, wj / w);
        for x in 0..r {
            self.cmeans[i * ms + x] = a * self.cmeans[i * ms + x] + b * self.cmeans[j * ms + x];
        }
        self.log_dets[i] = log_det;
    }

    /// Recomputes the merged component's costs and repairs the best-partner cache.
    fn update_after_merge(&mut self, weights: &[f64], i: usize, j: usize) {
        let n = self.active.len();
        self.pairs.clear();
        for k in 0..n {
            if k != i && self.active[k] {
                self.pairs.push(if k < i { (k, i) } else { (i, k) });
            }
        }
        self.batch_costs(weights);
        for (&(a, b), &c) in self.pairs.iter().zip(&self.pair_costs) {
            self.costs[Self::cost_index(a, b)] = c;
        }
        for k in 0..n {
            if !self.active[k] {
                continue;
            }
            let bj = self.best_j[k];
            if k == i || bj == i || bj == j {
                self.rescan_row(k);
            } else if k < i {
                let c = self.costs[Self::cost_index(k, i)];
                if c < self.best_cost[k] || (c == self.best_cost[k] && i < bj) {
                    self.best_cost[k] = c;
                    self.best_j[k] = i;
                }
            }
        }
    }

    /// Moves the survivors to the front, keeping label order.
    fn compact(&mut self, weights: &mut Vec<f64>, means: &mut Vec<f64>, covs: &mut Vec<f64>) {
        let d = self.d;
        let mut out = 0;
        for k in 0..self.active.len() {
            if self.active[k] {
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
    fn finish(&mut self, mut w: Vec<f64>, means: &[f64], covs: &[f64]) -> Reduction {
        let d = self.d;
        let labels: Vec<usize> = if self.active.is_empty() {
            (0..w.len()).collect()
        } else {
            (0..self.active.len()).filter(|&k| self.active[k]).collect()
        };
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

/// The batched pair costs as a `pulp` operation: `with_simd` and everything it calls
/// are `inline(always)`, so they compile with the dispatched target features.
struct BatchOp<'a> {
    reducer: &'a Reducer,
    weights: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for BatchOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let BatchOp { reducer, weights, out } = self;
        for (g, chunk) in out.chunks_exact_mut(LANES).enumerate() {
            reducer.lane_group(weights, g * LANES, chunk);
        }
    }
}

/// Lanes of the batched cost kernel: eight pair costs computed side by side, so the
/// dependent chain of each Cholesky (a square root and a division a column) overlaps
/// with the others'. Lanes are independent and each follows exactly the operations of
/// a one-lane call, so batching never changes a result bit.
const LANES: usize = 8;

/// A running product of pivots stays inside this range, else the `ln` of each pivot is
/// summed instead (no overflow, underflow or loss of precision in subnormals).
const PRODUCT_RANGE: (f64, f64) = (1e-290, 1e290);

/// The largest cost-space dimension served by the fixed-size kernel.
const MAX_FIXED: usize = 8;
const MAX_PACKED: usize = MAX_FIXED * (MAX_FIXED + 1) / 2;

/// A padded storage block as a fixed-length array.
#[inline(always)]
fn fixed<const N: usize>(s: &[f64]) -> &[f64; N] {
    s[..N].try_into().expect("blocks are padded to the fixed size")
}

/// `L` values processed side by side, element by element (written out, not looped,
/// so the compiler keeps them in registers and vectorises them).
#[derive(Clone, Copy)]
struct Lanes<const L: usize>([f64; L]);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const L: usize> std::ops::$trait for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                let mut out = self.0;
                for l in 0..L {
                    out[l] $op o.0[l];
                }
                Lanes(out)
            }
        }
    };
}
lanewise!(Add, add, +=);
lanewise!(Sub, sub, -=);
lanewise!(Mul, mul, *=);

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; L])
    }

    #[inline(always)]
    fn gather<const N: usize>(src: [&[f64; N]; L], idx: usize) -> Self {
        let mut out = [0.0; L];
        for l in 0..L {
            out[l] = src[l][idx];
        }
        Lanes(out)
    }
}

/// `ln det(S + delta I)` for each lane's `S = a S_i + b S_j + a b (m_i - m_j)(m_i - m_j)^T`
/// (packed inputs); `+inf` for a lane whose factorisation fails.
#[inline(always)]
fn merged_log_det_lanes<const R: usize, const P: usize, const L: usize>(
    a: [f64; L],
    b: [f64; L],
    mi: [&[f64; MAX_FIXED]; L],
    mj: [&[f64; MAX_FIXED]; L],
    si: [&[f64; MAX_PACKED]; L],
    sj: [&[f64; MAX_PACKED]; L],
    delta: f64,
) -> [f64; L] {
    let (av, bv) = (Lanes(a), Lanes(b));
    let ab = av * bv;
    let mut d = [Lanes::splat(0.0); R];
    for x in 0..R {
        d[x] = Lanes::gather(mi, x) - Lanes::gather(mj, x);
    }
    // The lower triangle of S + delta I, packed into exactly `P = R (R + 1) / 2` entries:
    // every entry is written before it is read, so the compiler drops the zero-fill
    // (with a larger array it kept a memset that cost a quarter of the reduction).
    debug_assert_eq!(P, R * (R + 1) / 2);
    let mut m = [Lanes::splat(0.0); P];
    for x in 0..R {
        for y in 0..x + 1 {
            let idx = x * (x + 1) / 2 + y;
            m[idx] = av * Lanes::gather(si, idx) + bv * Lanes::gather(sj, idx) + ab * d[x] * d[y];
        }
        m[x * (x + 1) / 2 + x] = m[x * (x + 1) / 2 + x] + Lanes::splat(delta);
    }
    let mut pivots = [[0.0; L]; R];
    let mut failed = [false; L];
    for j in 0..R {
        let jj = j * (j + 1) / 2;
        let mut pivot = m[jj + j];
        for k in 0..j {
            pivot = pivot - m[jj + k] * m[jj + k];
        }
        // A failed lane goes on with a harmless pivot; its result is discarded.
        let mut ljj = [0.0; L];
        let mut inv = [0.0; L];
        for l in 0..L {
            let p = pivot.0[l];
            failed[l] |= !(p > 0.0);
            let p = if p > 0.0 { p } else { 1.0 };
            pivots[j][l] = p;
            ljj[l] = p.sqrt();
            inv[l] = 1.0 / ljj[l];
        }
        m[jj + j] = Lanes(ljj);
        for i in j + 1..R {
            let ii = i * (i + 1) / 2;
            let mut s = m[ii + j];
            for k in 0..j {
                s = s - m[ii + k] * m[jj + k];
            }
            m[ii + j] = s * Lanes(inv);
        }
    }
    let mut out = [0.0; L];
    for l in 0..L {
        out[l] = if failed[l] { f64::INFINITY } else { log_of_product(&pivots, l) };
    }
    out
}

/// `ln` of the product of lane `l`'s pivots: one `ln` call when the running product
/// stays in [`PRODUCT_RANGE`], a sum of `ln`s otherwise.
#[inline(always)]
fn log_of_product<const R: usize, const L: usize>(pivots: &[[f64; L]; R], l: usize) -> f64 {
    let mut prod = 1.0;
    let mut in_range = true;
    for p in pivots {
        prod *= p[l];
        in_range &= prod > PRODUCT_RANGE.0 && prod < PRODUCT_RANGE.1;
    }
    if in_range { prod.ln() } else { pivots.iter().map(|p| p[l].ln()).sum() }
}

/// The packed merged covariance `a S_i + b S_j + a b (m_i - m_j)(m_i - m_j)^T`, with
/// the arithmetic of [`merged_log_det_lanes`].
fn merged_packed(r: usize, a: f64, b: f64, mi: &[f64], mj: &[f64], si: &[f64], sj: &[f64], out: &mut [f64]) {
    let mut idx = 0;
    for x in 0..r {
        for y in 0..=x {
            out[idx] = a * si[idx] + b * sj[idx] + a * b * (mi[x] - mj[x]) * (mi[y] - mj[y]);
            idx += 1;
        }
    }
}

/// [`merged_log_det_lanes`] for one pair of size above 8, with a caller-owned `r x r`
/// scratch `m` (same arithmetic, same product rule).
fn merged_log_det_dyn(
    r: usize,
    a: f64,
    b: f64,
    mi: &[f64],
    mj: &[f64],
    si: &[f64],
    sj: &[f64],
    delta: f64,
    m: &mut [f64],
) -> f64 {
    let mut idx = 0;
    for x in 0..r {
        for y in 0..=x {
            m[x * r + y] = a * si[idx] + b * sj[idx] + a * b * (mi[x] - mj[x]) * (mi[y] - mj[y]);
            idx += 1;
        }
        m[x * r + x] += delta;
    }
    let mut prod = 1.0;
    let mut in_range = true;
    let mut log_sum = 0.0;
    for j in 0..r {
        let mut pivot = m[j * r + j];
        for k in 0..j {
            pivot -= m[j * r + k] * m[j * r + k];
        }
        if !(pivot > 0.0) {
            return f64::INFINITY;
        }
        prod *= pivot;
        in_range &= prod > PRODUCT_RANGE.0 && prod < PRODUCT_RANGE.1;
        log_sum += pivot.ln();
        let l = pivot.sqrt();
        m[j * r + j] = l;
        let inv = 1.0 / l;
        for i in j + 1..r {
            let mut s = m[i * r + j];
            for k in 0..j {
                s -= m[i * r + k] * m[j * r + k];
            }
            m[i * r + j] = s * inv;
        }
    }
    if in_range { prod.ln() } else { log_sum }
}
