//! The loadings M-step's blocks: `E[f f^T]` of each trial, weighted per knot and input,
//! summed over the trials.
//!
//! Trial by trial, every trial would load and store every block. Here each block is
//! summed over all trials at once, up to 8 entries at a time in registers, adding the
//! same products in the same order (trials in turn, zero weights skipped): the same
//! bits.

/// Entries of a block of `len` summed side by side (1, 2, 4 or 8); the packed blocks are
/// padded to a multiple.
fn lanes(len: usize) -> usize {
    len.max(1).next_power_of_two().min(8)
}

/// The padded length of a packed block of `len` entries.
pub(super) fn padded(len: usize) -> usize {
    len.div_ceil(lanes(len)) * lanes(len)
}

/// `diag[b] = sum_s wd[s][b] t_s` and `pair[b] = sum_s wp[s][b] t_s` for every block `b`
/// (`wd`, `wp`: one row of block weights per trial; `t`: one [`padded`] packed block
/// per trial, of length `width`), the trials in order and zero weights skipped.
pub(super) fn weighted_sums(wd: &[f64], wp: &[f64], t: &[f64], width: usize, diag: &mut [f64], pair: &mut [f64]) {
    super::simd::dispatch(Sums { wd, wp, t, width, diag, pair });
}

/// [`weighted_sums`] as a dispatched kernel.
struct Sums<'a> {
    wd: &'a [f64],
    wp: &'a [f64],
    t: &'a [f64],
    width: usize,
    diag: &'a mut [f64],
    pair: &'a mut [f64],
}

impl pulp::WithSimd for Sums<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        sums_here(self.wd, self.wp, self.t, self.width, self.diag, self.pair);
    }
}

/// The body of [`weighted_sums`], with `width` a multiple of `lanes(width)` (each
/// block's lanes, one per entry, are independent: any count gives the same bits).
#[inline(always)]
fn sums_here(wd: &[f64], wp: &[f64], t: &[f64], width: usize, diag: &mut [f64], pair: &mut [f64]) {
    match lanes(width) {
        1 => sums_in::<1>(wd, wp, t, width, diag, pair),
        2 => sums_in::<2>(wd, wp, t, width, diag, pair),
        4 => sums_in::<4>(wd, wp, t, width, diag, pair),
        _ => sums_in::<8>(wd, wp, t, width, diag, pair),
    }
}

/// [`sums_here`] `L` entries at a time.
#[inline(always)]
fn sums_in<const L: usize>(wd: &[f64], wp: &[f64], t: &[f64], width: usize, diag: &mut [f64], pair: &mut [f64]) {
    let blocks = diag.len() / width.max(1);
    if blocks == 0 {
        return;
    }
    let rows = wd.chunks_exact(blocks).zip(wp.chunks_exact(blocks)).zip(t.chunks_exact(width));
    for (b, (out_d, out_p)) in diag.chunks_exact_mut(width).zip(pair.chunks_exact_mut(width)).enumerate() {
        for c0 in (0..width).step_by(L) {
            let (mut acc_d, mut acc_p) = ([0.0; L], [0.0; L]);
            for ((wd, wp), ts) in rows.clone() {
                let ts: &[f64; L] = ts[c0..c0 + L].try_into().expect("blocks are padded");
                add_lanes(&mut acc_d, wd[b], ts);
                add_lanes(&mut acc_p, wp[b], ts);
            }
            out_d[c0..c0 + L].copy_from_slice(&acc_d);
            out_p[c0..c0 + L].copy_from_slice(&acc_p);
        }
    }
}

/// `acc += v t` (each term `v * t_j`), unless `v` is zero.
#[inline(always)]
fn add_lanes<const L: usize>(acc: &mut [f64; L], v: f64, t: &[f64; L]) {
    if v != 0.0 {
        for (a, x) in acc.iter_mut().zip(t) {
            *a += v * x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sums equal the trial-by-trial ones bit for bit, zero weights included, for
    /// blocks summed 1, 4 and 8 entries at a time.
    #[test]
    fn the_block_sums_are_the_trial_by_trial_ones() {
        for len in [1, 3, 10] {
            block_sums_match(len);
        }
    }

    fn block_sums_match(len: usize) {
        let (trials, blocks) = (7, 5);
        let width = padded(len);
        let wobble = |i: usize, p: usize| ((i * 7919 + p) % 89) as f64 / 29.0 - 1.2;
        let weight = |s: usize, b: usize, p: usize| {
            if (s + b).is_multiple_of(4) { 0.0 } else { wobble(s * blocks + b, p).abs() }
        };
        let wd: Vec<f64> = (0..trials * blocks).map(|e| weight(e / blocks, e % blocks, 1)).collect();
        let wp: Vec<f64> = (0..trials * blocks).map(|e| weight(e / blocks, e % blocks, 2)).collect();
        let mut t = vec![0.0; trials * width];
        for s in 0..trials {
            for j in 0..len {
                t[s * width + j] = wobble(s * len + j, 3);
            }
        }
        let (mut want_d, mut want_p) = (vec![0.0; blocks * width], vec![0.0; blocks * width]);
        for s in 0..trials {
            for b in 0..blocks {
                for j in 0..len {
                    if wd[s * blocks + b] != 0.0 {
                        want_d[b * width + j] += wd[s * blocks + b] * t[s * width + j];
                    }
                    if wp[s * blocks + b] != 0.0 {
                        want_p[b * width + j] += wp[s * blocks + b] * t[s * width + j];
                    }
                }
            }
        }
        let (mut diag, mut pair) = (vec![f64::NAN; blocks * width], vec![f64::NAN; blocks * width]);
        weighted_sums(&wd, &wp, &t, width, &mut diag, &mut pair);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&diag), bits(&want_d));
        assert_eq!(bits(&pair), bits(&want_p));
    }
}
