//! Runnalls' greedy Kullback–Leibler-bound mixture reduction (the method: [`Reducer`]).

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg::{self, packed_index, packed_len};
use crate::merge::{RawComponent, merge_pair_raw};
use crate::mixture::{Mixture, check_components};

#[cfg(test)]
mod reference;

/// Eigenvalues below this fraction of the largest are the null space (see [`Reducer`],
/// "Singular covariances").
pub const RANGE_RTOL: f64 = 1e-12;
/// `delta = COST_REGULARISATION x` the largest diagonal entry of the projected total
/// covariance (see [`Reducer`], "Singular covariances").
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
    /// Runnalls' cost `B(i, j)` of this merge (as evaluated, see [`Reducer`]).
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
/// [`Mixture::reduce`] run it on [`Gaussian`]s.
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
/// only the merged component's costs are recomputed (and the rows whose best partner
/// was one of the merged pair are rescanned). `ln det` of every component is cached. A
/// reduction of `n` to `m` components thus costs `O(n^2)` cost evaluations for the
/// initial table plus `O(n)` per merge.
///
/// A cost is one `r x r` merge and `ln det`. The costs of one component against all
/// others are computed eight at a time, side by side (one component broadcast, the
/// others read from a lane-blocked copy), with a square-root-free `L D L^T`
/// factorisation and one `ln` of the product of the pivots. See `docs/decisions.md`
/// ("Runnalls' cost kernel") for what this buys.
///
/// # Tie-break
/// The pair with the smallest cost is merged; among exactly equal costs, the pair
/// `(i, j)`, `i < j`, with the smallest `i`, then the smallest `j`. Indices are
/// *labels*: input positions, the merged component keeping the smaller label. The
/// survivors are returned in ascending label order.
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
    d: usize,
    /// Dimension of the cost space (the common range), `r <= d`.
    r: usize,
    /// Projection onto the common range, `r x d` row-major; unused when `projected` is false.
    basis: Vec<f64>,
    projected: bool,
    delta: f64,
    /// Cost-space means (`n x r`) and packed covariances (`n x packed(r)`), by label.
    cmeans: Vec<f64>,
    ccovs: Vec<f64>,
    /// The same components by position, laid out for the lane kernel.
    columns: Columns,
    log_dets: Vec<f64>,
    /// Pair costs `(i, j)`, `i < j`, at `i n + j` (row `i` contiguous for rescans);
    /// `NaN` once `j` is merged away.
    costs: Vec<f64>,
    /// The merged `ln det` behind each cost, same layout: a merge reuses it.
    pair_log_dets: Vec<f64>,
    best_cost: Vec<f64>,
    best_j: Vec<usize>,
    active: Vec<bool>,
    active_count: usize,
    merges: Vec<Merge>,
    /// One row of results by position, and the merged `ln det`s behind its costs (see
    /// [`Reducer::row`]).
    row: Vec<f64>,
    row_log_dets: Vec<f64>,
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

/// The active cost-space components by *position*, in blocks of [`LANES`] positions:
/// within a block, entry `e` (the `r` mean coordinates, then the packed covariance) of
/// its `LANES` components is contiguous, so one block is one lane group of the kernel
/// and each entry one vector load, where a pair list would gather it value by value.
/// Positions `0..len` hold the active components; the last one moves into the place of
/// a component merged away, so a row of costs covers exactly the active components.
#[derive(Debug, Clone, Default)]
struct Columns {
    data: Vec<f64>,
    /// Weights by position; zero in the padding, so padded lanes stay finite.
    weights: Vec<f64>,
    /// Cached `ln det(S + delta I)` by position.
    log_dets: Vec<f64>,
    /// Positions allocated (a whole number of blocks).
    stride: usize,
    entries: usize,
    len: usize,
    label: Vec<usize>,
    pos: Vec<usize>,
}

