//! Runnalls' pair cost `B(i, j)` and its kernel: one component against every active
//! one, [`LANES`] at a time.

use super::columns::Columns;
use super::lanes::{Isa, LANES, LaneOp, Lanes, MAX_FIXED, MAX_PACKED, dispatch, fixed, unroll};
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::linalg;

/// Runnalls' cost `B(i, j)` of merging two positive-definite components, exactly as
/// defined (no projection, no regularisation). Weights may be unnormalised.
pub fn runnalls_cost(wi: f64, gi: &Gaussian, wj: f64, gj: &Gaussian) -> Result<f64> {
    let (w, merged) = crate::merge::merge_pair(wi, gi, wj, gj)?;
    let lij = merged.log_det()?;
    Ok(0.5 * (w * lij - wi * gi.log_det()? - wj * gj.log_det()?))
}

/// What a row computes (see [`cost_row`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Row {
    Costs,
    OwnLogDets,
}

/// What a row reads: the cost-space components by label (means `n x ms`, packed
/// *weighted* covariances `W = w (S + delta I)`, `n x cs`, padded to the `(ms, cs)`
/// strides) and by position (the columns), and their own terms `w ln det(S + delta I)`
/// by label.
pub(super) struct RowSource<'a> {
    pub(super) r: usize,
    pub(super) strides: (usize, usize),
    pub(super) cmeans: &'a [f64],
    pub(super) ccovs: &'a [f64],
    pub(super) own: &'a [f64],
    pub(super) columns: &'a Columns,
    /// Whether a row looks for lane groups that leave a component unchanged (see
    /// [`row_lanes`]): where a component may absorb another.
    pub(super) unchanged_groups: bool,
}

/// Storage strides of the cost-space means and packed covariances in a space of
/// dimension `r`: padded to the largest fixed kernel size, so the kernel sees
/// fixed-length arrays (no bounds checks, full unrolling).
pub(super) fn strides(r: usize) -> (usize, usize) {
    if r <= MAX_FIXED { (MAX_FIXED, linalg::packed_len(MAX_FIXED)) } else { (r, linalg::packed_len(r)) }
}

/// One row over the active positions `p >= from` (`from` a multiple of [`LANES`]),
/// into `out[p]`: the cost `B` of merging label `c` with the component at `p`
/// ([`Row::Costs`]), with the merged `ln det(S + delta I)` behind it in
/// `out_log_dets[p]`; or each position's own term `w ln det(S + delta I)`
/// ([`Row::OwnLogDets`], `c` unused; zero for a zero weight), with the `ln det` itself
/// behind it (unspecified for a zero weight). `scratch` holds `r x r`.
///
/// # Arithmetic
/// With the components' weighted covariances `W = w (S + delta I)`, the merge of `c`
/// and `k` (weights summing to `w`) is `w (S_ck + delta I) = W_c + W_k + g d d^T`,
/// `d = m_c - m_k`, `g = w_c w_k (1 / w)`: one addition and one fused multiply-add an
/// entry (the textbook `a S_c + b S_k + a b d d^T` takes five operations), and the
/// same bits for `(c, k)` as for `(k, c)` (a sum of the same two terms, and `g d`
/// only changes sign). Its `L D L^T` factorisation uses fused multiply-adds too; the
/// pivots divided by `w` are those of `S_ck + delta I`, and `ln det` is one `ln` of
/// their product. Then `B = (w ln det - (E_c + E_k)) / 2` with the own terms `E`.
///
/// Rows run [`LANES`] positions at a time on the best instruction set of the CPU (see
/// [`dispatch`]), whose operations are IEEE's on every path (a fused multiply-add is
/// rounded once everywhere); the one-pair path of the test-only reference reducer
/// (`reduce/reference.rs`) is a lane of the same kernel, so a row and a pair agree to
/// the bit.
pub(super) fn cost_row(
    src: &RowSource<'_>,
    c: usize,
    from: usize,
    mode: Row,
    out: &mut [f64],
    out_log_dets: &mut [f64],
    scratch: &mut [f64],
) {
    debug_assert!(from.is_multiple_of(LANES));
    dispatch(RowOp { src, c, from, mode, out, out_log_dets, scratch });
}

