//! Side-by-side arithmetic for the cost kernels: [`LANES`] values at a time, as explicit
//! vectors of `pulp`'s safe SIMD types.
//!
//! A lane group is a `pulp::f64x8`: on a CPU with AVX2 and FMA, two 4-wide registers
//! (`pulp::x86::V3_512b`, under `V3`'s target features), elsewhere eight scalars
//! (`pulp::Scalar512b`). Both perform the same IEEE operations lane by lane (a fused
//! multiply-add is fused on both), so a kernel gives the same bits on either path and
//! for a lane computed alone. Written as vector values from the start: arrays of
//! `[f64; 8]` left the vectorisation to LLVM's SLP pass over thousands of scalar
//! operations, which it did only in part.

use pulp::{Simd, bytemuck, f64x8, m32x16, m64x8, u32x16};

/// Lanes of the row kernel: eight merges computed side by side, so the dependent chain
/// of each factorisation (a division a column) overlaps with the others'. Lanes are
/// independent and each follows exactly the operations of a one-lane call, so batching
/// never changes a result bit.
pub(super) const LANES: usize = 8;

/// The largest cost-space dimension served by the fixed-size kernel.
pub(super) const MAX_FIXED: usize = 8;
/// Packed lower triangle of a [`MAX_FIXED`] matrix.
pub(super) const MAX_PACKED: usize = MAX_FIXED * (MAX_FIXED + 1) / 2;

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
pub(super) use unroll;
const _: () = assert!(MAX_FIXED == 8, "unroll! writes out 0..8");

/// An instruction set with eight-lane `f64` vectors (and the `u32` view of the same
/// bits the `ln` works on): what the kernels are written for.
pub(super) trait Isa: Simd<f64s = f64x8, m64s = m64x8, u32s = u32x16, m32s = m32x16> {}
impl<S: Simd<f64s = f64x8, m64s = m64x8, u32s = u32x16, m32s = m32x16>> Isa for S {}

/// An operation run on the best [`Isa`] of this CPU.
pub(super) trait LaneOp {
    type Output;
    /// The operation; implementations are `#[inline(always)]`, so that they compile
    /// with the target features of the dispatch.
    fn run<S: Isa>(self, simd: S) -> Self::Output;
}

/// Runs `op` with AVX2 and FMA where the CPU has them (checked at run time, once per
/// call: a cached CPUID test), else on scalar code.
#[inline(always)]
pub(super) fn dispatch<Op: LaneOp>(op: Op) -> Op::Output {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return v3.vectorize(OnV3(v3, op));
    }
    op.run(pulp::Scalar512b)
}

/// `op` as the nullary function `V3::vectorize` compiles with AVX2 and FMA enabled.
#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
struct OnV3<Op>(pulp::x86::V3, Op);

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
impl<Op: LaneOp> pulp::NullaryFnOnce for OnV3<Op> {
    type Output = Op::Output;

    #[inline(always)]
    fn call(self) -> Op::Output {
        self.1.run(pulp::x86::V3_512b(self.0))
    }
}

/// Runs `make()`'s operation on every instruction set this CPU has (AVX2 and FMA,
/// plain scalar code), for tests that hold the paths to the same bits.
#[cfg(test)]
pub(super) fn on_every_isa<Op: LaneOp>(make: impl Fn() -> Op) -> Vec<Op::Output> {
    let mut out = Vec::new();
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if let Some(v3) = pulp::x86::V3::try_new() {
        out.push(v3.vectorize(OnV3(v3, make())));
    }
    out.push(make().run(pulp::Scalar512b));
    out
}

/// A padded storage block as a fixed-length array.
#[inline(always)]
pub(super) fn fixed<const N: usize>(s: &[f64]) -> &[f64; N] {
    s[..N].try_into().expect("blocks are padded to the fixed size")
}

/// [`LANES`] values side by side, with the instruction set they run on.
#[derive(Clone, Copy)]
pub(super) struct Lanes<S: Isa>(S, f64x8);

/// A lane mask.
#[derive(Clone, Copy)]
pub(super) struct Mask<S: Isa>(S, m64x8);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:ident) => {
        impl<S: Isa> std::ops::$trait for Lanes<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Lanes(self.0, self.0.$op(self.1, o.1))
            }
        }
    };
}
lanewise!(Add, add, add_f64s);
lanewise!(Sub, sub, sub_f64s);
lanewise!(Mul, mul, mul_f64s);
lanewise!(Div, div, div_f64s);

