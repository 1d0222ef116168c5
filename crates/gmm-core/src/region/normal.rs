//! The standard normal in one dimension (method: the parent module's docs).

// Cody's coefficients are kept exactly as published.
#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_1_SQRT_2, LN_2, PI};

/// `ln(sqrt(2 pi))`.
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;
/// `1 / sqrt(2 pi)`.
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;
/// `1 / sqrt(pi)`.
const INV_SQRT_PI: f64 = 0.564_189_583_547_756_3;

/// Cody's erf coefficients for `|x| <= 0.46875` (numerator, then denominator).
const ERF_A: [f64; 5] = [
    3.161_123_743_870_565_6e0,
    1.138_641_541_510_501_6e2,
    3.774_852_376_853_020_2e2,
    3.209_377_589_138_469_5e3,
    1.857_777_061_846_031_5e-1,
];
const ERF_B: [f64; 4] =
    [2.360_129_095_234_412e1, 2.440_246_379_344_441_7e2, 1.282_616_526_077_372_3e3, 2.844_236_833_439_170_6e3];
/// Cody's erfcx coefficients for `0.46875 < x <= 4`.
const ERF_C: [f64; 9] = [
    5.641_884_969_886_701e-1,
    8.883_149_794_388_376e0,
    6.611_919_063_714_163e1,
    2.986_351_381_974_001_3e2,
    8.819_522_212_417_691e2,
    1.712_047_612_634_070_6e3,
    2.051_078_377_826_071_5e3,
    1.230_339_354_797_997_2e3,
    2.153_115_354_744_038_5e-8,
];
const ERF_D: [f64; 8] = [
    1.574_492_611_070_983_5e1,
    1.176_939_508_913_125e2,
    5.371_811_018_620_099e2,
    1.621_389_574_566_690_2e3,
    3.290_799_235_733_459_7e3,
    4.362_619_090_143_247e3,
    3.439_367_674_143_721_6e3,
    1.230_339_354_803_749_4e3,
];
/// Cody's erfcx coefficients for `x > 4` (in powers of `1/x^2`).
const ERF_P: [f64; 6] = [
    3.053_266_349_612_323_4e-1,
    3.603_448_999_498_044e-1,
    1.257_817_261_112_292_5e-1,
    1.608_378_514_874_227_7e-2,
    6.587_491_615_298_378e-4,
    1.631_538_713_730_209_8e-2,
];
const ERF_Q: [f64; 5] = [
    2.568_520_192_289_822_4e0,
    1.872_952_849_923_460_5e0,
    5.279_051_029_514_284e-1,
    6.051_834_131_244_132e-2,
    2.335_204_976_268_691_8e-3,
];

/// `erf(x)` for `|x| <= 0.46875` (Cody's first interval), relative accuracy.
fn erf_small(x: f64) -> f64 {
    let z = x * x;
    let mut num = ERF_A[4] * z;
    let mut den = z;
    for i in 0..3 {
        num = (num + ERF_A[i]) * z;
        den = (den + ERF_B[i]) * z;
    }
    x * (num + ERF_A[3]) / (den + ERF_B[3])
}

/// Scaled complementary error function `exp(y^2) erfc(y)` for `y >= 0`.
///
/// Cody's three intervals; for huge `y` the asymptotic `1 / (y sqrt(pi))`
/// (exact to double precision beyond 6.71e7, where Cody switches too).
fn erfcx_nonneg(y: f64) -> f64 {
    debug_assert!(y >= 0.0);
    if y <= 0.46875 {
        return (1.0 - erf_small(y)) * (y * y).exp();
    }
    if y <= 4.0 {
        let mut num = ERF_C[8] * y;
        let mut den = y;
        for i in 0..7 {
            num = (num + ERF_C[i]) * y;
            den = (den + ERF_D[i]) * y;
        }
        return (num + ERF_C[7]) / (den + ERF_D[7]);
    }
    if y >= 6.71e7 {
        return INV_SQRT_PI / y;
    }
    let z = 1.0 / (y * y);
    let mut num = ERF_P[5] * z;
    let mut den = z;
    for i in 0..4 {
        num = (num + ERF_P[i]) * z;
        den = (den + ERF_Q[i]) * z;
    }
    let r = z * (num + ERF_P[4]) / (den + ERF_Q[4]);
    (INV_SQRT_PI - r) / y
}

