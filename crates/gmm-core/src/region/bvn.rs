//! Standard bivariate normal rectangles (method: the parent module's docs).

// The quadrature tables are published values, kept digit for digit.
#![allow(clippy::excessive_precision)]

use super::normal::{TWO_PI, log_norm_interval, log_norm_interval_width, log_norm_pdf, norm_interval, norm_sf};

/// Smallest fast-path result accepted without the robust integration. The
/// four-term inclusion-exclusion carries an absolute error of a few 1e-16,
/// i.e. at most ~1e-11 relative at this size, well inside the 1e-10 target.
pub(crate) const FAST_PATH_MIN: f64 = 1e-4;

/// Gauss-Legendre half-rules (weights, positive nodes) on `[-1, 1]` with
/// 6, 12 and 20 points, as used by Genz's `BVND`.
const GL6: [(f64, f64); 3] = [
    (0.171_324_492_379_170_5, 0.932_469_514_203_152_2),
    (0.360_761_573_048_138_4, 0.661_209_386_466_264_7),
    (0.467_913_934_572_690_4, 0.238_619_186_083_197),
];
const GL12: [(f64, f64); 6] = [
    (0.047_175_336_386_511_77, 0.981_560_634_246_719_1),
    (0.106_939_325_995_318_3, 0.904_117_256_370_475),
    (0.160_078_328_543_346_4, 0.769_902_674_194_305),
    (0.203_167_426_723_065_9, 0.587_317_954_286_617_1),
    (0.233_492_536_538_354_7, 0.367_831_498_998_180_2),
    (0.249_147_045_813_402_9, 0.125_233_408_511_469_2),
];
const GL20: [(f64, f64); 10] = [
    (0.017_614_007_139_152_12, 0.993_128_599_185_094_9),
    (0.040_601_429_800_386_94, 0.963_971_927_277_913_8),
    (0.062_672_048_334_109_06, 0.912_234_428_251_325_9),
    (0.083_276_741_576_704_75, 0.839_116_971_822_218_8),
    (0.101_930_119_817_240_4, 0.746_331_906_460_150_8),
    (0.118_194_531_961_518_4, 0.636_053_680_726_515),
    (0.131_688_638_449_176_6, 0.510_867_001_950_827_1),
    (0.142_096_109_318_382_1, 0.373_706_088_715_419_6),
    (0.149_172_986_472_603_7, 0.227_785_851_141_645_1),
    (0.152_753_387_130_725_9, 0.076_526_521_133_497_33),
];

/// Genz's choice of rule by `|rho|`.
fn gl_rule(rho: f64) -> &'static [(f64, f64)] {
    let r = rho.abs();
    if r < 0.3 {
        &GL6
    } else if r < 0.75 {
        &GL12
    } else {
        &GL20
    }
}

/// Maximum number of nodes in a rule (both halves of the 20-point rule).
const MAX_NODES: usize = 20;

/// The Drezner-Wesolowsky integrand's `rho`-dependent parts for
/// `|rho| < 0.925`, precomputed once per `rho` so that each orthant costs only
/// one `exp` per node (this is what keeps a rectangle under a microsecond).
///
/// `P(X > h, Y > k) = Q(h) Q(k) + asin(rho)/(4 pi) sum_i w_i
///  exp((sn_i h k - (h^2 + k^2)/2) / (1 - sn_i^2))`, `sn_i = sin(asin(rho) (1 ± x_i)/2)`.
struct ModerateRho {
    n: usize,
    w: [f64; MAX_NODES],
    sn: [f64; MAX_NODES],
    inv_c2: [f64; MAX_NODES],
    scale: f64,
}

impl ModerateRho {
    fn new(rho: f64) -> Self {
        let asr = rho.asin();
        let mut out = ModerateRho {
            n: 0,
            w: [0.0; MAX_NODES],
            sn: [0.0; MAX_NODES],
            inv_c2: [0.0; MAX_NODES],
            scale: asr / (2.0 * TWO_PI),
        };
        for &(w, x) in gl_rule(rho) {
            for t in [1.0 - x, 1.0 + x] {
                let sn = (asr * t * 0.5).sin();
                out.w[out.n] = w;
                out.sn[out.n] = sn;
                out.inv_c2[out.n] = 1.0 / ((1.0 - sn) * (1.0 + sn));
                out.n += 1;
            }
        }
        out
    }

    /// `P(X > h, Y > k)` given finite `h, k` and their tails `qh = Q(h)`, `qk = Q(k)`.
    fn upper(&self, h: f64, k: f64, qh: f64, qk: f64) -> f64 {
        let hk = h * k;
        let hs = 0.5 * (h * h + k * k);
        let mut sum = 0.0;
        for i in 0..self.n {
            sum += self.w[i] * ((self.sn[i] * hk - hs) * self.inv_c2[i]).exp();
        }
        sum * self.scale + qh * qk
    }
}