/// [`cost_row`] in a cost space above [`MAX_FIXED`] dimensions: one pair at a time.
#[inline(always)]
fn row_dyn(op: RowOp<'_, '_>) {
    let RowOp { src, c, from, mode, out, out_log_dets, scratch } = op;
    let (r, (ms, cs)) = (src.r, src.strides);
    let cols = src.columns;
    for p in from..cols.len {
        let k = cols.label[p];
        let wk = cols.weights[p];
        let (mk, sk) = (&src.cmeans[k * ms..k * ms + r], &src.ccovs[k * cs..(k + 1) * cs]);
        if mode == Row::OwnLogDets {
            let ld = merged_log_det_dyn(WeightedPair::own(r, wk, mk, sk), scratch);
            (out[p], out_log_dets[p]) = (own_term(wk, ld), ld);
            continue;
        }
        let wc = cols.weights[cols.pos[c]];
        let (mc, sc) = (&src.cmeans[c * ms..c * ms + r], &src.ccovs[c * cs..(c + 1) * cs]);
        let ld = merged_log_det_dyn(WeightedPair { r, wi: wc, wj: wk, mi: mc, mj: mk, si: sc, sj: sk }, scratch);
        out_log_dets[p] = ld;
        out[p] = cost_of(wc + wk, ld, src.own[c], src.own[k]);
    }
}

/// [`cost_row`] for a fixed cost-space size.
#[inline(always)]
fn row_lanes<S: Isa, const R: usize, const P: usize>(
    simd: S,
    src: &RowSource<'_>,
    c: usize,
    from: usize,
    mode: Row,
    out: &mut [f64],
    out_log_dets: &mut [f64],
) {
    let cols = src.columns;
    debug_assert!(cols.entries == R + P);
    let splat = |v: f64| Lanes::splat(simd, v);
    if mode == Row::OwnLogDets {
        for p in (from..cols.len).step_by(LANES) {
            let block = &cols.block(p / LANES)[..(R + P) * LANES];
            let wk = Lanes::load(simd, &cols.weights[p..]);
            let m: [Lanes<S>; P] = std::array::from_fn(|e| Lanes::load(simd, &block[(R + e) * LANES..]));
            let ld = log_det_lanes::<S, R, P>(m, splat(1.0) / wk);
            wk.eq(splat(0.0)).select(splat(0.0), wk * ld).store(&mut out[p..]);
            ld.store(&mut out_log_dets[p..]);
        }
        return;
    }
    let (ms, cs) = src.strides;
    let mc = fixed(&src.cmeans[c * ms..(c + 1) * ms]);
    let sc = fixed(&src.ccovs[c * cs..(c + 1) * cs]);
    let wc_value = cols.weights[cols.pos[c]];
    let wc = splat(wc_value);
    let own_c = splat(src.own[c]);
    // A lane group whose merges all leave `c` unchanged to the bit (components of
    // negligible weight: `w = w_c` and every merged entry is `c`'s) has `c`'s own
    // `ln det` for each: the factorisation would repeat `c`'s own, on the same values.
    // Likewise a group that `c` leaves unchanged has each lane's own `ln det`.
    let absorbing = (src.unchanged_groups && wc_value > 0.0).then(|| splat(cols.log_dets[cols.pos[c]]));
    // The weight terms first, parked in the outputs (each group reads its own before
    // writing them): see `weight_terms`.
    for p in (from..cols.len).step_by(LANES) {
        let (inv_w, g) = weight_terms(wc, Lanes::load(simd, &cols.weights[p..]));
        inv_w.store(&mut out[p..]);
        g.store(&mut out_log_dets[p..]);
    }
    for p in (from..cols.len).step_by(LANES) {
        let block = &cols.block(p / LANES)[..(R + P) * LANES];
        let load = |e: usize| Lanes::load(simd, &block[e * LANES..]);
        let wk = Lanes::load(simd, &cols.weights[p..]);
        let w = wc + wk;
        let (inv_w, g) = (Lanes::load(simd, &out[p..]), Lanes::load(simd, &out_log_dets[p..]));
        let ld = match absorbing {
            Some(ld_c) if w.eq(wc).all() => {
                let m = merged_entries_lanes::<S, R, P>(g, mc, sc, load);
                if (0..P).all(|e| m[e].eq(splat(sc[e])).all()) { ld_c } else { log_det_lanes::<S, R, P>(m, inv_w) }
            }
            // Every lane's weight positive: a zero one has no own `ln det`.
            _ if src.unchanged_groups && w.eq(wk).all() && splat(0.0).lt(wk).all() => {
                let m = merged_entries_lanes::<S, R, P>(g, mc, sc, load);
                if (0..P).all(|e| m[e].eq(load(R + e)).all()) {
                    Lanes::load(simd, &cols.log_dets[p..])
                } else {
                    log_det_lanes::<S, R, P>(m, inv_w)
                }
            }
            _ => log_det_lanes::<S, R, P>(merged_entries_lanes::<S, R, P>(g, mc, sc, load), inv_w),
        };
        ld.store(&mut out_log_dets[p..]);
        let cost = splat(0.5) * (w * ld - (own_c + Lanes::load(simd, &cols.own[p..])));
        cost.is_number().select(cost, splat(f64::INFINITY)).store(&mut out[p..]);
    }
}

