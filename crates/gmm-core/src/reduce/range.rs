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
        // Only its lower triangle, which is all the Cholesky test reads; the rest only
        // when the eigen-decomposition needs it.
        shift.fill(0.0);
        for k in 0..n {
            let p = weights[k] / total;
            for (s, (&m, &m0)) in shift.iter_mut().zip(means[k * d..(k + 1) * d].iter().zip(&means[..d])) {
                *s += p * (m - m0);
            }
        }
        // `values` serves as the offsets' scratch until the eigen-decomposition.
        let da = &mut *values;
        tc.fill(0.0);
        let set = ComponentSet { weights, means, covs, d, total };
        total_covariance(&set, shift, da, tc, false);
        if linalg::cholesky(tc, d, factor) {
            self.projected = false;
            self.r = d;
            let max_diag = (0..d).map(|a| tc[a * d + a]).fold(0.0f64, f64::max);
            self.delta = COST_REGULARISATION * max_diag;
            return;
        }
        total_covariance(&set, shift, da, tc, true);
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
                cs[packed_index(a, 0)..packed_index(a, a) + 1].copy_from_slice(&s[a * d..a * d + a + 1]);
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

/// The components a common range is chosen for (flat, row-major) and their total weight.
#[derive(Clone, Copy)]
struct ComponentSet<'a> {
    weights: &'a [f64],
    means: &'a [f64],
    covs: &'a [f64],
    d: usize,
    total: f64,
}

/// Adds the law-of-total-covariance terms `p_k (S_k + dm_k dm_k^T)` (`p_k = w_k /
/// total`, `dm_k` the mean's offset from the first mean, less `shift`) to `tc`: its
/// lower triangle, or its strict upper triangle if `upper`. `da` is a scratch of `d`.
fn total_covariance(set: &ComponentSet<'_>, shift: &[f64], da: &mut [f64], tc: &mut [f64], upper: bool) {
    let ComponentSet { weights, means, covs, d, total } = *set;
    let da = &mut da[..d];
    for (k, &w) in weights.iter().enumerate() {
        let p = w / total;
        for ((x, &m), (&m0, &s)) in da.iter_mut().zip(&means[k * d..(k + 1) * d]).zip(means.iter().zip(shift)) {
            *x = m - m0 - s;
        }
        let cov = &covs[k * d * d..(k + 1) * d * d];
        for a in 0..d {
            let cols = if upper { a + 1..d } else { 0..a + 1 };
            let (row, tc_row) =
                (&cov[a * d + cols.start..a * d + cols.end], &mut tc[a * d + cols.start..a * d + cols.end]);
            let da_a = da[a];
            for ((t, &s), &db) in tc_row.iter_mut().zip(row).zip(&da[cols]) {
                *t += p * (s + da_a * db);
            }
        }
    }
}