/// Genz's `BVND` branch for `0.925 <= |rho| < 1` and finite `h, k`: an
/// expansion of the integrand in `1 - rho^2` whose singular part is
/// integrated exactly, the remainder by Gauss-Legendre.
fn upper_strong(h: f64, k: f64, rho: f64) -> f64 {
    let k = if rho < 0.0 { -k } else { k };
    let hk = h * k;
    let a2 = (1.0 - rho) * (1.0 + rho);
    let mut a = a2.sqrt();
    let bs = (h - k) * (h - k);
    let c = (4.0 - hk) / 8.0;
    let d = (12.0 - hk) / 16.0;
    let asr = -0.5 * (bs / a2 + hk);
    let mut bvn = 0.0;
    if asr > -100.0 {
        bvn = a * asr.exp() * (1.0 - c * (bs - a2) * (1.0 - d * bs / 5.0) / 3.0 + c * d * a2 * a2 / 5.0);
    }
    if -hk < 100.0 {
        let b = bs.sqrt();
        bvn -= (-hk / 2.0).exp() * TWO_PI.sqrt() * norm_sf(b / a) * b * (1.0 - c * bs * (1.0 - d * bs / 5.0) / 3.0);
    }
    a *= 0.5;
    for &(w, x) in &GL20 {
        for t in [1.0 - x, 1.0 + x] {
            let xs = (a * t) * (a * t);
            let rs = (1.0 - xs).sqrt();
            let asr = -0.5 * (bs / xs + hk);
            if asr > -100.0 {
                bvn += a
                    * w
                    * asr.exp()
                    * ((-hk * (1.0 - rs) / (2.0 * (1.0 + rs))).exp() / rs - (1.0 + c * xs * (1.0 + d * xs)));
            }
        }
    }
    let bvn = -bvn / TWO_PI;
    if rho > 0.0 {
        bvn + norm_sf(h.max(k))
    } else if k > h {
        // k here is -k of the caller: P(h < X < -k) minus the correction.
        norm_interval(h, k) - bvn
    } else {
        -bvn
    }
}

/// `P(X > h, Y > k)` with infinite ends and `|rho| = 1` resolved exactly, or
/// `None` if the general formula is needed.
fn upper_special(h: f64, k: f64, rho: f64) -> Option<f64> {
    if h == f64::INFINITY || k == f64::INFINITY {
        return Some(0.0);
    }
    if h == f64::NEG_INFINITY {
        return Some(norm_sf(k));
    }
    if k == f64::NEG_INFINITY {
        return Some(norm_sf(h));
    }
    if rho >= 1.0 {
        return Some(norm_sf(h.max(k)));
    }
    if rho <= -1.0 {
        // Y = -X: P(h < X < -k).
        return Some(norm_interval(h, -k));
    }
    None
}

/// Upper orthant probability `P(X > h, Y > k)` of the standard bivariate
/// normal with correlation `rho` (clamped to `[-1, 1]`), by Genz's method
/// (Genz 2004, `BVND`). Infinite `h`, `k` allowed.
///
/// Absolute error about 1e-16; relative accuracy is *not* guaranteed for
/// small results with `rho < 0` (the method subtracts), use [`bvn_rect`] for
/// tail-accurate rectangles.
pub fn bvn_upper(h: f64, k: f64, rho: f64) -> f64 {
    debug_assert!(!h.is_nan() && !k.is_nan() && !rho.is_nan());
    let rho = rho.clamp(-1.0, 1.0);
    if let Some(p) = upper_special(h, k, rho) {
        return p;
    }
    let p = if rho == 0.0 {
        norm_sf(h) * norm_sf(k)
    } else if rho.abs() < 0.925 {
        ModerateRho::new(rho).upper(h, k, norm_sf(h), norm_sf(k))
    } else {
        upper_strong(h, k, rho)
    };
    p.clamp(0.0, 1.0)
}

/// Box probability `P(l1 < X < u1, l2 < Y < u2)` for the standard bivariate
/// normal with correlation `rho` (clamped to `[-1, 1]`); infinite bounds allowed.
///
/// Absolute error below 1e-15 and relative error below 1e-10 wherever the
/// result is at least 1e-300: in the body through Genz's inclusion-exclusion
/// (about 0.3 us), elsewhere (tails, boxes much narrower than 1, boxes
/// against a strong correlation) through the robust log-space integral
/// described in the [`crate::region`] docs. Returns 0 for an empty box.
pub fn bvn_rect(lower: [f64; 2], upper: [f64; 2], rho: f64) -> f64 {
    bvn_rect_within(lower, upper, rho, 0.0)
}

/// The absolute error of Genz's inclusion-exclusion (the fast path of [`bvn_rect`]) on
/// any box: its worst on the 231 mpmath references of `fixtures/region` is 3.3e-16 (a
/// test holds it below this, and random boxes to the robust integral).
pub const BVN_FAST_ABS_ERROR: f64 = 1e-15;

/// [`bvn_rect`] for a caller that needs the box only to an absolute error of `abs_tol`:
/// from [`BVN_FAST_ABS_ERROR`] up, Genz's inclusion-exclusion is taken for every box,
/// where [`bvn_rect`] takes it only above `1e-4` (to keep `1e-10` relative) and
/// integrates smaller boxes in log space, tens of times slower. A sum of weighted boxes
/// that needs only its own relative accuracy can ask each term for that much (see
/// [`crate::region::mixture_box_probability_raw`]). `abs_tol = 0` is [`bvn_rect`].
pub fn bvn_rect_within(lower: [f64; 2], upper: [f64; 2], rho: f64, abs_tol: f64) -> f64 {
    match classify(lower, upper, rho, abs_tol >= BVN_FAST_ABS_ERROR) {
        Rect::Empty => 0.0,
        Rect::Exact(p) => p,
        Rect::Fast(p) => p,
        Rect::LogExact(lp) => lp.exp(),
        // A box less likely than either of its intervals below `e^UNDERFLOW_LOG` has a
        // mass whose `exp` is 0: the integral (about 15 us) is skipped, same result.
        Rect::Robust(_) if interval_bound(lower, upper) < UNDERFLOW_LOG => 0.0,
        Rect::Robust(r) => r.log_mass().exp(),
    }
}