/// Runnalls' `B` of a merge of total weight `w` from the merged `ln det` and the two
/// own terms: the expression of the lane kernel (symmetric in the two), for the paths
/// outside it. A `NaN` (from a degenerate pair) becomes `+inf`: such a pair is merged
/// last.
#[inline(always)]
pub(super) fn cost_of(w: f64, lij: f64, own_i: f64, own_j: f64) -> f64 {
    let c = 0.5 * (w * lij - (own_i + own_j));
    if c.is_nan() { f64::INFINITY } else { c }
}

/// A component's own term `w ln det(S + delta I)` from its `ln det`: zero for a zero
/// weight (whose weighted covariance is zero and has no `ln det`).
#[inline(always)]
pub(super) fn own_term(w: f64, log_det: f64) -> f64 {
    if w == 0.0 { 0.0 } else { w * log_det }
}

/// One row as a [`LaneOp`] (above [`MAX_FIXED`] dimensions too, so that the fused
/// multiply-adds of [`merged_log_det_dyn`] are instructions, not calls to libm).
struct RowOp<'a, 'b> {
    src: &'a RowSource<'b>,
    c: usize,
    from: usize,
    mode: Row,
    out: &'a mut [f64],
    out_log_dets: &'a mut [f64],
    scratch: &'a mut [f64],
}

impl LaneOp for RowOp<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<S: Isa>(self, simd: S) {
        macro_rules! run {
            ($r:literal, $p:literal) => {{
                let RowOp { src, c, from, mode, out, out_log_dets, .. } = self;
                row_lanes::<S, $r, $p>(simd, src, c, from, mode, out, out_log_dets)
            }};
        }
        match self.src.r {
            1 => run!(1, 1),
            2 => run!(2, 3),
            3 => run!(3, 6),
            4 => run!(4, 10),
            5 => run!(5, 15),
            6 => run!(6, 21),
            7 => run!(7, 28),
            8 => run!(8, 36),
            _ => row_dyn(self),
        }
    }
}

/// [`merged_packed`] under the dispatch, where its fused multiply-adds are
/// instructions (outside, calls to libm's `fma`; the same bits either way).
pub(super) fn merge_weighted(pair: WeightedPair<'_>, out: &mut [f64]) {
    dispatch(MergeOp { pair, out });
}

struct MergeOp<'a, 'b> {
    pair: WeightedPair<'a>,
    out: &'b mut [f64],
}

impl LaneOp for MergeOp<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<S: Isa>(self, _simd: S) {
        merged_packed(self.pair, self.out);
    }
}

/// In cost spaces above [`MAX_FIXED`] dimensions, a running product of pivots that
/// stays inside this range gives the `ln det` as one `ln`; otherwise the `ln`s of the
/// pivots are summed (no overflow, underflow or loss of precision in subnormals).
const PRODUCT_RANGE: (f64, f64) = (1e-290, 1e290);

/// When every pivot of a lane is at least this, no partial product of its at most
/// [`MAX_FIXED`] pivots underflows (each is at least `1e-288`), and one `ln` of the
/// product is exact enough if the product is finite (an overflow is `+inf` from there
/// on); otherwise the `ln`s of the pivots are summed.
const PIVOT_MIN: f64 = 1e-36;

