//! Finite Gaussian mixtures: construction, densities, moments and closed-form operations.

use crate::error::{GmmError, Result};
use crate::gaussian::{Gaussian, check_affine, check_dims, check_point};
use crate::linalg::log_sum_exp;
use crate::merge;
use crate::reduce::{ReduceOptions, Reduction, reduce};
use rand::Rng;

/// Weights must sum to 1 within this tolerance.
pub const WEIGHT_SUM_TOL: f64 = 1e-9;

/// A finite mixture `sum_k w_k N(mu_k, S_k)` with weights summing to 1.
///
/// All components share one dimension `d >= 1`. Components may be singular
/// (see [`Gaussian`]); the mixture density is then undefined and returns an error.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    weights: Vec<f64>,
    components: Vec<Gaussian>,
}

impl Mixture {
    /// A mixture from weights and components; the weights must be non-negative and sum
    /// to 1 within [`WEIGHT_SUM_TOL`].
    pub fn new(weights: Vec<f64>, components: Vec<Gaussian>) -> Result<Self> {
        check_components(&weights, &components)?;
        let sum: f64 = weights.iter().sum();
        if (sum - 1.0).abs() > WEIGHT_SUM_TOL {
            return Err(GmmError::WeightsNotNormalised { sum });
        }
        Ok(Mixture { weights, components })
    }

    /// A mixture from non-negative weights of any positive total, rescaled to sum to 1.
    pub fn normalised(mut weights: Vec<f64>, components: Vec<Gaussian>) -> Result<Self> {
        check_components(&weights, &components)?;
        let sum: f64 = weights.iter().sum();
        if !(sum > 0.0) || !sum.is_finite() {
            return Err(GmmError::ZeroTotalWeight);
        }
        weights.iter_mut().for_each(|w| *w /= sum);
        Ok(Mixture { weights, components })
    }

    /// A mixture from flat storage: `weights` (K), `means` (K x d), `covariances`
    /// (K x d x d, row-major), each component validated. The weights must sum to 1.
    pub fn from_flat(d: usize, weights: &[f64], means: &[f64], covariances: &[f64]) -> Result<Self> {
        let k = weights.len();
        if d == 0 {
            return Err(GmmError::ZeroDimension);
        }
        if means.len() != k * d {
            return Err(GmmError::DimensionMismatch {
                what: "flat means (one mean per weight)".into(),
                expected: k * d,
                found: means.len(),
            });
        }
        if covariances.len() != k * d * d {
            return Err(GmmError::DimensionMismatch {
                what: "flat covariances (one d x d matrix per weight)".into(),
                expected: k * d * d,
                found: covariances.len(),
            });
        }
        let comps = (0..k)
            .map(|c| {
                let (m, s) = (&means[c * d..(c + 1) * d], &covariances[c * d * d..(c + 1) * d * d]);
                Gaussian::with_name(m.to_vec(), s.to_vec(), &format!("of component {c}"))
            })
            .collect::<Result<Vec<_>>>()?;
        Mixture::new(weights.to_vec(), comps)
    }

    /// The means, flat `K x d`.
    pub fn flat_means(&self) -> Vec<f64> {
        self.components.iter().flat_map(|g| g.mean().iter().copied()).collect()
    }

    /// The covariances, flat `K x d x d`.
    pub fn flat_covariances(&self) -> Vec<f64> {
        self.components.iter().flat_map(|g| g.covariance().iter().copied()).collect()
    }

    /// A one-component mixture.
    pub fn single(g: Gaussian) -> Self {
        Mixture { weights: vec![1.0], components: vec![g] }
    }

    /// Builds a mixture from parts that this crate's arithmetic guarantees valid.
    pub(crate) fn from_valid(weights: Vec<f64>, components: Vec<Gaussian>) -> Self {
        Mixture { weights, components }
    }

    /// The dimension `d`.
    pub fn dim(&self) -> usize {
        self.components[0].dim()
    }