/// Below this log mass `exp` rounds to zero (it does from about -745.13), with room
/// for the rounding of a computed log mass of that size (1e-10 relative at most).
const UNDERFLOW_LOG: f64 = -750.0;

/// `ln` of the smaller of the two intervals' probabilities: a bound on the box's log
/// mass from above.
fn interval_bound(lower: [f64; 2], upper: [f64; 2]) -> f64 {
    log_norm_interval(lower[0], upper[0]).min(log_norm_interval(lower[1], upper[1]))
}

/// `ln P(l1 < X < u1, l2 < Y < u2)`: as [`bvn_rect`] but without underflow,
/// finite for every non-empty box with finite-magnitude bounds; `-inf` for an
/// empty box.
pub fn log_bvn_rect(lower: [f64; 2], upper: [f64; 2], rho: f64) -> f64 {
    match classify(lower, upper, rho, false) {
        Rect::Empty => f64::NEG_INFINITY,
        Rect::Exact(p) | Rect::Fast(p) => p.ln(),
        Rect::Robust(r) => r.log_mass(),
        Rect::LogExact(lp) => lp,
    }
}

/// How a rectangle is evaluated.
enum Rect {
    Empty,
    /// Closed form (`rho = 0` or `|rho| = 1`) representable in linear space.
    Exact(f64),
    /// Closed form whose value may underflow: its logarithm.
    LogExact(f64),
    /// Accepted fast-path value.
    Fast(f64),
    /// Needs the conditional integral.
    Robust(Conditional),
}

/// `a > b`, false for NaN (so a NaN box is treated as empty, never NaN out).
fn strictly_greater(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Greater)
}

/// How a box is evaluated; `any_fast` takes the fast path's value at any size (see
/// [`bvn_rect_within`]).
fn classify(lower: [f64; 2], upper: [f64; 2], rho: f64, any_fast: bool) -> Rect {
    debug_assert!(lower.iter().chain(&upper).all(|v| !v.is_nan()) && !rho.is_nan());
    let rho = rho.clamp(-1.0, 1.0);
    let [l1, l2] = lower;
    let [u1, u2] = upper;
    if !(strictly_greater(u1, l1) && strictly_greater(u2, l2)) {
        return Rect::Empty;
    }
    if let Some(r) = degenerate(l1, u1, l2, u2, rho) {
        return r;
    }
    let fast = genz_rect(l1, u1, l2, u2, rho);
    if fast >= FAST_PATH_MIN {
        return Rect::Fast(fast.min(1.0));
    }
    if any_fast {
        // The inclusion-exclusion may cancel to a little below zero.
        return Rect::Fast(fast.clamp(0.0, 1.0));
    }
    Rect::Robust(Conditional::new(l1, u1, l2, u2, rho))
}

/// Exact forms for `rho = 0` (independence) and `|rho| = 1` (all mass on a
/// line), falling back to log form where the linear value would underflow.
fn degenerate(l1: f64, u1: f64, l2: f64, u2: f64, rho: f64) -> Option<Rect> {
    if rho == 0.0 {
        let p = norm_interval(l1, u1) * norm_interval(l2, u2);
        if p > LINEAR_MIN {
            return Some(Rect::Exact(p));
        }
        let lp = log_norm_interval(l1, u1) + log_norm_interval(l2, u2);
        return Some(Rect::LogExact(lp));
    }
    let (a, b) = if rho >= 1.0 {
        (l1.max(l2), u1.min(u2))
    } else if rho <= -1.0 {
        (l1.max(-u2), u1.min(-l2))
    } else {
        return None;
    };
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        return Some(Rect::Empty);
    }
    let p = norm_interval(a, b);
    if p > LINEAR_MIN { Some(Rect::Exact(p)) } else { Some(Rect::LogExact(log_norm_interval(a, b))) }
}

/// Below this a product of linear probabilities may have lost precision to
/// gradual underflow; the log form is used instead.
const LINEAR_MIN: f64 = 1e-290;

/// Four-term inclusion-exclusion of Genz orthant probabilities, sharing the
/// tail probabilities and (for `|rho| < 0.925`) the quadrature's sines.
fn genz_rect(l1: f64, u1: f64, l2: f64, u2: f64, rho: f64) -> f64 {
    let terms = [(l1, l2, 1.0), (u1, l2, -1.0), (l1, u2, -1.0), (u1, u2, 1.0)];
    let mut sum = 0.0;
    if rho.abs() < 0.925 {
        let rule = ModerateRho::new(rho);
        let (q1l, q1u, q2l, q2u) = (norm_sf(l1), norm_sf(u1), norm_sf(l2), norm_sf(u2));
        let qs = [(q1l, q2l), (q1u, q2l), (q1l, q2u), (q1u, q2u)];
        for (&(h, k, sign), &(qh, qk)) in terms.iter().zip(&qs) {
            let p = match upper_special(h, k, rho) {
                Some(p) => p,
                None => rule.upper(h, k, qh, qk),
            };
            sum += sign * p;
        }
    } else {
        for &(h, k, sign) in &terms {
            sum += sign * bvn_upper(h, k, rho);
        }
    }
    sum
}

// ---------------------------------------------------------------------------
// Robust path: integral of the conditional probability, in log space.
// ---------------------------------------------------------------------------

/// `ln` of the integrand `phi(x) P(l2 < Y < u2 | X = x)`, with the box
/// oriented so that `x` is the integration variable.
struct Conditional {
    /// Integration range of `x`.
    lo: f64,
    hi: f64,
    /// Bounds of the other variable.
    l2: f64,
    u2: f64,
    rho: f64,
    /// Conditional standard deviation `sqrt(1 - rho^2)`.
    sd: f64,
    /// Width of the conditional interval, `(u2 - l2) / sd`, computed once
    /// from the exact bound difference (infinite for a half-line).
    cond_width: f64,
}