/// `(1 / w, g)` of merges of weights `wc` and `wk`: `w = wc + wk`, `g = wc wk (1 / w)`
/// (symmetric in the two). One division serves both; a row computes them for all its
/// positions first, so that no lane group waits on the divider before its merge.
#[inline(always)]
pub(super) fn weight_terms<S: Isa>(wc: Lanes<S>, wk: Lanes<S>) -> (Lanes<S>, Lanes<S>) {
    let inv_w = Lanes::splat(wc.simd(), 1.0) / (wc + wk);
    (inv_w, wc * wk * inv_w)
}

/// `ln det(S_ck + delta I)` for each lane's merge of component `c` (the same in every
/// lane: mean `mc`, packed weighted covariance `sc`) with the lane's `k` (entry `e`, the
/// mean then the packed weighted covariance, from `load(e)`), given each lane's
/// [`weight_terms`]; `+inf` for a lane whose factorisation fails. Symmetric in `c` and `k` bit
/// for bit (see [`cost_row`], "Arithmetic"); a row runs the same two steps
/// ([`merged_entries_lanes`], then the factorisation), so it computes exactly the cost
/// a pair `(i, j)` would. (Test-only: the reference reducer's one-pair path.)
#[cfg(test)]
#[inline(always)]
pub(super) fn merged_log_det_lanes<S: Isa, const R: usize, const P: usize>(
    (inv_w, g): (Lanes<S>, Lanes<S>),
    mc: &[f64; MAX_FIXED],
    sc: &[f64; MAX_PACKED],
    load: impl Fn(usize) -> Lanes<S>,
) -> Lanes<S> {
    log_det_lanes::<S, R, P>(merged_entries_lanes::<S, R, P>(g, mc, sc, load), inv_w)
}

/// The packed weighted covariances `W_c + W_k + g d d^T` of [`merged_log_det_lanes`].
#[inline(always)]
fn merged_entries_lanes<S: Isa, const R: usize, const P: usize>(
    g: Lanes<S>,
    mc: &[f64; MAX_FIXED],
    sc: &[f64; MAX_PACKED],
    load: impl Fn(usize) -> Lanes<S>,
) -> [Lanes<S>; P] {
    let splat = |v: f64| Lanes::splat(g.simd(), v);
    let (mut d, mut gd) = ([splat(0.0); R], [splat(0.0); R]);
    unroll!(x < R => {
        d[x] = splat(mc[x]) - load(x);
        gd[x] = g * d[x];
    });
    // The lower triangle, packed into exactly `P = R (R + 1) / 2` entries: every entry
    // is written before it is read, so the compiler drops the zero-fill.
    debug_assert_eq!(P, R * (R + 1) / 2);
    let mut m = [splat(0.0); P];
    unroll!(x < R => {
        for y in 0..x + 1 {
            let idx = x * (x + 1) / 2 + y;
            m[idx] = gd[x].mul_add(d[y], splat(sc[idx]) + load(R + idx));
        }
    });
    m
}