    /// The number of components.
    pub fn len(&self) -> usize {
        self.components.len()
    }

    /// Always `false`: a mixture has at least one component. (Present for clippy's
    /// `len_without_is_empty`.)
    pub fn is_empty(&self) -> bool {
        self.components.is_empty()
    }

    /// The weights.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The components.
    pub fn components(&self) -> &[Gaussian] {
        &self.components
    }

    /// Splits into weights and components.
    pub fn into_parts(self) -> (Vec<f64>, Vec<Gaussian>) {
        (self.weights, self.components)
    }

    /// Log-density at `x`, by log-sum-exp over components: finite far into the tails.
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64> {
        let d = self.dim();
        check_point(x, d)?;
        let log_dets = self.log_dets()?;
        let mut z = vec![0.0; d];
        let mut terms = vec![0.0; self.len()];
        Ok(self.log_pdf_with(x, &log_dets, &mut z, &mut terms))
    }

    fn log_dets(&self) -> Result<Vec<f64>> {
        self.components
            .iter()
            .enumerate()
            .map(|(k, g)| {
                g.log_det()
                    .map_err(|_| GmmError::SingularCovariance { what: format!("component {k}"), operation: "density" })
            })
            .collect()
    }

    fn log_pdf_with(&self, x: &[f64], log_dets: &[f64], z: &mut [f64], terms: &mut [f64]) -> f64 {
        for (k, g) in self.components.iter().enumerate() {
            terms[k] = self.weights[k].ln() + g.log_pdf_with(x, log_dets[k], z);
        }
        log_sum_exp(terms)
    }

    /// Density at `x`.
    pub fn pdf(&self, x: &[f64]) -> Result<f64> {
        self.log_pdf(x).map(f64::exp)
    }

    /// Log-densities at many points, given row-major as `n x d`.
    pub fn log_pdf_many(&self, points: &[f64]) -> Result<Vec<f64>> {
        let d = self.dim();
        if !points.len().is_multiple_of(d) {
            return Err(GmmError::NotWholePoints { what: "points", dim: d, found: points.len() });
        }
        if points.iter().any(|v| !v.is_finite()) {
            return Err(GmmError::NonFinite { what: "points".into() });
        }
        let log_dets = self.log_dets()?;
        let mut z = vec![0.0; d];
        let mut terms = vec![0.0; self.len()];
        Ok(points.chunks_exact(d).map(|x| self.log_pdf_with(x, &log_dets, &mut z, &mut terms)).collect())
    }

    /// Index of the component drawn for a uniform `u` in `[0, 1)`.
    pub(crate) fn pick(&self, u: f64) -> usize {
        let total: f64 = self.weights.iter().sum();
        let mut target = u * total;
        for (k, w) in self.weights.iter().enumerate() {
            if target < *w {
                return k;
            }
            target -= w;
        }
        // Rounding left `target` a hair above the last weight: take the last positive one.
        self.weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
    }