/// Half-width beyond which a coordinate is considered unbounded when
/// comparing the two possible integration variables.
const CLIP: f64 = 40.0;

/// Drop of the log integrand at which the range is truncated: by
/// log-concavity the neglected mass is below `exp(-39)` of the total.
const TRUNC_LO: f64 = 40.0;
const TRUNC_HI: f64 = 60.0;

/// A drop of the log integrand across a panel beyond which one 15-point Kronrod panel
/// misses [`QUAD_RTOL`] by far: on `exp(-6 t)` over `[0, 1]` (log-linear, that drop)
/// its error estimate is 1.8e-9 of the integral, 175 times the tolerance (at a drop of
/// 4 it is 1.0e-11; `exp(-t^2)`, a drop of 1, gives 1.1e-12). Only a cost: a panel
/// split that was not needed costs 15 evaluations and is no less accurate.
const SPLIT_DROP: f64 = 6.0;

impl Conditional {
    /// Integrate over whichever variable has the shorter range: the other
    /// one is then handled exactly by the 1-D interval function, and a short
    /// range needs fewer quadrature nodes (a strip `R x [2, 2 + 1e-6]` is a
    /// trivial integral over `y`, but a sharply peaked one over `x`).
    fn new(l1: f64, u1: f64, l2: f64, u2: f64, rho: f64) -> Self {
        let width = |l: f64, u: f64| u.min(CLIP) - l.max(-CLIP);
        let sd = ((1.0 - rho) * (1.0 + rho)).sqrt();
        let (lo, hi, l2, u2) = if width(l2, u2) < width(l1, u1) { (l2, u2, l1, u1) } else { (l1, u1, l2, u2) };
        Conditional { lo, hi, l2, u2, rho, sd, cond_width: (u2 - l2) / sd }
    }

    /// Log integrand at a finite `x`.
    fn log_f(&self, x: f64) -> f64 {
        let m = self.rho * x;
        let a = (self.l2 - m) / self.sd;
        if a.is_finite() && self.cond_width.is_finite() {
            return log_norm_pdf(x) + log_norm_interval_width(a, self.cond_width);
        }
        let b = (self.u2 - m) / self.sd;
        log_norm_pdf(x) + log_norm_interval(a, b)
    }

    /// Finite range `[a, b]` of `x` guaranteed to hold everything within
    /// `TRUNC_HI` of the maximum of the log integrand: since the conditional
    /// probability is at most 1, `ln f(x) <= ln phi(x)`, so the maximum is at
    /// least `ln f(x0)` for any admissible `x0`.
    fn bracket(&self) -> (f64, f64) {
        let x0 = 0.0_f64.clamp(self.lo, self.hi);
        let lf0 = self.log_f(x0);
        let r = if lf0.is_finite() { (-2.0 * (lf0 - TRUNC_HI - 1.0 + 0.918_938_533_204_672_8)).sqrt() } else { CLIP };
        (self.lo.max(-r).min(x0), self.hi.min(r).max(x0))
    }