/// `P(0 < Z < x) = erf(x / sqrt 2) / 2` for `x >= 0`, accurate in relative
/// terms (for larger `x` it is `1/2 - Q(x) >= 0.18`, which is benign).
fn central_mass(x: f64) -> f64 {
    let y = x * FRAC_1_SQRT_2;
    if y <= 0.46875 { 0.5 * erf_small(y) } else { 0.5 - upper_tail_pos(x) }
}

/// `exp(-x^2 / 2)` with a relative error of a few ulps even for large `|x|`.
///
/// `x = h + t` with `h = round(16 x) / 16`: `h^2 / 2` is exact in `f64`, and
/// the remainder `t (x + h) / 2` is small, so rounding the exponent no longer
/// costs `x^2 * eps` of relative accuracy.
fn exp_neg_half_sq(x: f64) -> f64 {
    let x = x.abs();
    if x > 40.0 {
        // exp(-800) = 0 in f64 (below the smallest subnormal).
        return 0.0;
    }
    let h = (x * 16.0).round() / 16.0;
    let t = x - h;
    (-0.5 * h * h).exp() * (-0.5 * t * (x + h)).exp()
}

/// Upper tail `Q(x) = P(Z > x)` for `x >= 0`, accurate in relative terms.
fn upper_tail_pos(x: f64) -> f64 {
    debug_assert!(x >= 0.0);
    if x == f64::INFINITY {
        return 0.0;
    }
    let y = x * FRAC_1_SQRT_2;
    if y <= 0.46875 {
        // Near the centre Q is about 1/2: subtracting erf costs nothing.
        return 0.5 - 0.5 * erf_small(y);
    }
    0.5 * exp_neg_half_sq(x) * erfcx_nonneg(y)
}

/// `ln Q(x)` for `x >= 0`; finite for every finite `x` (no underflow).
fn log_upper_tail_pos(x: f64) -> f64 {
    if x == f64::INFINITY {
        return f64::NEG_INFINITY;
    }
    let y = x * FRAC_1_SQRT_2;
    if y <= 0.46875 {
        return (0.5 - 0.5 * erf_small(y)).ln();
    }
    neg_half_sq(x) + (0.5 * erfcx_nonneg(y)).ln()
}

/// Upper tail `Q(x) = P(Z > x) = Phi(-x)`, accurate in relative terms for
/// every `x`; underflows to 0 only beyond `x` of about 38.5.
pub fn norm_sf(x: f64) -> f64 {
    debug_assert!(!x.is_nan());
    if x >= 0.0 {
        upper_tail_pos(x)
    } else {
        // Q(x) >= 1/2 here, so the subtraction loses nothing.
        1.0 - upper_tail_pos(-x)
    }
}

/// Standard normal cumulative distribution function `Phi(x) = P(Z < x)`.
///
/// Relative error about 1e-15 in both tails (see the [`crate::region`] docs for how
/// the steep `exp(-x^2/2)` factor is kept accurate); `Phi(x)` underflows to
/// 0 below about -38.5, where [`log_norm_cdf`] should be used.
pub fn norm_cdf(x: f64) -> f64 {
    norm_sf(-x)
}

/// `ln Phi(x)`, accurate for all `x`, including very negative `x` where
/// `Phi` itself underflows (uses `ln Phi(x) = -x^2/2 + ln(erfcx(-x/sqrt 2)/2)`).
/// Returns `-inf` only at `x = -inf`.
pub fn log_norm_cdf(x: f64) -> f64 {
    debug_assert!(!x.is_nan());
    if x <= 0.0 {
        log_upper_tail_pos(-x)
    } else {
        // ln(1 - Q) with Q <= 1/2: ln_1p keeps relative accuracy as Q -> 0.
        (-upper_tail_pos(x)).ln_1p()
    }
}

/// Standard normal density `phi(x) = exp(-x^2/2) / sqrt(2 pi)`, accurate to a
/// few ulps for large `|x|`.
pub fn norm_pdf(x: f64) -> f64 {
    debug_assert!(!x.is_nan());
    INV_SQRT_2PI * exp_neg_half_sq(x)
}

/// `ln phi(x) = -x^2/2 - ln sqrt(2 pi)`; `-inf` at `x = ±inf`.
pub fn log_norm_pdf(x: f64) -> f64 {
    debug_assert!(!x.is_nan());
    neg_half_sq(x) - LN_SQRT_2PI
}

