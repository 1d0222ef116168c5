//! `hilcps.Mixture`: gmm-core's [`Mixture`] with numpy arrays in and out.

use crate::convert::{F64Array, array1, array2, array3, points, seed_or_fresh, shape_text, value_error, zeroed};
use gmm_core::linalg::{LN_2PI, log_sum_exp, solve_lower_in_place};
use gmm_core::{BoxRegion, Mixture, ReduceOptions};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Non-negative Python integers as indices (a negative one is a `ValueError`, not an
/// `OverflowError`).
pub fn indices(values: &[i64], what: &str) -> PyResult<Vec<usize>> {
    values
        .iter()
        .map(|&v| usize::try_from(v).map_err(|_| PyValueError::new_err(format!("{what} must be >= 0, found {v}"))))
        .collect()
}

/// A count that must be at least `min`.
pub fn count(value: i64, min: usize, what: &str) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(v) if v >= min => Ok(v),
        _ => Err(PyValueError::new_err(format!("{what} must be at least {min}, found {value}"))),
    }
}

/// A mixture from `weights` `(K,)`, `means` `(K, d)` and `covariances` `(K, d, d)`.
pub fn mixture_from_arrays(
    weights: &Bound<'_, PyAny>,
    means: &Bound<'_, PyAny>,
    covariances: &Bound<'_, PyAny>,
) -> PyResult<Mixture> {
    let w = F64Array::new(weights, "weights")?;
    let m = F64Array::new(means, "means")?;
    let c = F64Array::new(covariances, "covariances")?;
    w.expect_ndim(1, "(K,)")?;
    m.expect_ndim(2, "(K, d)")?;
    c.expect_ndim(3, "(K, d, d)")?;
    let (k, d) = (m.shape()[0], m.shape()[1]);
    if w.shape()[0] != k {
        return Err(PyValueError::new_err(format!("weights has {} entries but means has {k} rows", w.shape()[0])));
    }
    if c.shape() != [k, d, d] {
        return Err(PyValueError::new_err(format!(
            "covariances must have shape (K, d, d) = {} to match means, found shape {}",
            shape_text(&[k, d, d]),
            shape_text(c.shape())
        )));
    }
    Mixture::from_flat(d, w.slice()?, m.slice()?, c.slice()?).map_err(value_error)
}

/// A Gaussian mixture `sum_k w_k N(mu_k, S_k)`.
///
/// Mixture(weights, means, covariances)
///
/// weights: (K,) non-negative, summing to 1 (within 1e-9).
/// means: (K, d).
/// covariances: (K, d, d), symmetric positive semi-definite (a singular component, such
///     as a point mass, is allowed; the density is then undefined and raises).
///
/// Arrays out are new float64 numpy arrays; arrays in are read in place when they are
/// C-contiguous float64. Invalid input raises ValueError with gmm-core's message.
#[pyclass(module = "hilcps", name = "Mixture", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyMixture {
    pub(crate) inner: Mixture,
}

impl PyMixture {
    /// Wraps a mixture.
    pub fn wrap(inner: Mixture) -> Self {
        PyMixture { inner }
    }

    /// `ln w_k + ln N(x; mu_k, S_k)` for every component of one point, as gmm-core
    /// computes a density (Cholesky factor, then the squared norm).
    fn weighted_log_densities(&self, x: &[f64], log_dets: &[f64], z: &mut [f64], terms: &mut [f64]) {
        let d = self.inner.dim();
        for (k, (w, g)) in self.inner.weights().iter().zip(self.inner.components()).enumerate() {
            for i in 0..d {
                z[i] = x[i] - g.mean()[i];
            }
            solve_lower_in_place(g.factor(), d, z);
            let maha: f64 = z.iter().map(|v| v * v).sum();
            terms[k] = w.ln() + -0.5 * (maha + log_dets[k] + d as f64 * LN_2PI);
        }
    }
}

#[pymethods]
impl PyMixture {
    #[new]
    #[pyo3(signature = (weights, means, covariances))]
    fn py_new(weights: &Bound<'_, PyAny>, means: &Bound<'_, PyAny>, covariances: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(PyMixture { inner: mixture_from_arrays(weights, means, covariances)? })
    }

