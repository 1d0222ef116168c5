//! Small dense kernels for the many tiny matrices of this crate.
//!
//! Mixture work is dominated by thousands of d x d operations with d around 2..10
//! (reduction, propagation, conditioning). A general library pays for allocation and
//! dispatch on every call; these loops work on caller-owned row-major slices and
//! allocate nothing. See `docs/decisions.md` ("small-matrix kernel").
//!
//! Conventions: matrices are row-major `&[f64]` of length `d * d`; "packed" means
//! the lower triangle stored row by row, `p[i * (i + 1) / 2 + j]` for `j <= i`.

/// Index of `(i, j)`, `j <= i`, in a packed lower triangle.
#[inline(always)]
pub(crate) fn packed_index(i: usize, j: usize) -> usize {
    i * (i + 1) / 2 + j
}

/// Length of a packed lower triangle of a d x d matrix.
#[inline(always)]
pub(crate) fn packed_len(d: usize) -> usize {
    d * (d + 1) / 2
}

/// `ln(2 pi)`, the constant of every Gaussian log-density: `(2.0 * PI).ln()` bit for
/// bit, which is what scikit-learn's `np.log(2 * np.pi)` gives too (one ulp below the
/// correctly rounded `ln(2 pi)`, since `2.0 * PI` is itself rounded down). One constant
/// for every crate, so log-densities computed in different places agree to the bit.
pub const LN_2PI: f64 = f64::from_bits(0x3ffd_67f1_c864_beb4);

/// Relative threshold under which a Cholesky pivot counts as zero: the conditional
/// variance of a coordinate given the earlier ones is below `1e-13` of its own
/// variance, i.e. the matrix is singular to within the rounding of its entries.
pub const PIVOT_RTOL: f64 = 1e-13;

/// Lower Cholesky factor of the symmetric matrix `a` (row-major, only the lower
/// triangle is read) written into `l` (upper triangle set to zero).
///
/// Returns `false` when a pivot is not clearly positive (relative to the original
/// diagonal entry, see [`PIVOT_RTOL`]): the matrix is singular or indefinite.
pub fn cholesky(a: &[f64], d: usize, l: &mut [f64]) -> bool {
    debug_assert!(a.len() >= d * d && l.len() >= d * d);
    for i in 0..d {
        for j in 0..=i {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            if i == j {
                let scale = a[i * d + i];
                if !(s > PIVOT_RTOL * scale) || !(scale > 0.0) {
                    return false;
                }
                l[i * d + i] = s.sqrt();
            } else {
                l[i * d + j] = s / l[j * d + j];
            }
        }
        for j in i + 1..d {
            l[i * d + j] = 0.0;
        }
    }
    true
}

/// `ln det` of a matrix from its lower Cholesky factor.
#[inline]
pub fn log_det_from_cholesky(l: &[f64], d: usize) -> f64 {
    let mut s = 0.0;
    for i in 0..d {
        s += l[i * d + i].ln();
    }
    2.0 * s
}

/// Solves `L y = b` in place (forward substitution) for lower-triangular `L`.
#[inline]
pub fn solve_lower_in_place(l: &[f64], d: usize, b: &mut [f64]) {
    for i in 0..d {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * d + k] * b[k];
        }
        b[i] = s / l[i * d + i];
    }
}

/// Solves `L^T y = b` in place (back substitution) for lower-triangular `L`: with
/// [`solve_lower_in_place`], a solve with `L L^T` and no inverse formed.
#[inline]
pub fn solve_lower_transpose_in_place(l: &[f64], d: usize, b: &mut [f64]) {
    for i in (0..d).rev() {
        let mut s = b[i];
        for k in i + 1..d {
            s -= l[k * d + i] * b[k];
        }
        b[i] = s / l[i * d + i];
    }
}

