//! Scenarios, human models, the analytic prediction and Monte-Carlo: `hilcps.Scenario`,
//! `hilcps.Model`, `hilcps.predict`, `hilcps.simulate` (crates hilcps-dynamics and
//! reach-predict), driven the way `hilcps predict` and `hilcps simulate` drive them.
//!
//! Files are read as the CLI reads them (`hilcps::files`: a model file is a mixture with
//! optional `"columns"` and `"input_process"`, or `.postcard`), with the same messages;
//! that module is the CLI crate's, which this one sits beside, so the few lines are
//! mirrored here rather than depended on.

use crate::convert::{array1, array2, array3, internal, value_error};
use crate::mixture::{PyMixture, count};
use gmm_core::{BoxRegion, Mixture};
use gmr::InputProcess;
use hilcps_dynamics::Scenario;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use reach_predict::{HumanModel, InputLaw, MonteCarloParams, PredictedStep};
use std::path::PathBuf;

/// A prediction scenario: system, step, initial state mixture, horizon, component cap
/// and geometry (the danger zone gives the collision probability).
///
/// Scenario.paper_default(), Scenario.from_json(text) and Scenario.load(path) make one
/// (the JSON form of `hilcps scenario`); scenario.replace(horizon=..., max_components=...)
/// a modified copy.
#[pyclass(module = "hilcps", name = "Scenario", frozen)]
#[derive(Debug, Clone)]
pub struct PyScenario {
    inner: Scenario,
}

fn region_dict<'py>(py: Python<'py>, r: &Option<BoxRegion>) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(r) = r else { return Ok(None) };
    let d = PyDict::new(py);
    d.set_item("dims", r.dims().to_vec())?;
    d.set_item("lower", r.lower().to_vec())?;
    d.set_item("upper", r.upper().to_vec())?;
    Ok(Some(d))
}

#[pymethods]
impl PyScenario {
    /// The paper's near-collision scenario (what `hilcps scenario` prints).
    #[staticmethod]
    fn paper_default() -> PyScenario {
        PyScenario { inner: Scenario::paper_default() }
    }

    /// Scenario.from_json(text) -> Scenario
    ///
    /// Parses and validates a scenario (errors name the field).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyScenario> {
        Ok(PyScenario { inner: Scenario::from_json_str(text).map_err(value_error)? })
    }

    /// Scenario.load(path) -> Scenario
    ///
    /// Reads a scenario file, with the CLI's messages.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScenario> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PyValueError::new_err(format!("cannot read {}: {e}", path.display())))?;
        let inner = Scenario::from_json_str(&text)
            .map_err(|e| PyValueError::new_err(format!("invalid scenario in {}: {e}", path.display())))?;
        Ok(PyScenario { inner })
    }

    /// The JSON form (as `hilcps scenario` prints it).
    fn to_json(&self) -> String {
        self.inner.to_json_string()
    }

    /// replace(horizon=None, max_components=None) -> Scenario
    ///
    /// A copy with these fields changed (as the CLI's --horizon and --max-components),
    /// validated.
    #[pyo3(signature = (*, horizon = None, max_components = None))]
    fn replace(&self, horizon: Option<f64>, max_components: Option<i64>) -> PyResult<PyScenario> {
        Ok(PyScenario { inner: overridden(&self.inner, horizon, max_components)? })
    }

    /// The step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }

    /// The horizon, s after start_time.
    #[getter]
    fn horizon(&self) -> f64 {
        self.inner.horizon
    }

    /// The component cap of the predicted mixture.
    #[getter]
    fn max_components(&self) -> usize {
        self.inner.max_components
    }

    /// The time of step 0, s.
    #[getter]
    fn start_time(&self) -> f64 {
        self.inner.start_time
    }

    /// The number of steps of the horizon.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.horizon_steps()
    }

    /// The initial state distribution.
    #[getter]
    fn initial(&self) -> PyMixture {
        PyMixture::wrap(self.inner.initial.clone())
    }

    /// The danger zone as {"dims", "lower", "upper"}, or None.
    #[getter]
    fn danger_zone<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        region_dict(py, &self.inner.danger_zone)
    }

    /// The input box as (lower, upper), or None.
    #[getter]
    fn input_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.inner.input_bounds.as_ref().map(|b| (b.lower().to_vec(), b.upper().to_vec()))
    }

    /// The state names (px, py, theta, vx, vy, omega for the multi-rotor).
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.inner.state_names()
    }

    /// The input names (alpha, thrust for the multi-rotor).
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.inner.input_names()
    }

    /// The discrete system's A (n, n).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sys = self.inner.linear_system().map_err(value_error)?;
        array2(py, sys.a().to_vec(), sys.state_dim(), sys.state_dim())
    }

    /// The discrete system's B (n, m).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sys = self.inner.linear_system().map_err(value_error)?;
        array2(py, sys.b().to_vec(), sys.state_dim(), sys.input_dim())
    }

    /// The times of the steps 0..=steps, (steps + 1,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let grid = self.inner.time_grid();
        array1(py, (0..=grid.steps).map(|k| grid.time(k)).collect())
    }

    /// step_of(t) -> int
    ///
    /// The step of a time t after start_time: round(t / dt), ties up (1.5 s -> 38 at 0.04).
    fn step_of(&self, t: f64) -> PyResult<usize> {
        if !(t >= 0.0) || !t.is_finite() {
            return Err(PyValueError::new_err(format!("time {t} must be finite and >= 0")));
        }
        Ok(self.inner.step_of(t))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(dt={}, horizon={}, max_components={}, state_names={:?})",
            self.inner.dt,
            self.inner.horizon,
            self.inner.max_components,
            self.inner.state_names()
        )
    }
}