impl<S: Isa> Lanes<S> {
    /// The instruction set.
    #[inline(always)]
    pub(super) fn simd(self) -> S {
        self.0
    }

    #[inline(always)]
    pub(super) fn splat(simd: S, v: f64) -> Self {
        Lanes(simd, simd.splat_f64s(v))
    }

    /// The first [`LANES`] values of `s`.
    #[inline(always)]
    pub(super) fn load(simd: S, s: &[f64]) -> Self {
        Lanes(simd, bytemuck::cast(*fixed::<LANES>(s)))
    }

    /// Writes the lanes to the first [`LANES`] values of `out`.
    #[inline(always)]
    pub(super) fn store(self, out: &mut [f64]) {
        out[..LANES].copy_from_slice(&self.to_array());
    }

    #[inline(always)]
    pub(super) fn to_array(self) -> [f64; LANES] {
        bytemuck::cast(self.1)
    }

    #[inline(always)]
    pub(super) fn from_array(simd: S, v: [f64; LANES]) -> Self {
        Lanes(simd, bytemuck::cast(v))
    }

    /// `self * b + c`, rounded once.
    #[inline(always)]
    pub(super) fn mul_add(self, b: Self, c: Self) -> Self {
        Lanes(self.0, self.0.mul_add_f64s(self.1, b.1, c.1))
    }

    /// `c - self * b`, rounded once.
    #[inline(always)]
    pub(super) fn neg_mul_add(self, b: Self, c: Self) -> Self {
        Lanes(self.0, self.0.negate_mul_add_f64s(self.1, b.1, c.1))
    }

    #[inline(always)]
    pub(super) fn eq(self, o: Self) -> Mask<S> {
        Mask(self.0, self.0.equal_f64s(self.1, o.1))
    }

    /// Natural logarithm of every lane: musl's `log` (fdlibm's algorithm, below 1 ulp;
    /// the scalar original and the tests are below), as vector operations, so it runs
    /// in the lanes where `f64::ln` would be one library call a lane. musl works on the
    /// high 32-bit word of each value, which is the odd `u32` lane of the same bits.
    /// Positive, finite, normal lanes only (other lanes give unspecified values:
    /// callers check the range).
    #[inline(always)]
    pub(super) fn ln_normal(self) -> Self {
        const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
        const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
        const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593);
        const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04);
        const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359);
        const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af);
        const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de);
        const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f);
        const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244);
        let simd = self.0;
        let splat = |v: f64| Lanes::splat(simd, v);
        let u = |v: u32| simd.splat_u32s(v);
        let words: u32x16 = bytemuck::cast(self.1);
        // The odd `u32` lanes: the high words (little-endian).
        let parity: u32x16 = bytemuck::cast(std::array::from_fn::<u32, { 2 * LANES }, _>(|l| (l % 2) as u32));
        let high: m32x16 = simd.equal_u32s(parity, u(1));
        // x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)): on the high word,
        // hx = hi + (0x3ff00000 - 0x3fe6a09e), k = (hx >> 20) - 0x3ff and
        // (hx & 0xfffff) + 0x3fe6a09e is 1 + f's high word.
        let hx = simd.add_u32s(words, u(0x3ff0_0000 - 0x3fe6_a09e));
        let one_plus_f =
            simd.select_u32s(high, simd.add_u32s(simd.and_u32s(hx, u(0x000f_ffff)), u(0x3fe6_a09e)), words);
        let f = Lanes(simd, bytemuck::cast(one_plus_f)) - splat(1.0);
        // `k + 0x3ff` (below 2^12) in the high word's mantissa bits over 2^52, the low
        // word zero: exactly `2^52 + (k + 0x3ff) 2^32`, so `k` follows exactly.
        let biased = simd.or_u32s(simd.wrapping_dyn_shr_u32s(hx, u(20)), u(0x4330_0000));
        let biased = Lanes(simd, bytemuck::cast(simd.select_u32s(high, biased, u(0))));
        let dk = (biased - splat(f64::from_bits(0x4330_0000_0000_0000))) * splat(2f64.powi(-32)) - splat(1023.0);
        let hfsq = splat(0.5) * f * f;
        let s = f / (splat(2.0) + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (splat(LG2) + w * (splat(LG4) + w * splat(LG6)));
        let t2 = z * (splat(LG1) + w * (splat(LG3) + w * (splat(LG5) + w * splat(LG7))));
        s * (hfsq + (t2 + t1)) + dk * splat(LN2_LO) - hfsq + f + dk * splat(LN2_HI)
    }

    #[inline(always)]
    pub(super) fn lt(self, o: Self) -> Mask<S> {
        Mask(self.0, self.0.less_than_f64s(self.1, o.1))
    }

    #[inline(always)]
    pub(super) fn le(self, o: Self) -> Mask<S> {
        Mask(self.0, self.0.less_than_or_equal_f64s(self.1, o.1))
    }

    /// Set where the lane is not `NaN`.
    #[inline(always)]
    pub(super) fn is_number(self) -> Mask<S> {
        Mask(self.0, self.0.equal_f64s(self.1, self.1))
    }

    /// The smaller of the two; which one where they are unordered may depend on the
    /// instruction set (callers do not rely on it).
    #[inline(always)]
    pub(super) fn min(self, o: Self) -> Self {
        Lanes(self.0, self.0.min_f64s(self.1, o.1))
    }
}

