//! The latent map's matrix products, dense and skipping zeros.
//!
//! The process's transition `F` is block-diagonal (the identity on the trial factors,
//! a 1 x 1 or 2 x 2 block per remainder), and so are its powers and the latent noise;
//! their dense products spent most of a calibrated prediction multiplying zeros. The
//! sparse forms add the same products in the same order and only leave out those with
//! a zero factor, so they give the dense forms' bits: every sum starts at `+0.0`, and a
//! zero product (the factors are finite) cannot change a partial sum then (`+0 + -0`
//! is `+0`; a sum that cancels to zero is `+0` too).

/// `out = a b` for `a` (`r x k`) and `b` (`k x c`), each entry summed from `+0.0`.
pub(super) fn mul(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            out[i * c + j] = (0..k).fold(0.0, |acc, x| acc + a[i * k + x] * b[x * c + j]);
        }
    }
}

/// `out = a b^T` for `a` (`r x k`) and `b` (`c x k`), each entry summed from `+0.0`:
/// the reference of [`mul_t_sparse_right`].
#[cfg(test)]
pub(super) fn mul_t(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            out[i * c + j] = (0..k).fold(0.0, |acc, x| acc + a[i * k + x] * b[j * k + x]);
        }
    }
}

/// [`mul`] skipping the zero entries of `a`: row `i` of the product accumulates
/// `a[i][x] b[x]` for the non-zero `a[i][x]`, in increasing `x`. The same bits for
/// finite `b`.
pub(super) fn mul_sparse_left(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        let row = &mut out[i * c..(i + 1) * c];
        row.fill(0.0);
        for x in 0..k {
            let v = a[i * k + x];
            if v != 0.0 {
                for (o, &w) in row.iter_mut().zip(&b[x * c..(x + 1) * c]) {
                    *o += v * w;
                }
            }
        }
    }
}

/// [`mul`] skipping the zero entries of `b`. The same bits for finite `a`.
pub(super) fn mul_sparse_right(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            out[i * c + j] = dot_skipping(&a[i * k..(i + 1) * k], |x| b[x * c + j]);
        }
    }
}

/// [`mul_t`] skipping the zero entries of `b`. The same bits for finite `a`.
pub(super) fn mul_t_sparse_right(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            out[i * c + j] = dot_skipping(&a[i * k..(i + 1) * k], |x| b[j * k + x]);
        }
    }
}

/// `sum_x row[x] b(x)` from `+0.0` in increasing `x`, leaving out the zero `b(x)`.
#[inline(always)]
fn dot_skipping(row: &[f64], b: impl Fn(usize) -> f64) -> f64 {
    let mut acc = 0.0;
    for (x, &v) in row.iter().enumerate() {
        let w = b(x);
        if w != 0.0 {
            acc += v * w;
        }
    }
    acc
}

/// [`gmm_core::linalg::congruence`] (`out = a s a^T`, `a` `m x d`, `s` `d x d`, both of
/// its sums from `+0.0`) skipping the zero entries of `a`. The same bits for finite `s`.
pub(super) fn congruence_sparse(a: &[f64], m: usize, d: usize, s: &[f64], tmp: &mut [f64], out: &mut [f64]) {
    for i in 0..m {
        let row = &mut tmp[i * d..(i + 1) * d];
        row.fill(0.0);
        for x in 0..d {
            let v = a[i * d + x];
            if v != 0.0 {
                for (o, &w) in row.iter_mut().zip(&s[x * d..(x + 1) * d]) {
                    *o += v * w;
                }
            }
        }
    }
    for i in 0..m {
        for j in 0..=i {
            let mut acc = 0.0;
            for x in 0..d {
                let v = a[j * d + x];
                if v != 0.0 {
                    acc += tmp[i * d + x] * v;
                }
            }
            out[i * m + j] = acc;
            out[j * m + i] = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gmm_core::linalg::congruence;

    /// Block-diagonal-like matrices: a deterministic spread of values with about two
    /// thirds exact zeros, some of them `-0.0`, and rows that cancel exactly.
    fn sparse(len: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..len)
            .map(|e| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                match state % 6 {
                    0 | 1 => 0.0,
                    2 => -0.0,
                    3 => 0.5 - (e % 4) as f64 * 0.25,
                    _ => (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5,
                }
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn sparse_products_are_the_dense_ones_bit_for_bit() {
        for (seed, (r, k, c)) in [(1, (1, 1, 1)), (2, (3, 5, 4)), (3, (6, 16, 16)), (4, (16, 16, 16)), (5, (7, 2, 9))] {
            let (a, b) = (sparse(r * k, seed), sparse(k * c, seed + 100));
            let (mut want, mut got) = (vec![0.0; r * c], vec![1.0; r * c]);
            mul(&a, &b, r, k, c, &mut want);
            mul_sparse_left(&a, &b, r, k, c, &mut got);
            assert_eq!(bits(&got), bits(&want), "left {r} x {k} x {c}");
            mul_sparse_right(&a, &b, r, k, c, &mut got);
            assert_eq!(bits(&got), bits(&want), "right {r} x {k} x {c}");
            let bt = sparse(c * k, seed + 200);
            mul_t(&a, &bt, r, k, c, &mut want);
            mul_t_sparse_right(&a, &bt, r, k, c, &mut got);
            assert_eq!(bits(&got), bits(&want), "transposed {r} x {k} x {c}");
            let (f, s) = (sparse(r * k, seed + 300), sparse(k * k, seed + 400));
            let (mut t1, mut t2) = (vec![0.0; r * k], vec![0.0; r * k]);
            let (mut o1, mut o2) = (vec![0.0; r * r], vec![2.0; r * r]);
            congruence(&f, r, k, &s, &mut t1, &mut o1);
            congruence_sparse(&f, r, k, &s, &mut t2, &mut o2);
            assert_eq!(bits(&o2), bits(&o1), "congruence {r} x {k}");
        }
        // Zeros of both signs in a result: `-0 + +0` and the all-zero row.
        let a = [0.0, -0.0, 1.0, -1.0];
        let b = [-0.0, 0.0, 0.0, -0.0];
        let (mut want, mut got) = ([0.0; 4], [0.0; 4]);
        mul(&a, &b, 2, 2, 2, &mut want);
        mul_sparse_left(&a, &b, 2, 2, 2, &mut got);
        assert_eq!(bits(&got), bits(&want));
        mul_sparse_right(&a, &b, 2, 2, 2, &mut got);
        assert_eq!(bits(&got), bits(&want));
    }
}
