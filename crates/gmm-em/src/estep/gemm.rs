//! The E-step and the M-step's sums of a chunk through faer's matrix products, for full
//! covariances in higher dimension.
//!
//! Per block of [`ROWS`] rows and per component, the Mahalanobis distances are the row
//! norms of `Z = (X - 1 mu^T) P^T` (`P = L^-1`), one `ROWS x d` by triangular `d x d`
//! product, and the second moments are `W^T (X - 1 mu^T)` with `W` the centred rows
//! scaled by their responsibilities, one `d x ROWS` by `ROWS x d` product of which only
//! the lower triangle is formed. The centring is done before the product, as in the
//! lane kernel, so data far from the origin does not cancel. Measured against the lane
//! kernel in `docs/decisions.md` ("EM in higher dimension: faer's products").
//!
//! Products run sequentially (`Par::Seq`) inside a chunk, whose sums are added in
//! block order: the result does not depend on the number of threads. faer's kernels
//! use fused multiply-adds and their own summation order, chosen for the CPU at run
//! time, so the bits differ from the lane kernel's (by rounding) and may differ between
//! CPUs with different vector units.

use super::{ChunkOp, Scratch};
use crate::fastmath::exp_nonpositive;
use crate::mstep::stats_per_component;
use faer::linalg::matmul::triangular::{BlockStructure, matmul};
use faer::{Accum, MatMut, MatRef, Par};

/// Rows per block: 128 measured as fast as 64 and faster than 256 and 1024 at
/// d = 8..64 (longer blocks lost at small d); a block's buffers stay in L2.
pub(crate) const ROWS: usize = 128;

/// The buffers of the matrix-product path, sized at first use.
#[derive(Debug, Default)]
pub(crate) struct Buffers {
    /// The block in working coordinates, column-major `ROWS x d`.
    xb: Vec<f64>,
    /// The block centred on one component's mean.
    dx: Vec<f64>,
    /// `Z` of the E-step, then `W` of the M-step.
    zw: Vec<f64>,
    /// Log-densities, then responsibilities, `K x ROWS`.
    lp: Vec<f64>,
    maha: Vec<f64>,
    mx: Vec<f64>,
    s: Vec<f64>,
    /// The second moments of every component, column-major `d x d` each.
    s2: Vec<f64>,
}

impl Buffers {
    fn ensure(&mut self, k: usize, d: usize) {
        for (v, len) in [
            (&mut self.xb, ROWS * d),
            (&mut self.dx, ROWS * d),
            (&mut self.zw, ROWS * d),
            (&mut self.lp, k * ROWS),
            (&mut self.maha, ROWS),
            (&mut self.mx, ROWS),
            (&mut self.s, ROWS),
            (&mut self.s2, k * d * d),
        ] {
            v.resize(len, 0.0);
        }
    }
}

/// `dx = xb - mu` column by column, for the first `nb` rows.
#[inline(always)]
fn centre(xb: &[f64], mu: &[f64], nb: usize, dx: &mut [f64]) {
    for (a, &m) in mu.iter().enumerate() {
        let (src, dst) = (&xb[a * ROWS..a * ROWS + nb], &mut dx[a * ROWS..a * ROWS + nb]);
        for (o, x) in dst.iter_mut().zip(src) {
            *o = x - m;
        }
    }
}

