//! Runtime CPU dispatch of the process fit's vector kernels (the E-step's tiles, the
//! knot forms, the loadings blocks): on a CPU with AVX2 their loops compile for it
//! (`pulp`'s x86-v3 target features), elsewhere for the baseline.
//!
//! A kernel is a [`pulp::WithSimd`] whose `with_simd`, and everything it calls, is
//! `#[inline(always)]`, so that it compiles inside the target-feature function (a
//! closure would not be guaranteed to). The kernels are plain loops of IEEE additions
//! and multiplications, which Rust never fuses, so either path gives the same bits.

/// Runs `op` with the best instruction set of this CPU.
#[inline(always)]
pub(super) fn dispatch<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    pulp::Arch::new().dispatch(op)
}
