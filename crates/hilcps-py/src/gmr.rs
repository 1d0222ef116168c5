//! Gaussian mixture regression: `hilcps.Conditioner`, `hilcps.condition` and their
//! batched result, `hilcps.Conditionals` (crate `gmr`).

use crate::convert::{F64Array, array2, array3, internal, shape_text, value_error};
use crate::mixture::{PyMixture, indices};
use gmm_core::Mixture;
use gmr::Conditioner;
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// Batches at least this large go through gmr's `condition_many` (parallel from 2048
/// values with its rayon feature); smaller ones reuse one buffer.
const PARALLEL_MIN: usize = 2048;

/// A joint mixture prepared for conditioning on fixed dimensions (GMR).
///
/// Conditioner(mixture, given_dims, clamp=None)
///
/// Each component's regression x -> b_k + A_k x, its conditional covariance and its
/// marginal's constants are computed once; condition() then costs a few dot products a
/// value. The output dimensions are the others, in increasing order. clamp=(min, max),
/// one entry per dimension of the joint model (a fitted model's data range), clamps the
/// conditioning values before conditioning; without it the regression extrapolates
/// linearly. The weights are normalised in log space, so they stay finite however far the
/// value is from the data.
#[pyclass(module = "hilcps", name = "Conditioner", frozen)]
pub struct PyConditioner {
    inner: Conditioner,
}

/// The conditionals at a batch of values: weights (n, K), component means (n, K, q),
/// the component covariances (K, q, q) (constant in the value), and the moment-matched
/// mean (n, q) and covariance (n, q, q) of each. len() is n; c[i] (or c.mixture(i)) is
/// the i-th conditional as a Mixture.
#[pyclass(module = "hilcps", name = "Conditionals", frozen)]
pub struct PyConditionals {
    n: usize,
    k: usize,
    q: usize,
    weights: Vec<f64>,
    means: Vec<f64>,
    covariances: Vec<f64>,
    mean: Vec<f64>,
    covariance: Vec<f64>,
    output_dims: Vec<usize>,
}

impl PyConditioner {
    /// Conditions at `values`: `(n, p)`, or one value `(p,)`; for `p == 1` also `n`
    /// values `(n,)` or a float.
    fn condition_values(&self, py: Python<'_>, values: &Bound<'_, PyAny>) -> PyResult<PyConditionals> {
        let (p, q, k) = (self.inner.given().len(), self.inner.output().len(), self.inner.len());
        let a = F64Array::new(values, "values")?;
        let ok = match *a.shape() {
            [_, pp] => pp == p,
            [pp] => p == 1 || pp == p,
            [] => p == 1,
            _ => false,
        };
        if !ok {
            return Err(PyValueError::new_err(format!(
                "values must have shape (n, {p}) or ({p},) for {p} conditioning dimensions, found shape {}",
                shape_text(a.shape())
            )));
        }
        let xs = a.slice()?;
        let n = xs.len() / p;
        let gmr = &self.inner;
        let (weights, means, mean, covariance) = py
            .detach(|| -> Result<_, gmr::GmrError> {
                let (mut weights, mut means) = (Vec::with_capacity(n * k), Vec::with_capacity(n * k * q));
                let (mut mean, mut covariance) = (vec![0.0; n * q], vec![0.0; n * q * q]);
                let mut keep = |i: usize, c: &gmr::Conditional| {
                    weights.extend_from_slice(&c.weights);
                    means.extend_from_slice(&c.means);
                    gmr.moments_into(c, &mut mean[i * q..(i + 1) * q], &mut covariance[i * q * q..(i + 1) * q * q]);
                };
                if n >= PARALLEL_MIN {
                    // gmr's batch (in parallel), one conditional a value.
                    for (i, c) in gmr.condition_many(xs)?.iter().enumerate() {
                        keep(i, c);
                    }
                } else {
                    // One reused conditional: no allocation a value (the same arithmetic).
                    let mut c = gmr::Conditional { weights: vec![0.0; k], means: vec![0.0; k * q] };
                    let mut scratch = vec![0.0; p];
                    for (i, x) in xs.chunks_exact(p).enumerate() {
                        gmr.condition_into(x, &mut scratch, &mut c)?;
                        keep(i, &c);
                    }
                }
                Ok((weights, means, mean, covariance))
            })
            .map_err(value_error)?;
        Ok(PyConditionals {
            n,
            k,
            q,
            weights,
            means,
            covariances: gmr.covariances().flat_map(|c| c.iter().copied()).collect(),
            mean,
            covariance,
            output_dims: gmr.output().to_vec(),
        })
    }
}

#[pymethods]
impl PyConditioner {
    #[new]
    #[pyo3(signature = (mixture, given_dims, clamp = None))]
    fn py_new(mixture: &PyMixture, given_dims: Vec<i64>, clamp: Option<(Vec<f64>, Vec<f64>)>) -> PyResult<Self> {
        let given = indices(&given_dims, "given_dims")?;
        let mut inner = Conditioner::new(&mixture.inner, &given).map_err(value_error)?;
        if let Some((lo, hi)) = clamp {
            inner = inner.with_clamp(&lo, &hi).map_err(value_error)?;
        }
        Ok(PyConditioner { inner })
    }