/// `ln det` of each lane's packed symmetric matrix times `scale` (per lane, `> 0`), by
/// a square-root-free `L D L^T` factorisation: the determinant is the product of the
/// pivots `D`, so a column costs one division and no square root. `+inf` for a lane
/// with a non-positive pivot.
#[inline(always)]
fn log_det_lanes<S: Isa, const R: usize, const P: usize>(mut m: [Lanes<S>; P], scale: Lanes<S>) -> Lanes<S> {
    let simd = scale.simd();
    let splat = |v: f64| Lanes::splat(simd, v);
    // `m` keeps the unscaled column entries `u_ij = L_ij d_j`, `unit` the factor `L_ij`.
    let mut unit = [splat(0.0); P];
    let mut pivots = [splat(1.0); R];
    // The least scaled pivot, tracked so the check vectorises with the rest; a lane is
    // looked at alone only when it is off. A failed lane (a pivot `<= 0` or `NaN`) goes
    // on with its pivot: its result is discarded, and a `NaN` reaches the product,
    // which is checked.
    let mut low = splat(1.0);
    unroll!(j < R => {
        let jj = j * (j + 1) / 2;
        let mut pivot = m[jj + j];
        for k in 0..j {
            pivot = m[jj + k].neg_mul_add(unit[jj + k], pivot);
        }
        let inv = splat(1.0) / pivot;
        for i in j + 1..R {
            let ii = i * (i + 1) / 2;
            let mut s = m[ii + j];
            for k in 0..j {
                s = m[ii + k].neg_mul_add(unit[jj + k], s);
            }
            m[ii + j] = s;
            unit[ii + j] = s * inv;
        }
        let pivot = pivot * scale;
        low = low.min(pivot);
        pivots[j] = pivot;
    });
    let mut prod = pivots[0];
    for p in &pivots[1..] {
        prod = prod * *p;
    }
    let out = prod.ln_normal();
    // Not `NaN`, not `+inf`.
    let finite = |v: Lanes<S>| v.lt(splat(f64::INFINITY));
    let plain = splat(PIVOT_MIN).le(low).and(finite(prod));
    if plain.all() {
        return out;
    }
    let (out, pivots) = (out.to_array(), pivots.map(Lanes::to_array));
    let (low, prod) = (low.to_array(), prod.to_array());
    Lanes::from_array(
        simd,
        std::array::from_fn(|l| {
            if pivots.iter().any(|p| !(p[l] > 0.0)) {
                f64::INFINITY
            } else if low[l] >= PIVOT_MIN && prod[l] < f64::INFINITY {
                out[l]
            } else {
                pivots.iter().map(|p| p[l].ln()).sum()
            }
        }),
    )
}

/// Two weighted cost-space components: weights, means (length `r`) and packed weighted
/// covariances (length `r (r + 1) / 2`).
#[derive(Clone, Copy)]
pub(super) struct WeightedPair<'a> {
    pub(super) r: usize,
    pub(super) wi: f64,
    pub(super) wj: f64,
    pub(super) mi: &'a [f64],
    pub(super) mj: &'a [f64],
    pub(super) si: &'a [f64],
    pub(super) sj: &'a [f64],
}

impl<'a> WeightedPair<'a> {
    /// A component alone (paired with nothing of zero weight): its merge is itself.
    fn own(r: usize, w: f64, m: &'a [f64], s: &'a [f64]) -> Self {
        WeightedPair { r, wi: 0.0, wj: w, mi: m, mj: m, si: &[], sj: s }
    }
}

/// The packed weighted covariance `W_i + W_j + g d d^T` of a merge, with the arithmetic
/// of [`merged_log_det_lanes`] (so a merged component's cached `ln det` is exactly the
/// one its cost used).
#[inline(always)]
fn merged_packed(pair: WeightedPair<'_>, out: &mut [f64]) {
    let WeightedPair { r, wi, wj, mi, mj, si, sj } = pair;
    let g = wi * wj * (1.0 / (wi + wj));
    let mut idx = 0;
    for x in 0..r {
        let gd = g * (mi[x] - mj[x]);
        for y in 0..=x {
            out[idx] = gd.mul_add(mi[y] - mj[y], si[idx] + sj[idx]);
            idx += 1;
        }
    }
}

