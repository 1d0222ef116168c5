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
/// covariances `n x cs`, padded to the `(ms, cs)` strides) and by position (the
/// columns), their cached `ln det`s by label, and the regularisation.
pub(super) struct RowSource<'a> {
    pub(super) r: usize,
    pub(super) delta: f64,
    pub(super) strides: (usize, usize),
    pub(super) cmeans: &'a [f64],
    pub(super) ccovs: &'a [f64],
    pub(super) log_dets: &'a [f64],
    pub(super) columns: &'a Columns,
}

/// Storage strides of the cost-space means and packed covariances in a space of
/// dimension `r`: padded to the largest fixed kernel size, so the kernel sees
/// fixed-length arrays (no bounds checks, full unrolling).
pub(super) fn strides(r: usize) -> (usize, usize) {
    if r <= MAX_FIXED { (MAX_FIXED, linalg::packed_len(MAX_FIXED)) } else { (r, linalg::packed_len(r)) }
}

/// One row over the active positions `p >= from` (`from` a multiple of [`LANES`]),
/// into `out[p]`: the cost of merging label `c` with the component at `p`
/// ([`Row::Costs`]), or each position's own `ln det(S + delta I)` ([`Row::OwnLogDets`]:
/// weights 0 for `c` and 1 for the other give the other's covariance exactly); the
/// merged `ln det` behind each cost into `out_log_dets[p]`. `scratch` holds `r x r`.
///
/// Rows run [`LANES`] positions at a time on the best instruction set of the CPU (see
/// [`dispatch`]), in plain IEEE operations (no fused multiply-add: the bits are those
/// of the scalar arithmetic, on every path); the one-pair path of the test-only
/// reference reducer (`reduce/reference.rs`) is a lane of the same kernel, so a row
/// and a pair agree to the bit.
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
    if (1..=MAX_FIXED).contains(&src.r) {
        dispatch(RowOp { src, c, from, mode, out, out_log_dets });
        return;
    }
    let (r, (ms, cs)) = (src.r, src.strides);
    let cols = src.columns;
    let wc = cols.weights[cols.pos[c]];
    for p in from..cols.len {
        let k = cols.label[p];
        let wk = cols.weights[p];
        let (a, b) = match mode {
            Row::OwnLogDets => (0.0, 1.0),
            Row::Costs => (wc / (wc + wk), wk / (wc + wk)),
        };
        let (mc, mk) = (&src.cmeans[c * ms..(c + 1) * ms], &src.cmeans[k * ms..(k + 1) * ms]);
        let (sc, sk) = (&src.ccovs[c * cs..(c + 1) * cs], &src.ccovs[k * cs..(k + 1) * cs]);
        let pair = PackedPair { r, a, b, mi: mc, mj: mk, si: sc, sj: sk };
        let ld = merged_log_det_dyn(pair, src.delta, scratch);
        out_log_dets[p] = ld;
        out[p] = match mode {
            Row::OwnLogDets => ld,
            Row::Costs if c < k => cost_of(wc, wk, ld, src.log_dets[c], src.log_dets[k]),
            Row::Costs => cost_of(wk, wc, ld, src.log_dets[k], src.log_dets[c]),
        };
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
    let (ms, cs) = src.strides;
    let mc = fixed(&src.cmeans[c * ms..(c + 1) * ms]);
    let sc = fixed(&src.ccovs[c * cs..(c + 1) * cs]);
    let cols = src.columns;
    debug_assert!(cols.entries == R + P);
    let splat = |v: f64| Lanes::splat(simd, v);
    if mode == Row::OwnLogDets {
        for p in (from..cols.len).step_by(LANES) {
            let block = &cols.block(p / LANES)[..(R + P) * LANES];
            let load = |e: usize| Lanes::load(simd, &block[e * LANES..]);
            merged_log_det_lanes::<S, R, P>((splat(0.0), splat(1.0)), mc, sc, load, src.delta).store(&mut out[p..]);
        }
        return;
    }
    let wc = splat(cols.weights[cols.pos[c]]);
    let wc_ldc = wc * splat(cols.log_dets[cols.pos[c]]);
    let label_c = splat(c as f64);
    // The proportions `wc / w` and `wk / w` first, parked in the outputs (each group
    // reads its own before writing them): two divisions a lane, which would otherwise
    // stand at the head of each group's chain of dependent operations.
    for p in (from..cols.len).step_by(LANES) {
        let w = wc + Lanes::load(simd, &cols.weights[p..]);
        (wc / w).store(&mut out[p..]);
        (Lanes::load(simd, &cols.weights[p..]) / w).store(&mut out_log_dets[p..]);
    }
    for p in (from..cols.len).step_by(LANES) {
        let block = &cols.block(p / LANES)[..(R + P) * LANES];
        let load = |e: usize| Lanes::load(simd, &block[e * LANES..]);
        let wk = Lanes::load(simd, &cols.weights[p..]);
        let w = wc + wk;
        let ab = (Lanes::load(simd, &out[p..]), Lanes::load(simd, &out_log_dets[p..]));
        let ld = merged_log_det_lanes::<S, R, P>(ab, mc, sc, load, src.delta);
        ld.store(&mut out_log_dets[p..]);
        // `B` in the order of the labels, as [`cost_of`] takes it: the first term is
        // the smaller label's.
        let wk_ldk = wk * Lanes::load(simd, &cols.log_dets[p..]);
        let earlier = Lanes::load(simd, &cols.label_f64[p..]).lt(label_c);
        let first = earlier.select(wk_ldk, wc_ldc);
        let second = earlier.select(wc_ldc, wk_ldk);
        let cost = splat(0.5) * ((w * ld - first) - second);
        cost.is_number().select(cost, splat(f64::INFINITY)).store(&mut out[p..]);
    }
}