impl Columns {
    /// Room for `n` components of `entries` values. Old values stay in place (they are
    /// finite), so nothing is zero-filled but the padding's weights.
    fn reset(&mut self, n: usize, entries: usize) {
        self.stride = n.div_ceil(LANES) * LANES;
        self.entries = entries;
        self.len = n;
        // Room for the largest fixed cost space from the start, so that a later
        // reduction of as many components in a space of higher rank (a propagated point
        // mass gains rank step by step) does not allocate.
        let room = entries.max(MAX_FIXED + MAX_PACKED) * self.stride;
        self.data.reserve(room.saturating_sub(self.data.len()));
        self.data.resize(entries * self.stride, 0.0);
        for v in [&mut self.weights, &mut self.log_dets] {
            v.resize(self.stride, 0.0);
            v[n..].fill(0.0);
        }
        self.label.clear();
        self.label.extend(0..n);
        self.label.resize(self.stride, NONE);
        self.pos.clear();
        self.pos.extend(0..n);
    }

    /// Writes label `k`'s weight and entries (mean, then packed covariance) in its place.
    fn put(&mut self, k: usize, weight: f64, mean: &[f64], cov: &[f64]) {
        let p = self.pos[k];
        self.weights[p] = weight;
        let base = self.index(p, 0);
        for (e, &v) in mean.iter().chain(cov).enumerate() {
            self.data[base + e * LANES] = v;
        }
    }

    #[inline(always)]
    fn index(&self, p: usize, e: usize) -> usize {
        (p / LANES * self.entries + e) * LANES + p % LANES
    }

    /// Entries of the block of positions `g * LANES..(g + 1) * LANES`.
    #[inline(always)]
    fn block(&self, g: usize) -> &[f64] {
        let len = self.entries * LANES;
        &self.data[g * len..(g + 1) * len]
    }

    /// Drops label `k`; the component at the last position takes its place.
    fn remove(&mut self, k: usize) {
        let (p, last) = (self.pos[k], self.len - 1);
        if p != last {
            for e in 0..self.entries {
                let (to, from) = (self.index(p, e), self.index(last, e));
                self.data[to] = self.data[from];
            }
            self.weights[p] = self.weights[last];
            self.log_dets[p] = self.log_dets[last];
            let moved = self.label[last];
            self.label[p] = moved;
            self.pos[moved] = p;
        }
        self.weights[last] = 0.0;
        self.label[last] = NONE;
        self.len = last;
    }
}

const NONE: usize = usize::MAX;

impl Reducer {
    /// A workspace for components of dimension `d`.
    pub fn new(d: usize) -> Self {
        Reducer {
            d,
            r: d,
            basis: Vec::with_capacity(d * d),
            projected: false,
            delta: 0.0,
            cmeans: Vec::new(),
            ccovs: Vec::new(),
            columns: Columns::default(),
            log_dets: Vec::new(),
            costs: Vec::new(),
            pair_log_dets: Vec::new(),
            best_cost: Vec::new(),
            best_j: Vec::new(),
            active: Vec::new(),
            active_count: 0,
            merges: Vec::new(),
            row: Vec::new(),
            row_log_dets: Vec::new(),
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
            let log_det = self.pair_log_dets[self.cost_index(i, j)];
            self.apply_merge(weights, means, covs, Merge { i, j, cost }, log_det);
            self.update_after_merge(i, j);
        }
        self.compact(weights, means, covs);
        Ok(())
    }