    /// One draw with the caller's generator.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let d = self.dim();
        let mut out = vec![0.0; d];
        let mut z = vec![0.0; d];
        self.sample_into(rng, &mut z, &mut out);
        out
    }

    /// One draw into `out` with scratch `z` (both length `d`): no allocation.
    pub fn sample_into<R: Rng + ?Sized>(&self, rng: &mut R, z: &mut [f64], out: &mut [f64]) {
        let u: f64 = rand::RngExt::random(rng);
        self.components[self.pick(u)].sample_into(rng, z, out);
    }

    /// `n` draws, row-major `n x d`.
    pub fn sample_n<R: Rng + ?Sized>(&self, rng: &mut R, n: usize) -> Vec<f64> {
        let d = self.dim();
        let mut out = vec![0.0; n * d];
        let mut z = vec![0.0; d];
        for row in out.chunks_exact_mut(d) {
            self.sample_into(rng, &mut z, row);
        }
        out
    }

    /// The marginal over the coordinates `dims`, in that order.
    pub fn marginal(&self, dims: &[usize]) -> Result<Mixture> {
        check_dims(dims, self.dim())?;
        let comps = self.components.iter().map(|g| g.marginal(dims)).collect::<Result<_>>()?;
        Ok(Mixture::from_valid(self.weights.clone(), comps))
    }

    /// The image under `x -> A x + b` (`A` row-major `m x d`).
    pub fn affine(&self, a: &[f64], b: &[f64]) -> Result<Mixture> {
        let m = check_affine(a, b, self.dim())?;
        let comps = self.components.iter().map(|g| g.affine_unchecked(a, b, m)).collect();
        Ok(Mixture::from_valid(self.weights.clone(), comps))
    }

    /// The distribution of `X + Y` for independent `X ~ self` and `Y ~ other`: the
    /// `len(self) * len(other)` pairwise convolutions, weights multiplied. Component
    /// `(i, j)` sits at index `i * other.len() + j`.
    pub fn convolve(&self, other: &Mixture) -> Result<Mixture> {
        if other.dim() != self.dim() {
            return Err(GmmError::DimensionMismatch {
                what: "convolution".into(),
                expected: self.dim(),
                found: other.dim(),
            });
        }
        let mut weights = Vec::with_capacity(self.len() * other.len());
        let mut comps = Vec::with_capacity(self.len() * other.len());
        for (wi, gi) in self.weights.iter().zip(&self.components) {
            for (wj, gj) in other.weights.iter().zip(&other.components) {
                weights.push(wi * wj);
                comps.push(gi.convolve(gj)?);
            }
        }
        Ok(Mixture::from_valid(weights, comps))
    }

    /// The mixture's mean `sum_k w_k mu_k` (accumulated about the heaviest component's
    /// mean, as [`merge_set`](crate::merge_set) does, with the same bits).
    pub fn mean(&self) -> Vec<f64> {
        merge::set_mean(&self.weights, &self.components, self.total_weight())
    }

    /// The mixture's covariance (law of total covariance), row-major `d x d`.
    pub fn covariance(&self) -> Vec<f64> {
        merge::set_moments(&self.weights, &self.components, self.total_weight()).1
    }

    /// The mixture's overall mean and covariance as one Gaussian (moment matching).
    pub fn moment_match(&self) -> Gaussian {
        let (mean, cov) = merge::set_moments(&self.weights, &self.components, self.total_weight());
        Gaussian::from_valid(mean, cov)
    }

    /// The sum of the weights: positive, since a mixture's weights are non-negative
    /// and sum to 1 (within [`WEIGHT_SUM_TOL`]) or were rescaled to, and every
    /// operation that builds a mixture keeps its total. The moments divide by it, so
    /// they need no error path.
    fn total_weight(&self) -> f64 {
        self.weights.iter().sum()
    }

    /// Runnalls' greedy reduction to at most `max_components` (the method: [`Reducer`](crate::Reducer)).
    pub fn reduce(&self, max_components: usize) -> Result<Mixture> {
        let r = self.reduce_with(&ReduceOptions::new(max_components))?;
        Ok(r.into_mixture())
    }

    /// Runnalls' reduction with full options, returning the merge record too.
    pub fn reduce_with(&self, options: &ReduceOptions) -> Result<Reduction> {
        reduce(&self.weights, &self.components, options)
    }

    /// The reduction by any merging `method` ([`reduce_by`](crate::reduce_by)) as a
    /// probability mixture: Runnalls' is [`Mixture::reduce_with`]'s bit for bit, and
    /// COWA's re-chosen weights (the same total up to rounding) are renormalised.
    /// GM-PHD's pruning loses mass, so it is [`gm_phd_reduce`](crate::gm_phd_reduce)'s
    /// alone (an error here).
    pub fn reduce_by(&self, method: crate::Method, options: &ReduceOptions) -> Result<Mixture> {
        match method {
            crate::Method::Runnalls => Ok(self.reduce_with(options)?.into_mixture()),
            crate::Method::GmPhd => Err(GmmError::InvalidArgument(
                "method: gmphd prunes mass and keeps an intensity; use gm_phd_reduce".into(),
            )),
            _ => {
                let r = crate::reduce_by(method, &self.weights, &self.components, options)?;
                Mixture::normalised(r.weights, r.components)
            }
        }
    }
}

