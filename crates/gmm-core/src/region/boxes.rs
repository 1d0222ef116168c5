//! Boxes and their probabilities under a Gaussian or a mixture: the types
//! ([`BoxRegion`], [`BoxProbability`], re-exported at the crate root) and the dispatch
//! to the 1-, 2- and n-dimensional kernels of this module's parent.

use super::bvn::bvn_rect_within;
use super::{QMC_POINTS, QMC_SEED, QMC_SHIFTS, mvn_rect_qmc, norm_interval};
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::linalg;
use crate::mixture::Mixture;

/// An axis-aligned box over chosen dimensions; the other dimensions are free.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct BoxRegion {
    dims: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl BoxRegion {
    /// The box `lower[i] <= x[dims[i]] <= upper[i]`; bounds may be infinite, not NaN,
    /// and `lower <= upper`. Dimensions must be distinct.
    pub fn new(dims: Vec<usize>, lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        if dims.is_empty() {
            return Err(GmmError::InvalidArgument("a box needs at least one dimension".into()));
        }
        for (what, v) in [("lower", &lower), ("upper", &upper)] {
            if v.len() != dims.len() {
                return Err(GmmError::DimensionMismatch {
                    what: format!("{what} bounds"),
                    expected: dims.len(),
                    found: v.len(),
                });
            }
            if v.iter().any(|x| x.is_nan()) {
                return Err(GmmError::NonFinite { what: format!("{what} bounds (NaN)") });
            }
        }
        for (k, &d) in dims.iter().enumerate() {
            if dims[..k].contains(&d) {
                return Err(GmmError::InvalidArgument(format!("dimension {d} given twice")));
            }
            if lower[k] > upper[k] {
                return Err(GmmError::InvalidArgument(format!(
                    "lower bound {} exceeds upper bound {} in dimension {d}",
                    lower[k], upper[k]
                )));
            }
        }
        Ok(BoxRegion { dims, lower, upper })
    }

    /// A box on dimensions `[0, 1]` (a position) from `x` and `y` ranges.
    pub fn xy(x: [f64; 2], y: [f64; 2]) -> Result<Self> {
        Self::new(vec![0, 1], vec![x[0], y[0]], vec![x[1], y[1]])
    }

    /// Whether the point `x` lies in the box (bounds included); `false` when `x` is too
    /// short to have one of the box's dimensions.
    pub fn contains(&self, x: &[f64]) -> bool {
        self.dims
            .iter()
            .zip(&self.lower)
            .zip(&self.upper)
            .all(|((&d, l), h)| x.get(d).is_some_and(|v| l <= v && v <= h))
    }

    /// The constrained dimensions.
    pub fn dims(&self) -> &[usize] {
        &self.dims
    }

    /// The lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// The upper bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Checks that every constrained dimension is below `d`.
    pub fn check_dim(&self, d: usize) -> Result<()> {
        match self.dims.iter().find(|&&i| i >= d) {
            Some(&index) => Err(GmmError::IndexOutOfRange { what: "box dimension", index, len: d }),
            None => Ok(()),
        }
    }
}

/// A box probability, with an error estimate when it is approximate (d >= 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxProbability {
    /// The probability.
    pub probability: f64,
    /// Three standard errors of the quasi-Monte-Carlo estimate; `None` when exact.
    pub error_estimate: Option<f64>,
}

impl Gaussian {
    /// The probability that `x` lies in `region`.
    pub fn box_probability(&self, region: &BoxRegion) -> Result<BoxProbability> {
        region.check_dim(self.dim())?;
        Ok(box_probability_raw(self.mean(), self.covariance(), self.dim(), region))
    }
}

/// [`Gaussian::box_probability`] on a raw mean and row-major covariance of dimension
/// `d` that the caller has validated, with `region`'s dimensions below `d`. Allocates
/// nothing for boxes over one or two dimensions, so a prediction loop can call it
/// every step.
pub fn box_probability_raw(mean: &[f64], cov: &[f64], d: usize, region: &BoxRegion) -> BoxProbability {
    box_probability_within(mean, cov, d, region, 0.0)
}