    /// Sets up the cost space (common range, regularisation), the columns and the
    /// cached `ln det`s.
    fn prepare(&mut self, weights: &[f64], means: &[f64], covs: &[f64]) {
        let (d, n) = (self.d, weights.len());
        self.choose_cost_space(weights, means, covs);
        let (r, pr, (ms, cs)) = (self.r, packed_len(self.r), self.strides());
        self.cmeans.resize(n * ms, 0.0);
        self.ccovs.resize(n * cs, 0.0);
        for k in 0..n {
            let (m, s) = (&means[k * d..(k + 1) * d], &covs[k * d * d..(k + 1) * d * d]);
            self.project(m, s, k);
        }
        self.columns.reset(n, r + pr);
        for k in 0..n {
            self.columns.put(k, weights[k], &self.cmeans[k * ms..k * ms + r], &self.ccovs[k * cs..k * cs + pr]);
        }
        // Each component's own `ln det`, through the merge kernel (weights 0 and 1 give
        // the component's covariance exactly), so a cost compares like with like.
        self.row(0, 0, Row::OwnLogDets);
        self.log_dets.clear();
        self.log_dets.extend_from_slice(&self.row[..n]);
        self.columns.log_dets[..n].copy_from_slice(&self.row[..n]);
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

    /// One row over the active positions `p >= from` (`from` a multiple of [`LANES`]),
    /// into `self.row[p]`: the cost of merging
    /// label `c` with the component at `p` ([`Row::Costs`]), or each position's own
    /// `ln det(S + delta I)` ([`Row::OwnLogDets`]: weights 0 for `c` and 1 for the other
    /// give the other's covariance exactly).
    ///
    /// Rows run [`LANES`] positions at a time under `pulp`'s runtime CPU dispatch (the
    /// lanes compile for AVX2 where the CPU has it; the IEEE operations, and so the
    /// bits, are those of the one-pair path of the test-only reference reducer on every
    /// path: `reduce/reference.rs`).
    fn row(&mut self, c: usize, from: usize, mode: Row) {
        if self.row.len() < self.columns.stride {
            self.row.resize(self.columns.stride, 0.0);
            self.row_log_dets.resize(self.columns.stride, 0.0);
        }
        debug_assert!(from.is_multiple_of(LANES));
        if (1..=MAX_FIXED).contains(&self.r) {
            let (mut row, mut lds) = (std::mem::take(&mut self.row), std::mem::take(&mut self.row_log_dets));
            pulp::Arch::new().dispatch(RowOp { reducer: self, c, from, mode, out: &mut row, out_log_dets: &mut lds });
            (self.row, self.row_log_dets) = (row, lds);
            return;
        }
        let (r, (ms, cs)) = (self.r, self.strides());
        let cols = &self.columns;
        let wc = cols.weights[cols.pos[c]];
        for p in from..cols.len {
            let k = cols.label[p];
            let wk = cols.weights[p];
            let (a, b) = match mode {
                Row::OwnLogDets => (0.0, 1.0),
                Row::Costs => (wc / (wc + wk), wk / (wc + wk)),
            };
            let (mc, mk) = (&self.cmeans[c * ms..(c + 1) * ms], &self.cmeans[k * ms..(k + 1) * ms]);
            let (sc, sk) = (&self.ccovs[c * cs..(c + 1) * cs], &self.ccovs[k * cs..(k + 1) * cs]);
            let pair = PackedPair { r, a, b, mi: mc, mj: mk, si: sc, sj: sk };
            let ld = merged_log_det_dyn(pair, self.delta, &mut self.scratch_c);
            self.row_log_dets[p] = ld;
            self.row[p] = match mode {
                Row::OwnLogDets => ld,
                Row::Costs if c < k => cost_of(wc, wk, ld, self.log_dets[c], self.log_dets[k]),
                Row::Costs => cost_of(wk, wc, ld, self.log_dets[k], self.log_dets[c]),
            };
        }
    }

    /// [`Reducer::row`] for a fixed cost-space size.
    #[inline(always)]
    fn row_lanes<const R: usize, const P: usize>(
        &self,
        c: usize,
        from: usize,
        mode: Row,
        out: &mut [f64],
        out_log_dets: &mut [f64],
    ) {
        let (ms, cs) = self.strides();
        let mc = fixed(&self.cmeans[c * ms..(c + 1) * ms]);
        let sc = fixed(&self.ccovs[c * cs..(c + 1) * cs]);
        let cols = &self.columns;
        debug_assert!(cols.entries == R + P);
        let wc = Lanes::splat(cols.weights[cols.pos[c]]);
        let wc_ldc = wc * Lanes::splat(cols.log_dets[cols.pos[c]]);
        for p in (from..cols.len).step_by(LANES) {
            let block = &cols.block(p / LANES)[..(R + P) * LANES];
            let load = |e: usize| Lanes::<LANES>(*fixed(&block[e * LANES..]));
            let wk = Lanes(*fixed(&cols.weights[p..]));
            let w = wc + wk;
            let out = fixed_mut::<LANES>(&mut out[p..]);
            if mode == Row::OwnLogDets {
                *out =
                    merged_log_det_lanes::<R, P, LANES>(Lanes::splat(0.0), Lanes::splat(1.0), mc, sc, load, self.delta);
                continue;
            }
            let ld = Lanes(merged_log_det_lanes::<R, P, LANES>(wc / w, wk / w, mc, sc, load, self.delta));
            *fixed_mut::<LANES>(&mut out_log_dets[p..]) = ld.0;
            // `B` in the order of the labels, as [`cost_of`] takes it: the first term is
            // the smaller label's.
            let wk_ldk = wk * Lanes(*fixed(&cols.log_dets[p..]));
            let later: [bool; LANES] = std::array::from_fn(|l| cols.label[p + l] > c);
            let first = Lanes::select(later, wc_ldc, wk_ldk);
            let second = Lanes::select(later, wk_ldk, wc_ldc);
            let cost = Lanes::splat(0.5) * ((w * ld - first) - second);
            *out = cost.0.map(|v| if v.is_nan() { f64::INFINITY } else { v });
        }
    }

    #[inline(always)]
    fn cost_index(&self, i: usize, j: usize) -> usize {
        debug_assert!(i < j);
        i * self.active.len() + j
    }

    fn fill_cost_table(&mut self, weights: &[f64]) {
        let n = weights.len();
        self.costs.resize(n * n, f64::NAN);
        self.pair_log_dets.resize(n * n, f64::NAN);
        // Row `c` against every position (positions are labels before any merge); the
        // pairs `(c, k)`, `k > c`, are the table's row `c`.
        for c in 0..n - 1 {
            self.row(c, (c + 1) / LANES * LANES, Row::Costs);
            self.costs[c * n + c + 1..(c + 1) * n].copy_from_slice(&self.row[c + 1..n]);
            self.pair_log_dets[c * n + c + 1..(c + 1) * n].copy_from_slice(&self.row_log_dets[c + 1..n]);
        }
        self.best_cost.resize(n, f64::INFINITY);
        self.best_j.resize(n, NONE);
        for i in 0..n {
            self.rescan_row(i);
        }
    }

    /// Best partner `j > i` of row `i` among the active components: the cheapest, the
    /// smallest `j` on ties; merged-away partners hold `NaN` and never win, and an
    /// infinite cost (a failed factorisation) wins only when nothing finite is left.
    fn rescan_row(&mut self, i: usize) {
        let n = self.active.len();
        let (mut bc, mut bj) = (f64::INFINITY, NONE);
        for (o, &c) in self.costs[i * n + i + 1..(i + 1) * n].iter().enumerate() {
            if c < bc || (bj == NONE && c == f64::INFINITY) {
                bc = c;
                bj = i + 1 + o;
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

    /// Makes `merge` (`j` into `i`) in the full space and the cost space and records it.
    /// `log_det` is the merged `ln det` the merge's cost was computed with.
    fn apply_merge(&mut self, weights: &mut [f64], means: &mut [f64], covs: &mut [f64], merge: Merge, log_det: f64) {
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
        means[i * d..(i + 1) * d].copy_from_slice(&self.scratch_m);
        covs[i * d * d..(i + 1) * d * d].copy_from_slice(&self.scratch_c);
        self.merge_cost_space(wi, wj, i, j, log_det);
        weights[i] = wi + wj;
        weights[j] = 0.0;
        let (r, pr, (ms, cs)) = (self.r, packed_len(self.r), self.strides());
        self.columns.put(i, weights[i], &self.cmeans[i * ms..i * ms + r], &self.ccovs[i * cs..i * cs + pr]);
        let pi = self.columns.pos[i];
        self.columns.log_dets[pi] = self.log_dets[i];
        self.columns.remove(j);
        self.active[j] = false;
        self.active_count -= 1;
        self.merges.push(merge);
    }

    /// The cost-space merge, with the arithmetic of the cost kernel; the merged
    /// component's cached `ln det` is exactly the one its cost used.
    fn merge_cost_space(&mut self, wi: f64, wj: f64, i: usize, j: usize, log_det: f64) {
        let (r, pr, (ms, cs)) = (self.r, packed_len(self.r), self.strides());
        let w = wi + wj;
        let (a, b) = (wi / w, wj / w);
        {
            let (mi, mj) = (&self.cmeans[i * ms..(i + 1) * ms], &self.cmeans[j * ms..(j + 1) * ms]);
            let (si, sj) = (&self.ccovs[i * cs..(i + 1) * cs], &self.ccovs[j * cs..(j + 1) * cs]);
            merged_packed(PackedPair { r, a, b, mi, mj, si, sj }, &mut self.scratch_p[..pr]);
        }
        self.ccovs[i * cs..i * cs + pr].copy_from_slice(&self.scratch_p[..pr]);
        for x in 0..r {
            self.cmeans[i * ms + x] = a * self.cmeans[i * ms + x] + b * self.cmeans[j * ms + x];
        }
        self.log_dets[i] = log_det;
    }

    /// Recomputes the merged component's costs (one row over the active positions) and
    /// repairs the best-partner cache.
    fn update_after_merge(&mut self, i: usize, j: usize) {
        let n = self.active.len();
        for k in 0..j {
            self.costs[k * n + j] = f64::NAN;
        }
        self.row(i, 0, Row::Costs);
        for p in 0..self.columns.len {
            let k = self.columns.label[p];
            if k != i {
                let at = if k < i { self.cost_index(k, i) } else { self.cost_index(i, k) };
                self.costs[at] = self.row[p];
                self.pair_log_dets[at] = self.row_log_dets[p];
            }
        }
        for k in 0..n {
            if !self.active[k] {
                continue;
            }
            let bj = self.best_j[k];
            if k == i || bj == i || bj == j {
                self.rescan_row(k);
            } else if k < i {
                let c = self.costs[self.cost_index(k, i)];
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

/// What a row computes (see [`Reducer::row`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Row {
    Costs,
    OwnLogDets,
}

/// Runnalls' `B(i, j)` from the merged `ln det` and the two own ones, in label order
/// (`i < j`): the one expression every path evaluates, so all give the same bits. A
/// `NaN` (from a degenerate pair) becomes `+inf`: such a pair is merged last.
#[inline(always)]
fn cost_of(wi: f64, wj: f64, lij: f64, ldi: f64, ldj: f64) -> f64 {
    let c = 0.5 * ((wi + wj) * lij - wi * ldi - wj * ldj);
    if c.is_nan() { f64::INFINITY } else { c }
}

/// One row as a `pulp` operation: `with_simd` and everything it calls are
/// `inline(always)`, so they compile with the dispatched target features.
struct RowOp<'a> {
    reducer: &'a Reducer,
    c: usize,
    from: usize,
    mode: Row,
    out: &'a mut [f64],
    out_log_dets: &'a mut [f64],
}

impl pulp::WithSimd for RowOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let RowOp { reducer, c, from, mode, out, out_log_dets } = self;
        macro_rules! run {
            ($r:literal, $p:literal) => {
                reducer.row_lanes::<$r, $p>(c, from, mode, out, out_log_dets)
            };
        }
        match reducer.r {
            1 => run!(1, 1),
            2 => run!(2, 3),
            3 => run!(3, 6),
            4 => run!(4, 10),
            5 => run!(5, 15),
            6 => run!(6, 21),
            7 => run!(7, 28),
            _ => run!(8, 36),
        }
    }
}

/// Lanes of the row kernel: eight merges computed side by side, so the dependent chain
/// of each factorisation (a division a column) overlaps with the others'. Lanes are
/// independent and each follows exactly the operations of a one-lane call, so batching
/// never changes a result bit.
const LANES: usize = 8;

/// In cost spaces above [`MAX_FIXED`] dimensions, a running product of pivots that
/// stays inside this range gives the `ln det` as one `ln`; otherwise the `ln`s of the
/// pivots are summed (no overflow, underflow or loss of precision in subnormals).
const PRODUCT_RANGE: (f64, f64) = (1e-290, 1e290);

/// When every pivot of a lane lies in this range, the product of its at most
/// [`MAX_FIXED`] pivots lies in [`PRODUCT_RANGE`] and one `ln` of the product is exact
/// enough; otherwise the `ln`s of the pivots are summed.
const PIVOT_RANGE: (f64, f64) = (1e-36, 1e36);

/// The largest cost-space dimension served by the fixed-size kernel.
const MAX_FIXED: usize = 8;
const MAX_PACKED: usize = MAX_FIXED * (MAX_FIXED + 1) / 2;

/// Runs `$body` once for each value `0..MAX_FIXED` of `$j` below `$n`, written out: with
/// `$j` a constant in each copy, every inner loop of a kernel has a fixed trip count and
/// unrolls fully, and the kernel's small arrays live in registers instead of memory.
macro_rules! unroll {
    ($j:ident < $n:expr => $body:block) => {
        unroll!(@each $j, $n, $body, 0 1 2 3 4 5 6 7)
    };
    (@each $j:ident, $n:expr, $body:block, $($v:literal)*) => {
        $(
            if $v < $n {
                let $j: usize = $v;
                $body
            }
        )*
    };
}
const _: () = assert!(MAX_FIXED == 8, "unroll! writes out 0..8");

/// A padded storage block as a fixed-length mutable array.
#[inline(always)]
fn fixed_mut<const N: usize>(s: &mut [f64]) -> &mut [f64; N] {
    (&mut s[..N]).try_into().expect("blocks are padded to the fixed size")
}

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
lanewise!(Div, div, /=);

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; L])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Lanes(self.0.map(f))
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }

    /// `yes` where `mask` is set, else `no`.
    #[inline(always)]
    fn select(mask: [bool; L], yes: Self, no: Self) -> Self {
        Lanes(std::array::from_fn(|l| if mask[l] { yes.0[l] } else { no.0[l] }))
    }
}

/// `ln det(S + delta I)` for each lane's `S = a S_c + b S_k + a b (m_c - m_k)(m_c - m_k)^T`:
/// component `c` (the same in every lane) against each lane's `k`, whose entry `e`
/// (mean, then packed covariance) `load(e)` returns. `+inf` for a lane whose
/// factorisation fails.
///
/// The expression is symmetric in `c` and `k` bit for bit (`a S_c + b S_k` is a sum of
/// the same two products either way, and the outer product of a negated difference is
/// the same), so a row computes exactly the cost a pair `(i, j)` would.
#[inline(always)]
fn merged_log_det_lanes<const R: usize, const P: usize, const L: usize>(
    a: Lanes<L>,
    b: Lanes<L>,
    mc: &[f64; MAX_FIXED],
    sc: &[f64; MAX_PACKED],
    load: impl Fn(usize) -> Lanes<L>,
    delta: f64,
) -> [f64; L] {
    let ab = a * b;
    let mut d = [Lanes::splat(0.0); R];
    unroll!(x < R => {
        d[x] = Lanes::splat(mc[x]) - load(x);
    });
    // The lower triangle of S + delta I, packed into exactly `P = R (R + 1) / 2` entries:
    // every entry is written before it is read, so the compiler drops the zero-fill
    // (with a larger array it kept a memset that cost a quarter of the reduction).
    debug_assert_eq!(P, R * (R + 1) / 2);
    let mut m = [Lanes::splat(0.0); P];
    unroll!(x < R => {
        for y in 0..x + 1 {
            let idx = x * (x + 1) / 2 + y;
            m[idx] = a * Lanes::splat(sc[idx]) + b * load(R + idx) + ab * d[x] * d[y];
        }
        m[x * (x + 1) / 2 + x] = m[x * (x + 1) / 2 + x] + Lanes::splat(delta);
    });
    log_det_lanes::<R, P, L>(m)
}

