//! The factor E-step's sums, ordered so that independent sums run side by side.
//!
//! A trial's posterior precision is `I + sum_k lam_k lam_k^T / psi_k` over its rows
//! (`lam_k`: `r` loadings). Summed row by row, every row loads and stores the whole
//! triangle; here each `T x T` block of the triangle is summed over all rows in
//! registers instead (rows padded to a multiple of the tile; `T` is 1 or 2 for one or
//! two factors, else 4). The posterior's
//! covariance and mean are dot products, each a chain of dependent additions; here the
//! entries are summed a term at a time across the whole row, so the chains overlap.
//! Every entry still adds the same products in the same order (from `-0.0`, as
//! `Iterator::sum` does), so the results are the same bits as the plain loops.

/// The side of the tiles for `r` factors; rows are padded with zeros to a multiple of
/// it.
#[inline(always)]
fn tile_side(r: usize) -> usize {
    r.clamp(1, 4).next_power_of_two()
}

/// The padded length of a row of `r` loadings.
#[inline(always)]
pub(super) fn padded(r: usize) -> usize {
    r.div_ceil(tile_side(r)) * tile_side(r)
}

/// One trial's rows for the E-step: the knots' loadings (`g x m x r`), each row's hat
/// weights, `1 / psi` and `eps / psi` (`m` per row).
pub(super) struct TrialRows<'a> {
    pub loadings: &'a [f64],
    pub hats: &'a [(usize, f64)],
    pub inv_psi: &'a [f64],
    pub e: &'a [f64],
    pub m: usize,
    pub g: usize,
    pub r: usize,
}

impl TrialRows<'_> {
    /// Writes the rows' loadings into `lam` (`m` rows of [`padded`] length per row; the
    /// padding is left alone), adds `sum_k lam_k e_k` to `rhs` ([`padded`] long) and
    /// `sum_k (lam_k / psi_k) lam_k^T` to the lower triangle of `prec` (`r x r`,
    /// row-major; the upper triangle is left alone).
    pub fn sums(&self, lam: &mut [f64], rhs: &mut [f64], prec: &mut [f64]) {
        super::simd::dispatch(Sums { rows: self, lam, rhs, prec });
    }
}

/// [`TrialRows::sums`] as a dispatched kernel.
struct Sums<'a, 'b> {
    rows: &'a TrialRows<'b>,
    lam: &'a mut [f64],
    rhs: &'a mut [f64],
    prec: &'a mut [f64],
}

impl pulp::WithSimd for Sums<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let rows = self.rows;
        row_loadings(rows.loadings, rows.hats, rows.m, rows.g, rows.r, self.lam);
        match tile_side(rows.r) {
            1 => self.tiles::<1>(),
            2 => self.tiles::<2>(),
            _ => self.tiles::<4>(),
        }
    }
}

impl Sums<'_, '_> {
    /// The right-hand side and the precision in tiles of side `T`.
    #[inline(always)]
    fn tiles<const T: usize>(self) {
        add_rhs::<T>(self.lam, self.rows.e, self.rhs);
        add_gram::<T>(self.lam, self.rows.inv_psi, self.rows.r, self.prec);
    }
}

/// `Lambda(t_k)` of rows with hat weights `hats` from the knots' `loadings`: `m` rows of
/// `r` loadings each, written into the first `r` entries of each [`padded`]-long row of
/// `out`.
#[inline(always)]
fn row_loadings(loadings: &[f64], hats: &[(usize, f64)], m: usize, g: usize, r: usize, out: &mut [f64]) {
    let w = padded(r);
    for (lam, &(i, t)) in out.chunks_exact_mut(m * w).zip(hats) {
        let j = (i + 1).min(g - 1);
        let (la, lb) = (&loadings[i * m * r..(i + 1) * m * r], &loadings[j * m * r..(j + 1) * m * r]);
        for ((row, a), b) in lam.chunks_exact_mut(w).zip(la.chunks_exact(r)).zip(lb.chunks_exact(r)) {
            for ((o, x), y) in row.iter_mut().zip(a).zip(b) {
                *o = (1.0 - t) * x + t * y;
            }
        }
    }
}

