//! The E-step, fused with the accumulation of the M-step's sufficient statistics.
//!
//! One pass over the data computes, for every sample, the log-density of every
//! component, the log-sum-exp over components (the sample's log-likelihood) and the
//! responsibilities, and adds `r`, `r (x - mu)` and `r (x - mu)(x - mu)^T` into
//! per-component sums. Responsibilities live only in a small per-thread lane block:
//! memory stays `O(K d)` per thread whatever `N`.
//!
//! # Determinism
//!
//! The samples are cut into fixed chunks of [`CHUNK`] rows. Each chunk's partial sums
//! are computed sequentially in a fixed order (eight accumulators per statistic, one per
//! lane of a row block), and the chunks' sums are then added in chunk order. Which
//! thread computed a chunk never matters, so the result has the same bits for any
//! number of threads.
//!
//! # Speed
//!
//! Rows are processed in blocks of [`LANES`], every step a loop over the block's lanes
//! of one coordinate (the data is column-major), with a branch-free `exp`: such loops
//! vectorise. The whole chunk runs under `pulp`'s runtime CPU dispatch (re-exported by
//! faer), so on AVX2 hardware those loops are compiled for AVX2.
//!
//! Full covariances from [`GEMM_MIN_D`] dimensions on go through faer's matrix
//! products instead (`gemm.rs`): the `d^2` work per sample and component is then a
//! product of blocks, which faer's kernels do faster than the loops across lanes. The
//! chunks, their order and so the independence of the thread count are the same; the
//! bits are faer's, which uses fused multiply-adds and picks its kernels for the CPU at
//! run time, so they may differ between CPUs with different vector units (the lane
//! kernel's do not).

use crate::data::Dataset;
use crate::fastmath::exp_nonpositive;
use crate::mstep::{Model, stats_per_component};
use faer::traits::pulp::{Arch, Simd, WithSimd};
use rayon::prelude::*;

mod gemm;

/// Rows per parallel task. Fixed: it defines the summation order.
pub(crate) const CHUNK: usize = 4096;
/// Rows per block within a chunk: small enough that the block's working set stays in L1.
pub(crate) const LANES: usize = 64;
/// Accumulators per statistic.
const ACC: usize = 8;
/// Lanes per group in the fixed-dimension kernel (one AVX2 register of `f64`).
const V: usize = 4;

/// The affine map from data to working coordinates, `(x - shift) * inv_scale` per column.
#[derive(Debug, Clone)]
pub(crate) struct Transform {
    pub shift: Vec<f64>,
    pub inv_scale: Vec<f64>,
}

/// The result of one pass.
#[derive(Debug, Clone)]
pub(crate) struct Pass {
    /// Sum over samples of the log-likelihood (working coordinates).
    pub sum_log_lik: f64,
    /// Per component: `[n_k, s1 (d), s2 (packed)]`, about the model's means. Empty when
    /// statistics were not asked for.
    pub stats: Vec<f64>,
}

struct Scratch {
    xb: Vec<f64>,
    dx: Vec<f64>,
    lp: Vec<f64>,
    z: Vec<f64>,
    maha: Vec<f64>,
    mx: Vec<f64>,
    s: Vec<f64>,
    w: Vec<f64>,
    acc: Vec<[f64; ACC]>,
    gemm: gemm::Buffers,
}

impl Scratch {
    fn new(k: usize, d: usize, n_stats: usize) -> Self {
        Scratch {
            xb: vec![0.0; d * LANES],
            dx: vec![0.0; d * LANES],
            lp: vec![0.0; k * LANES],
            z: vec![0.0; LANES],
            maha: vec![0.0; LANES],
            mx: vec![0.0; LANES],
            s: vec![0.0; LANES],
            w: vec![0.0; LANES],
            acc: vec![[0.0; ACC]; n_stats + 1],
            gemm: gemm::Buffers::default(),
        }
    }
}

/// Which kernel computes a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kernel {
    /// Blocks of [`LANES`] rows, loops across the rows of a block.
    Lanes,
    /// faer's matrix products over blocks of rows (full covariances only).
    Gemm,
}