    /// Maximiser and maximum of the concave log integrand on `[a, b]`: an end when
    /// the integrand falls away from it, otherwise by golden-section search.
    fn mode(&self, mut a: f64, mut b: f64) -> (f64, f64) {
        const G: f64 = 0.618_033_988_749_894_8;
        // The mode only sets the scale `top` (which cancels from `top + ln(total)`),
        // a panel boundary and the truncation window, none of which needs it to more
        // than 1e-5 of the bracket; 1e-10 took 48 evaluations instead of 24, a third of
        // the integral's time.
        let tol = 1e-5 * (b - a);
        let mut c = b - G * (b - a);
        let mut d = a + G * (b - a);
        let (mut fc, mut fd) = (self.log_f(c), self.log_f(d));
        // A concave function no higher at `tol` inside an end than at the end is no
        // higher anywhere farther in: its maximum is within `tol` of that end, which is
        // what the search returns there too (it never moves that end). Only the end the
        // first comparison points to is tried. A box beside the bulk of the mass (every
        // box of the paper's prediction on this path) has its mode there: 4 evaluations
        // in all instead of 28. A mode inside costs 2 more.
        if b - a > tol {
            let (end, inside) = if fc >= fd { (a, a + tol) } else { (b, b - tol) };
            let at_end = self.log_f(end);
            if self.log_f(inside) <= at_end {
                return (end, at_end);
            }
        }
        // The cap guarantees termination once the bracket reaches the
        // floating-point resolution (0.618^100 ~ 1e-21 of the start).
        for _ in 0..100 {
            if b - a <= tol {
                break;
            }
            if fc >= fd {
                b = d;
                d = c;
                fd = fc;
                c = b - G * (b - a);
                fc = self.log_f(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + G * (b - a);
                fd = self.log_f(d);
            }
        }
        // The ends themselves may beat the interior (mode on the boundary).
        [(a, self.log_f(a)), (b, self.log_f(b)), (c, fc), (d, fd)]
            .into_iter()
            .fold((a, f64::NEG_INFINITY), |best, p| if p.1 > best.1 { p } else { best })
    }

    /// Point between `x_in` (at the mode) and `x_out` where the log integrand
    /// is between `top - TRUNC_HI` and `top - TRUNC_LO` (or `x_out` itself if
    /// the integrand never drops that far), by bisection.
    ///
    /// Returns the point and the log integrand there (for a point found by bisection
    /// that failed to land in the window, the window's lower edge, above its value).
    fn truncate(&self, x_in: f64, x_out: f64, top: f64) -> (f64, f64) {
        let at_out = self.log_f(x_out);
        if at_out >= top - TRUNC_HI {
            return (x_out, at_out);
        }
        let (mut inside, mut outside) = (x_in, x_out);
        for _ in 0..200 {
            let mid = 0.5 * (inside + outside);
            let v = self.log_f(mid);
            if v > top - TRUNC_LO {
                inside = mid;
            } else if v < top - TRUNC_HI {
                outside = mid;
            } else {
                return (mid, v);
            }
        }
        (outside, top - TRUNC_HI)
    }

    /// `ln P` for the box.
    fn log_mass(&self) -> f64 {
        self.log_mass_and_panels().0
    }

    /// `ln P` and the number of quadrature panels it took.
    fn log_mass_and_panels(&self) -> (f64, usize) {
        self.log_mass_at(quadrature_tolerance, SPLIT_DROP)
    }

    /// [`Conditional::log_mass_and_panels`] with the quadrature's relative tolerance
    /// `rtol(top)`, a mode at an end splitting the range first beyond a drop of
    /// `split_drop`.
    fn log_mass_at(&self, rtol: impl Fn(f64) -> f64, split_drop: f64) -> (f64, usize) {
        let (a, b) = self.bracket();
        let (xm, top) = self.mode(a, b);
        if !top.is_finite() {
            return (f64::NEG_INFINITY, 0);
        }
        let (xa, at_a) = self.truncate(xm, a, top);
        let (xb, at_b) = self.truncate(xm, b, top);
        // A mode at an end leaves one panel over the whole range. If the integrand
        // falls by more than `SPLIT_DROP` across it, that panel misses the tolerance
        // and the quadrature's first step bisects it, so it starts from the two
        // halves: the same panels in the same order, the same bits, 15 evaluations
        // fewer.
        let far = if xm == xa {
            at_b
        } else if xm == xb {
            at_a
        } else {
            top
        };
        let split = if top - far > split_drop { 0.5 * (xa + xb) } else { xm };
        let f = |x: f64| (self.log_f(x) - top).exp();
        let (total, panels) = adaptive_gk(&f, &[xa, split, xb], rtol(top));
        (top + total.ln(), panels)
    }
}

// ---------------------------------------------------------------------------
// Adaptive Gauss-Kronrod quadrature.
// ---------------------------------------------------------------------------

/// Kronrod 15-point nodes (positive half, descending, centre last) and
/// weights; the 7-point Gauss rule uses the odd-indexed nodes (QUADPACK `qk15`).
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const WG: [f64; 4] =
    [0.129_484_966_168_869_7, 0.279_705_391_489_276_7, 0.381_830_050_505_118_9, 0.417_959_183_673_469_4];

/// One Gauss-Kronrod 7/15 panel on `[a, b]`: (Kronrod estimate, |K - G|).
fn gk15(f: &impl Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut k = WGK[7] * fc;
    let mut g = WG[3] * fc;
    for i in 0..7 {
        let s = f(c - h * XGK[i]) + f(c + h * XGK[i]);
        k += WGK[i] * s;
        if i % 2 == 1 {
            g += WG[i / 2] * s;
        }
    }
    (k * h, ((k - g) * h).abs())
}

/// Relative tolerance of the adaptive quadrature. `|K15 - G7|` overstates
/// the error of the Kronrod value by orders of magnitude for smooth
/// integrands, so the delivered accuracy is far better than this: against the
/// same quadrature asked for 1e-15, random boxes' `ln P` agree to its own rounding
/// (`8 |ln P| eps`) plus 2e-15 (a test), and the mpmath references' worst errors are
/// those of 1e-13. It was 1e-13, which took 4-8 panels a box where this takes 3-6.
const QUAD_RTOL: f64 = 1e-11;

/// The integrand `exp(ln f(x) - top)` carries the rounding of `ln f(x)`, an absolute
/// error of a few `|top| eps` in its exponent, so its relative noise is about that; far
/// in the tail (`|top|` above about 30) [`QUAD_RTOL`] is below the noise and bisection
/// would run to [`QUAD_MAX_PANELS`] (760 us for a box 600 standard deviations out). The
/// result `top + ln(total)` is itself only known to a few `|top| eps` in absolute
/// terms, so asking the quadrature for a relative error of `QUAD_NOISE |top| eps` costs
/// nothing in the returned log mass (and in the linear mass, below `e^-28` there, a
/// relative error of at most that).
const QUAD_NOISE: f64 = 16.0;

/// The quadrature's relative tolerance for a log integrand peaking at `top`.
fn quadrature_tolerance(top: f64) -> f64 {
    QUAD_RTOL.max(QUAD_NOISE * top.abs() * f64::EPSILON)
}
const QUAD_MAX_PANELS: usize = 400;

/// Globally adaptive quadrature of a non-negative `f` over consecutive
/// intervals `pts[0]..pts[1]..`: bisect the panel with the largest error
/// until the summed error is below `rtol` of the summed estimate.
///
/// The panels live on the stack (at most `QUAD_MAX_PANELS + 1` of them), so a
/// prediction loop that lands on this path still allocates nothing. Returns the
/// integral and the number of panels it ended with.
fn adaptive_gk(f: &impl Fn(f64) -> f64, pts: &[f64], rtol: f64) -> (f64, usize) {
    let mut panels = [(0.0, 0.0, 0.0, 0.0); QUAD_MAX_PANELS + 1];
    let mut len = 0;
    for w in pts.windows(2) {
        if w[1] > w[0] && len < QUAD_MAX_PANELS {
            let (v, e) = gk15(f, w[0], w[1]);
            panels[len] = (w[0], w[1], v, e);
            len += 1;
        }
    }
    loop {
        let live = &panels[..len];
        let total: f64 = live.iter().map(|p| p.2).sum();
        let err: f64 = live.iter().map(|p| p.3).sum();
        if err <= rtol * total.abs() || len >= QUAD_MAX_PANELS {
            return (total, len);
        }
        let Some((worst, _)) = live.iter().enumerate().max_by(|x, y| x.1.3.total_cmp(&y.1.3)) else {
            return (total, len);
        };
        // `Vec::swap_remove`'s order: the last panel takes the worst one's place.
        let (a, b, _, _) = panels[worst];
        panels[worst] = panels[len - 1];
        len -= 1;
        let m = 0.5 * (a + b);
        if !(m > a && m < b) {
            // Cannot split further in floating point: accept as is.
            return (total, len + 1);
        }
        let (v1, e1) = gk15(f, a, m);
        let (v2, e2) = gk15(f, m, b);
        panels[len] = (a, m, v1, e1);
        panels[len + 1] = (m, b, v2, e2);
        len += 2;
    }
}

#[cfg(test)]
mod tests {
    use super::super::uniform;
    use super::*;
    use std::f64::consts::PI;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b { 0.0 } else { (a - b).abs() / b.abs() }
    }