/// [`box_probability_raw`] to an absolute error of `abs_tol` for a box over two
/// dimensions (see [`super::bvn_rect_within`]); the same otherwise.
fn box_probability_within(mean: &[f64], cov: &[f64], d: usize, region: &BoxRegion, abs_tol: f64) -> BoxProbability {
    let dims = region.dims();
    let exact = |p: f64| BoxProbability { probability: p.clamp(0.0, 1.0), error_estimate: None };
    match *dims {
        [i] => exact(interval(region.lower[0] - mean[i], region.upper[0] - mean[i], cov[i * d + i])),
        [i, j] => {
            let lo = [region.lower[0] - mean[i], region.lower[1] - mean[j]];
            let hi = [region.upper[0] - mean[i], region.upper[1] - mean[j]];
            exact(rectangle(&lo, &hi, &[cov[i * d + i], cov[i * d + j], cov[j * d + i], cov[j * d + j]], abs_tol))
        }
        _ => {
            let p = dims.len();
            let lo: Vec<f64> = region.lower.iter().zip(dims).map(|(l, &i)| l - mean[i]).collect();
            let hi: Vec<f64> = region.upper.iter().zip(dims).map(|(u, &i)| u - mean[i]).collect();
            let sub: Vec<f64> = dims.iter().flat_map(|&i| dims.iter().map(move |&j| cov[i * d + j])).collect();
            let mut l = vec![0.0; p * p];
            linalg::semidefinite_cholesky(&sub, p, &mut l);
            let (est, err) = mvn_rect_qmc(&lo, &hi, &l, QMC_POINTS, QMC_SHIFTS, QMC_SEED);
            BoxProbability { probability: est.clamp(0.0, 1.0), error_estimate: Some(err) }
        }
    }
}

impl Mixture {
    /// The probability that `x` lies in `region`: the weighted sum of the components'
    /// (error estimates, when approximate, add up the same way).
    ///
    /// Accurate to `1e-10` relative as each component's is, plus at most
    /// [`MIXTURE_BOX_RTOL`]: see [`mixture_box_probability_raw`], which it is on the
    /// components.
    pub fn box_probability(&self, region: &BoxRegion) -> Result<BoxProbability> {
        region.check_dim(self.dim())?;
        let parts = self.weights().iter().zip(self.components()).map(|(&w, g)| (w, g.mean(), g.covariance()));
        Ok(mixture_box_probability_raw(parts, self.dim(), region))
    }
}

/// The relative error a weighted sum of box probabilities allows its smaller terms
/// (see [`mixture_box_probability_raw`]), far below the `1e-10` of each term.
pub const MIXTURE_BOX_RTOL: f64 = 1e-11;

/// `2^-54`: a non-negative term at most this fraction of a positive sum is below half
/// the sum's ulp, so adding it rounds back to the sum.
const NEGLIGIBLE: f64 = 1.0 / (1u64 << 54) as f64;

/// The probability `sum_k w_k P_k` that `x` lies in `region` under weighted components
/// `(w_k, mean_k, covariance_k)` of dimension `d` that the caller has validated (raw,
/// row-major, `region`'s dimensions below `d`), in their order, as
/// [`Mixture::box_probability`] and a prediction's collision probability take it.
///
/// Accurate to `1e-10` relative like each term ([`super::bvn_rect`]), plus at most
/// [`MIXTURE_BOX_RTOL`], at less cost:
/// * a term that [`box_probability_bound_raw`] puts below half an ulp of the sum so far
///   is skipped: added, it would leave the sum's bits as they are;
/// * a term over two dimensions needs only an absolute error of
///   `MIXTURE_BOX_RTOL s / (n w_k)` (`s` the sum so far, `n` the number of terms),
///   which sums to at most [`MIXTURE_BOX_RTOL`] of the result over all terms. From a
///   sum of `1e-4 n w_k` on, that takes Genz's inclusion-exclusion for a small
///   box too ([`super::bvn_rect_within`]), where the box alone would be integrated in
///   log space to keep its own relative accuracy, which the sum does not need.
///
/// The error estimate adds up those of the quasi-Monte-Carlo terms (boxes over three
/// or more dimensions), `None` if there are none.
pub fn mixture_box_probability_raw<'a>(
    components: impl ExactSizeIterator<Item = (f64, &'a [f64], &'a [f64])>,
    d: usize,
    region: &BoxRegion,
) -> BoxProbability {
    let n = components.len() as f64;
    let mut total = 0.0;
    let mut error: Option<f64> = None;
    for (w, mean, cov) in components {
        if total > 0.0 && w * box_probability_bound_raw(mean, cov, d, region) <= total * NEGLIGIBLE {
            continue;
        }
        // Zero for the first term and for `w = 0` (whose term is zero anyway).
        let abs_tol = if w > 0.0 { MIXTURE_BOX_RTOL * total / (n * w) } else { 0.0 };
        let b = box_probability_within(mean, cov, d, region, abs_tol);
        total += w * b.probability;
        if let Some(e) = b.error_estimate {
            *error.get_or_insert(0.0) += w * e;
        }
    }
    BoxProbability { probability: total.clamp(0.0, 1.0), error_estimate: error }
}