/// How an interval probability is best evaluated, after reflecting the
/// interval so that its midpoint is `>= 0` (the normal law is symmetric).
enum IntervalForm {
    /// Empty interval (`b <= a`): probability 0.
    Empty,
    /// Narrow interval `(a, a + w)`: `phi(a) exp(-(a w/2 + w^2/8)) w S`
    /// with `S` from [`narrow_series`] at the midpoint. `phi` is taken at
    /// the exact end `a`: rounding the midpoint would cost `m ulp(m)` of
    /// relative accuracy (1e-13 at m = 35).
    Narrow { a: f64, w: f64, s: f64 },
    /// Interval containing 0: `P(0 < Z < b) + P(0 < Z < -a)`, a sum of two
    /// non-negative terms.
    Straddle { a: f64, b: f64 },
    /// `0 < a < b`: `Q(a) (1 - Q(b)/Q(a)) = Q(a) * (-expm1(lr))` with `lr`
    /// the log ratio, computed from `erfcx` without cancellation.
    Tail { a: f64, lr: f64 },
}

/// Classify `(a, b)`; see [`IntervalForm`].
fn interval_form(a: f64, b: f64) -> IntervalForm {
    debug_assert!(!a.is_nan() && !b.is_nan());
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        return IntervalForm::Empty;
    }
    // b - a is exact when the ends are close (Sterbenz), which is when it matters.
    if let Some(form) = narrow_form(a, b - a) {
        return form;
    }
    wide_form(a, b)
}

/// The narrow form for `(a, a + w)` if `w (1 + |midpoint|)` is small. The
/// Hermite series is even in the midpoint, so no reflection is needed and
/// the exact `a` and `w` are used as given.
fn narrow_form(a: f64, w: f64) -> Option<IntervalForm> {
    if !w.is_finite() {
        return None;
    }
    let m = a + 0.5 * w;
    (w * (1.0 + m.abs()) <= NARROW_LIMIT).then(|| IntervalForm::Narrow { a, w, s: narrow_series(m, 0.5 * w) })
}

/// Straddle or tail form of a non-narrow `(a, b)`, `a < b`.
fn wide_form(a: f64, b: f64) -> IntervalForm {
    // Reflect so the midpoint is non-negative. For infinite ends a + b may be
    // inf - inf = NaN; handle those first.
    let (a, b) = if a == f64::NEG_INFINITY && b == f64::INFINITY {
        (a, b)
    } else if a == f64::NEG_INFINITY || (b != f64::INFINITY && a + b < 0.0) {
        (-b, -a)
    } else {
        (a, b)
    };
    if a <= 0.0 {
        return IntervalForm::Straddle { a, b };
    }
    IntervalForm::Tail { a, lr: log_tail_ratio(a, b) }
}

/// `ln P(a < Z < a + w)` for a width `w > 0` known more accurately than
/// `(a + w) - a` would be (the bivariate conditional interval has width
/// `(u2 - l2) / s` exactly, while its ends are each rounded: for a 1e-6 wide
/// interval at 12 that rounding alone is a 1e-9 relative error in the width).
pub(crate) fn log_norm_interval_width(a: f64, w: f64) -> f64 {
    debug_assert!(!a.is_nan() && w >= 0.0);
    if w.is_nan() || w <= 0.0 {
        return f64::NEG_INFINITY;
    }
    match narrow_form(a, w) {
        Some(form) => log_of_form(form),
        None => log_norm_interval(a, a + w),
    }
}

/// Largest `w (1 + m)` for which the Hermite series is used. At this size
/// the series terms fall by a factor of at least 100 per order, and the
/// log-ratio form above it has `|lr| > 0.1`, so `expm1` is well conditioned.
const NARROW_LIMIT: f64 = 0.25;

/// `ln(Q(b) / Q(a))` for `0 < a < b`, via
/// `-(b - a)(b + a)/2 + ln(erfcx(b/sqrt2) / erfcx(a/sqrt2))`.
fn log_tail_ratio(a: f64, b: f64) -> f64 {
    if b == f64::INFINITY {
        return f64::NEG_INFINITY;
    }
    let ya = a * FRAC_1_SQRT_2;
    let yb = b * FRAC_1_SQRT_2;
    if ya <= 0.46875 || yb <= 0.46875 {
        // Near the centre Q is O(1): the plain ratio is well conditioned.
        return (upper_tail_pos(b) / upper_tail_pos(a)).ln();
    }
    -0.5 * (b - a) * (b + a) + (erfcx_nonneg(yb) / erfcx_nonneg(ya)).ln()
}