    #[test]
    fn kronrod_rule_is_exact_for_degree_22() {
        // K15 integrates x^n exactly for n <= 22 and G7 for n <= 13; a typo
        // in any node or weight breaks one of these.
        for n in 0..=22 {
            let f = |x: f64| x.powi(n);
            let (k, _) = gk15(&f, 0.0, 1.0);
            assert!(rel(k, 1.0 / (n as f64 + 1.0)) < 1e-14, "n={n} k={k}");
        }
        let f = |x: f64| x.powi(12);
        let (_, e) = gk15(&f, 0.0, 1.0);
        assert!(e < 1e-15, "G7 not exact at degree 12: {e}");
        let g = |x: f64| x.powi(14);
        let (_, e) = gk15(&g, 0.0, 1.0);
        assert!(e > 1e-10, "G7 unexpectedly exact at degree 14: {e}");
    }

    #[test]
    fn gauss_legendre_rules_integrate_polynomials() {
        for rule in [&GL6[..], &GL12[..], &GL20[..]] {
            let n = 2 * rule.len();
            for deg in (0..2 * n).step_by(2) {
                let s: f64 = rule.iter().map(|&(w, x)| 2.0 * w * x.powi(deg as i32)).sum();
                let exact = 2.0 / (deg as f64 + 1.0);
                assert!(rel(s, exact) < 1e-14, "n={n} deg={deg}");
            }
        }
    }

    #[test]
    fn orthant_closed_form() {
        for &r in &[-0.999, -0.99, -0.9, -0.5, -0.2, 0.0, 0.1, 0.5, 0.93, 0.99, 1.0, -1.0] {
            let exact = 0.25 + f64::asin(r) / (2.0 * PI);
            let g = bvn_upper(0.0, 0.0, r);
            assert!((g - exact).abs() < 1e-15, "r={r} genz={g} exact={exact}");
            let p = bvn_rect([0.0, 0.0], [f64::INFINITY; 2], r);
            assert!((p - exact).abs() < 1e-15 && rel(p, exact) < 1e-12, "r={r} p={p}");
        }
    }

    #[test]
    fn rho_zero_is_product() {
        let boxes = [([-1.0, 0.5], [2.0, 3.0]), ([7.0, -9.0], [8.0, -8.0])];
        for (l, u) in boxes {
            let p = bvn_rect(l, u, 0.0);
            let q = norm_interval(l[0], u[0]) * norm_interval(l[1], u[1]);
            assert!(rel(p, q) < 1e-15);
            // Tiny correlation goes through Genz/robust: must be continuous.
            let p1 = bvn_rect(l, u, 1e-9);
            assert!(rel(p1, q) < 1e-6, "{p1} vs {q}");
        }
    }

    #[test]
    fn symmetries() {
        let cases = [
            ([-0.5, -1.0], [1.0, 1.5], 0.4),
            ([6.0, 6.5], [7.0, 8.0], -0.9),
            ([2.0, -3.0], [3.0, -2.0], -0.99),
            ([-8.0, 6.0], [-7.0, 7.0], 0.5),
        ];
        for (l, u, r) in cases {
            let p = bvn_rect(l, u, r);
            // Swap the coordinates.
            let ps = bvn_rect([l[1], l[0]], [u[1], u[0]], r);
            // Negate both coordinates.
            let pn = bvn_rect([-u[0], -u[1]], [-l[0], -l[1]], r);
            // Negate one coordinate and the correlation.
            let p1 = bvn_rect([-u[0], l[1]], [-l[0], u[1]], -r);
            for q in [ps, pn, p1] {
                assert!(rel(q, p) < 1e-11, "{l:?} {u:?} {r}: {p} vs {q}");
            }
        }
    }

    #[test]
    fn additivity_across_split() {
        // Splitting a box in two must add up, on either path.
        let (l, u, r) = ([-1.0, -2.0], [3.0, 1.0], -0.7);
        let whole = bvn_rect(l, u, r);
        let left = bvn_rect(l, [0.2, u[1]], r);
        let right = bvn_rect([0.2, l[1]], u, r);
        assert!(rel(left + right, whole) < 1e-14);
        let (l, u, r) = ([6.0, 6.0], [9.0, 9.0], 0.9);
        let whole = bvn_rect(l, u, r);
        let a = bvn_rect(l, [6.3, u[1]], r);
        let b = bvn_rect([6.3, l[1]], u, r);
        assert!(rel(a + b, whole) < 1e-11, "{} vs {whole}", a + b);
    }