/// The scenario with the CLI's overrides applied and validated.
pub(crate) fn overridden(s: &Scenario, horizon: Option<f64>, max_components: Option<i64>) -> PyResult<Scenario> {
    let mut s = s.clone();
    if let Some(h) = horizon {
        if !(h >= 0.0) || !h.is_finite() {
            return Err(PyValueError::new_err(format!("horizon must be a finite number of seconds >= 0, got {h}")));
        }
        s.horizon = h;
    }
    if let Some(k) = max_components {
        s.max_components = count(k, 1, "max_components")?;
    }
    s.validate().map_err(|e| PyValueError::new_err(format!("invalid scenario after overrides: {e}")))?;
    // Scenario::validate refuses a horizon of more than hilcps_dynamics::MAX_STEPS steps.
    Ok(s)
}

/// A human model: the joint mixture over [t, inputs...] (the column named t is time,
/// else dimension 0) and its input process ("independent": the paper's draws each step;
/// "latent": correlated in time, as `hilcps fit` writes it).
///
/// Model(mixture, columns=None) is the paper's independent model; Model.load(path) and
/// Model.from_json(text) read a model file as `hilcps predict --model` does.
#[pyclass(module = "hilcps", name = "Model", frozen)]
#[derive(Debug, Clone)]
pub struct PyModel {
    mixture: Mixture,
    columns: Option<Vec<String>>,
    process: InputProcess,
    name: String,
}