/// `ln det(S + delta I)` of one merge in a cost space above [`MAX_FIXED`] dimensions,
/// with a caller-owned `r x r` scratch `m`: the merge and the `L D L^T` factorisation of
/// [`merged_log_det_lanes`], with the [`PRODUCT_RANGE`] rule. Every cost of such a
/// reduction goes through it, so they all compare alike.
#[inline(always)]
pub(super) fn merged_log_det_dyn(pair: WeightedPair<'_>, m: &mut [f64]) -> f64 {
    let WeightedPair { r, wi, wj, mi, mj, si, sj } = pair;
    let scale = 1.0 / (wi + wj);
    let g = wi * wj * scale;
    let mut idx = 0;
    for x in 0..r {
        let gd = g * (mi[x] - mj[x]);
        for y in 0..=x {
            let sum = if si.is_empty() { sj[idx] } else { si[idx] + sj[idx] };
            m[x * r + y] = gd.mul_add(mi[y] - mj[y], sum);
            idx += 1;
        }
    }
    let mut prod = 1.0;
    let mut in_range = true;
    let mut log_sum = 0.0;
    // Row-major lower triangle: `m[i r + j]` holds `u_ij = L_ij d_j` once column `j` is
    // done, `m[j r + i]` (upper triangle) the factor `L_ij`.
    for j in 0..r {
        let mut pivot = m[j * r + j];
        for k in 0..j {
            pivot = (-m[j * r + k]).mul_add(m[k * r + j], pivot);
        }
        let inv = 1.0 / pivot;
        for i in j + 1..r {
            let mut s = m[i * r + j];
            for k in 0..j {
                s = (-m[i * r + k]).mul_add(m[k * r + j], s);
            }
            m[i * r + j] = s;
            m[j * r + i] = s * inv;
        }
        let pivot = pivot * scale;
        if !(pivot > 0.0) {
            return f64::INFINITY;
        }
        prod *= pivot;
        in_range &= prod > PRODUCT_RANGE.0 && prod < PRODUCT_RANGE.1;
        log_sum += pivot.ln();
    }
    if in_range { prod.ln() } else { log_sum }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::on_every_isa;
    use super::*;

    /// A deterministic spread of values in `[-1, 1)`.
    fn spread(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// `n` random components of dimension `r` (means, packed SPD covariances, weights),
    /// at the kernel's strides.
    fn components(n: usize, r: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (ms, cs) = strides(r);
        let mut state = seed;
        let (mut means, mut covs, mut weights) = (vec![0.0; n * ms], vec![0.0; n * cs], vec![0.0; n]);
        for k in 0..n {
            let g: Vec<f64> = (0..r * r).map(|_| spread(&mut state)).collect();
            for x in 0..r {
                means[k * ms + x] = 2.0 * spread(&mut state);
                for y in 0..=x {
                    let v: f64 =
                        (0..r).map(|z| g[x * r + z] * g[y * r + z]).sum::<f64>() + if x == y { 0.1 } else { 0.0 };
                    covs[k * cs + linalg::packed_index(x, y)] = v;
                }
            }
            weights[k] = 0.5 + spread(&mut state).abs();
        }
        (means, covs, weights)
    }

    /// A row of costs and its merged `ln det`s, or the own terms and their `ln det`s,
    /// on one instruction set.
    struct Both<'a> {
        src: &'a RowSource<'a>,
        c: usize,
        from: usize,
        mode: Row,
        n: usize,
    }

    impl LaneOp for Both<'_> {
        type Output = (Vec<u64>, Vec<u64>);

        #[inline(always)]
        fn run<S: Isa>(self, simd: S) -> Self::Output {
            let len = self.src.columns.stride;
            let (mut out, mut lds) = (vec![0.0; len], vec![0.0; len]);
            let mut scratch = vec![0.0; self.src.r * self.src.r];
            RowOp {
                src: self.src,
                c: self.c,
                from: self.from,
                mode: self.mode,
                out: &mut out,
                out_log_dets: &mut lds,
                scratch: &mut scratch,
            }
            .run(simd);
            let bits = |v: &[f64]| v[self.from..self.n].iter().map(|x| x.to_bits()).collect();
            (bits(&out), bits(&lds))
        }
    }

    /// A row's source over `columns` (the components `means`, `covs` at the kernel's
    /// strides in a space of dimension `r`).
    fn source<'a>(
        r: usize,
        (means, covs): (&'a [f64], &'a [f64]),
        own: &'a [f64],
        columns: &'a Columns,
        unchanged_groups: bool,
    ) -> RowSource<'a> {
        RowSource { r, strides: strides(r), cmeans: means, ccovs: covs, own, columns, unchanged_groups }
    }

    /// The columns of `n` components of dimension `r` (at the kernel's strides), and
    /// their own terms and `ln det`s, the same bits on every instruction set.
    fn columns_and_own(
        r: usize,
        n: usize,
        (means, covs, weights): (&[f64], &[f64], &[f64]),
    ) -> (Columns, Vec<f64>, Vec<f64>) {
        let ((ms, cs), pr) = (strides(r), linalg::packed_len(r));
        let mut columns = Columns::default();
        columns.reset(n, r + pr);
        for k in 0..n {
            columns.put(k, weights[k], &means[k * ms..k * ms + r], &covs[k * cs..k * cs + pr]);
        }
        let src = source(r, (means, covs), &[], &columns, false);
        let paths = on_every_isa(|| Both { src: &src, c: 0, from: 0, mode: Row::OwnLogDets, n });
        assert!(paths.windows(2).all(|w| w[0] == w[1]), "own ln dets differ, r = {r}");
        let values = |b: &[u64]| b.iter().map(|&b| f64::from_bits(b)).collect::<Vec<_>>();
        let (own, log_dets) = (values(&paths[0].0), values(&paths[0].1));
        columns.own[..n].copy_from_slice(&own);
        columns.log_dets[..n].copy_from_slice(&log_dets);
        (columns, own, log_dets)
    }

    /// Every instruction set gives the same bits for a row (rows from the start and from
    /// a later lane group), in every fixed cost-space size, and each cost is
    /// [`cost_of`] of the row's merged `ln det`.
    #[test]
    fn rows_are_the_same_bits_on_every_instruction_set() {
        for r in 1..=MAX_FIXED {
            let n = 37;
            let (means, covs, weights) = components(n, r, 0x5eed + r as u64);
            let (columns, own, _) = columns_and_own(r, n, (&means, &covs, &weights));
            assert!(own.iter().all(|v| v.is_finite()));
            let src = source(r, (&means, &covs), &own, &columns, false);
            for (c, from) in [(0, 0), (5, 0), (20, 16), (36, 32)] {
                let paths = on_every_isa(|| Both { src: &src, c, from, mode: Row::Costs, n });
                assert!(paths.windows(2).all(|w| w[0] == w[1]), "costs differ, r = {r}, row {c}");
                // And each cost is the one-pair expression of the same kernel.
                for (o, &bits) in paths[0].0.iter().enumerate() {
                    let k = from + o;
                    if k == c {
                        continue;
                    }
                    let lk = f64::from_bits(paths[0].1[o]);
                    let want = cost_of(weights[c] + weights[k], lk, own[c], own[k]);
                    assert_eq!(bits, want.to_bits(), "r = {r}, pair ({c}, {k})");
                }
            }
        }
    }

    /// A lane group of components of negligible weight merged into the row's component
    /// leaves it unchanged to the bit: the row takes that component's own `ln det` for
    /// the group instead of factorising, which is the factorisation's result; and a row
    /// of a negligible component takes each lane's own `ln det` for a group of heavier
    /// ones.
    #[test]
    fn a_group_left_unchanged_takes_the_own_ln_det_to_the_bit() {
        let (r, n) = (6, 29);
        let (means, mut covs, mut weights) = components(n, r, 0xab5);
        let (cs, pr) = (strides(r).1, linalg::packed_len(r));
        let negligible = 16..24;
        for k in 0..n {
            if negligible.contains(&k) {
                weights[k] *= 1e-40;
            }
            for v in &mut covs[k * cs..k * cs + pr] {
                *v *= weights[k];
            }
        }
        let (mut columns, own, log_dets) = columns_and_own(r, n, (&means, &covs, &weights));
        let row = |columns: &Columns, c: usize, unchanged_groups: bool| {
            let src = source(r, (&means, &covs), &own, columns, unchanged_groups);
            let paths = on_every_isa(|| Both { src: &src, c, from: 0, mode: Row::Costs, n });
            assert!(paths.windows(2).all(|w| w[0] == w[1]), "paths differ");
            paths.into_iter().next().unwrap()
        };
        // Every `ln det` moved by one, so that where one is taken it shows.
        let moved: Vec<f64> = log_dets.iter().map(|l| l + 1.0).collect();
        for (c, taken_at) in [(3, 16..24), (17, 0..16)] {
            columns.log_dets[..n].copy_from_slice(&log_dets);
            let factorised = row(&columns, c, false);
            assert_eq!(row(&columns, c, true), factorised, "row {c}");
            columns.log_dets[..n].copy_from_slice(&moved);
            let shifted = row(&columns, c, true);
            for k in (0..n).filter(|&k| k != c) {
                // The row's own `ln det` for a group it absorbs, the lane's for a group
                // that absorbs it; the last group holds padding (no weight): factorised.
                let own_ld = if negligible.contains(&c) { moved[k] } else { moved[c] };
                let taken = shifted.1[k] == own_ld.to_bits();
                assert_eq!(taken, taken_at.contains(&k), "row {c}, position {k}");
                assert_eq!(shifted.1[k] == factorised.1[k], !taken_at.contains(&k), "row {c}, position {k}");
            }
        }
    }
}
