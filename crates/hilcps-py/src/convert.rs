//! numpy arrays in and out, and the Rust errors as Python exceptions.
//!
//! Every array argument goes through [`F64Array::new`]: an `ndarray` of `float64` that is
//! C-contiguous already is read in place (no copy); anything else (a list, integers, a
//! Fortran-ordered or strided array) is converted once by `numpy.ascontiguousarray`.
//! Shapes are checked here, before any Rust code sees the data, and every failure is a
//! `ValueError` naming the argument: no Rust panic can be reached from Python input.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;
use std::fmt::Display;

/// A `ValueError` with the Rust error's message.
pub fn value_error(e: impl Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `RuntimeError` for a broken internal invariant (never expected).
pub fn internal(e: impl Display) -> PyErr {
    PyRuntimeError::new_err(format!("hilcps internal error: {e}"))
}

/// A read-only, C-contiguous `float64` view of a Python array argument.
pub struct F64Array<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
    what: &'static str,
}

impl<'py> F64Array<'py> {
    /// `obj` as a C-contiguous `float64` array, converting only when needed.
    pub fn new(obj: &Bound<'py, PyAny>, what: &'static str) -> PyResult<Self> {
        let py = obj.py();
        let direct = obj.cast::<PyArrayDyn<f64>>().ok().filter(|a| a.is_c_contiguous()).cloned();
        let array = match direct {
            Some(a) => a,
            None => {
                static ASCONTIGUOUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
                let f = ASCONTIGUOUS.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
                    Ok(py.import("numpy")?.getattr("ascontiguousarray")?.unbind())
                })?;
                let kwargs = PyDict::new(py);
                kwargs.set_item("dtype", "float64")?;
                let converted = f.bind(py).call((obj,), Some(&kwargs)).map_err(|e| {
                    PyValueError::new_err(format!("{what} must be an array of numbers: {}", e.value(py)))
                })?;
                converted
                    .cast_into::<PyArrayDyn<f64>>()
                    .map_err(|_| PyTypeError::new_err(format!("{what} must be an array of numbers")))?
            }
        };
        let array = array.try_readonly().map_err(|e| PyValueError::new_err(format!("{what} cannot be read: {e}")))?;
        Ok(F64Array { array, what })
    }

    /// The shape.
    pub fn shape(&self) -> &[usize] {
        self.array.shape()
    }

    /// The values in C (row-major) order.
    pub fn slice(&self) -> PyResult<&[f64]> {
        self.array.as_slice().map_err(|e| internal(format!("{} is not contiguous: {e}", self.what)))
    }

    /// Checks the number of dimensions.
    pub fn expect_ndim(&self, ndim: usize, form: &str) -> PyResult<()> {
        if self.shape().len() != ndim {
            return Err(PyValueError::new_err(format!(
                "{} must have shape {form}, found shape {}",
                self.what,
                shape_text(self.shape())
            )));
        }
        Ok(())
    }

    /// Checks that every value is finite.
    pub fn expect_finite(&self) -> PyResult<()> {
        let values = self.slice()?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{} has a non-finite value {} at flat index {i}",
                self.what, values[i]
            )));
        }
        Ok(())
    }

    /// The name of the argument, for messages.
    pub fn what(&self) -> &'static str {
        self.what
    }
}

/// `(2, 3)` for a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// Points given as `(n, d)`, or one point as `(d,)`; for `d == 1` also `n` values as
/// `(n,)`. Returns the row-major values, `n`, and whether a single point was given.
pub fn points<'a>(a: &'a F64Array<'_>, d: usize) -> PyResult<(&'a [f64], usize, bool)> {
    let values = a.slice()?;
    match *a.shape() {
        [n, dd] if dd == d => Ok((values, n, false)),
        [n] if d == 1 => Ok((values, n, false)),
        [dd] if dd == d => Ok((values, 1, true)),
        [] if d == 1 => Ok((values, 1, true)),
        _ => Err(PyValueError::new_err(format!(
            "{} must have shape (n, {d}) or ({d},), found shape {}",
            a.what(),
            shape_text(a.shape())
        ))),
    }
}

/// A vector as a 1-D array.
pub fn array1(py: Python<'_>, v: Vec<f64>) -> Bound<'_, PyAny> {
    Array1::from(v).into_pyarray(py).into_any()
}

/// Row-major values as an `(n, d)` array.
pub fn array2(py: Python<'_>, v: Vec<f64>, n: usize, d: usize) -> PyResult<Bound<'_, PyAny>> {
    Ok(Array2::from_shape_vec((n, d), v).map_err(internal)?.into_pyarray(py).into_any())
}

/// Row-major values as an `(a, b, c)` array.
pub fn array3(py: Python<'_>, v: Vec<f64>, a: usize, b: usize, c: usize) -> PyResult<Bound<'_, PyAny>> {
    Ok(Array3::from_shape_vec((a, b, c), v).map_err(internal)?.into_pyarray(py).into_any())
}

/// A seed: the given one, or 64 fresh bits from the operating system's entropy (through
/// Python's `secrets`) when `None`, as numpy does for an unseeded generator.
pub fn seed_or_fresh(py: Python<'_>, seed: Option<u64>) -> PyResult<u64> {
    match seed {
        Some(s) => Ok(s),
        None => py.import("secrets")?.getattr("randbits")?.call1((64,))?.extract(),
    }
}

/// A zeroed buffer of `rows x cols` values: `ValueError` when the size overflows and
/// `MemoryError` when it cannot be allocated (Rust would otherwise abort the process).
pub fn zeroed(rows: usize, cols: usize, what: &str) -> PyResult<Vec<f64>> {
    let len = rows
        .checked_mul(cols)
        .filter(|&n| n <= isize::MAX as usize / std::mem::size_of::<f64>())
        .ok_or_else(|| PyValueError::new_err(format!("{what}: {rows} x {cols} values are too many")))?;
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| PyMemoryError::new_err(format!("{what}: cannot allocate {len} values")))?;
    v.resize(len, 0.0);
    Ok(v)
}