impl PyModel {
    /// A model file's JSON text, checked as `hilcps::files::read_model` checks it; `name`
    /// (the file) starts every message.
    fn parse(text: &str, name: &str) -> Result<PyModel, String> {
        let mixture = Mixture::from_json_str(text).map_err(|e| format!("invalid mixture in {name}: {e}"))?;
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("{name} is not JSON: {e}"))?;
        let columns = match v.get("columns") {
            None => None,
            Some(c) => Some(
                serde_json::from_value::<Vec<String>>(c.clone())
                    .map_err(|e| format!("{name}: \"columns\" must be a list of names: {e}"))?,
            ),
        };
        Self::check_columns(&columns, &mixture, name)?;
        let process = match v.get("input_process") {
            None | Some(serde_json::Value::Null) => InputProcess::Independent,
            Some(p) => InputProcess::from_json_value(p).map_err(|e| format!("{name}: \"input_process\": {e}"))?,
        };
        if let Some(p) = process.latent()
            && p.inputs() + 1 != mixture.dim()
        {
            return Err(format!(
                "{name}: the input process has {} inputs, the {}-dimensional model {}",
                p.inputs(),
                mixture.dim(),
                mixture.dim() - 1
            ));
        }
        Ok(PyModel { mixture, columns, process, name: name.to_string() })
    }

    fn check_columns(columns: &Option<Vec<String>>, mixture: &Mixture, name: &str) -> Result<(), String> {
        match columns {
            Some(c) if c.len() != mixture.dim() => {
                Err(format!("{name}: {} column names for a {}-dimensional model", c.len(), mixture.dim()))
            }
            _ => Ok(()),
        }
    }

    /// The human model for a system with `inputs` inputs (`ModelFile::human`).
    pub(crate) fn human(&self, inputs: usize, what: &str) -> PyResult<HumanModel> {
        let time = reach_predict::scenario::time_dimension(self.columns.as_deref());
        HumanModel::new(&self.mixture, time, inputs)
            .and_then(|h| h.with_process(self.process.clone()))
            .map_err(|e| PyValueError::new_err(format!("cannot {what} with {}: {e}", self.name)))
    }

    /// A model argument: a Model, a Mixture (the independent model, time in dimension 0)
    /// or the path of a model file.
    pub(crate) fn from_arg(obj: &Bound<'_, PyAny>) -> PyResult<PyModel> {
        if let Ok(m) = obj.cast::<PyModel>() {
            return Ok(m.get().clone());
        }
        if let Ok(m) = obj.cast::<PyMixture>() {
            return Ok(PyModel::independent(m.get().inner.clone(), None));
        }
        if let Ok(path) = obj.extract::<PathBuf>() {
            return PyModel::load(path);
        }
        Err(PyValueError::new_err("model must be a hilcps.Model, a hilcps.Mixture or the path of a model file"))
    }

    fn independent(mixture: Mixture, columns: Option<Vec<String>>) -> PyModel {
        PyModel { mixture, columns, process: InputProcess::Independent, name: "the model".into() }
    }
}

#[pymethods]
impl PyModel {
    #[new]
    #[pyo3(signature = (mixture, columns = None))]
    fn py_new(mixture: &PyMixture, columns: Option<Vec<String>>) -> PyResult<Self> {
        PyModel::check_columns(&columns, &mixture.inner, "the model").map_err(PyValueError::new_err)?;
        Ok(PyModel::independent(mixture.inner.clone(), columns))
    }

    /// Model.load(path) -> Model
    ///
    /// Reads a model file: JSON (a mixture with optional "columns" and "input_process",
    /// as `hilcps fit` writes it) or .postcard (the mixture alone).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyModel> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(&path).map_err(|e| PyValueError::new_err(format!("cannot read {shown}: {e}")))?;
        if path.extension().is_some_and(|e| e == "postcard") {
            let mixture = Mixture::from_postcard(&bytes)
                .map_err(|e| PyValueError::new_err(format!("invalid mixture in {shown}: {e}")))?;
            return Ok(PyModel { mixture, columns: None, process: InputProcess::Independent, name: shown });
        }
        let text = String::from_utf8(bytes).map_err(|_| PyValueError::new_err(format!("{shown} is not UTF-8 text")))?;
        PyModel::parse(&text, &shown).map_err(PyValueError::new_err)
    }

    /// Model.from_json(text) -> Model
    ///
    /// A model file's JSON text (see load).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyModel> {
        PyModel::parse(text, "the model").map_err(PyValueError::new_err)
    }

    /// The model file's JSON: the mixture, "columns" (when known) and "input_process".
    fn to_json(&self) -> PyResult<String> {
        let mut v = self.mixture.to_json_value();
        if let Some(c) = &self.columns {
            v["columns"] = serde_json::json!(c);
        }
        v["input_process"] = self.process.to_json_value();
        serde_json::to_string(&v).map_err(internal)
    }

    /// The joint mixture over [t, inputs...].
    #[getter]
    fn mixture(&self) -> PyMixture {
        PyMixture::wrap(self.mixture.clone())
    }

    /// The column names, when the file gives them.
    #[getter]
    fn columns(&self) -> Option<Vec<String>> {
        self.columns.clone()
    }

    /// "independent" or "latent".
    #[getter]
    fn input_process(&self) -> &'static str {
        self.process.kind()
    }

    /// The time dimension (the column named t, else 0).
    #[getter]
    fn time_dim(&self) -> usize {
        reach_predict::scenario::time_dimension(self.columns.as_deref())
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(dim={}, n_components={}, input_process={:?})",
            self.mixture.dim(),
            self.mixture.len(),
            self.process.kind()
        )
    }
}