/// Rows `start..end` of `op`: the chunk's statistics followed by its log-likelihood sum,
/// laid out as the lane kernel's (second moments packed lower by rows).
#[inline(always)]
pub(crate) fn chunk(op: ChunkOp<'_>) -> Vec<f64> {
    let ChunkOp { cols, n, start, end, tf, model, n_stats, sc, .. } = op;
    let Scratch { gemm: b, .. } = sc;
    let (k, d) = (model.k, model.d);
    debug_assert!(!model.diag);
    let per = stats_per_component(d, false);
    b.ensure(k, d);
    b.s2.iter_mut().for_each(|v| *v = 0.0);
    let mut out = vec![0.0; n_stats + 1];
    let mut log_lik = 0.0;
    let mut b0 = start;
    while b0 < end {
        let nb = ROWS.min(end - b0);
        for j in 0..d {
            let (sh, is) = (tf.shift[j], tf.inv_scale[j]);
            let src = &cols[j * n + b0..j * n + b0 + nb];
            for (x, v) in b.xb[j * ROWS..j * ROWS + nb].iter_mut().zip(src) {
                *x = (v - sh) * is;
            }
        }
        for c in 0..k {
            centre(&b.xb, &model.means[c * d..(c + 1) * d], nb, &mut b.dx);
            // The row-major `P` read column-major is `P^T`.
            let pt = MatRef::from_column_major_slice(&model.prec[c * d * d..(c + 1) * d * d], d, d);
            let dx = MatRef::from_column_major_slice_with_stride(&b.dx, nb, d, ROWS);
            let z = MatMut::from_column_major_slice_with_stride_mut(&mut b.zw, nb, d, ROWS);
            let full = BlockStructure::Rectangular;
            matmul(z, full, Accum::Replace, dx, full, pt, BlockStructure::TriangularUpper, 1.0, Par::Seq);
            let maha = &mut b.maha[..nb];
            maha.iter_mut().for_each(|m| *m = 0.0);
            for a in 0..d {
                for (m, z) in maha.iter_mut().zip(&b.zw[a * ROWS..a * ROWS + nb]) {
                    *m += z * z;
                }
            }
            let ln = model.log_norm[c];
            for (o, m) in b.lp[c * ROWS..c * ROWS + nb].iter_mut().zip(maha.iter()) {
                *o = ln - 0.5 * m;
            }
        }
        let mx = &mut b.mx[..nb];
        mx.copy_from_slice(&b.lp[..nb]);
        for c in 1..k {
            for (m, v) in mx.iter_mut().zip(&b.lp[c * ROWS..c * ROWS + nb]) {
                *m = m.max(*v);
            }
        }
        let s = &mut b.s[..nb];
        s.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..k {
            for ((v, m), t) in b.lp[c * ROWS..c * ROWS + nb].iter_mut().zip(mx.iter()).zip(s.iter_mut()) {
                *v = exp_nonpositive(*v - m);
                *t += *v;
            }
        }
        for (m, t) in mx.iter().zip(s.iter()) {
            log_lik += m + t.ln();
        }
        if n_stats == 0 {
            b0 += nb;
            continue;
        }
        for v in s.iter_mut() {
            *v = 1.0 / *v;
        }
        for c in 0..k {
            let r = &mut b.lp[c * ROWS..c * ROWS + nb];
            for (v, inv) in r.iter_mut().zip(s.iter()) {
                *v *= inv;
            }
            let acc = &mut out[c * per..(c + 1) * per];
            acc[0] += r.iter().sum::<f64>();
            centre(&b.xb, &model.means[c * d..(c + 1) * d], nb, &mut b.dx);
            for a in 0..d {
                let w = &mut b.zw[a * ROWS..a * ROWS + nb];
                for ((o, rv), x) in w.iter_mut().zip(r.iter()).zip(&b.dx[a * ROWS..a * ROWS + nb]) {
                    *o = rv * x;
                }
                acc[1 + a] += w.iter().sum::<f64>();
            }
            let w = MatRef::from_column_major_slice_with_stride(&b.zw, nb, d, ROWS);
            let dx = MatRef::from_column_major_slice_with_stride(&b.dx, nb, d, ROWS);
            let s2 = MatMut::from_column_major_slice_mut(&mut b.s2[c * d * d..(c + 1) * d * d], d, d);
            // Only the lower triangle is computed (and read).
            let full = BlockStructure::Rectangular;
            matmul(s2, BlockStructure::TriangularLower, Accum::Add, w.transpose(), full, dx, full, 1.0, Par::Seq);
        }
        b0 += nb;
    }
    if n_stats > 0 {
        for c in 0..k {
            let s2 = &b.s2[c * d * d..(c + 1) * d * d];
            let mut q = c * per + 1 + d;
            for i in 0..d {
                for j in 0..=i {
                    // Column-major: (i, j) at i + j d.
                    out[q] = s2[i + j * d];
                    q += 1;
                }
            }
        }
    }
    out[n_stats] = log_lik;
    out
}