/// `ln det` of each lane's packed symmetric matrix by a square-root-free `L D L^T`
/// factorisation: the determinant is the product of the pivots `D`, so a column costs
/// one division and no square root (the divider is the kernel's bottleneck). `+inf` for
/// a lane with a non-positive pivot.
#[inline(always)]
fn log_det_lanes<const R: usize, const P: usize, const L: usize>(mut m: [Lanes<L>; P]) -> [f64; L] {
    // `m` keeps the unscaled column entries `u_ij = L_ij d_j`, `unit` the factor `L_ij`.
    let mut unit = [Lanes::splat(0.0); P];
    let mut pivots = [Lanes::splat(1.0); R];
    // Counted as floats, and the pivots' range tracked by min and max, so the checks
    // vectorise with the rest; a lane is looked at alone only when one is off.
    let mut failures = Lanes::splat(0.0);
    let (mut low, mut high) = (Lanes::splat(1.0), Lanes::splat(1.0));
    unroll!(j < R => {
        let jj = j * (j + 1) / 2;
        let mut pivot = m[jj + j];
        for k in 0..j {
            pivot = pivot - m[jj + k] * unit[jj + k];
        }
        // A failed lane goes on with a harmless pivot; its result is discarded.
        failures = failures + pivot.map(|p| if p > 0.0 { 0.0 } else { 1.0 });
        let pivot = pivot.map(|p| if p > 0.0 { p } else { 1.0 });
        (low, high) = (low.zip(pivot, f64::min), high.zip(pivot, f64::max));
        pivots[j] = pivot;
        let inv = Lanes::splat(1.0) / pivot;
        for i in j + 1..R {
            let ii = i * (i + 1) / 2;
            let mut s = m[ii + j];
            for k in 0..j {
                s = s - m[ii + k] * unit[jj + k];
            }
            m[ii + j] = s;
            unit[ii + j] = s * inv;
        }
    });
    let mut prod = Lanes::splat(1.0);
    for p in pivots {
        prod = prod * p;
    }
    let out = prod.map(linalg::ln_normal).0;
    let plain = |l: usize| failures.0[l] == 0.0 && low.0[l] >= PIVOT_RANGE.0 && high.0[l] <= PIVOT_RANGE.1;
    if (0..L).all(plain) {
        return out;
    }
    std::array::from_fn(|l| {
        if failures.0[l] > 0.0 {
            f64::INFINITY
        } else if plain(l) {
            out[l]
        } else {
            pivots.iter().map(|p| p.0[l].ln()).sum()
        }
    })
}