/// One predicted step: k, its time t, the state mixture (reduced to the scenario's cap,
/// as `hilcps predict` writes it) and the collision probability (the exact mixture's;
/// None without a danger zone).
#[pyclass(module = "hilcps", name = "Step", frozen, get_all)]
pub struct PyStep {
    /// The step index.
    k: usize,
    /// Its time, s.
    t: f64,
    /// The state distribution.
    mixture: Py<PyMixture>,
    /// The mass in the danger zone, or None.
    collision_probability: Option<f64>,
}

#[pymethods]
impl PyStep {
    fn __repr__(&self) -> String {
        let p = self.collision_probability.map_or_else(|| "None".to_string(), |p| p.to_string());
        format!("Step(k={}, t={}, collision_probability={p})", self.k, self.t)
    }
}

/// A scenario argument: a Scenario, the path of a scenario file, or None (the default).
pub(crate) fn scenario_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    match obj {
        None => Ok(Scenario::paper_default()),
        Some(o) if o.is_none() => Ok(Scenario::paper_default()),
        Some(o) => {
            if let Ok(s) = o.cast::<PyScenario>() {
                return Ok(s.get().inner.clone());
            }
            if o.is_instance_of::<PyString>() || o.extract::<PathBuf>().is_ok() {
                return Ok(PyScenario::load(o.extract::<PathBuf>()?)?.inner);
            }
            Err(PyValueError::new_err("scenario must be a hilcps.Scenario, the path of a scenario file, or None"))
        }
    }
}

/// predict(model, scenario=None, *, horizon=None, max_components=None) -> list[Step]
///
/// The analytic prediction of reach-predict (`hilcps predict`): the state mixture and
/// collision probability at every step 0..=K. model: a Model, a Mixture (the paper's
/// independent model, time in dimension 0) or a model file's path; scenario: a Scenario,
/// a scenario file's path, or None for the paper's. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (model, scenario = None, *, horizon = None, max_components = None))]
pub fn predict(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    scenario: Option<&Bound<'_, PyAny>>,
    horizon: Option<f64>,
    max_components: Option<i64>,
) -> PyResult<Vec<PyStep>> {
    let scn = overridden(&scenario_arg(scenario)?, horizon, max_components)?;
    let model = PyModel::from_arg(model)?;
    let sys = scn.linear_system().map_err(value_error)?;
    let human = model.human(sys.input_dim(), "predict")?;
    let cap = scn.max_components;
    let steps = py
        .detach(|| -> Result<Vec<PredictedStep>, reach_predict::PredictError> {
            let mut predictor = reach_predict::scenario::predictor(&scn, &human)?;
            // As `hilcps predict`: a latent process carries every component exactly; each
            // step's mixture is reduced to the cap (moment-preserving), the collision
            // probability is the exact mixture's.
            predictor
                .predict()?
                .into_iter()
                .map(|s| {
                    let mixture = if s.mixture.len() > cap { s.mixture.reduce(cap)? } else { s.mixture };
                    Ok(PredictedStep { mixture, ..s })
                })
                .collect()
        })
        .map_err(|e| PyValueError::new_err(format!("cannot predict with {}: {e}", model.name)))?;
    steps
        .into_iter()
        .map(|s| {
            Ok(PyStep {
                k: s.k,
                t: s.t,
                mixture: Py::new(py, PyMixture::wrap(s.mixture))?,
                collision_probability: s.collision_probability,
            })
        })
        .collect()
}

/// Monte-Carlo states at the recorded steps: steps (R,), times (R,), states (R, S, n)
/// (S samples of the n-dimensional state at each recorded step), state_names.
#[pyclass(module = "hilcps", name = "Samples", frozen)]
pub struct PySamples {
    steps: Vec<usize>,
    times: Vec<f64>,
    n: usize,
    samples: usize,
    states: Vec<f64>,
    state_names: Vec<String>,
}