/// `out = L^-1` for lower-triangular `L` with a non-zero diagonal (column by column
/// forward substitution; `out` is lower-triangular too, its upper triangle zeroed).
///
/// For EM's E-step, which applies `L^-1` to every sample: a matrix-vector product per
/// sample vectorises across samples, where a substitution per sample would not.
pub fn invert_lower(l: &[f64], d: usize, out: &mut [f64]) {
    out[..d * d].iter_mut().for_each(|v| *v = 0.0);
    for col in 0..d {
        for i in col..d {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for p in col..i {
                s -= l[i * d + p] * out[p * d + col];
            }
            out[i * d + col] = s / l[i * d + i];
        }
    }
}

/// Relative size under which a pivot of [`semidefinite_cholesky`] counts as zero: the
/// conditional variance of a coordinate given the earlier ones is below `1e-14` of its
/// own variance.
pub const SEMIDEFINITE_PIVOT_RTOL: f64 = 1e-14;

/// A lower Cholesky factor `L` (`L L^T = A`) of a symmetric positive *semi*-definite
/// `a`, written into `l` (`d x d`, every entry set): a pivot at or below
/// [`SEMIDEFINITE_PIVOT_RTOL`] of its diagonal entry leaves its column zero, so the
/// coordinate is an exact function of the earlier ones (the form the
/// quasi-Monte-Carlo box probability needs for a singular covariance). Where
/// [`cholesky`] would reject the matrix, this still returns a factor of it.
pub fn semidefinite_cholesky(a: &[f64], d: usize, l: &mut [f64]) {
    l[..d * d].iter_mut().for_each(|v| *v = 0.0);
    for j in 0..d {
        let mut pivot = a[j * d + j];
        for k in 0..j {
            pivot -= l[j * d + k] * l[j * d + k];
        }
        if !(pivot > SEMIDEFINITE_PIVOT_RTOL * a[j * d + j]) {
            continue; // column j stays zero
        }
        let ljj = pivot.sqrt();
        l[j * d + j] = ljj;
        for i in j + 1..d {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            l[i * d + j] = s / ljj;
        }
    }
}

/// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations.
///
/// Returns the eigenvalues (unsorted) and writes the eigenvectors as the columns of
/// `vectors` (row-major d x d). Jacobi is slow for large d but unconditionally
/// accurate for the small matrices here, including singular and indefinite ones,
/// which is what validation and the common-range projection need.
pub fn symmetric_eigen(a: &[f64], d: usize, vectors: &mut [f64]) -> Vec<f64> {
    let mut work = vec![0.0; d * d];
    let mut values = vec![0.0; d];
    symmetric_eigen_into(a, d, &mut work, vectors, &mut values);
    values
}