impl<S: Isa> Mask<S> {
    /// `yes` where set, else `no`.
    #[inline(always)]
    pub(super) fn select(self, yes: Lanes<S>, no: Lanes<S>) -> Lanes<S> {
        Lanes(self.0, self.0.select_f64s(self.1, yes.1, no.1))
    }

    #[inline(always)]
    pub(super) fn and(self, o: Self) -> Self {
        Mask(self.0, self.0.and_m64s(self.1, o.1))
    }

    /// Whether every lane is set.
    #[inline(always)]
    pub(super) fn all(self) -> bool {
        let bits: [u64; LANES] = bytemuck::cast(self.1);
        bits.iter().all(|&b| b != 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// musl's `log` for a positive, finite, normal `x`, one value at a time: the
    /// reference [`Lanes::ln_normal`] is held to bit for bit.
    fn ln_scalar(x: f64) -> f64 {
        const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
        const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
        const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593);
        const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04);
        const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359);
        const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af);
        const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de);
        const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f);
        const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244);
        let bits = x.to_bits();
        // x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)).
        let hx = ((bits >> 32) as u32).wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
        let k = (hx >> 20) as i32 - 0x3ff;
        let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
        let f = f64::from_bits(((hx as u64) << 32) | (bits & 0xffff_ffff)) - 1.0;
        let hfsq = 0.5 * f * f;
        let s = f / (2.0 + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (LG2 + w * (LG4 + w * LG6));
        let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
        let dk = k as f64;
        s * (hfsq + (t2 + t1)) + dk * LN2_LO - hfsq + f + dk * LN2_HI
    }

    /// Every binade's edges and a deterministic spread of mantissas, from the least
    /// normal number to the largest finite one.
    fn inputs() -> Vec<f64> {
        let mut out = Vec::new();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for exp in 1..2047u64 {
            for edge in [0u64, 1, (1 << 52) - 1, 0x6a09e667f3bcc] {
                out.push(f64::from_bits((exp << 52) | edge));
            }
            for _ in 0..60 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                out.push(f64::from_bits((exp << 52) | (state >> 12)));
            }
        }
        out
    }

    #[test]
    fn scalar_ln_is_within_one_ulp_of_libm() {
        let worst = inputs().iter().map(|&x| ln_scalar(x).to_bits().abs_diff(x.ln().to_bits())).max();
        assert!(worst <= Some(1), "{worst:?} ulp from libm");
        assert_eq!(ln_scalar(1.0), 0.0);
        assert_eq!(ln_scalar(std::f64::consts::E), 1.0);
    }

    /// [`Lanes::ln_normal`] of every input, [`LANES`] at a time, on the dispatched
    /// instruction set.
    struct LnAll<'a>(&'a [f64]);

    impl LaneOp for LnAll<'_> {
        type Output = Vec<f64>;

        #[inline(always)]
        fn run<S: Isa>(self, simd: S) -> Vec<f64> {
            self.0.chunks_exact(LANES).flat_map(|c| Lanes::load(simd, c).ln_normal().to_array()).collect()
        }
    }

    #[test]
    fn lanes_ln_is_the_scalar_ln_bit_for_bit_on_every_path() {
        let xs = inputs();
        let xs = &xs[..xs.len() / LANES * LANES];
        let want: Vec<u64> = xs.iter().map(|&x| ln_scalar(x).to_bits()).collect();
        for got in on_every_isa(|| LnAll(xs)) {
            assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want);
        }
    }
}