/// Two cost-space components in a merge's proportions `a = w_i / w`, `b = w_j / w`:
/// means (length `r`) and packed covariances (length `r (r + 1) / 2`).
#[derive(Clone, Copy)]
struct PackedPair<'a> {
    r: usize,
    a: f64,
    b: f64,
    mi: &'a [f64],
    mj: &'a [f64],
    si: &'a [f64],
    sj: &'a [f64],
}

/// The packed merged covariance `a S_i + b S_j + a b (m_i - m_j)(m_i - m_j)^T`, with
/// the arithmetic of [`merged_log_det_lanes`].
fn merged_packed(pair: PackedPair<'_>, out: &mut [f64]) {
    let PackedPair { r, a, b, mi, mj, si, sj } = pair;
    let mut idx = 0;
    for x in 0..r {
        for y in 0..=x {
            out[idx] = a * si[idx] + b * sj[idx] + a * b * (mi[x] - mj[x]) * (mi[y] - mj[y]);
            idx += 1;
        }
    }
}

/// `ln det(S + delta I)` of one merge in a cost space above [`MAX_FIXED`] dimensions,
/// with a caller-owned `r x r` scratch `m`: the merge of [`merged_log_det_lanes`], then
/// a Cholesky factorisation with the [`PRODUCT_RANGE`] rule. Every cost of such a
/// reduction goes through it, so they all compare alike.
fn merged_log_det_dyn(pair: PackedPair<'_>, delta: f64, m: &mut [f64]) -> f64 {
    let PackedPair { r, a, b, mi, mj, si, sj } = pair;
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

#[cfg(test)]
mod tests {
    use super::*;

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
