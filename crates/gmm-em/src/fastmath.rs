//! A branch-free `exp` the compiler can vectorise.
//!
//! `f64::exp` is a library call per element; with K exponentials per sample it dominates
//! an E-step at a million samples. This version is straight-line arithmetic plus bit
//! manipulation, so a loop over a lane block compiles to SIMD instructions, and it is
//! accurate to about one ulp on the range the E-step uses.

/// `1.5 * 2^52`: adding it rounds a float of magnitude `< 2^51` to an integer, which
/// then sits in the low mantissa bits.
const MAGIC: f64 = 6_755_399_441_055_744.0;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` split so that `n * LN2_HI` is exact for `|n| < 2^11` (Cody and Waite; fdlibm's constants).
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;

/// `exp(x)` for `x <= 0` (the E-step's `log p - max log p`).
///
/// Inputs below `-400` are clamped there: the result is then `~2e-174` instead of a
/// smaller number or zero, a responsibility that no statistic can notice (it is
/// `1e-174` of the sample's total). The clamp is about speed: the M-step multiplies
/// responsibilities by the data's first and second moments, and with responsibilities
/// near `1e-308` those products are subnormal numbers, which cost about a hundred times
/// a normal multiply (measured: one EM iteration at 1e6 x 3 on data drawn from
/// `fixtures/model_m3.json` took 68 ms with a `-708` clamp, 17 ms with this one).
/// Relative error about `2e-16` on `[-400, 0]`.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    let x = x.max(-400.0);
    let t = x * LOG2_E + MAGIC;
    let n = t - MAGIC;
    // r in [-ln2/2, ln2/2]; the split keeps it exact to the last bit.
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Taylor series to degree 13: the truncation error r^14/14! < 5e-18 on this range.
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^n built directly in the exponent field: the low 12 bits of `t`'s mantissa are
    // `n mod 4096`, and `n + 1023` is in [1, 1023] here.
    let two_n = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    p * two_n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm() {
        let mut worst = 0.0f64;
        let mut x = 0.0;
        while x > -400.0 {
            let (a, b) = (exp_nonpositive(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x -= 0.013_7;
        }
        assert!(worst < 1e-15, "worst relative error {worst:e}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        // The clamp: a tiny normal number, never zero or subnormal.
        let floor = exp_nonpositive(-1e6);
        assert!(floor.is_normal() && floor < 1e-170, "{floor:e}");
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY), floor);
    }
}
