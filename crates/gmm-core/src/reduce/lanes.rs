//! Side-by-side arithmetic for the cost kernels: [`LANES`] values at a time, written
//! so that the compiler keeps them in registers and vectorises them.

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

/// A padded storage block as a fixed-length mutable array.
#[inline(always)]
pub(super) fn fixed_mut<const N: usize>(s: &mut [f64]) -> &mut [f64; N] {
    (&mut s[..N]).try_into().expect("blocks are padded to the fixed size")
}

/// A padded storage block as a fixed-length array.
#[inline(always)]
pub(super) fn fixed<const N: usize>(s: &[f64]) -> &[f64; N] {
    s[..N].try_into().expect("blocks are padded to the fixed size")
}

/// `L` values processed side by side, element by element (written out, not looped,
/// so the compiler keeps them in registers and vectorises them).
#[derive(Clone, Copy)]
pub(super) struct Lanes<const L: usize>(pub(super) [f64; L]);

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
    pub(super) fn splat(v: f64) -> Self {
        Lanes([v; L])
    }

    #[inline(always)]
    pub(super) fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Lanes(self.0.map(f))
    }

    #[inline(always)]
    pub(super) fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }

    /// `yes` where `mask` is set, else `no`.
    #[inline(always)]
    pub(super) fn select(mask: [bool; L], yes: Self, no: Self) -> Self {
        Lanes(std::array::from_fn(|l| if mask[l] { yes.0[l] } else { no.0[l] }))
    }
}