/// `ln(phi(a + w/2) / phi(a)) = -(a w/2 + w^2/8)`, small for narrow intervals.
fn narrow_shift(a: f64, w: f64) -> f64 {
    let hw = 0.5 * w;
    -(a * hw + 0.5 * hw * hw)
}

/// `-x^2 / 2` with the bulk `h^2 / 2` exact (`h = round(16 x) / 16`), so the
/// only rounding is the final sum.
fn neg_half_sq(x: f64) -> f64 {
    let x = x.abs();
    if x >= 1e6 {
        return -0.5 * x * x;
    }
    let h = (x * 16.0).round() / 16.0;
    let t = x - h;
    -0.5 * h * h - 0.5 * t * (x + h)
}

/// `(1/(2h)) * integral_{-h}^{h} phi(m + t) / phi(m) dt`
/// `= sum_k He_{2k}(m) h^{2k} / (2k+1)!` (Taylor series of
/// `exp(-m t - t^2/2)` in probabilists' Hermite polynomials), for small
/// `h (1 + |m|)`.
fn narrow_series(m: f64, h: f64) -> f64 {
    // He_{n+1} = m He_n - n He_{n-1}.
    let (mut he_prev, mut he) = (1.0, m); // He_0, He_1
    let h2 = h * h;
    let mut sum = 1.0;
    let mut pow = 1.0; // h^{2k} / (2k+1)!
    let mut n = 1.0; // index of `he`
    // With h (1 + m) <= NARROW_LIMIT / 2 the k-th term is below
    // (h (m + sqrt(2k)))^{2k} / (2k+1)! < 1e-19 by k = 8; a fixed count
    // avoids a stopping test that a zero of He_{2k}(m) would fool.
    for k in 1..=10 {
        // Advance twice: He_{2k}.
        let he2 = m * he - n * he_prev;
        let he3 = m * he2 - (n + 1.0) * he;
        he_prev = he2;
        he = he3;
        n += 2.0;
        let kk = 2.0 * k as f64;
        pow *= h2 / (kk * (kk + 1.0));
        sum += he_prev * pow;
    }
    sum
}

/// `P(a < Z < b)` for a standard normal `Z`; `a <= b` expected (returns 0
/// if `b <= a`), infinite ends allowed.
///
/// Accurate in relative terms (about 1e-15) in every regime: intervals deep
/// in either tail (reflected to the upper tail and computed as
/// `Q(a) * (1 - Q(b)/Q(a))` with the ratio in log space from Cody's scaled
/// `erfcx`), intervals straddling 0 (sum of two `erf`s), and intervals much
/// narrower than 1 (`phi(midpoint) * width * Hermite series`). Underflows to
/// 0 only when the true value is below the subnormal range; use
/// [`log_norm_interval`] there.
pub fn norm_interval(a: f64, b: f64) -> f64 {
    match interval_form(a, b) {
        IntervalForm::Empty => 0.0,
        IntervalForm::Narrow { a, w, s } => norm_pdf(a) * narrow_shift(a, w).exp() * w * s,
        IntervalForm::Straddle { a, b } => central_mass(b) + central_mass(-a),
        IntervalForm::Tail { a, lr } => upper_tail_pos(a) * -lr.exp_m1(),
    }
}

/// `ln P(a < Z < b)`, finite for every non-empty interval with finite
/// ends (never underflows); `-inf` for an empty interval.
pub fn log_norm_interval(a: f64, b: f64) -> f64 {
    log_of_form(interval_form(a, b))
}

/// Logarithm of a classified interval probability.
fn log_of_form(form: IntervalForm) -> f64 {
    match form {
        IntervalForm::Empty => f64::NEG_INFINITY,
        IntervalForm::Narrow { a, w, s } => log_norm_pdf(a) + narrow_shift(a, w) + w.ln() + s.ln(),
        IntervalForm::Straddle { a, b } => (central_mass(b) + central_mass(-a)).ln(),
        IntervalForm::Tail { a, lr } => log_upper_tail_pos(a) + log1m_exp(lr),
    }
}

/// `ln(1 - exp(x))` for `x <= 0`, choosing the accurate form on each side of
/// `-ln 2` (Maechler 2012, "Accurately computing log(1 - exp(-|a|))").
fn log1m_exp(x: f64) -> f64 {
    if x > -LN_2 { (-x.exp_m1()).ln() } else { (-x.exp()).ln_1p() }
}