    #[test]
    fn log_rect_matches_where_representable_and_survives_underflow() {
        let (l, u, r) = ([7.0, 7.0], [8.0, 8.0], -0.5);
        let p = bvn_rect(l, u, r);
        assert!(rel(log_bvn_rect(l, u, r), p.ln()) < 1e-13);
        let lp = log_bvn_rect([30.0, 30.0], [31.0, 31.0], -0.9);
        assert!(lp.is_finite() && lp < -700.0 * 10.0, "{lp}");
        assert_eq!(bvn_rect([30.0, 30.0], [31.0, 31.0], -0.9), 0.0);
    }

    /// Far in the tail the quadrature stops at the integrand's rounding noise instead
    /// of bisecting to its panel cap (which took 760 us a box), and stays exact: with
    /// `rho = 1e-20` the box probability is the product of the two intervals' to far
    /// below the returned log mass's own rounding.
    #[test]
    fn far_tail_boxes_take_few_panels_and_keep_their_accuracy() {
        for scale in [5.0, 30.0, 600.0, 6e4] {
            for (l, u) in [([1.2, 1.0], [2.2, 2.0]), ([1.0, -2.0], [3.0, -1.5]), ([-2.0, -1.1], [-1.0, -1.0])] {
                let (lo, hi) = (l.map(|v: f64| v * scale), u.map(|v: f64| v * scale));
                let want = log_norm_interval(lo[0], hi[0]) + log_norm_interval(lo[1], hi[1]);
                let Rect::Robust(r) = classify(lo, hi, 1e-20, false) else {
                    panic!("{lo:?} {hi:?}: not the robust path")
                };
                let (got, panels) = r.log_mass_and_panels();
                assert!(panels <= 24, "{lo:?} {hi:?}: {panels} panels");
                let tol = 64.0 * want.abs() * f64::EPSILON + 1e-13;
                assert!((got - want).abs() <= tol, "{lo:?} {hi:?}: {got} want {want}");
                // Correlated, the same far boxes end early as well.
                for rho in [-0.9, 0.5, 0.99] {
                    if let Rect::Robust(r) = classify(lo, hi, rho, false) {
                        let (lp, panels) = r.log_mass_and_panels();
                        assert!(lp.is_finite() && lp < 0.0 && panels <= 40, "{lo:?} {hi:?} {rho}: {panels} panels");
                    }
                }
            }
        }
    }

    /// Boxes whose interval bound is below `e^-750` give `0.0` without the integral,
    /// which is what the integral gives: checked on both sides of the threshold.
    #[test]
    fn boxes_beyond_underflow_are_zero_as_the_integral_says() {
        let mut skipped = 0;
        for shift in [35.0, 37.0, 38.5, 39.0, 40.0, 45.0, 600.0] {
            for rho in [-0.99, -0.5, 0.3, 0.9, 0.999] {
                let (lo, hi) = ([shift, shift - 2.0], [shift + 1.0, shift + 3.0]);
                let Rect::Robust(r) = classify(lo, hi, rho, false) else { continue };
                let integral = r.log_mass().exp();
                assert_eq!(bvn_rect(lo, hi, rho).to_bits(), integral.to_bits(), "{lo:?} {hi:?} {rho}");
                skipped += usize::from(interval_bound(lo, hi) < UNDERFLOW_LOG);
            }
        }
        assert!(skipped >= 10, "the shortcut was taken {skipped} times");
    }

    /// The tolerance [`QUAD_RTOL`] leaves the box probability where a ten-thousand
    /// times stricter quadrature puts it, on random boxes of the robust path.
    #[test]
    fn the_quadrature_tolerance_costs_no_accuracy() {
        let mut next = uniform(0x2545_f491_4f6c_dd1du64);
        let (mut robust, mut worst) = (0, 0.0f64);
        for _ in 0..3000 {
            let (lo, hi, rho) = random_box(&mut next);
            let Rect::Robust(r) = classify(lo, hi, rho, false) else { continue };
            robust += 1;
            let (got, _) = r.log_mass_at(quadrature_tolerance, SPLIT_DROP);
            let strict_tolerance = |top: f64| (QUAD_RTOL * 1e-4).max(QUAD_NOISE * top.abs() * f64::EPSILON);
            let (strict, _) = r.log_mass_at(strict_tolerance, SPLIT_DROP);
            // `ln P` to 2e-15 absolute (`P` to 2e-15 relative) beyond its own rounding.
            worst = worst.max((got - strict).abs() - 8.0 * strict.abs() * f64::EPSILON);
        }
        assert!(robust > 500, "{robust} boxes on the robust path");
        assert!(worst <= 2e-15, "worst excess |d ln P| {worst:e}");
    }

