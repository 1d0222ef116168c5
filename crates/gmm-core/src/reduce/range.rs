//! The common range of the components, where costs are evaluated when covariances are
//! singular, and the cost regularisation (see [`Reducer`](crate::Reducer), "Singular
//! covariances").

use crate::linalg::{self, packed_index};

/// Eigenvalues below this fraction of the largest are the null space (see
/// [`Reducer`](crate::Reducer), "Singular covariances").
pub const RANGE_RTOL: f64 = 1e-12;
/// `delta = COST_REGULARISATION x` the largest diagonal entry of the projected total
/// covariance (see [`Reducer`](crate::Reducer), "Singular covariances").
pub const COST_REGULARISATION: f64 = 1e-12;

/// The cost space of one reduction: the common range of its components (the span of
/// their total covariance) and the regularisation `delta` of every `ln det` there.
#[derive(Debug, Clone)]
pub(super) struct CommonRange {
    d: usize,
    /// Dimension of the cost space, `r <= d`.
    pub(super) r: usize,
    /// Projection onto the common range, `r x d` row-major; unused when `projected` is false.
    basis: Vec<f64>,
    pub(super) projected: bool,
    pub(super) delta: f64,
    scratch: Scratch,
}

/// Buffers for finding and applying the projection, kept so that a reduction
/// allocates nothing.
#[derive(Debug, Clone)]
struct Scratch {
    shift: Vec<f64>,
    total_cov: Vec<f64>,
    factor: Vec<f64>,
    vectors: Vec<f64>,
    values: Vec<f64>,
    /// `U S` of one projection.
    us: Vec<f64>,
}

impl CommonRange {
    /// The full space of dimension `d` (until [`CommonRange::choose`] says otherwise).
    pub(super) fn new(d: usize) -> Self {
        CommonRange {
            d,
            r: d,
            basis: Vec::with_capacity(d * d),
            projected: false,
            delta: 0.0,
            scratch: Scratch {
                shift: vec![0.0; d],
                total_cov: vec![0.0; d * d],
                factor: vec![0.0; d * d],
                vectors: vec![0.0; d * d],
                values: vec![0.0; d],
                us: vec![0.0; d * d],
            },
        }
    }

    /// Finds the common range of the components and the cost regularisation.
    pub(super) fn choose(&mut self, weights: &[f64], means: &[f64], covs: &[f64]) {
        let (d, n) = (self.d, weights.len());
        let total: f64 = weights.iter().sum();
        let Scratch { shift, total_cov: tc, factor, vectors, values, .. } = &mut self.scratch;
        // Total (law of total covariance) about the first mean, to avoid cancellation.
        shift.fill(0.0);
        for k in 0..n {
            for a in 0..d {
                shift[a] += weights[k] / total * (means[k * d + a] - means[a]);
            }
        }
        tc.fill(0.0);
        for k in 0..n {
            let p = weights[k] / total;
            for a in 0..d {
                let da = means[k * d + a] - means[a] - shift[a];
                for b in 0..d {
                    let db = means[k * d + b] - means[b] - shift[b];
                    tc[a * d + b] += p * (covs[k * d * d + a * d + b] + da * db);
                }
            }
        }
        if linalg::cholesky(tc, d, factor) {
            self.projected = false;
            self.r = d;
            let max_diag = (0..d).map(|a| tc[a * d + a]).fold(0.0f64, f64::max);
            self.delta = COST_REGULARISATION * max_diag;
            return;
        }
        linalg::symmetric_eigen_into(tc, d, factor, vectors, values);
        let max = values.iter().copied().fold(0.0f64, f64::max);
        self.projected = true;
        self.basis.clear();
        let mut max_kept = 0.0f64;
        for k in (0..d).filter(|&k| values[k] > RANGE_RTOL * max) {
            self.basis.extend((0..d).map(|a| vectors[a * d + k]));
            max_kept = max_kept.max(values[k]);
        }
        self.r = self.basis.len() / d;
        self.delta = COST_REGULARISATION * max_kept;
    }

    /// Writes the cost-space mean `cm` (length `r`) and packed covariance `cs` of the
    /// component with mean `m` and covariance `s`.
    pub(super) fn project(&mut self, m: &[f64], s: &[f64], cm: &mut [f64], cs: &mut [f64]) {
        let (d, r) = (self.d, self.r);
        if !self.projected {
            cm.copy_from_slice(m);
            for a in 0..d {
                for b in 0..=a {
                    cs[packed_index(a, b)] = s[a * d + b];
                }
            }
            return;
        }
        let u = &self.basis;
        for a in 0..r {
            cm[a] = (0..d).map(|x| u[a * d + x] * m[x]).sum();
        }
        // U S U^T, with U S accumulated row by row into the scratch.
        let us = &mut self.scratch.us;
        for a in 0..r {
            for y in 0..d {
                us[a * d + y] = (0..d).map(|x| u[a * d + x] * s[x * d + y]).sum();
            }
        }
        for a in 0..r {
            for b in 0..=a {
                cs[packed_index(a, b)] = (0..d).map(|y| us[a * d + y] * u[b * d + y]).sum();
            }
        }
    }
}