    /// The weights, (K,).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array1(py, self.inner.weights().to_vec())
    }

    /// The component means, (K, d).
    #[getter]
    fn means<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array2(py, self.inner.flat_means(), self.inner.len(), self.inner.dim())
    }

    /// The component covariances, (K, d, d).
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (k, d) = (self.inner.len(), self.inner.dim());
        array3(py, self.inner.flat_covariances(), k, d, d)
    }

    /// The dimension d.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// The number of components K.
    #[getter]
    fn n_components(&self) -> usize {
        self.inner.len()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("Mixture(n_components={}, dim={})", self.inner.len(), self.inner.dim())
    }

    /// Pickling goes through the JSON form (exact: shortest round-trip numbers).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let from_json = py.get_type::<PyMixture>().getattr("from_json")?;
        PyTuple::new(py, [from_json, PyTuple::new(py, [self.inner.to_json_string()])?.into_any()])
    }

    /// The mixture's mean, (d,).
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array1(py, self.inner.mean())
    }

    /// The mixture's covariance (law of total covariance), (d, d).
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        array2(py, self.inner.covariance(), d, d)
    }

    /// logpdf(x) -> float or (n,) array
    ///
    /// Log-density at x: one point (d,) gives a float, points (n, d) an (n,) array (for
    /// d == 1 also (n,) values). Computed by log-sum-exp, finite far into the tails.
    /// Raises ValueError for non-finite points or a singular component.
    fn logpdf<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let a = F64Array::new(x, "x")?;
        let (values, _, single) = points(&a, self.inner.dim())?;
        let out = py.detach(|| self.inner.log_pdf_many(values)).map_err(value_error)?;
        if single { Ok(out[0].into_pyobject(py)?.into_any()) } else { Ok(array1(py, out)) }
    }

    /// pdf(x) -> float or (n,) array
    ///
    /// Density at x (exp of logpdf; it underflows to 0 far in the tails, where logpdf
    /// stays finite). Shapes as logpdf.
    fn pdf<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let a = F64Array::new(x, "x")?;
        let (values, _, single) = points(&a, self.inner.dim())?;
        let mut out = py.detach(|| self.inner.log_pdf_many(values)).map_err(value_error)?;
        out.iter_mut().for_each(|v| *v = v.exp());
        if single { Ok(out[0].into_pyobject(py)?.into_any()) } else { Ok(array1(py, out)) }
    }

    /// responsibilities(x) -> (n, K) array
    ///
    /// The posterior probability of each component given each point (scikit-learn's
    /// predict_proba), computed in log space so that every row sums to 1.
    fn responsibilities<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let a = F64Array::new(x, "x")?;
        let (values, n, _) = points(&a, self.inner.dim())?;
        a.expect_finite()?;
        let k = self.inner.len();
        let log_dets = self
            .inner
            .components()
            .iter()
            .enumerate()
            .map(|(c, g)| g.log_det().map_err(|_| PyValueError::new_err(format!("component {c} is singular"))))
            .collect::<PyResult<Vec<f64>>>()?;
        let mut out = zeroed(n, k, "responsibilities")?;
        let out = py.detach(move || {
            let d = self.inner.dim();
            let mut z = vec![0.0; d];
            for (x, row) in values.chunks_exact(d).zip(out.chunks_exact_mut(k)) {
                self.weighted_log_densities(x, &log_dets, &mut z, row);
                let total = log_sum_exp(row);
                row.iter_mut().for_each(|v| *v = (*v - total).exp());
            }
            out
        });
        array2(py, out, n, k)
    }

    /// sample(n_samples=1, random_state=None, return_labels=False)
    ///
    /// n_samples draws, an (n_samples, d) array (and with return_labels the (n_samples,)
    /// component of each draw). random_state: an int seed (ChaCha8; the same seed gives
    /// the same bits) or None for a fresh seed from the operating system.
    #[pyo3(signature = (n_samples = 1, random_state = None, return_labels = false))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        n_samples: i64,
        random_state: Option<u64>,
        return_labels: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = count(n_samples, 0, "n_samples")?;
        let seed = seed_or_fresh(py, random_state)?;
        let d = self.inner.dim();
        let mut out = zeroed(n, d, "sample")?;
        let mut labels: Vec<i64> = Vec::new();
        if return_labels {
            labels.try_reserve_exact(n).map_err(|_| PyMemoryError::new_err("sample: cannot allocate the labels"))?;
        }
        let (out, labels) = py.detach(move || {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut z = vec![0.0; d];
            let (weights, comps) = (self.inner.weights(), self.inner.components());
            for row in out.chunks_exact_mut(d) {
                // gmm-core's component choice (Mixture::sample_into), with the label kept.
                let u: f64 = rng.random();
                let k = pick(weights, u);
                comps[k].sample_into(&mut rng, &mut z, row);
                if return_labels {
                    labels.push(k as i64);
                }
            }
            (out, labels)
        });
        let x = array2(py, out, n, d)?;
        if return_labels {
            let labels = numpy::PyArray1::from_vec(py, labels).into_any();
            Ok(PyTuple::new(py, [x, labels])?.into_any())
        } else {
            Ok(x)
        }
    }

    /// marginal(dims) -> Mixture
    ///
    /// The marginal over the coordinates dims, in that order.
    fn marginal(&self, dims: Vec<i64>) -> PyResult<PyMixture> {
        let dims = indices(&dims, "dims")?;
        Ok(PyMixture { inner: self.inner.marginal(&dims).map_err(value_error)? })
    }

    /// reduce(max_components, threshold=None) -> Mixture
    ///
    /// Reduction to at most max_components, by default Runnalls' greedy KL-bound merge
    /// (gmm-core's Reducer): the weight, mean and covariance are preserved exactly. With
    /// threshold, merging also stops as soon as the cheapest merge would cost more than
    /// it (the result may then keep more components). method names another merging
    /// reducer: west, salmond, williams, min-ise, cowa (re-weights: the mean and
    /// covariance change), gmrc or brute-force (at most 12 components), as
    /// `hilcps reduce --method`.
    #[pyo3(signature = (max_components, threshold = None, method = "runnalls"))]
    fn reduce(&self, py: Python<'_>, max_components: i64, threshold: Option<f64>, method: &str) -> PyResult<PyMixture> {
        let mut options = ReduceOptions::new(count(max_components, 1, "max_components")?);
        if let Some(t) = threshold {
            options = options.with_threshold(t);
        }
        let method: gmm_core::Method = method.parse().map_err(value_error)?;
        let inner = py.detach(|| self.inner.reduce_by(method, &options)).map_err(value_error)?;
        Ok(PyMixture { inner })
    }

    /// box_probability(lower, upper, dims=None, return_error=False) -> float
    ///
    /// The mass in the box lower[i] <= x[dims[i]] <= upper[i] (bounds may be +-inf; dims
    /// default to 0..len(lower)). Exact (to rounding) over one or two dimensions, accurate
    /// in relative terms deep in the tails; over three or more a quasi-Monte-Carlo
    /// estimate, whose three-standard-error bound return_error=True returns too, as
    /// (probability, error or None).
    #[pyo3(signature = (lower, upper, dims = None, return_error = false))]
    fn box_probability<'py>(
        &self,
        py: Python<'py>,
        lower: Vec<f64>,
        upper: Vec<f64>,
        dims: Option<Vec<i64>>,
        return_error: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let dims = match dims {
            Some(d) => indices(&d, "dims")?,
            None => (0..lower.len()).collect(),
        };
        let region = BoxRegion::new(dims, lower, upper).map_err(value_error)?;
        let b = py.detach(|| self.inner.box_probability(&region)).map_err(value_error)?;
        if return_error {
            Ok((b.probability, b.error_estimate).into_pyobject(py)?.into_any())
        } else {
            Ok(b.probability.into_pyobject(py)?.into_any())
        }
    }

    /// ise(other) -> float
    ///
    /// The integrated squared error, int (f - g)^2, in closed form.
    fn ise(&self, other: &PyMixture) -> PyResult<f64> {
        gmm_core::ise(&self.inner, &other.inner).map_err(value_error)
    }

    /// nise(other) -> float
    ///
    /// The normalised integrated squared error, ISE / (int f^2 + int g^2), in [0, 1].
    fn nise(&self, other: &PyMixture) -> PyResult<f64> {
        gmm_core::normalised_ise(&self.inner, &other.inner).map_err(value_error)
    }

    /// to_json() -> str
    ///
    /// The JSON form of the Rust crates and the CLI: {"weights": [..], "means": [[..]],
    /// "covariances": [[[..]]]}, numbers in shortest round-trip form (exact).
    fn to_json(&self) -> String {
        self.inner.to_json_string()
    }

    /// Mixture.from_json(text) -> Mixture
    ///
    /// Reads the JSON form (scikit-learn's weights_/means_/covariances_ names accepted;
    /// covariances full (K, d, d), diagonal (K, d) or spherical (K,)), as the CLI does.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyMixture> {
        Ok(PyMixture { inner: Mixture::from_json_str(text).map_err(value_error)? })
    }
}

/// gmm-core's component choice for a uniform `u` in `[0, 1)` (`Mixture::pick`).
fn pick(weights: &[f64], u: f64) -> usize {
    let total: f64 = weights.iter().sum();
    let mut target = u * total;
    for (k, w) in weights.iter().enumerate() {
        if target < *w {
            return k;
        }
        target -= w;
    }
    weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
}

/// ise(f, g) -> float
///
/// The integrated squared error between two mixtures of one dimension.
#[pyfunction]
pub fn ise(f: &PyMixture, g: &PyMixture) -> PyResult<f64> {
    f.ise(g)
}

/// nise(f, g) -> float
///
/// The normalised integrated squared error, in [0, 1].
#[pyfunction]
pub fn nise(f: &PyMixture, g: &PyMixture) -> PyResult<f64> {
    f.nise(g)
}
