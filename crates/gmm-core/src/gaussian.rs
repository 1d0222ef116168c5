//! A single multivariate normal distribution, possibly degenerate.

use crate::error::{GmmError, Result};
use crate::linalg;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Relative tolerance for the symmetry check: `|a_ij - a_ji| <= SYM_RTOL * max|a|`.
const SYM_RTOL: f64 = 1e-9;
/// Relative tolerance for semi-definiteness: eigenvalues down to `-PSD_RTOL * max|eig|`
/// are rounding and count as zero.
const PSD_RTOL: f64 = 1e-10;

/// A multivariate normal `N(mean, covariance)` of dimension `d >= 1`.
///
/// The covariance is symmetric positive semi-definite. A singular covariance (a point
/// mass, or a distribution on a subspace) is allowed: it arises naturally when a state
/// known exactly is pushed through `x' = A x + B u`. Operations that need a density
/// return [`GmmError::SingularCovariance`] for it instead of NaN.
#[derive(Debug, Clone)]
pub struct Gaussian {
    mean: Vec<f64>,
    cov: Vec<f64>,
    /// A square-root factor `F` with `F F^T = cov`: the Cholesky factor when the
    /// covariance is positive definite, otherwise `U sqrt(Lambda)` from its eigen-decomposition.
    factor: Vec<f64>,
    /// `ln det cov` when positive definite.
    log_det: Option<f64>,
}

impl PartialEq for Gaussian {
    fn eq(&self, other: &Self) -> bool {
        self.mean == other.mean && self.cov == other.cov
    }
}

impl Gaussian {
    /// Builds a Gaussian from its mean and row-major `d x d` covariance, validating both.
    ///
    /// The covariance must be finite, symmetric to within `1e-9` relative (it is then
    /// symmetrised exactly) and positive semi-definite to within `1e-10` of its largest
    /// eigenvalue.
    pub fn new(mean: Vec<f64>, covariance: Vec<f64>) -> Result<Self> {
        Self::with_name(mean, covariance, "of the Gaussian")
    }

    /// As [`Gaussian::new`], naming the Gaussian in error messages (`"of component 3"`).
    pub(crate) fn with_name(mean: Vec<f64>, mut cov: Vec<f64>, name: &str) -> Result<Self> {
        let d = mean.len();
        if d == 0 {
            return Err(GmmError::ZeroDimension);
        }
        if cov.len() != d * d {
            return Err(GmmError::DimensionMismatch {
                what: format!("covariance {name} (entries)"),
                expected: d * d,
                found: cov.len(),
            });
        }
        if mean.iter().any(|v| !v.is_finite()) {
            return Err(GmmError::NonFinite { what: format!("mean {name}") });
        }
        if cov.iter().any(|v| !v.is_finite()) {
            return Err(GmmError::NonFinite { what: format!("covariance {name}") });
        }
        symmetrise_checked(&mut cov, d, name)?;
        check_psd(&cov, d, name)?;
        Ok(Self::from_valid(mean, cov))
    }

    /// Builds a Gaussian from values already known to be valid (finite, symmetric,
    /// semi-definite): the result of this crate's own arithmetic.
    pub(crate) fn from_valid(mean: Vec<f64>, cov: Vec<f64>) -> Self {
        let d = mean.len();
        let mut factor = vec![0.0; d * d];
        let log_det = if linalg::cholesky(&cov, d, &mut factor) {
            Some(linalg::log_det_from_cholesky(&factor, d))
        } else {
            eigen_factor(&cov, d, &mut factor);
            None
        };
        Gaussian { mean, cov, factor, log_det }
    }

    /// The same covariance about a new mean: cheap (the factorisation is reused).
    pub fn with_mean(&self, mean: Vec<f64>) -> Result<Gaussian> {
        check_point(&mean, self.dim())?;
        Ok(Gaussian { mean, cov: self.cov.clone(), factor: self.factor.clone(), log_det: self.log_det })
    }

    /// The square-root factor `F` with `F F^T = covariance` (row-major): the lower
    /// Cholesky factor when the covariance is definite, else `U sqrt(Lambda)`.
    pub fn factor(&self) -> &[f64] {
        &self.factor
    }

    /// A point mass at `mean` (zero covariance).
    pub fn point_mass(mean: Vec<f64>) -> Result<Self> {
        let d = mean.len();
        Self::new(mean, vec![0.0; d * d])
    }

    /// The dimension `d`.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean vector.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The covariance, row-major `d x d`, exactly symmetric.
    pub fn covariance(&self) -> &[f64] {
        &self.cov
    }

    /// Entry `(i, j)` of the covariance.
    pub fn cov_entry(&self, i: usize, j: usize) -> f64 {
        self.cov[i * self.dim() + j]
    }

    /// Whether the covariance is (numerically) singular: its density is then undefined.
    pub fn is_singular(&self) -> bool {
        self.log_det.is_none()
    }