/// Full covariances of at least this dimension go through faer's matrix products
/// ([`Kernel::Gemm`]); below it, and for diagonal covariances, the lane kernel is
/// faster. Measured here (one thread, K = 10, an E-step with the M-step's sums): the
/// lane kernel wins by 6-9 % at d = 10, the products by 0-9 % at 12, 14-17 % at 14,
/// 25-36 % at 30 and 1.9 times at 64. See `docs/decisions.md` ("EM in higher
/// dimension: faer's products").
pub(crate) const GEMM_MIN_D: usize = 14;

impl Kernel {
    /// The faster kernel for `model`.
    pub(crate) fn for_model(model: &Model) -> Self {
        if !model.diag && model.d >= GEMM_MIN_D { Kernel::Gemm } else { Kernel::Lanes }
    }
}

/// One E-step over all of `data` with `model`; statistics too when `want_stats`.
pub(crate) fn e_step(data: &Dataset, tf: &Transform, model: &Model, want_stats: bool) -> Pass {
    e_step_with(data, tf, model, want_stats, Kernel::for_model(model))
}

/// [`e_step`] with the kernel chosen by the caller.
pub(crate) fn e_step_with(data: &Dataset, tf: &Transform, model: &Model, want_stats: bool, kernel: Kernel) -> Pass {
    debug_assert!(kernel == Kernel::Lanes || !model.diag);
    let n = data.n_samples();
    let n_stats = if want_stats { model.k * stats_per_component(model.d, model.diag) } else { 0 };
    let n_chunks = n.div_ceil(CHUNK);
    let arch = Arch::new();
    let partials: Vec<Vec<f64>> = (0..n_chunks)
        .into_par_iter()
        .map_init(
            || Scratch::new(model.k, model.d, n_stats),
            |sc, c| {
                let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
                arch.dispatch(ChunkOp { cols: data.raw(), n, start, end, tf, model, n_stats, sc, kernel })
            },
        )
        .collect();
    // Fixed order: chunk 0, 1, 2, ...
    let mut total = vec![0.0; n_stats + 1];
    for p in &partials {
        for (t, v) in total.iter_mut().zip(p) {
            *t += v;
        }
    }
    let sum_log_lik = total[n_stats];
    total.truncate(n_stats);
    Pass { sum_log_lik, stats: total }
}

/// One chunk as a `pulp` operation. A closure would not do: it is not guaranteed to
/// be inlined into the target-feature function, and outside it the loops compile for
/// the baseline CPU. `with_simd` and everything below it are `inline(always)`.
struct ChunkOp<'a> {
    cols: &'a [f64],
    n: usize,
    start: usize,
    end: usize,
    tf: &'a Transform,
    model: &'a Model,
    n_stats: usize,
    sc: &'a mut Scratch,
    kernel: Kernel,
}

impl WithSimd for ChunkOp<'_> {
    type Output = Vec<f64>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> Vec<f64> {
        if self.kernel == Kernel::Gemm {
            return gemm::chunk(self);
        }
        // Small dimensions get a kernel with `d` known at compile time (fully unrolled,
        // everything for one sample in registers); the rest a generic one.
        match self.model.d {
            1 => chunk::<1>(self),
            2 => chunk::<2>(self),
            3 => chunk::<3>(self),
            4 => chunk::<4>(self),
            _ => chunk::<0>(self),
        }
    }
}

/// `acc[l % 8] += v[l]`.
#[inline(always)]
fn acc_sum(acc: &mut [f64; ACC], v: &[f64]) {
    // A local copy stays in registers; accumulating through memory would chain every
    // add behind a store.
    let mut s = *acc;
    let mut it = v.chunks_exact(ACC);
    for c in &mut it {
        for l in 0..ACC {
            s[l] += c[l];
        }
    }
    for (a, x) in s.iter_mut().zip(it.remainder()) {
        *a += x;
    }
    *acc = s;
}

/// `acc[l % 8] += a[l] * b[l]`.
#[inline(always)]
fn acc_dot(acc: &mut [f64; ACC], a: &[f64], b: &[f64]) {
    let mut s = *acc;
    let mut ia = a.chunks_exact(ACC);
    let mut ib = b.chunks_exact(ACC);
    for (ca, cb) in (&mut ia).zip(&mut ib) {
        for l in 0..ACC {
            s[l] += ca[l] * cb[l];
        }
    }
    for ((t, x), y) in s.iter_mut().zip(ia.remainder()).zip(ib.remainder()) {
        *t += x * y;
    }
    *acc = s;
}