/// Is the point `0` inside `[lo, hi]` (a zero-variance coordinate)?
fn contains_zero(lo: f64, hi: f64) -> bool {
    lo <= 0.0 && 0.0 <= hi
}

/// An upper bound on what [`box_probability_raw`] returns for a box over one or two
/// dimensions, from each side's interval: one that holds the mean bounds nothing (1);
/// one `t > 0` standard deviations from it has a probability of at most
/// `Q(t) <= exp(-t^2 / 2) / 2` (Chernoff's bound on the normal tail), and the box is no
/// likelier than either side. The least, raised by `1e-9` relative and `1e-300`
/// absolute to cover the rounding of both computations (the box probability is
/// accurate to far better than `1e-10` relative). One `exp` a side, a few
/// hundredths of the cost of a small box probability, so that a sum of many of them
/// can skip the terms that cannot change it. `+inf` for boxes over more dimensions,
/// whose quasi-Monte-Carlo estimate has no such bound.
pub fn box_probability_bound_raw(mean: &[f64], cov: &[f64], d: usize, region: &BoxRegion) -> f64 {
    let dims = region.dims();
    if dims.len() > 2 {
        return f64::INFINITY;
    }
    let side = |a: usize| {
        let i = dims[a];
        let (lo, hi, var) = (region.lower[a] - mean[i], region.upper[a] - mean[i], cov[i * d + i]);
        let gap = if lo > 0.0 {
            lo
        } else if hi < 0.0 {
            -hi
        } else {
            return 1.0;
        };
        // A zero variance puts all the mass at the mean, outside the interval.
        if var > 0.0 { 0.5 * (-0.5 * gap * (gap / var)).exp() } else { 0.0 }
    };
    let least = if dims.len() == 1 { side(0) } else { side(0).min(side(1)) };
    least * (1.0 + 1e-9) + 1e-300
}

/// `P(lo <= X <= hi)` for `X ~ N(0, var)`, `var >= 0`.
fn interval(lo: f64, hi: f64, var: f64) -> f64 {
    if var > 0.0 {
        let sd = var.sqrt();
        norm_interval(lo / sd, hi / sd)
    } else if contains_zero(lo, hi) {
        1.0
    } else {
        0.0
    }
}

/// `P(lo <= X <= hi)` for `X ~ N(0, S)` in 2-D.
fn rectangle(lo: &[f64], hi: &[f64], s: &[f64], abs_tol: f64) -> f64 {
    let (v1, v2) = (s[0], s[3]);
    if !(v1 > 0.0) {
        return if contains_zero(lo[0], hi[0]) { interval(lo[1], hi[1], v2) } else { 0.0 };
    }
    if !(v2 > 0.0) {
        return if contains_zero(lo[1], hi[1]) { interval(lo[0], hi[0], v1) } else { 0.0 };
    }
    let (s1, s2) = (v1.sqrt(), v2.sqrt());
    let rho = (s[1] / (s1 * s2)).clamp(-1.0, 1.0);
    bvn_rect_within([lo[0] / s1, lo[1] / s2], [hi[0] / s1, hi[1] / s2], rho, abs_tol)
}

#[cfg(test)]
mod tests {
    use super::super::uniform;
    use super::*;

    fn g2(mean: [f64; 2], cov: [f64; 4]) -> Gaussian {
        Gaussian::new(mean.to_vec(), cov.to_vec()).unwrap()
    }