/// Checks a set of weighted components: non-empty, one dimension, weights `>= 0` and finite.
pub(crate) fn check_components(weights: &[f64], components: &[Gaussian]) -> Result<()> {
    if components.is_empty() {
        return Err(GmmError::EmptyMixture);
    }
    if weights.len() != components.len() {
        return Err(GmmError::DimensionMismatch {
            what: "weights (one per component)".into(),
            expected: components.len(),
            found: weights.len(),
        });
    }
    let d = components[0].dim();
    for (k, g) in components.iter().enumerate() {
        if g.dim() != d {
            return Err(GmmError::DimensionMismatch { what: format!("component {k}"), expected: d, found: g.dim() });
        }
    }
    for (index, &value) in weights.iter().enumerate() {
        if !(value >= 0.0) || !value.is_finite() {
            return Err(GmmError::NegativeWeight { index, value });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_are_merge_sets_bit_for_bit_and_need_no_factor() {
        // A point mass and a singular component: their covariances have no Cholesky
        // factor, and the moments must not care.
        let a = Gaussian::point_mass(vec![1e6, -3.0]).unwrap();
        let b = Gaussian::new(vec![1e6 + 2.0, 1.0], vec![1.0, 1.0, 1.0, 1.0]).unwrap();
        let c = Gaussian::new(vec![1e6 - 1.0, 0.5], vec![0.5, 0.1, 0.1, 0.3]).unwrap();
        let mix = Mixture::new(vec![0.2, 0.5, 0.3], vec![a, b, c]).unwrap();
        let (total, merged) = crate::merge_set(mix.weights(), mix.components()).unwrap();
        assert_eq!(total, 1.0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&mix.mean()), bits(merged.mean()));
        assert_eq!(bits(&mix.covariance()), bits(merged.covariance()));
        assert_eq!(mix.moment_match(), merged);
        // The mean is the weighted sum of the means.
        let want = [0.2 * 1e6 + 0.5 * (1e6 + 2.0) + 0.3 * (1e6 - 1.0), 0.2 * -3.0 + 0.5 * 1.0 + 0.3 * 0.5];
        for (x, y) in mix.mean().iter().zip(want) {
            assert!((x - y).abs() <= 1e-15 * y.abs().max(1.0), "{x} vs {y}");
        }
    }

    #[test]
    fn flat_and_batch_shape_errors_name_the_buffer() {
        let e = Mixture::from_flat(2, &[1.0], &[0.0; 3], &[1.0, 0.0, 0.0, 1.0]).unwrap_err();
        assert!(matches!(e, GmmError::DimensionMismatch { expected: 2, found: 3, .. }), "{e:?}");
        assert_eq!(e.to_string(), "dimension mismatch in flat means (one mean per weight): expected 2, found 3");
        // Means right, covariances short: the covariances are named, with their own sizes.
        let e = Mixture::from_flat(2, &[1.0], &[0.0; 2], &[1.0, 0.0, 0.0]).unwrap_err();
        assert!(matches!(e, GmmError::DimensionMismatch { expected: 4, found: 3, .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "dimension mismatch in flat covariances (one d x d matrix per weight): expected 4, found 3"
        );
        let mix = Mixture::from_flat(2, &[1.0], &[0.0; 2], &[1.0, 0.0, 0.0, 1.0]).unwrap();
        let e = mix.log_pdf_many(&[0.0; 5]).unwrap_err();
        assert_eq!(e, GmmError::NotWholePoints { what: "points", dim: 2, found: 5 });
        assert_eq!(e.to_string(), "points has 5 entries, not a multiple of the dimension 2");
    }
}