/// [`symmetric_eigen`] without allocation: `work` holds `d * d`, `values` `d`.
pub fn symmetric_eigen_into(a: &[f64], d: usize, work: &mut [f64], vectors: &mut [f64], values: &mut [f64]) {
    let m = work;
    m[..d * d].copy_from_slice(&a[..d * d]);
    // The eigenvectors are rotated as rows (of the transpose), which are contiguous, and
    // transposed at the end: the same operations on the same entries as rotating columns.
    for i in 0..d {
        for j in 0..d {
            vectors[i * d + j] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _sweep in 0..100 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..d {
            diag += m[i * d + i] * m[i * d + i];
            for j in 0..i {
                off += m[i * d + j] * m[i * d + j];
            }
        }
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..d {
            for q in p + 1..d {
                let apq = m[p * d + q];
                if apq == 0.0 {
                    continue;
                }
                let app = m[p * d + p];
                let aqq = m[q * d + q];
                // Rotation angle that zeroes m[p][q] (Golub & Van Loan, alg. 8.4.1).
                let tau = (aqq - app) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                for k in 0..d {
                    let mkp = m[k * d + p];
                    let mkq = m[k * d + q];
                    m[k * d + p] = c * mkp - s * mkq;
                    m[k * d + q] = s * mkp + c * mkq;
                }
                for k in 0..d {
                    let mpk = m[p * d + k];
                    let mqk = m[q * d + k];
                    m[p * d + k] = c * mpk - s * mqk;
                    m[q * d + k] = s * mpk + c * mqk;
                }
                let (head, tail) = vectors[..d * d].split_at_mut(q * d);
                for (vkp, vkq) in head[p * d..(p + 1) * d].iter_mut().zip(&mut tail[..d]) {
                    let (x, y) = (*vkp, *vkq);
                    *vkp = c * x - s * y;
                    *vkq = s * x + c * y;
                }
            }
        }
    }
    for i in 0..d {
        for j in 0..i {
            vectors.swap(i * d + j, j * d + i);
        }
    }
    for i in 0..d {
        values[i] = m[i * d + i];
    }
}

/// `out = A S A^T` for `A` (m x d) and symmetric `S` (d x d); `tmp` holds m x d.
/// The result is symmetrised exactly.
pub fn congruence(a: &[f64], m: usize, d: usize, s: &[f64], tmp: &mut [f64], out: &mut [f64]) {
    // The state sizes of the paper's multirotor and of small latent augmentations: the
    // same sums in the same order, with the loop bounds known to the compiler.
    match (m, d) {
        (6, 6) => congruence_sized(a, 6, 6, s, tmp, out),
        (8, 8) => congruence_sized(a, 8, 8, s, tmp, out),
        _ => congruence_sized(a, m, d, s, tmp, out),
    }
}

/// [`congruence`]'s loops, inlined into each size's call (so that constant sizes
/// unroll), on slices cut to size first (so that the indexing needs no checks).
#[inline(always)]
fn congruence_sized(a: &[f64], m: usize, d: usize, s: &[f64], tmp: &mut [f64], out: &mut [f64]) {
    let (a, s, tmp, out) = (&a[..m * d], &s[..d * d], &mut tmp[..m * d], &mut out[..m * m]);
    for i in 0..m {
        for j in 0..d {
            let mut acc = 0.0;
            for k in 0..d {
                acc += a[i * d + k] * s[k * d + j];
            }
            tmp[i * d + j] = acc;
        }
    }
    for i in 0..m {
        for j in 0..=i {
            let mut acc = 0.0;
            for k in 0..d {
                acc += tmp[i * d + k] * a[j * d + k];
            }
            out[i * m + j] = acc;
            out[j * m + i] = acc;
        }
    }
}

/// `out = A x` for `A` (m x d).
pub fn mat_vec(a: &[f64], m: usize, d: usize, x: &[f64], out: &mut [f64]) {
    for i in 0..m {
        let mut acc = 0.0;
        for k in 0..d {
            acc += a[i * d + k] * x[k];
        }
        out[i] = acc;
    }
}

/// `ln(sum(exp(v)))` without overflow; `-inf` for an empty or all `-inf` input.
pub fn log_sum_exp(v: &[f64]) -> f64 {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return f64::NEG_INFINITY;
    }
    let s: f64 = v.iter().map(|&x| (x - max).exp()).sum();
    max + s.ln()
}