/// Inverse of [`norm_cdf`]: the `x` with `Phi(x) = p`, for `0 <= p <= 1`
/// (`-inf` at 0, `+inf` at 1).
///
/// Starts from Abramowitz & Stegun 26.2.23 (absolute error < 4.5e-4) and
/// applies three Halley steps on the accurate tail function, which converge
/// cubically to full double precision (relative, in both tails).
pub fn norm_quantile(p: f64) -> f64 {
    debug_assert!((0.0..=1.0).contains(&p));
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    if p > 0.5 {
        // Work with the smaller tail q = 1 - p (exact in f64 for p > 1/2).
        return -lower_quantile(1.0 - p);
    }
    lower_quantile(p)
}

/// Quantile for `0 < p <= 1/2` (result `<= 0`).
fn lower_quantile(p: f64) -> f64 {
    let t = (-2.0 * p.ln()).sqrt();
    let mut x = -(t
        - (2.515_517 + t * (0.802_853 + t * 0.010_328)) / (1.0 + t * (1.432_788 + t * (0.189_269 + t * 0.001_308))));
    for _ in 0..3 {
        // Halley's method on f(x) = Phi(x) - p: u = f/f', step u/(1 + x u/2).
        let pdf = norm_pdf(x);
        if pdf == 0.0 {
            break;
        }
        let u = (norm_cdf(x) - p) / pdf;
        x -= u / (1.0 + 0.5 * x * u);
    }
    x
}

/// `2 pi`, shared by the bivariate code.
pub(crate) const TWO_PI: f64 = 2.0 * PI;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdf_symmetry_and_centre() {
        assert_eq!(norm_cdf(0.0), 0.5);
        for &x in &[0.1, 0.5, 1.0, 2.5, 5.0, 10.0] {
            let s = norm_cdf(x) + norm_cdf(-x);
            assert!((s - 1.0).abs() < 2e-16, "x={x} s={s}");
        }
    }

    #[test]
    fn log_cdf_matches_cdf_where_representable() {
        for &x in &[-37.0, -20.0, -5.0, -1.0, 0.0] {
            let l = log_norm_cdf(x);
            let d = (l - norm_cdf(x).ln()).abs();
            assert!(d < 1e-15 * l.abs(), "x={x}");
        }
        for &x in &[0.5, 1.0, 5.0, 20.0] {
            // ln(1 - Q) ~ -Q: relative accuracy must survive Q -> 0.
            let q = norm_sf(x);
            assert!((log_norm_cdf(x) / -q - 1.0).abs() < q + 1e-15, "x={x}");
        }
        // Asymptotic ln Phi(x) ~ -x^2/2 - ln(-x sqrt(2 pi)) for x -> -inf.
        let x = -1e5_f64;
        let asym = -0.5 * x * x - (-x).ln() - LN_SQRT_2PI;
        assert!((log_norm_cdf(x) - asym).abs() / asym.abs() < 1e-15);
    }

    #[test]
    fn interval_forms_agree_at_the_narrow_limit() {
        // Just inside the narrow limit, the Hermite series must agree with
        // the general (straddle / tail) forms, which are still accurate there.
        for &m in &[0.0, 0.05, 0.3, 2.0, 7.0, 30.0] {
            let w = 0.9 * NARROW_LIMIT / (1.0 + m);
            let (a, b) = (m - 0.5 * w, m + 0.5 * w);
            let (m, w) = (0.5 * (a + b), b - a);
            let narrow = norm_pdf(a) * narrow_shift(a, w).exp() * w * narrow_series(m, 0.5 * w);
            let general = if a <= 0.0 {
                central_mass(b) + central_mass(-a)
            } else {
                upper_tail_pos(a) * -log_tail_ratio(a, b).exp_m1()
            };
            let r = (narrow - general).abs() / general;
            assert!(r < 3e-15, "m={m} narrow={narrow} general={general} r={r}");
        }
    }

    #[test]
    fn quantile_roundtrip() {
        for &p in &[1e-300, 1e-100, 1e-20, 1e-5, 0.01, 0.3, 0.5, 0.7, 0.999] {
            let x = norm_quantile(p);
            let back = norm_cdf(x);
            // Rounding x to f64 alone moves Phi(x) by about |x|^2 eps relative.
            let tol = 4e-16 * (1.0 + x * x) + 1e-15;
            assert!(((back - p) / p).abs() < tol, "p={p} x={x} back={back}");
        }
        assert_eq!(norm_quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(norm_quantile(1.0), f64::INFINITY);
    }
}