    /// `ln det` of the covariance; an error when singular.
    pub fn log_det(&self) -> Result<f64> {
        self.log_det.ok_or_else(|| singular("the Gaussian", "log-determinant"))
    }

    /// Log-density at `x`. Finite however far `x` is in the tails (no `exp` is taken).
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64> {
        let d = self.dim();
        check_point(x, d)?;
        let log_det = self.log_det.ok_or_else(|| singular("the Gaussian", "density"))?;
        let mut z = vec![0.0; d];
        Ok(self.log_pdf_with(x, log_det, &mut z))
    }

    /// Log-density with the scratch vector supplied; the covariance must be definite.
    pub(crate) fn log_pdf_with(&self, x: &[f64], log_det: f64, z: &mut [f64]) -> f64 {
        let d = self.dim();
        for i in 0..d {
            z[i] = x[i] - self.mean[i];
        }
        linalg::solve_lower_in_place(&self.factor, d, z);
        let maha: f64 = z.iter().map(|v| v * v).sum();
        -0.5 * (maha + log_det + d as f64 * linalg::LN_2PI)
    }

    /// Density at `x` (may underflow to 0 far in the tails; use [`Gaussian::log_pdf`] there).
    pub fn pdf(&self, x: &[f64]) -> Result<f64> {
        self.log_pdf(x).map(f64::exp)
    }

    /// One draw `x = mean + F z`, `z ~ N(0, I)`, with the caller's generator.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let d = self.dim();
        let mut out = vec![0.0; d];
        let mut z = vec![0.0; d];
        self.sample_into(rng, &mut z, &mut out);
        out
    }

    /// One draw written into `out`, with `z` as scratch (both length `d`): no allocation.
    pub fn sample_into<R: Rng + ?Sized>(&self, rng: &mut R, z: &mut [f64], out: &mut [f64]) {
        let d = self.dim();
        for zi in z.iter_mut().take(d) {
            *zi = StandardNormal.sample(rng);
        }
        linalg::mat_vec(&self.factor, d, d, z, out);
        for i in 0..d {
            out[i] += self.mean[i];
        }
    }

    /// The marginal over the coordinates `dims` (in that order; repeats are errors).
    pub fn marginal(&self, dims: &[usize]) -> Result<Gaussian> {
        let d = self.dim();
        check_dims(dims, d)?;
        let mean = dims.iter().map(|&i| self.mean[i]).collect();
        let mut cov = Vec::with_capacity(dims.len() * dims.len());
        for &i in dims {
            for &j in dims {
                cov.push(self.cov[i * d + j]);
            }
        }
        Ok(Gaussian::from_valid(mean, cov))
    }

    /// The image under `x -> A x + b`, `A` row-major `m x d`, `b` of length `m`.
    pub fn affine(&self, a: &[f64], b: &[f64]) -> Result<Gaussian> {
        let d = self.dim();
        let m = check_affine(a, b, d)?;
        Ok(self.affine_unchecked(a, b, m))
    }

    pub(crate) fn affine_unchecked(&self, a: &[f64], b: &[f64], m: usize) -> Gaussian {
        let d = self.dim();
        let mut mean = vec![0.0; m];
        linalg::mat_vec(a, m, d, &self.mean, &mut mean);
        for i in 0..m {
            mean[i] += b[i];
        }
        let mut tmp = vec![0.0; m * d];
        let mut cov = vec![0.0; m * m];
        linalg::congruence(a, m, d, &self.cov, &mut tmp, &mut cov);
        Gaussian::from_valid(mean, cov)
    }

    /// The distribution of `X + Y` for independent `X ~ self`, `Y ~ other`.
    pub fn convolve(&self, other: &Gaussian) -> Result<Gaussian> {
        if other.dim() != self.dim() {
            return Err(GmmError::DimensionMismatch {
                what: "convolution".into(),
                expected: self.dim(),
                found: other.dim(),
            });
        }
        let mean = self.mean.iter().zip(&other.mean).map(|(a, b)| a + b).collect();
        let cov = self.cov.iter().zip(&other.cov).map(|(a, b)| a + b).collect();
        Ok(Gaussian::from_valid(mean, cov))
    }
}

fn singular(what: &str, operation: &'static str) -> GmmError {
    GmmError::SingularCovariance { what: what.to_string(), operation }
}

/// Checks `x` is a finite point of dimension `d`.
pub(crate) fn check_point(x: &[f64], d: usize) -> Result<()> {
    if x.len() != d {
        return Err(GmmError::DimensionMismatch { what: "point".into(), expected: d, found: x.len() });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(GmmError::NonFinite { what: "point".into() });
    }
    Ok(())
}