/// Adds `sum_k (lam_k / psi_k) lam_k^T` to the lower triangle of `prec` (`r x r`,
/// row-major; the upper triangle is left alone), for rows `lam` of [`padded`] length
/// (zero beyond `r`) and their `inv_psi = 1 / psi`.
#[inline(always)]
fn add_gram<const T: usize>(lam: &[f64], inv_psi: &[f64], r: usize, prec: &mut [f64]) {
    for a0 in (0..r).step_by(T) {
        for b0 in (0..=a0).step_by(T) {
            let inside = |i: usize, j: usize| a0 + i < r && b0 + j <= a0 + i;
            let mut acc = [[0.0; T]; T];
            for (i, row) in acc.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate().filter(|&(j, _)| inside(i, j)) {
                    *x = prec[(a0 + i) * r + b0 + j];
                }
            }
            tile::<T>(lam, inv_psi, padded(r), a0, b0, &mut acc);
            for (i, row) in acc.iter().enumerate() {
                for (j, &x) in row.iter().enumerate().filter(|&(j, _)| inside(i, j)) {
                    prec[(a0 + i) * r + b0 + j] = x;
                }
            }
        }
    }
}

/// Adds `sum_k lam_k e_k` to `rhs` (the padded length of the rows), for rows `lam` of
/// [`padded`] length, each entry summed over the rows in order in a register.
#[inline(always)]
fn add_rhs<const T: usize>(lam: &[f64], e: &[f64], rhs: &mut [f64]) {
    let width = rhs.len();
    for a0 in (0..width).step_by(T) {
        let mut acc: [f64; T] = rhs[a0..a0 + T].try_into().expect("a tile of the padded row");
        for (row, &ek) in lam.chunks_exact(width).zip(e) {
            for (x, &l) in acc.iter_mut().zip(&row[a0..a0 + T]) {
                *x += l * ek;
            }
        }
        rhs[a0..a0 + T].copy_from_slice(&acc);
    }
}

/// `acc[i][j] += sum_k (lam_k[a0 + i] inv_psi_k) lam_k[b0 + j]`, row by row.
#[inline(always)]
fn tile<const T: usize>(lam: &[f64], inv_psi: &[f64], width: usize, a0: usize, b0: usize, acc: &mut [[f64; T]; T]) {
    for (row, &inv) in lam.chunks_exact(width).zip(inv_psi) {
        let s: &[f64; T] = row[a0..a0 + T].try_into().expect("a tile of the padded row");
        let l: &[f64; T] = row[b0..b0 + T].try_into().expect("a tile of the padded row");
        for (out, &si) in acc.iter_mut().zip(s) {
            let si = si * inv;
            for (x, &lj) in out.iter_mut().zip(l) {
                *x += si * lj;
            }
        }
    }
}

/// `cov = L^-T L^-1` from `inv_l = L^-1` (lower, `r x r`): entry `(a, b)` is `sum_{k >=
/// max(a, b)} inv_l[k][a] inv_l[k][b]`, summed in increasing `k`. Entries `(a, b)` and
/// `(b, a)` add the same products in the same order, so `cov` is exactly symmetric.
pub(super) fn covariance_from_inverse_factor(inv_l: &[f64], r: usize, cov: &mut [f64]) {
    cov[..r * r].fill(-0.0);
    for k in 0..r {
        let row = &inv_l[k * r..k * r + k + 1];
        for (a, &x) in row.iter().enumerate() {
            for (c, &y) in cov[a * r..a * r + k + 1].iter_mut().zip(row) {
                *c += x * y;
            }
        }
    }
}