    /// Beyond the references, on random boxes (two in three on the robust path, down to
    /// `1e-40`, correlations up to 0.999 either way), the fast path's value is within
    /// [`BVN_FAST_ABS_ERROR`] of the robust integral's.
    #[test]
    fn the_fast_path_keeps_its_absolute_error_where_the_robust_path_is_taken() {
        let mut next = uniform(0x51f1_5e5a_c0ff_ee11);
        let (mut robust, mut worst) = (0, 0.0f64);
        for _ in 0..4000 {
            let (lo, hi, rho) = random_box(&mut next);
            if !matches!(classify(lo, hi, rho, false), Rect::Robust(_)) {
                continue;
            }
            robust += 1;
            let (fast, strict) = (bvn_rect_within(lo, hi, rho, BVN_FAST_ABS_ERROR), bvn_rect(lo, hi, rho));
            // The robust value is itself within `1e-10` of its own size.
            let e = (fast - strict).abs() - 1e-10 * strict;
            worst = worst.max(e);
            assert!(e <= BVN_FAST_ABS_ERROR, "{lo:?} {hi:?} {rho}: {fast:e} against {strict:e}");
        }
        eprintln!("{robust} boxes, worst {worst:e}");
        assert!(robust > 2000 && worst < 0.5 * BVN_FAST_ABS_ERROR, "{robust} boxes, worst {worst:e}");
    }

    /// A random box of side up to 8 in `[-6, 14]^2` and a correlation in `(-1, 1)`:
    /// about two in three take the robust path.
    fn random_box(next: &mut impl FnMut() -> f64) -> ([f64; 2], [f64; 2], f64) {
        let lo = [12.0 * next() - 6.0, 12.0 * next() - 6.0];
        let hi = [lo[0] + 8.0 * next() * next() + 1e-3, lo[1] + 8.0 * next() * next() + 1e-3];
        (lo, hi, 1.998 * next() - 0.999)
    }

    /// The mode search returns the maximum of the log integrand over its bracket (to
    /// what its tolerance allows, `1e-4` here against a 2001-point grid), whether it
    /// lies at an end (where the search stops after the end test) or inside, on random
    /// boxes of the robust path; an end is returned exactly.
    #[test]
    fn the_mode_is_the_maximum_at_an_end_or_inside() {
        let mut next = uniform(0x9e37_79b9_7f4a_7c15u64);
        let (mut at_end, mut inside) = (0, 0);
        for _ in 0..3000 {
            let (lo, hi, rho) = random_box(&mut next);
            let Rect::Robust(r) = classify(lo, hi, rho, false) else { continue };
            let (a, b) = r.bracket();
            let (x, top) = r.mode(a, b);
            assert_eq!(top.to_bits(), r.log_f(x).to_bits());
            let grid = (0..=2000).map(|k| r.log_f(a + (b - a) * k as f64 / 2000.0)).fold(f64::NEG_INFINITY, f64::max);
            assert!(top >= grid - 1e-4, "{lo:?} {hi:?} {rho}: {top} at {x} below the grid's {grid}");
            if x == a || x == b {
                at_end += 1;
            } else {
                inside += 1;
            }
        }
        assert!(at_end > 100 && inside > 20, "{at_end} at an end, {inside} inside");
    }

    /// Starting a mode-at-an-end range from its two halves gives the bits of
    /// bisecting the one panel, wherever the quadrature bisects it (every random box
    /// that was split here); where one panel would have done, the split result is as
    /// accurate. Random boxes of the robust path, with the far-tail ones of the
    /// paper's prediction's kind (beside the bulk, nearly independent).
    #[test]
    fn splitting_a_steep_range_first_keeps_the_bisection_bits() {
        let mut next = uniform(0x1234_5678_9abc_def1u64);
        // Steep ranges split to the bisection's bits, and those split needlessly.
        let (mut same, mut split) = (0, 0);
        for case in 0..4000 {
            let (lo, hi, rho) = if case % 2 == 0 {
                random_box(&mut next)
            } else {
                let x = -7.0 + 2.5 * next();
                ([x, -1.5 - next()], [x + 2.0, 1.5 + next()], 1e-5 * (next() - 0.5))
            };
            let Rect::Robust(r) = classify(lo, hi, rho, false) else { continue };
            let (a, b) = r.bracket();
            let (xm, top) = r.mode(a, b);
            let ((xa, at_a), (xb, at_b)) = (r.truncate(xm, a, top), r.truncate(xm, b, top));
            let steep = (xm == xa && top - at_b > SPLIT_DROP) || (xm == xb && top - at_a > SPLIT_DROP);
            let (got, panels) = r.log_mass_at(quadrature_tolerance, SPLIT_DROP);
            let (unsplit, unsplit_panels) = r.log_mass_at(quadrature_tolerance, f64::INFINITY);
            if got.to_bits() == unsplit.to_bits() && panels == unsplit_panels {
                same += usize::from(steep);
                continue;
            }
            split += 1;
            // Only where the unsplit range took one panel (no bisection to repeat).
            assert_eq!(unsplit_panels, 1, "{lo:?} {hi:?} {rho}: {got} against {unsplit}");
            let tol = 8.0 * unsplit.abs() * f64::EPSILON + 2e-15;
            assert!((got - unsplit).abs() <= tol, "{lo:?} {hi:?} {rho}: {got} against {unsplit}");
        }
        assert!(same > 500, "{same} split to the same bits");
        assert!(split < same / 10, "{split} split where one panel would have done");
    }

    #[test]
    fn degenerate_correlations() {
        // rho = 1: X = Y.
        let p = bvn_rect([0.0, 0.5], [2.0, 3.0], 1.0);
        assert!(rel(p, norm_interval(0.5, 2.0)) < 1e-15);
        // rho = -1: Y = -X, so X in (max(l1, -u2), min(u1, -l2)).
        let p = bvn_rect([0.0, -1.5], [2.0, 3.0], -1.0);
        assert!(rel(p, norm_interval(0.0, 1.5)) < 1e-15);
        assert_eq!(bvn_rect([0.0, 0.0], [1.0, 1.0], -1.0), 0.0);
        assert_eq!(bvn_rect([1.0, 0.0], [1.0, 1.0], 0.3), 0.0);
    }
}