/// Checks a list of distinct coordinate indices below `d`.
pub(crate) fn check_dims(dims: &[usize], d: usize) -> Result<()> {
    if dims.is_empty() {
        return Err(GmmError::InvalidArgument("no dimensions given".into()));
    }
    for (k, &i) in dims.iter().enumerate() {
        if i >= d {
            return Err(GmmError::IndexOutOfRange { what: "dimension", index: i, len: d });
        }
        if dims[..k].contains(&i) {
            return Err(GmmError::InvalidArgument(format!("dimension {i} given twice")));
        }
    }
    Ok(())
}

/// Checks the shapes and finiteness of an affine map from dimension `d`; returns `m`.
pub(crate) fn check_affine(a: &[f64], b: &[f64], d: usize) -> Result<usize> {
    let m = b.len();
    if m == 0 {
        return Err(GmmError::ZeroDimension);
    }
    if a.len() != m * d {
        return Err(GmmError::DimensionMismatch {
            what: "affine matrix A (entries)".into(),
            expected: m * d,
            found: a.len(),
        });
    }
    if a.iter().chain(b).any(|v| !v.is_finite()) {
        return Err(GmmError::NonFinite { what: "affine map".into() });
    }
    Ok(m)
}

/// Checks symmetry to rounding and makes the matrix exactly symmetric.
fn symmetrise_checked(cov: &mut [f64], d: usize, name: &str) -> Result<()> {
    let scale = cov.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..d {
        for j in 0..i {
            let (a, b) = (cov[i * d + j], cov[j * d + i]);
            if (a - b).abs() > SYM_RTOL * scale {
                return Err(GmmError::NotSymmetric { what: name.to_string(), row: i, col: j });
            }
            let m = 0.5 * (a + b);
            cov[i * d + j] = m;
            cov[j * d + i] = m;
        }
    }
    Ok(())
}

/// Rejects a matrix with an eigenvalue clearly below zero.
fn check_psd(cov: &[f64], d: usize, name: &str) -> Result<()> {
    // Fast path: a successful Cholesky proves definiteness.
    let mut l = vec![0.0; d * d];
    if linalg::cholesky(cov, d, &mut l) {
        return Ok(());
    }
    let mut v = vec![0.0; d * d];
    let eig = linalg::symmetric_eigen(cov, d, &mut v);
    let max = eig.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
    if min < -PSD_RTOL * max {
        return Err(GmmError::NotPositiveSemiDefinite { what: name.to_string(), min_eigenvalue: min });
    }
    Ok(())
}

/// `F = U sqrt(max(Lambda, 0))`, a square root of a semi-definite matrix.
fn eigen_factor(cov: &[f64], d: usize, factor: &mut [f64]) {
    let mut v = vec![0.0; d * d];
    let eig = linalg::symmetric_eigen(cov, d, &mut v);
    for i in 0..d {
        for j in 0..d {
            factor[i * d + j] = v[i * d + j] * eig[j].max(0.0).sqrt();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn univariate_log_pdf_matches_closed_form() {
        let g = Gaussian::new(vec![1.0], vec![4.0]).unwrap();
        let x = 2.5f64;
        let want = -0.5 * ((x - 1.0) * (x - 1.0) / 4.0 + 4f64.ln() + (2.0 * std::f64::consts::PI).ln());
        assert!((g.log_pdf(&[x]).unwrap() - want).abs() < 1e-14);
        // Far in the tail the log-density stays finite and exact.
        let far = g.log_pdf(&[1e6]).unwrap();
        assert!(far.is_finite() && far < -1e10);
    }

    #[test]
    fn validation_errors() {
        assert!(matches!(Gaussian::new(vec![], vec![]), Err(GmmError::ZeroDimension)));
        assert!(matches!(Gaussian::new(vec![0.0; 2], vec![1.0; 3]), Err(GmmError::DimensionMismatch { .. })));
        assert!(matches!(Gaussian::new(vec![f64::NAN], vec![1.0]), Err(GmmError::NonFinite { .. })));
        assert!(matches!(Gaussian::new(vec![0.0; 2], vec![1.0, 0.5, 0.4, 1.0]), Err(GmmError::NotSymmetric { .. })));
        assert!(matches!(
            Gaussian::new(vec![0.0; 2], vec![1.0, 2.0, 2.0, 1.0]),
            Err(GmmError::NotPositiveSemiDefinite { .. })
        ));
        let singular = Gaussian::new(vec![0.0; 2], vec![1.0, 1.0, 1.0, 1.0]).unwrap();
        assert!(singular.is_singular());
        assert!(matches!(singular.log_pdf(&[0.0, 0.0]), Err(GmmError::SingularCovariance { .. })));
    }

    #[test]
    fn singular_samples_stay_on_the_subspace() {
        use rand::SeedableRng;
        let g = Gaussian::new(vec![1.0, 2.0], vec![1.0, 1.0, 1.0, 1.0]).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            let x = g.sample(&mut rng);
            assert!(((x[0] - 1.0) - (x[1] - 2.0)).abs() < 1e-12);
        }
    }
}