/// `out[l] = ln_norm - |P (x_l - mu)|^2 / 2` for the lanes of a block, `d = D` fixed.
///
/// Written on groups of [`V`] lanes held in small arrays, which the compiler turns into
/// SIMD registers. The last group may run past `nb` into stale (finite) lanes of the
/// block buffer; those results are never read. The operations per lane are those of the
/// generic passes of [`chunk`], in the same order.
#[inline(always)]
fn log_density_fixed<const D: usize>(
    xb: &[f64],
    nb: usize,
    mu: &[f64],
    p: &[f64],
    ln: f64,
    diag: bool,
    out: &mut [f64],
) {
    let mu: [f64; D] = std::array::from_fn(|a| mu[a]);
    let pm: [[f64; D]; D] = std::array::from_fn(|a| std::array::from_fn(|b| p[a * D + b]));
    // Stated up front so that the compiler can drop the bounds checks in the loop.
    assert!(nb <= LANES && xb.len() >= D * LANES && out.len() >= LANES);
    for g in 0..nb.div_ceil(V) {
        let base = g * V;
        let dx: [[f64; V]; D] = std::array::from_fn(|a| std::array::from_fn(|u| xb[a * LANES + base + u] - mu[a]));
        let mut maha = [0.0; V];
        for a in 0..D {
            let mut z = [0.0; V];
            if diag {
                for u in 0..V {
                    z[u] = pm[a][a] * dx[a][u];
                }
            } else {
                for u in 0..V {
                    z[u] = pm[a][0] * dx[0][u];
                }
                for b in 1..=a {
                    for u in 0..V {
                        z[u] += pm[a][b] * dx[b][u];
                    }
                }
            }
            for u in 0..V {
                maha[u] += z[u] * z[u];
            }
        }
        for u in 0..V {
            out[base + u] = ln - 0.5 * maha[u];
        }
    }
}

/// Largest number of statistics per component in the fixed-dimension kernel (`d = 4`).
const MAX_FIXED_STATS: usize = 15;

/// Adds the block's statistics of one component into `acc`, `d = D` fixed (at most 4):
/// `r = e * inv` (the responsibilities), `sum r`, `sum r dx`, `sum r dx dx^T`.
///
/// Groups of [`V`] lanes are accumulated in registers over the whole block, lane `u`
/// of the group into accumulator lane `u`; the lanes past the last full group go
/// through the same arithmetic one at a time. The block's sums are then added into
/// `acc`: a fixed order, as the determinism guarantee needs.
#[inline(always)]
fn stats_fixed<const D: usize>(
    xb: &[f64],
    nb: usize,
    e: &[f64],
    inv: &[f64],
    mu: &[f64],
    diag: bool,
    acc: &mut [[f64; ACC]],
) {
    let ns = stats_per_component(D, diag);
    assert!(ns <= MAX_FIXED_STATS && nb <= LANES && xb.len() >= D * LANES && e.len() >= nb && inv.len() >= nb);
    assert!(acc.len() >= ns);
    let mu: [f64; D] = std::array::from_fn(|a| mu[a]);
    let mut s = [[0.0f64; V]; MAX_FIXED_STATS];
    let full = nb / V;
    for g in 0..full {
        let base = g * V;
        let r: [f64; V] = std::array::from_fn(|u| e[base + u] * inv[base + u]);
        let dx: [[f64; V]; D] = std::array::from_fn(|a| std::array::from_fn(|u| xb[a * LANES + base + u] - mu[a]));
        for u in 0..V {
            s[0][u] += r[u];
        }
        let mut q = 1 + D;
        for a in 0..D {
            let w: [f64; V] = std::array::from_fn(|u| r[u] * dx[a][u]);
            for u in 0..V {
                s[1 + a][u] += w[u];
            }
            if diag {
                for u in 0..V {
                    s[1 + D + a][u] += w[u] * dx[a][u];
                }
            } else {
                for b in 0..=a {
                    for u in 0..V {
                        s[q][u] += w[u] * dx[b][u];
                    }
                    q += 1;
                }
            }
        }
    }
    for u in 0..nb - full * V {
        let l = full * V + u;
        let r = e[l] * inv[l];
        let dx: [f64; D] = std::array::from_fn(|a| xb[a * LANES + l] - mu[a]);
        s[0][u] += r;
        let mut q = 1 + D;
        for a in 0..D {
            let w = r * dx[a];
            s[1 + a][u] += w;
            if diag {
                s[1 + D + a][u] += w * dx[a];
            } else {
                for b in 0..=a {
                    s[q][u] += w * dx[b];
                    q += 1;
                }
            }
        }
    }
    for (a, t) in acc.iter_mut().zip(&s[..ns]) {
        for u in 0..V {
            a[u] += t[u];
        }
    }
}