    /// The conditioning dimensions.
    #[getter]
    fn given_dims(&self) -> Vec<usize> {
        self.inner.given().to_vec()
    }

    /// The output dimensions (the others, increasing).
    #[getter]
    fn output_dims(&self) -> Vec<usize> {
        self.inner.output().to_vec()
    }

    /// The number of components K.
    #[getter]
    fn n_components(&self) -> usize {
        self.inner.len()
    }

    /// The conditional covariance of each component, (K, q, q).
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (k, q) = (self.inner.len(), self.inner.output().len());
        array3(py, self.inner.covariances().flat_map(|c| c.iter().copied()).collect(), k, q, q)
    }

    /// affine_map(k) -> (A (q, p), b (q,))
    ///
    /// Component k's regression: its conditional mean is b + A x.
    fn affine_map<'py>(&self, py: Python<'py>, k: i64) -> PyResult<Bound<'py, PyTuple>> {
        let k = usize::try_from(k)
            .ok()
            .filter(|&k| k < self.inner.len())
            .ok_or_else(|| PyIndexError::new_err(format!("component {k} is out of range (0..{})", self.inner.len())))?;
        let (a, b) = self.inner.affine_map(k);
        let (p, q) = (self.inner.given().len(), self.inner.output().len());
        PyTuple::new(py, [array2(py, a.to_vec(), q, p)?, crate::convert::array1(py, b.to_vec())])
    }

    /// condition(values) -> Conditionals
    ///
    /// The conditionals P(y | x) at each value: values (n, p), or one value (p,); with
    /// one conditioning dimension also (n,) or a float. Large batches run in parallel
    /// (same results); the GIL is released.
    fn condition(&self, py: Python<'_>, values: &Bound<'_, PyAny>) -> PyResult<PyConditionals> {
        self.condition_values(py, values)
    }

    fn __repr__(&self) -> String {
        format!("Conditioner(given_dims={:?}, output_dims={:?})", self.inner.given(), self.inner.output())
    }
}

#[pymethods]
impl PyConditionals {
    /// Component weights of each conditional, (n, K), rows summing to 1.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array2(py, self.weights.clone(), self.n, self.k)
    }

    /// Component means of each conditional, (n, K, q).
    #[getter]
    fn means<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array3(py, self.means.clone(), self.n, self.k, self.q)
    }

    /// Component covariances, (K, q, q): the same for every value.
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array3(py, self.covariances.clone(), self.k, self.q, self.q)
    }

    /// The moment-matched mean of each conditional, (n, q): the GMR prediction.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array2(py, self.mean.clone(), self.n, self.q)
    }

    /// The covariance of each conditional (law of total covariance), (n, q, q).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array3(py, self.covariance.clone(), self.n, self.q, self.q)
    }

    /// The output dimensions of the joint model, in order.
    #[getter]
    fn output_dims(&self) -> Vec<usize> {
        self.output_dims.clone()
    }

    fn __len__(&self) -> usize {
        self.n
    }

    /// mixture(i) -> Mixture
    ///
    /// The i-th conditional as a Mixture over the output dimensions.
    fn mixture(&self, i: isize) -> PyResult<PyMixture> {
        let n = self.n as isize;
        let j = if i < 0 { i + n } else { i };
        if !(0..n).contains(&j) {
            return Err(PyIndexError::new_err(format!("conditional {i} is out of range ({} values)", self.n)));
        }
        let j = j as usize;
        let (k, q) = (self.k, self.q);
        let m = Mixture::from_flat(
            q,
            &self.weights[j * k..(j + 1) * k],
            &self.means[j * k * q..(j + 1) * k * q],
            &self.covariances,
        )
        .map_err(internal)?;
        Ok(PyMixture::wrap(m))
    }

    fn __getitem__(&self, i: isize) -> PyResult<PyMixture> {
        self.mixture(i)
    }

    fn __repr__(&self) -> String {
        format!("Conditionals(n={}, n_components={}, output_dims={:?})", self.n, self.k, self.output_dims)
    }
}

/// condition(mixture, given_dims, values, clamp=None) -> Conditionals
///
/// Gaussian mixture regression: the conditionals P(y | x) of the joint mixture given its
/// dimensions given_dims at each value (see Conditioner, which this builds once; keep a
/// Conditioner to condition the same model many times).
#[pyfunction]
#[pyo3(signature = (mixture, given_dims, values, clamp = None))]
pub fn condition(
    py: Python<'_>,
    mixture: &PyMixture,
    given_dims: Vec<i64>,
    values: &Bound<'_, PyAny>,
    clamp: Option<(Vec<f64>, Vec<f64>)>,
) -> PyResult<PyConditionals> {
    PyConditioner::py_new(mixture, given_dims, clamp)?.condition_values(py, values)
}