/// Solves the symmetric positive-definite block-tridiagonal system `A x = b` in place,
/// `g` blocks of size `r`: `diag` holds the diagonal blocks `A[i][i]` (`g` row-major
/// `r x r` blocks), `lower` the blocks below them, `A[i + 1][i]` (`g - 1` blocks);
/// both are overwritten by the block Cholesky factors. `b` (`g r` entries) becomes `x`.
///
/// Block Cholesky costs `O(g r^3)` where a dense solve would cost `O((g r)^3)`: the
/// normal equations of loadings on a hat-function basis are this shape. Returns
/// `false` (with `b` unspecified) when a pivot block is not positive definite.
pub fn solve_block_tridiagonal(diag: &mut [f64], lower: &mut [f64], r: usize, g: usize, b: &mut [f64]) -> bool {
    debug_assert!(diag.len() >= g * r * r && lower.len() >= g.saturating_sub(1) * r * r && b.len() >= g * r);
    let rr = r * r;
    let mut l = vec![0.0; rr];
    let mut row = vec![0.0; r];
    for i in 0..g {
        if i > 0 {
            // M = A[i][i-1] L_{i-1}^-T, row by row (L_{i-1} m^T = e^T), then
            // A[i][i] -= M M^T.
            let (done, rest) = diag.split_at_mut(i * rr);
            let prev = &done[(i - 1) * rr..];
            let m = &mut lower[(i - 1) * rr..i * rr];
            for a in 0..r {
                row.copy_from_slice(&m[a * r..(a + 1) * r]);
                solve_lower_in_place(prev, r, &mut row);
                m[a * r..(a + 1) * r].copy_from_slice(&row);
            }
            let d = &mut rest[..rr];
            for a in 0..r {
                for c in 0..=a {
                    let s: f64 = (0..r).map(|k| m[a * r + k] * m[c * r + k]).sum();
                    d[a * r + c] -= s;
                    d[c * r + a] = d[a * r + c];
                }
            }
        }
        let d = &mut diag[i * rr..(i + 1) * rr];
        if !cholesky(d, r, &mut l) {
            return false;
        }
        d.copy_from_slice(&l);
    }
    // Forward: y_i = L_i^-1 (b_i - M_i y_{i-1}).
    for i in 0..g {
        if i > 0 {
            let (done, rest) = b.split_at_mut(i * r);
            let y = &done[(i - 1) * r..];
            let m = &lower[(i - 1) * rr..i * rr];
            for a in 0..r {
                rest[a] -= (0..r).map(|k| m[a * r + k] * y[k]).sum::<f64>();
            }
        }
        solve_lower_in_place(&diag[i * rr..(i + 1) * rr], r, &mut b[i * r..(i + 1) * r]);
    }
    // Backward: x_i = L_i^-T (y_i - M_{i+1}^T x_{i+1}).
    for i in (0..g).rev() {
        if i + 1 < g {
            let (head, tail) = b.split_at_mut((i + 1) * r);
            let x = &tail[..r];
            let m = &lower[i * rr..(i + 1) * rr];
            for c in 0..r {
                head[i * r + c] -= (0..r).map(|a| m[a * r + c] * x[a]).sum::<f64>();
            }
        }
        solve_lower_transpose_in_place(&diag[i * rr..(i + 1) * rr], r, &mut b[i * r..(i + 1) * r]);
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The congruence at the sizes it specialises (and one it does not) adds the same
    /// terms in the same order as the plain triple loop: the same bits.
    #[test]
    fn congruences_are_the_plain_loops_bit_for_bit() {
        for d in [5usize, 6, 8] {
            let a: Vec<f64> = (0..d * d).map(|k| ((k * 37 % 19) as f64 - 9.0) / 7.0 + 1e-3 * k as f64).collect();
            let s: Vec<f64> = (0..d * d)
                .map(|e| 1.0 / (1.0 + (e / d) as f64 + (e % d) as f64) + if e / d == e % d { 0.3 } else { 0.0 })
                .collect();
            let (mut tmp, mut got) = (vec![0.0; d * d], vec![0.0; d * d]);
            congruence(&a, d, d, &s, &mut tmp, &mut got);
            let as_: Vec<f64> =
                (0..d * d).map(|e| (0..d).fold(0.0, |acc, k| acc + a[(e / d) * d + k] * s[k * d + e % d])).collect();
            for i in 0..d {
                for j in 0..d {
                    let (r, c) = (i.max(j), i.min(j));
                    let want = (0..d).fold(0.0, |acc, k| acc + as_[r * d + k] * a[c * d + k]);
                    assert_eq!(got[i * d + j].to_bits(), want.to_bits(), "d = {d}, ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn cholesky_reconstructs() {
        let a = [4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0];
        let mut l = [0.0; 9];
        assert!(cholesky(&a, 3, &mut l));
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((s - a[i * 3 + j]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn cholesky_rejects_singular_and_indefinite() {
        let singular = [1.0, 1.0, 1.0, 1.0];
        let indefinite = [1.0, 2.0, 2.0, 1.0];
        let mut l = [0.0; 4];
        assert!(!cholesky(&singular, 2, &mut l));
        assert!(!cholesky(&indefinite, 2, &mut l));
    }

    #[test]
    fn ln_2pi_is_the_computed_value_bit_for_bit() {
        assert_eq!(LN_2PI.to_bits(), (2.0 * std::f64::consts::PI).ln().to_bits());
    }

    /// `L L^T` of a lower factor, row-major.
    fn gram(l: &[f64], d: usize) -> Vec<f64> {
        let mut out = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                out[i * d + j] = (0..d).map(|k| l[i * d + k] * l[j * d + k]).sum();
            }
        }
        out
    }

    #[test]
    fn triangular_solves_invert_l_and_l_transpose() {
        let a = [4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0];
        let mut l = [0.0; 9];
        assert!(cholesky(&a, 3, &mut l));
        let b = [1.0, -2.0, 0.5];
        let mut y = b;
        solve_lower_in_place(&l, 3, &mut y);
        solve_lower_transpose_in_place(&l, 3, &mut y);
        // y = A^-1 b, so A y = b.
        for i in 0..3 {
            let ay: f64 = (0..3).map(|j| a[i * 3 + j] * y[j]).sum();
            assert!((ay - b[i]).abs() < 1e-14, "row {i}: {ay} vs {}", b[i]);
        }
        // L^T alone: L^T y = b.
        let mut y = b;
        solve_lower_transpose_in_place(&l, 3, &mut y);
        for i in 0..3 {
            let lty: f64 = (0..3).map(|k| l[k * 3 + i] * y[k]).sum();
            assert!((lty - b[i]).abs() < 1e-14);
        }
    }

    #[test]
    fn invert_lower_gives_the_inverse_factor() {
        let a = [4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0];
        let mut l = [0.0; 9];
        assert!(cholesky(&a, 3, &mut l));
        // Stale values in `out` must not leak into the result.
        let mut inv = [7.0; 9];
        invert_lower(&l, 3, &mut inv);
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|p| inv[i * 3 + p] * l[p * 3 + j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14, "({i}, {j}): {s}");
                if j > i {
                    assert_eq!(inv[i * 3 + j], 0.0);
                }
            }
        }
    }

    #[test]
    fn semidefinite_cholesky_factors_singular_matrices() {
        // Definite: a factor that reconstructs the matrix, like `cholesky`'s.
        let a = [4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0];
        let mut l = [9.0; 9];
        semidefinite_cholesky(&a, 3, &mut l);
        let mut want = [0.0; 9];
        assert!(cholesky(&a, 3, &mut want));
        for (x, y) in l.iter().zip(&want) {
            assert!((x - y).abs() < 1e-15, "{x} vs {y}");
        }
        // Rank 2: the third coordinate is x0 + x1, `cholesky` rejects it; the second
        // pivot is exactly zero for a duplicated coordinate.
        let s = [1.0, 0.3, 1.3, 0.3, 2.0, 2.3, 1.3, 2.3, 3.6];
        assert!(!cholesky(&s, 3, &mut want));
        semidefinite_cholesky(&s, 3, &mut l);
        assert_eq!(l[2 * 3 + 2], 0.0, "the dependent coordinate's pivot is zero");
        for (x, y) in gram(&l, 3).iter().zip(&s) {
            assert!((x - y).abs() < 1e-14, "{x} vs {y}");
        }
        let dup = [1.0, 1.0, 1.0, 1.0];
        let mut l2 = [5.0; 4];
        semidefinite_cholesky(&dup, 2, &mut l2);
        assert_eq!(l2, [1.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn jacobi_eigenvalues() {
        let a = [2.0, 1.0, 1.0, 2.0];
        let mut v = [0.0; 4];
        let mut e = symmetric_eigen(&a, 2, &mut v);
        e.sort_by(f64::total_cmp);
        assert!((e[0] - 1.0).abs() < 1e-14 && (e[1] - 3.0).abs() < 1e-14);
    }

    /// The eigenvectors, rotated as rows and transposed, are the bits of rotating them
    /// as columns (the plain Jacobi sweep, written out here).
    #[test]
    fn jacobi_rotates_the_vectors_as_columns_would() {
        let d = 7;
        let mut a = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..=i {
                let v = ((i * 31 + j * 17) % 23) as f64 / 7.0 - 1.5 + if i == j { 3.0 } else { 0.0 };
                (a[i * d + j], a[j * d + i]) = (v, v);
            }
        }
        let (mut m, mut want) = (a.clone(), vec![0.0; d * d]);
        for i in 0..d {
            want[i * d + i] = 1.0;
        }
        for _ in 0..100 {
            let (mut off, mut diag) = (0.0, 0.0);
            for i in 0..d {
                diag += m[i * d + i] * m[i * d + i];
                for j in 0..i {
                    off += m[i * d + j] * m[i * d + j];
                }
            }
            if off <= 1e-30 * diag || off == 0.0 {
                break;
            }
            for p in 0..d {
                for q in p + 1..d {
                    let apq = m[p * d + q];
                    if apq == 0.0 {
                        continue;
                    }
                    let tau = (m[q * d + q] - m[p * d + p]) / (2.0 * apq);
                    let t = if tau == 0.0 { 1.0 } else { tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt()) };
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = t * c;
                    for k in 0..d {
                        let (x, y) = (m[k * d + p], m[k * d + q]);
                        (m[k * d + p], m[k * d + q]) = (c * x - s * y, s * x + c * y);
                    }
                    for k in 0..d {
                        let (x, y) = (m[p * d + k], m[q * d + k]);
                        (m[p * d + k], m[q * d + k]) = (c * x - s * y, s * x + c * y);
                    }
                    for k in 0..d {
                        let (x, y) = (want[k * d + p], want[k * d + q]);
                        (want[k * d + p], want[k * d + q]) = (c * x - s * y, s * x + c * y);
                    }
                }
            }
        }
        let mut v = vec![0.0; d * d];
        let e = symmetric_eigen(&a, d, &mut v);
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&v), bits(&want));
        assert_eq!(bits(&e), bits(&(0..d).map(|i| m[i * d + i]).collect::<Vec<_>>()));
    }

    /// Distance in units in the last place between two positive finite values.
    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[f64::NEG_INFINITY]), f64::NEG_INFINITY);
    }

    #[test]
    fn block_tridiagonal_solve_matches_the_dense_solve() {
        // Three 2 x 2 blocks of a diagonally dominant SPD matrix.
        let (r, g) = (2, 3);
        let n = r * g;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = 4.0 + i as f64;
        }
        let off = [(0, 2, 0.5), (1, 2, -0.3), (1, 3, 0.7), (2, 4, 0.2), (3, 5, -0.4), (0, 1, 0.1), (4, 5, 0.3)];
        for &(i, j, v) in &off {
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
        let want_x: Vec<f64> = (0..n).map(|i| 1.0 - 0.3 * i as f64).collect();
        let mut b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| a[i * n + j] * want_x[j]).sum()).collect();
        let mut diag = vec![0.0; g * r * r];
        let mut lower = vec![0.0; (g - 1) * r * r];
        for blk in 0..g {
            for p in 0..r {
                for q in 0..r {
                    diag[blk * r * r + p * r + q] = a[(blk * r + p) * n + blk * r + q];
                    if blk + 1 < g {
                        lower[blk * r * r + p * r + q] = a[((blk + 1) * r + p) * n + blk * r + q];
                    }
                }
            }
        }
        assert!(solve_block_tridiagonal(&mut diag, &mut lower, r, g, &mut b));
        for (x, y) in b.iter().zip(&want_x) {
            assert!((x - y).abs() < 1e-13, "{x} vs {y}");
        }
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!solve_block_tridiagonal(&mut bad, &mut [], 2, 1, &mut [0.0, 0.0]));
    }
}