/// Rows `start..end` of `op`: returns the chunk's statistics followed by its
/// log-likelihood sum. `D` is the dimension when known at compile time, 0 otherwise.
#[inline(always)]
fn chunk<const D: usize>(op: ChunkOp<'_>) -> Vec<f64> {
    let ChunkOp { cols, n, start, end, tf, model, n_stats, sc, .. } = op;
    let (k, d, diag) = (model.k, model.d, model.diag);
    let per = stats_per_component(d, diag);
    sc.acc.iter_mut().for_each(|a| *a = [0.0; ACC]);
    let mut log_prod_sum = 0.0;
    let mut b0 = start;
    while b0 < end {
        let nb = LANES.min(end - b0);
        // Load the block in working coordinates.
        for j in 0..d {
            let (sh, is) = (tf.shift[j], tf.inv_scale[j]);
            let src = &cols[j * n + b0..j * n + b0 + nb];
            for (x, v) in sc.xb[j * LANES..j * LANES + nb].iter_mut().zip(src) {
                *x = (v - sh) * is;
            }
        }
        // Log-densities of each component.
        for c in 0..k {
            let mu = &model.means[c * d..(c + 1) * d];
            let p = &model.prec[c * d * d..(c + 1) * d * d];
            if D > 0 {
                let out = &mut sc.lp[c * LANES..(c + 1) * LANES];
                log_density_fixed::<D>(&sc.xb, nb, mu, p, model.log_norm[c], diag, out);
                continue;
            }
            let maha = &mut sc.maha[..nb];
            maha.iter_mut().for_each(|m| *m = 0.0);
            for a in 0..d {
                let dst = &mut sc.dx[a * LANES..a * LANES + nb];
                for (o, x) in dst.iter_mut().zip(&sc.xb[a * LANES..a * LANES + nb]) {
                    *o = x - mu[a];
                }
            }
            for a in 0..d {
                let z = &mut sc.z[..nb];
                if diag {
                    let paa = p[a * d + a];
                    for (zl, x) in z.iter_mut().zip(&sc.dx[a * LANES..a * LANES + nb]) {
                        *zl = paa * x;
                    }
                } else {
                    let p0 = p[a * d];
                    for (zl, x) in z.iter_mut().zip(&sc.dx[..nb]) {
                        *zl = p0 * x;
                    }
                    for b in 1..=a {
                        let pab = p[a * d + b];
                        for (zl, x) in z.iter_mut().zip(&sc.dx[b * LANES..b * LANES + nb]) {
                            *zl += pab * x;
                        }
                    }
                }
                for (m, zl) in maha.iter_mut().zip(z.iter()) {
                    *m += zl * zl;
                }
            }
            let ln = model.log_norm[c];
            for (o, m) in sc.lp[c * LANES..c * LANES + nb].iter_mut().zip(maha.iter()) {
                *o = ln - 0.5 * m;
            }
        }
        // Log-sum-exp and responsibilities.
        let mx = &mut sc.mx[..nb];
        mx.copy_from_slice(&sc.lp[..nb]);
        for c in 1..k {
            for (m, v) in mx.iter_mut().zip(&sc.lp[c * LANES..c * LANES + nb]) {
                *m = m.max(*v);
            }
        }
        let s = &mut sc.s[..nb];
        s.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..k {
            for ((v, m), t) in sc.lp[c * LANES..c * LANES + nb].iter_mut().zip(mx.iter()).zip(s.iter_mut()) {
                *v = exp_nonpositive(*v - m);
                *t += *v;
            }
        }
        acc_sum(&mut sc.acc[n_stats], mx);
        // Each s is in [1, K]: a product of eight stays far from overflow, and one
        // logarithm per eight samples is cheap enough to leave to libm.
        let mut prod = [1.0f64; ACC];
        let mut it = s.chunks_exact(ACC);
        for ch in &mut it {
            for l in 0..ACC {
                prod[l] *= ch[l];
            }
        }
        for (p, v) in prod.iter_mut().zip(it.remainder()) {
            *p *= v;
        }
        for p in prod {
            log_prod_sum += p.ln();
        }
        if n_stats == 0 {
            b0 += nb;
            continue;
        }
        for v in s.iter_mut() {
            *v = 1.0 / *v;
        }
        if D > 0 {
            for c in 0..k {
                let e = &sc.lp[c * LANES..(c + 1) * LANES];
                let mu = &model.means[c * d..(c + 1) * d];
                stats_fixed::<D>(&sc.xb, nb, e, s, mu, diag, &mut sc.acc[c * per..(c + 1) * per]);
            }
            b0 += nb;
            continue;
        }
        for c in 0..k {
            let r = &mut sc.lp[c * LANES..c * LANES + nb];
            for (v, inv) in r.iter_mut().zip(s.iter()) {
                *v *= inv;
            }
            let acc = &mut sc.acc[c * per..(c + 1) * per];
            acc_sum(&mut acc[0], r);
            let mu = &model.means[c * d..(c + 1) * d];
            for a in 0..d {
                let dst = &mut sc.dx[a * LANES..a * LANES + nb];
                for (o, x) in dst.iter_mut().zip(&sc.xb[a * LANES..a * LANES + nb]) {
                    *o = x - mu[a];
                }
            }
            let mut q = 1 + d;
            for a in 0..d {
                let w = &mut sc.w[..nb];
                for ((o, rv), x) in w.iter_mut().zip(r.iter()).zip(&sc.dx[a * LANES..a * LANES + nb]) {
                    *o = rv * x;
                }
                acc_sum(&mut acc[1 + a], w);
                if diag {
                    acc_dot(&mut acc[1 + d + a], w, &sc.dx[a * LANES..a * LANES + nb]);
                } else {
                    for b in 0..=a {
                        acc_dot(&mut acc[q], w, &sc.dx[b * LANES..b * LANES + nb]);
                        q += 1;
                    }
                }
            }
        }
        b0 += nb;
    }
    let mut out: Vec<f64> = sc.acc.iter().map(|a| a.iter().sum()).collect();
    out[n_stats] += log_prod_sum;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-dimension kernel and the generic one compute the same quantities (the
    /// log-likelihood with the same per-sample arithmetic, the sums in another order).
    #[test]
    fn fixed_and_generic_kernels_agree() {
        let d = 3;
        let n = 1000;
        let rows: Vec<f64> = (0..n * d).map(|i| ((i * 7919) % 1013) as f64 / 1013.0 + (i % d) as f64).collect();
        let data = Dataset::from_rows(&rows, d).unwrap();
        let tf = Transform { shift: vec![0.1, 1.0, 2.0], inv_scale: vec![1.0, 2.0, 0.5] };
        for kind in [crate::CovarianceType::Full, crate::CovarianceType::Diagonal] {
            let diag = kind == crate::CovarianceType::Diagonal;
            let covs: Vec<f64> = (0..2)
                .flat_map(|c| {
                    let o = if diag { 0.0 } else { 0.05 * (c + 1) as f64 };
                    vec![0.5, o, 0.0, o, 0.4, o, 0.0, o, 0.3]
                })
                .collect();
            let model = Model::new(vec![0.4, 0.6], vec![0.2, 0.1, 0.0, 0.7, 0.6, 0.5], covs, d, kind, 0).unwrap();
            let n_stats = 2 * stats_per_component(d, diag);
            let mut sc = Scratch::new(2, d, n_stats);
            let (cols, tf, model) = (data.raw(), &tf, &model);
            let fixed = chunk::<3>(ChunkOp {
                cols,
                n,
                start: 0,
                end: n,
                tf,
                model,
                n_stats,
                sc: &mut sc,
                kernel: Kernel::Lanes,
            });
            let generic = chunk::<0>(ChunkOp {
                cols,
                n,
                start: 0,
                end: n,
                tf,
                model,
                n_stats,
                sc: &mut sc,
                kernel: Kernel::Lanes,
            });
            for (a, b) in fixed.iter().zip(&generic) {
                assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{a} vs {b}");
            }
        }
    }
}
