//! The online predictor (`hilcps watch`'s loop): `hilcps.OnlinePredictor`, crate
//! reach-predict's `OnlinePredictor` driven one observation at a time.

use crate::convert::{F64Array, array1, value_error};
use crate::mixture::PyMixture;
use crate::predict::{PyModel, overridden, scenario_arg};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use reach_predict::{Observation, OnlineParams, OnlinePredictor, StateEstimate};

/// OnlinePredictor(model, scenario=None, *, ahead=(), threshold=0.05, horizon=None)
///
/// The loop a safety layer runs every step (`hilcps watch`): update(t, state,
/// covariance=None, input=None) conditions the operator's latent input state on the
/// input applied over the previous step (exactly, with a latent input process), then
/// predicts the horizon from the state estimate. It returns a dict: t,
/// collision_probability (the maximum over the horizon, or None without a danger zone),
/// collision (the probability at every step, an array), first_risk_t, alarm, and ahead (a
/// list of dicts with t, mixture and collision_probability at each look-ahead time,
/// rounded to the step grid). A time at the scenario's start begins a new trial;
/// otherwise times increase along the grid. reset() forgets the history. Bad input
/// raises ValueError and changes nothing.
#[pyclass(module = "hilcps", name = "OnlinePredictor")]
pub struct PyOnlinePredictor {
    inner: OnlinePredictor,
    n: usize,
    m: usize,
}

#[pymethods]
impl PyOnlinePredictor {
    #[new]
    #[pyo3(signature = (model, scenario = None, *, ahead = Vec::new(), threshold = 0.05, horizon = None))]
    fn py_new(
        model: &Bound<'_, PyAny>,
        scenario: Option<&Bound<'_, PyAny>>,
        ahead: Vec<f64>,
        threshold: f64,
        horizon: Option<f64>,
    ) -> PyResult<Self> {
        let scn = overridden(&scenario_arg(scenario)?, horizon, None)?;
        let model = PyModel::from_arg(model)?;
        let (sys, params) = reach_predict::scenario::setup(&scn).map_err(value_error)?;
        let human = model.human(sys.input_dim(), "predict")?;
        let params =
            OnlineParams { predict: params.params().clone(), ahead, threshold }.check().map_err(value_error)?;
        let inner = OnlinePredictor::new(&sys, &human, &params).map_err(value_error)?;
        Ok(PyOnlinePredictor { inner, n: sys.state_dim(), m: sys.input_dim() })
    }

    /// update(t, state, covariance=None, input=None) -> dict
    ///
    /// One step: t on the scenario's grid, the state estimate (n,) with an optional
    /// covariance (n, n) (without it the state is exact), and optionally the input (m,)
    /// applied from t - dt to t. The GIL is released while it runs.
    #[pyo3(signature = (t, state, covariance = None, input = None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        state: &Bound<'py, PyAny>,
        covariance: Option<&Bound<'py, PyAny>>,
        input: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (n, m) = (self.n, self.m);
        let state = F64Array::new(state, "state")?;
        state.expect_ndim(1, &format!("({n},)"))?;
        let state = state.slice()?.to_vec();
        let cov = match covariance.filter(|c| !c.is_none()) {
            Some(c) => {
                let c = F64Array::new(c, "covariance")?;
                c.expect_ndim(2, &format!("({n}, {n})"))?;
                Some(c.slice()?.to_vec())
            }
            None => None,
        };
        let input = match input.filter(|u| !u.is_none()) {
            Some(u) => {
                let u = F64Array::new(u, "input")?;
                u.expect_ndim(1, &format!("({m},)"))?;
                Some(u.slice()?.to_vec())
            }
            None => None,
        };
        let inner = &mut self.inner;
        let assessment = py
            .detach(|| {
                let estimate = match &cov {
                    Some(c) => StateEstimate::Gaussian { mean: &state, covariance: c },
                    None => StateEstimate::Known(&state),
                };
                inner.update(&Observation { t, state: estimate, input: input.as_deref() }).cloned()
            })
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let out = PyDict::new(py);
        out.set_item("t", assessment.t)?;
        out.set_item("collision_probability", assessment.max_collision)?;
        out.set_item("collision", array1(py, assessment.collision.clone()))?;
        out.set_item("first_risk_t", assessment.first_risk_t)?;
        out.set_item("alarm", assessment.alarm)?;
        let ahead = PyList::empty(py);
        for a in &assessment.ahead {
            let d = PyDict::new(py);
            d.set_item("t", a.t)?;
            d.set_item("mixture", Py::new(py, PyMixture::wrap(a.mixture().map_err(value_error)?))?)?;
            d.set_item("collision_probability", a.collision_probability)?;
            ahead.append(d)?;
        }
        out.set_item("ahead", ahead)?;
        Ok(out)
    }

    /// reset(): forget the history; the next update starts a new trial.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!(
            "OnlinePredictor(state dim {}, inputs {}, ahead {:?}, threshold {})",
            self.n,
            self.m,
            self.inner.params().ahead(),
            self.inner.params().threshold()
        )
    }
}