/// `out = s x` for an exactly symmetric `s` (`r x r`): `out[a] = sum_b s[a][b] x[b]`,
/// summed in increasing `b`, reading `s[a][b]` as `s[b][a]` (row `b`).
pub(super) fn times_symmetric(s: &[f64], x: &[f64], out: &mut [f64]) {
    let r = x.len();
    out[..r].fill(-0.0);
    for (row, &xb) in s.chunks_exact(r).zip(x) {
        for (o, &v) in out.iter_mut().zip(row) {
            *o += v * xb;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The covariance and mean equal the plain dot products bit for bit.
    #[test]
    fn the_moments_are_the_plain_dot_products() {
        for r in [1, 2, 5, 12] {
            let inv_l: Vec<f64> =
                (0..r * r).map(|e| if e % r <= e / r { ((e * 7919) % 23) as f64 / 7.0 - 1.1 } else { 0.0 }).collect();
            let x: Vec<f64> = (0..r).map(|a| 0.37 * a as f64 - 0.9).collect();
            let want: Vec<f64> = (0..r * r)
                .map(|e| {
                    let (a, b) = (e / r, e % r);
                    (a.max(b)..r).map(|k| inv_l[k * r + a] * inv_l[k * r + b]).sum()
                })
                .collect();
            let want_mean: Vec<f64> = (0..r).map(|a| (0..r).map(|b| want[a * r + b] * x[b]).sum()).collect();
            let (mut cov, mut mean) = (vec![f64::NAN; r * r], vec![f64::NAN; r]);
            covariance_from_inverse_factor(&inv_l, r, &mut cov);
            times_symmetric(&cov, &x, &mut mean);
            assert_eq!(
                cov.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            assert_eq!(
                mean.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want_mean.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    /// The tiled sums equal the row-by-row ones bit for bit, for sizes around the
    /// tile's.
    #[test]
    fn the_tiled_gram_is_the_row_by_row_sum() {
        for r in [1, 2, 3, 4, 5, 8, 9, 12] {
            let n = 37;
            let lam: Vec<f64> = (0..n * r).map(|i| ((i * 7919) % 101) as f64 / 37.0 - 1.3).collect();
            let psi: Vec<f64> = (0..n).map(|k| 0.3 + (k % 5) as f64 * 0.21).collect();
            let mut want = vec![0.0; r * r];
            for a in 0..r {
                want[a * r + a] = 1.0;
            }
            for k in 0..n {
                let (row, inv) = (&lam[k * r..(k + 1) * r], 1.0 / psi[k]);
                for a in 0..r {
                    for b in 0..=a {
                        want[a * r + b] += row[a] * inv * row[b];
                    }
                }
            }
            let mut got = vec![0.0; r * r];
            for a in 0..r {
                got[a * r + a] = 1.0;
                for b in a + 1..r {
                    got[a * r + b] = f64::NAN;
                }
            }
            let w = padded(r);
            let mut rows = vec![0.0; n * w];
            for k in 0..n {
                rows[k * w..k * w + r].copy_from_slice(&lam[k * r..(k + 1) * r]);
            }
            let inv: Vec<f64> = psi.iter().map(|p| 1.0 / p).collect();
            match tile_side(r) {
                1 => add_gram::<1>(&rows, &inv, r, &mut got),
                2 => add_gram::<2>(&rows, &inv, r, &mut got),
                _ => add_gram::<4>(&rows, &inv, r, &mut got),
            }
            let e: Vec<f64> = (0..n).map(|k| (((k * 31) % 13) as f64 / 6.0 - 1.0) * inv[k]).collect();
            let mut rhs = vec![0.0; w];
            match tile_side(r) {
                1 => add_rhs::<1>(&rows, &e, &mut rhs),
                2 => add_rhs::<2>(&rows, &e, &mut rhs),
                _ => add_rhs::<4>(&rows, &e, &mut rhs),
            }
            let want_rhs: Vec<f64> = (0..r).map(|a| (0..n).fold(0.0, |acc, k| acc + lam[k * r + a] * e[k])).collect();
            assert_eq!(rhs[..r], want_rhs[..], "r = {r}");
            assert!(rhs[r..].iter().all(|&v| v == 0.0), "the padding stays zero");
            for a in 0..r {
                assert_eq!(got[a * r..a * r + a + 1], want[a * r..a * r + a + 1], "r = {r}, row {a}");
                assert!(got[a * r + a + 1..(a + 1) * r].iter().all(|v| v.is_nan()), "the upper triangle is left alone");
            }
        }
    }
}