/// Runnalls' `B(i, j)` from the merged `ln det` and the two own ones, in label order
/// (`i < j`): the one expression every path evaluates, so all give the same bits. A
/// `NaN` (from a degenerate pair) becomes `+inf`: such a pair is merged last.
#[inline(always)]
pub(super) fn cost_of(wi: f64, wj: f64, lij: f64, ldi: f64, ldj: f64) -> f64 {
    let c = 0.5 * ((wi + wj) * lij - wi * ldi - wj * ldj);
    if c.is_nan() { f64::INFINITY } else { c }
}

/// One row as a [`LaneOp`].
struct RowOp<'a, 'b> {
    src: &'a RowSource<'b>,
    c: usize,
    from: usize,
    mode: Row,
    out: &'a mut [f64],
    out_log_dets: &'a mut [f64],
}

impl LaneOp for RowOp<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<S: Isa>(self, simd: S) {
        let RowOp { src, c, from, mode, out, out_log_dets } = self;
        macro_rules! run {
            ($r:literal, $p:literal) => {
                row_lanes::<S, $r, $p>(simd, src, c, from, mode, out, out_log_dets)
            };
        }
        match src.r {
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

/// In cost spaces above [`MAX_FIXED`] dimensions, a running product of pivots that
/// stays inside this range gives the `ln det` as one `ln`; otherwise the `ln`s of the
/// pivots are summed (no overflow, underflow or loss of precision in subnormals).
const PRODUCT_RANGE: (f64, f64) = (1e-290, 1e290);

/// When every pivot of a lane lies in this range, the product of its at most
/// [`MAX_FIXED`] pivots lies in [`PRODUCT_RANGE`] and one `ln` of the product is exact
/// enough; otherwise the `ln`s of the pivots are summed.
const PIVOT_RANGE: (f64, f64) = (1e-36, 1e36);

/// `ln det(S + delta I)` for each lane's `S = a S_c + b S_k + a b (m_c - m_k)(m_c - m_k)^T`:
/// component `c` (the same in every lane) against each lane's `k`, whose entry `e`
/// (mean, then packed covariance) `load(e)` returns, in the lanes' proportions
/// `(a, b)`. `+inf` for a lane whose factorisation fails.
///
/// The expression is symmetric in `c` and `k` bit for bit (`a S_c + b S_k` is a sum of
/// the same two products either way, and the outer product of a negated difference is
/// the same), so a row computes exactly the cost a pair `(i, j)` would.
#[inline(always)]
pub(super) fn merged_log_det_lanes<S: Isa, const R: usize, const P: usize>(
    (a, b): (Lanes<S>, Lanes<S>),
    mc: &[f64; MAX_FIXED],
    sc: &[f64; MAX_PACKED],
    load: impl Fn(usize) -> Lanes<S>,
    delta: f64,
) -> Lanes<S> {
    let splat = |v: f64| Lanes::splat(a.simd(), v);
    let ab = a * b;
    let mut d = [splat(0.0); R];
    unroll!(x < R => {
        d[x] = splat(mc[x]) - load(x);
    });
    // The lower triangle of S + delta I, packed into exactly `P = R (R + 1) / 2` entries:
    // every entry is written before it is read, so the compiler drops the zero-fill
    // (with a larger array it kept a memset that cost a quarter of the reduction).
    debug_assert_eq!(P, R * (R + 1) / 2);
    let mut m = [splat(0.0); P];
    unroll!(x < R => {
        for y in 0..x + 1 {
            let idx = x * (x + 1) / 2 + y;
            m[idx] = a * splat(sc[idx]) + b * load(R + idx) + ab * d[x] * d[y];
        }
        m[x * (x + 1) / 2 + x] = m[x * (x + 1) / 2 + x] + splat(delta);
    });
    log_det_lanes::<S, R, P>(m)
}

/// `ln det` of each lane's packed symmetric matrix by a square-root-free `L D L^T`
/// factorisation: the determinant is the product of the pivots `D`, so a column costs
/// one division and no square root. `+inf` for a lane with a non-positive pivot.
#[inline(always)]
fn log_det_lanes<S: Isa, const R: usize, const P: usize>(mut m: [Lanes<S>; P]) -> Lanes<S> {
    let simd = m[0].simd();
    let splat = |v: f64| Lanes::splat(simd, v);
    // `m` keeps the unscaled column entries `u_ij = L_ij d_j`, `unit` the factor `L_ij`.
    let mut unit = [splat(0.0); P];
    let mut pivots = [splat(1.0); R];
    // The pivots' range, tracked by min and max so the checks vectorise with the rest;
    // a lane is looked at alone only when one is off. A failed lane (a pivot `<= 0` or
    // `NaN`) goes on with its pivot: its result is discarded, and a `NaN` reaches the
    // product, which is checked.
    let (mut low, mut high) = (splat(1.0), splat(1.0));
    unroll!(j < R => {
        let jj = j * (j + 1) / 2;
        let mut pivot = m[jj + j];
        for k in 0..j {
            pivot = pivot - m[jj + k] * unit[jj + k];
        }
        (low, high) = (low.min(pivot), high.max(pivot));
        pivots[j] = pivot;
        let inv = splat(1.0) / pivot;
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
    let mut prod = splat(1.0);
    for p in pivots {
        prod = prod * p;
    }
    let out = prod.ln_normal();
    let plain = splat(PIVOT_RANGE.0).le(low).and(high.le(splat(PIVOT_RANGE.1))).and(prod.is_number());
    if plain.all() {
        return out;
    }
    let (out, pivots) = (out.to_array(), pivots.map(Lanes::to_array));
    let (low, high, prod) = (low.to_array(), high.to_array(), prod.to_array());
    Lanes::from_array(
        simd,
        std::array::from_fn(|l| {
            if pivots.iter().any(|p| !(p[l] > 0.0)) {
                f64::INFINITY
            } else if low[l] >= PIVOT_RANGE.0 && high[l] <= PIVOT_RANGE.1 && !prod[l].is_nan() {
                out[l]
            } else {
                pivots.iter().map(|p| p[l].ln()).sum()
            }
        }),
    )
}

/// Two cost-space components in a merge's proportions `a = w_i / w`, `b = w_j / w`:
/// means (length `r`) and packed covariances (length `r (r + 1) / 2`).
#[derive(Clone, Copy)]
pub(super) struct PackedPair<'a> {
    pub(super) r: usize,
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) mi: &'a [f64],
    pub(super) mj: &'a [f64],
    pub(super) si: &'a [f64],
    pub(super) sj: &'a [f64],
}

/// The packed merged covariance `a S_i + b S_j + a b (m_i - m_j)(m_i - m_j)^T`, with
/// the arithmetic of [`merged_log_det_lanes`].
pub(super) fn merged_packed(pair: PackedPair<'_>, out: &mut [f64]) {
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
pub(super) fn merged_log_det_dyn(pair: PackedPair<'_>, delta: f64, m: &mut [f64]) -> f64 {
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

    /// A row of costs and its merged `ln det`s, and the own `ln det`s, on one
    /// instruction set.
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
            RowOp { src: self.src, c: self.c, from: self.from, mode: self.mode, out: &mut out, out_log_dets: &mut lds }
                .run(simd);
            let bits = |v: &[f64]| v[self.from..self.n].iter().map(|x| x.to_bits()).collect();
            (bits(&out), if self.mode == Row::Costs { bits(&lds) } else { Vec::new() })
        }
    }

    /// Every instruction set gives the same bits for a row (rows from the start and from
    /// a later lane group), in every fixed cost-space size, and each cost is
    /// [`cost_of`] of the row's merged `ln det`.
    #[test]
    fn rows_are_the_same_bits_on_every_instruction_set() {
        for r in 1..=MAX_FIXED {
            let n = 37;
            let (means, covs, weights) = components(n, r, 0x5eed + r as u64);
            let (ms, cs) = strides(r);
            let pr = linalg::packed_len(r);
            let mut columns = Columns::default();
            columns.reset(n, r + pr);
            for k in 0..n {
                columns.put(k, weights[k], &means[k * ms..k * ms + r], &covs[k * cs..k * cs + pr]);
            }
            let own = {
                let src = RowSource {
                    r,
                    delta: 1e-12,
                    strides: (ms, cs),
                    cmeans: &means,
                    ccovs: &covs,
                    log_dets: &[],
                    columns: &columns,
                };
                let paths = on_every_isa(|| Both { src: &src, c: 0, from: 0, mode: Row::OwnLogDets, n });
                assert!(paths.windows(2).all(|w| w[0] == w[1]), "own ln dets differ, r = {r}");
                paths[0].0.iter().map(|&b| f64::from_bits(b)).collect::<Vec<_>>()
            };
            assert!(own.iter().all(|v| v.is_finite()));
            columns.log_dets[..n].copy_from_slice(&own);
            let src = RowSource {
                r,
                delta: 1e-12,
                strides: (ms, cs),
                cmeans: &means,
                ccovs: &covs,
                log_dets: &own,
                columns: &columns,
            };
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
                    let want = if c < k {
                        cost_of(weights[c], weights[k], lk, own[c], own[k])
                    } else {
                        cost_of(weights[k], weights[c], lk, own[k], own[c])
                    };
                    assert_eq!(bits, want.to_bits(), "r = {r}, pair ({c}, {k})");
                }
            }
        }
    }
}