#[cfg(test)]
mod tests {
    use super::super::{Kernel, Transform, e_step_with};
    use crate::data::Dataset;
    use crate::mstep::Model;
    use rand::SeedableRng;
    use std::time::Instant;

    /// A `k`-component model in `d` dimensions (working coordinates) and `n` samples of it.
    fn problem(k: usize, d: usize, n: usize, seed: u64) -> (Dataset, Model) {
        use rand::RngExt;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut means = Vec::new();
        let mut covs = Vec::new();
        let mut comps = Vec::new();
        for _ in 0..k {
            let mean: Vec<f64> = (0..d).map(|_| 2.0 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
            let g: Vec<f64> = (0..d * d).map(|_| StandardNormal.sample(&mut rng)).collect();
            let mut c = vec![0.0; d * d];
            for i in 0..d {
                for j in 0..d {
                    c[i * d + j] = (0..d).map(|p| g[i * d + p] * g[j * d + p]).sum::<f64>() / d as f64;
                }
                c[i * d + i] += 0.3;
            }
            comps.push(gmm_core::Gaussian::new(mean.clone(), c.clone()).unwrap());
            means.extend(mean);
            covs.extend(c);
        }
        let weights: Vec<f64> = (0..k).map(|_| 0.5 + rng.random::<f64>()).collect();
        let total: f64 = weights.iter().sum();
        let weights: Vec<f64> = weights.iter().map(|w| w / total).collect();
        let mix = gmm_core::Mixture::new(weights.clone(), comps).unwrap();
        let data = Dataset::from_rows(&mix.sample_n(&mut rng, n), d).unwrap();
        (data, Model::new(weights, means, covs, d, crate::CovarianceType::Full, 0).unwrap())
    }

    fn identity(d: usize) -> Transform {
        Transform { shift: vec![0.0; d], inv_scale: vec![1.0; d] }
    }

    #[test]
    fn matrix_products_agree_with_the_lane_kernel() {
        for d in [5, 13, 30] {
            let (data, model) = problem(4, d, 9_000, d as u64);
            let tf = identity(d);
            for want in [false, true] {
                let lanes = e_step_with(&data, &tf, &model, want, Kernel::Lanes);
                let gemm = e_step_with(&data, &tf, &model, want, Kernel::Gemm);
                let (a, b) = (lanes.sum_log_lik, gemm.sum_log_lik);
                assert!((a - b).abs() <= 1e-12 * a.abs(), "d {d}: {a} vs {b}");
                assert_eq!(lanes.stats.len(), gemm.stats.len());
                let scale = lanes.stats.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for (i, (x, y)) in lanes.stats.iter().zip(&gemm.stats).enumerate() {
                    assert!((x - y).abs() <= 1e-11 * scale, "d {d}, statistic {i}: {x} vs {y}");
                }
            }
        }
    }

    fn median(mut v: Vec<f64>) -> f64 {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    /// `cargo test --release -p gmm-em -- --ignored --nocapture lanes_against_products`:
    /// one E-step with the M-step's sums, K = 10, one thread, the two kernels alternately.
    #[test]
    #[ignore = "a timing table, not a check"]
    fn lanes_against_products() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        println!("| d | N | lanes (ms) | faer (ms) | lanes / faer |");
        println!("| --- | --- | --- | --- | --- |");
        for d in [8, 10, 12, 14, 16, 20, 30, 64] {
            for n in [20_000, 100_000] {
                let (data, model) = problem(10, d, n, 1);
                let tf = identity(d);
                let reps = if d * n > 2_000_000 { 7 } else { 15 };
                let (mut tl, mut tg) = (Vec::new(), Vec::new());
                pool.install(|| {
                    for _ in 0..reps {
                        for (kernel, times) in [(Kernel::Lanes, &mut tl), (Kernel::Gemm, &mut tg)] {
                            let t = Instant::now();
                            std::hint::black_box(e_step_with(&data, &tf, &model, true, kernel));
                            times.push(t.elapsed().as_secs_f64() * 1e3);
                        }
                    }
                });
                let (l, g) = (median(tl), median(tg));
                println!("| {d} | {n} | {l:.2} | {g:.2} | {:.2} |", l / g);
            }
        }
    }
}