    /// The bound is above the box probability, near and far, correlated or not, and
    /// infinite past two dimensions.
    #[test]
    fn the_bound_is_above_the_box_probability() {
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        for _ in 0..2000 {
            let (s1, s2, rho) = (0.01 + 3.0 * next(), 0.01 + 3.0 * next(), 1.98 * next() - 0.99);
            let cov = [s1 * s1, rho * s1 * s2, rho * s1 * s2, s2 * s2];
            let far = 40.0 * next();
            let mean = [far * (next() - 0.5), far * (next() - 0.5)];
            let lo = [4.0 * next() - 2.0, 4.0 * next() - 2.0];
            let b = BoxRegion::new(vec![0, 1], lo.to_vec(), vec![lo[0] + 3.0 * next(), lo[1] + 0.5 * next() + 1e-3])
                .unwrap();
            let p = box_probability_raw(&mean, &cov, 2, &b).probability;
            let bound = box_probability_bound_raw(&mean, &cov, 2, &b);
            assert!(p <= bound, "{mean:?} {cov:?} {b:?}: {p} > {bound}");
        }
        // Far from the mean it is small enough to skip terms: 30 standard deviations
        // out, `exp(-450) / 2`, against the box's `1.2e-197`; holding the mean, 1.
        let far = BoxRegion::new(vec![0, 1], vec![30.0, -1.0], vec![31.0, 1.0]).unwrap();
        let bound = box_probability_bound_raw(&[0.0, 0.0], &[1.0, 0.0, 0.0, 1.0], 2, &far);
        let p = box_probability_raw(&[0.0, 0.0], &[1.0, 0.0, 0.0, 1.0], 2, &far).probability;
        assert!(p <= bound && bound < 1e-195, "{p} {bound}");
        let near = BoxRegion::new(vec![0, 1], vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
        assert!(box_probability_bound_raw(&[0.0, 0.0], &[1.0, 0.0, 0.0, 1.0], 2, &near) >= 1.0);
        let b3 = BoxRegion::new(vec![0, 1, 2], vec![0.0; 3], vec![1.0; 3]).unwrap();
        let eye: Vec<f64> = (0..9).map(|e| if e % 4 == 0 { 1.0 } else { 0.0 }).collect();
        assert_eq!(box_probability_bound_raw(&[0.0; 3], &eye, 3, &b3), f64::INFINITY);
    }

    #[test]
    fn independent_box_is_a_product_of_intervals() {
        let g = g2([0.3, -0.2], [1.0, 0.0, 0.0, 2.0]);
        let b = BoxRegion::new(vec![0, 1], vec![-0.5, -1.0], vec![1.0, 1.5]).unwrap();
        let want = norm_interval(-0.8, 0.7) * norm_interval(-0.8 / 2f64.sqrt(), 1.7 / 2f64.sqrt());
        let got = g.box_probability(&b).unwrap();
        assert!((got.probability - want).abs() < 1e-15 && got.error_estimate.is_none());
    }

    #[test]
    fn orthant_closed_form() {
        // P(X > 0, Y > 0) = 1/4 + asin(rho) / (2 pi).
        for rho in [-0.9, -0.3, 0.0, 0.5, 0.99] {
            let g = g2([0.0, 0.0], [1.0, rho, rho, 1.0]);
            let b = BoxRegion::new(vec![0, 1], vec![0.0, 0.0], vec![f64::INFINITY; 2]).unwrap();
            let want = 0.25 + rho.asin() / (2.0 * std::f64::consts::PI);
            assert!((g.box_probability(&b).unwrap().probability - want).abs() < 1e-15, "rho {rho}");
        }
    }

    #[test]
    fn mixture_is_the_weighted_sum() {
        let a = g2([0.0, 0.0], [1.0, 0.5, 0.5, 1.0]);
        let c = g2([3.0, -1.0], [0.5, -0.2, -0.2, 2.0]);
        let b = BoxRegion::new(vec![1, 0], vec![-1.0, -1.0], vec![1.0, 2.5]).unwrap();
        let m = Mixture::new(vec![0.3, 0.7], vec![a.clone(), c.clone()]).unwrap();
        let want = 0.3 * a.box_probability(&b).unwrap().probability + 0.7 * c.box_probability(&b).unwrap().probability;
        assert!((m.box_probability(&b).unwrap().probability - want).abs() < 1e-16);
    }

    /// A mixture's box probability is the term-by-term sum of its components' to
    /// `1e-10` relative, whether the box is beside the mixture (where small terms take
    /// Genz's inclusion-exclusion: the bits differ) or far from it (tail boxes down to
    /// `1e-300`, which must keep their own relative accuracy: taking the fast path
    /// there fails this).
    #[test]
    fn a_mixture_sum_keeps_its_relative_accuracy_with_cheaper_small_terms() {
        let mut next = uniform(0x2545_f491_4f6c_dd1d);
        let zone = BoxRegion::xy([0.0, 1.0], [0.0, 0.5]).unwrap();
        let (mut cheaper, mut far, mut worst) = (0, 0, 0.0f64);
        for case in 0..600 {
            let n = 2 + (15.0 * next()) as usize;
            // Beside the box, or a cloud centred 10 to 40 away.
            let (centre, spread) = if case % 2 == 0 { (0.5, 6.0) } else { (10.0 + 30.0 * next(), 8.0) };
            let (mut w, mut means, mut covs) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..n {
                let (s1, s2, rho) = (0.05 + next(), 0.05 + next(), 1.98 * next() - 0.99);
                means.push([centre + spread * (next() - 0.5), centre + spread * (next() - 0.5)]);
                covs.push([s1 * s1, rho * s1 * s2, rho * s1 * s2, s2 * s2]);
                w.push(0.05 + next());
            }
            let total: f64 = w.iter().sum();
            w.iter_mut().for_each(|v| *v /= total);
            let mut exact = 0.0;
            for k in 0..n {
                exact += w[k] * box_probability_raw(&means[k], &covs[k], 2, &zone).probability;
            }
            let parts = (0..n).map(|k| (w[k], &means[k][..], &covs[k][..]));
            let got = mixture_box_probability_raw(parts, 2, &zone).probability;
            if exact >= 1e-300 {
                let e = (got - exact).abs() / exact;
                worst = worst.max(e);
                assert!(e <= 1e-10, "case {case}: {got:e} against {exact:e}");
            }
            far += usize::from(exact < 1e-8);
            cheaper += usize::from(got.to_bits() != exact.to_bits());
        }
        assert!(far > 100 && cheaper > 50, "{far} far sums, {cheaper} with a cheaper term");
        assert!(worst <= 1e-12, "worst relative difference {worst:e}");
    }

    #[test]
    fn singular_covariances_are_exact() {
        // x fixed at 1, y ~ N(0, 4): the box [0, 2] x [-2, 2] holds P(|Y| <= 2).
        let g = g2([1.0, 0.0], [0.0, 0.0, 0.0, 4.0]);
        let b = BoxRegion::new(vec![0, 1], vec![0.0, -2.0], vec![2.0, 2.0]).unwrap();
        assert!((g.box_probability(&b).unwrap().probability - norm_interval(-1.0, 1.0)).abs() < 1e-15);
        let outside = BoxRegion::new(vec![0, 1], vec![1.5, -2.0], vec![2.0, 2.0]).unwrap();
        assert_eq!(g.box_probability(&outside).unwrap().probability, 0.0);
        // Perfectly correlated: all mass on y = x.
        let line = g2([0.0, 0.0], [1.0, 1.0, 1.0, 1.0]);
        let b = BoxRegion::new(vec![0, 1], vec![0.0, -10.0], vec![10.0, 0.5]).unwrap();
        assert!((line.box_probability(&b).unwrap().probability - norm_interval(0.0, 0.5)).abs() < 1e-15);
        let point = Gaussian::point_mass(vec![0.5]).unwrap();
        assert_eq!(
            point.box_probability(&BoxRegion::new(vec![0], vec![0.0], vec![1.0]).unwrap()).unwrap().probability,
            1.0
        );
    }

    #[test]
    fn three_dimensional_orthant_within_its_error_estimate() {
        // Equicorrelated trivariate orthant: 1/8 + 3 asin(r) / (4 pi).
        let r: f64 = 0.4;
        let cov = vec![1.0, r, r, r, 1.0, r, r, r, 1.0];
        let g = Gaussian::new(vec![0.0; 3], cov).unwrap();
        let b = BoxRegion::new(vec![0, 1, 2], vec![0.0; 3], vec![f64::INFINITY; 3]).unwrap();
        let got = g.box_probability(&b).unwrap();
        let want = 0.125 + 3.0 * r.asin() / (4.0 * std::f64::consts::PI);
        let err = got.error_estimate.unwrap();
        assert!(err > 0.0 && err < 1e-3);
        assert!((got.probability - want).abs() <= err, "{} vs {want} (+- {err})", got.probability);
    }

    #[test]
    fn bad_boxes_are_errors() {
        let e = BoxRegion::new(vec![0], vec![1.0], vec![0.0]).unwrap_err();
        assert_eq!(e, GmmError::InvalidArgument("lower bound 1 exceeds upper bound 0 in dimension 0".into()));
        let e = BoxRegion::new(vec![0, 0], vec![0.0; 2], vec![1.0; 2]).unwrap_err();
        assert_eq!(e, GmmError::InvalidArgument("dimension 0 given twice".into()));
        let e = BoxRegion::new(vec![0], vec![f64::NAN], vec![1.0]).unwrap_err();
        assert_eq!(e, GmmError::NonFinite { what: "lower bounds (NaN)".into() });
        let e = BoxRegion::new(vec![0, 1], vec![0.0], vec![1.0; 2]).unwrap_err();
        assert!(matches!(e, GmmError::DimensionMismatch { expected: 2, found: 1, .. }), "{e:?}");
        assert!(matches!(BoxRegion::new(vec![], vec![], vec![]), Err(GmmError::InvalidArgument(_))));
        let g = g2([0.0, 0.0], [1.0, 0.0, 0.0, 1.0]);
        let b = BoxRegion::new(vec![2], vec![0.0], vec![1.0]).unwrap();
        assert!(matches!(g.box_probability(&b), Err(GmmError::IndexOutOfRange { .. })));
    }
}