#[pymethods]
impl PySamples {
    /// The recorded steps.
    #[getter]
    fn steps(&self) -> Vec<usize> {
        self.steps.clone()
    }

    /// Their times, s.
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array1(py, self.times.clone())
    }

    /// The states, (R, S, n).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array3(py, self.states.clone(), self.steps.len(), self.samples, self.n)
    }

    /// The state names.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    /// The number of samples S.
    fn __len__(&self) -> usize {
        self.samples
    }

    /// at_step(k) -> (S, n) array
    ///
    /// The states at recorded step k.
    fn at_step<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyAny>> {
        let r =
            self.steps.iter().position(|&s| s == k).ok_or_else(|| {
                PyValueError::new_err(format!("step {k} was not recorded (recorded: {:?})", self.steps))
            })?;
        let size = self.samples * self.n;
        array2(py, self.states[r * size..(r + 1) * size].to_vec(), self.samples, self.n)
    }

    fn __repr__(&self) -> String {
        format!("Samples(samples={}, steps={:?})", self.samples, self.steps)
    }
}

/// simulate(model=None, scenario=None, *, samples, times=None, seed=0,
///          uniform_inputs=False, clip=False, horizon=None) -> Samples
///
/// Monte-Carlo runs of the scenario (`hilcps simulate`): inputs drawn from the human model
/// (its input process; model as for predict) or, with uniform_inputs, uniformly in the
/// scenario's input bounds (the paper's baseline; no model needed). times: report times
/// in s, each mapped to step round(t / dt) (default: the final step). clip: clip
/// model-drawn inputs to the input bounds. Sample s draws from its own ChaCha8 stream of
/// seed: the same seed gives the same bits whatever the thread count. The GIL is
/// released while it runs.
#[pyfunction]
#[pyo3(signature = (
    model = None, scenario = None, *, samples, times = None, seed = 0, uniform_inputs = false, clip = false,
    horizon = None
))]
#[allow(clippy::too_many_arguments)] // the CLI's flags, one to one
pub fn simulate(
    py: Python<'_>,
    model: Option<&Bound<'_, PyAny>>,
    scenario: Option<&Bound<'_, PyAny>>,
    samples: i64,
    times: Option<Vec<f64>>,
    seed: u64,
    uniform_inputs: bool,
    clip: bool,
    horizon: Option<f64>,
) -> PyResult<PySamples> {
    let scn = overridden(&scenario_arg(scenario)?, horizon, None)?;
    let sys = scn.linear_system().map_err(value_error)?;
    let grid = scn.time_grid();
    let bounds = || scn.input_bounds.clone().ok_or_else(|| PyValueError::new_err("the scenario has no input_bounds"));
    let law = if uniform_inputs {
        InputLaw::Uniform(bounds()?)
    } else {
        let model = model
            .filter(|m| !m.is_none())
            .ok_or_else(|| PyValueError::new_err("a model is needed unless uniform_inputs=True"))?;
        InputLaw::Model(PyModel::from_arg(model)?.human(sys.input_dim(), "use")?)
    };
    let mut record: Vec<usize> = Vec::new();
    for t in times.unwrap_or_default() {
        if !(t - scn.start_time >= 0.0) || !t.is_finite() {
            return Err(PyValueError::new_err(format!("report time {t} is before the start time {}", scn.start_time)));
        }
        let k = scn.step_of(t - scn.start_time);
        if k > grid.steps {
            return Err(PyValueError::new_err(format!("report time {t} is beyond the horizon ({} s)", scn.horizon)));
        }
        if !record.contains(&k) {
            record.push(k);
        }
    }
    if record.is_empty() {
        record.push(grid.steps);
    }
    let clip = if clip { Some(bounds()?) } else { None };
    let n_samples = count(samples, 1, "samples")?;
    let mc = MonteCarloParams { grid, samples: n_samples, seed, record, clip }.check().map_err(value_error)?;
    let out = py.detach(|| reach_predict::simulate(&sys, &scn.initial, &law, &mc, &|_| {})).map_err(value_error)?;
    Ok(PySamples {
        steps: out.record.clone(),
        times: out.times.clone(),
        n: out.n,
        samples: out.len(),
        states: out.states.concat(),
        state_names: scn.state_names(),
    })
}
