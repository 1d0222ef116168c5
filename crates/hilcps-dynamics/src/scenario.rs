//! The near-collision landing scenario (paper section 2, Figs. 1 and 4) as a JSON file.
//!
//! # JSON
//!
//! ```json
//! {
//!   "dt": 0.04,
//!   "system": {"multirotor": {"g": 9.8, "mass": 0.25, "inertia": 0.01, "k1": -0.1, "k2": -1.0, "k3": -30.0}},
//!   "initial": {"weights": [..], "means": [[..]], "covariances": [[[..]]]},
//!   "horizon": 4.0,
//!   "max_components": 16,
//!   "start_time": 0.0,
//!   "position_dims": [0, 1],
//!   "danger_zone": {"dims": [0, 1], "lower": [-1.5, 2.5], "upper": [1.5, 5.0]},
//!   "input_bounds": {"lower": [-0.5, -1.7], "upper": [0.5, 1.7]},
//!   "start_state": [0.0, 10.0, 0.0, 0.0, -2.0, 0.0],
//!   "obstacle": {"dims": [0, 1], "lower": [-1.0, 3.0], "upper": [1.0, 4.5]},
//!   "lanes": [-5.0, 0.0, 5.0],
//!   "touch_pad": {"dims": [0, 1], "lower": [-1.0, -0.2], "upper": [1.0, 0.0]}
//! }
//! ```
//!
//! | field | required | meaning | default |
//! | --- | --- | --- | --- |
//! | `dt` | yes | step, s (> 0) | |
//! | `system` | yes | `{"multirotor": {..}}` (omitted parameters: Table 1) or `{"A": [[..]], "B": [[..]]}` (any discrete linear system, `A` `n x n`, `B` `n x m`) | |
//! | `initial` | yes | initial state mixture, absolute (mixture JSON of `gmm-core`, dimension `n`) | |
//! | `horizon` | yes | prediction horizon, s (>= 0) | |
//! | `max_components` | yes | component cap (>= 1) | |
//! | `start_time` | no | time of step 0, s (the obstacle's appearance) | `0` |
//! | `position_dims` | no | the two state dimensions plotted as position (ignored for a one-state system) | `[0, 1]` |
//! | `danger_zone` | no | box whose probability is the collision probability | none: no collision probability |
//! | `input_bounds` | no | input box (`m` entries each) | none: unbounded |
//! | `start_state` | no | nominal start state (`n` entries; plots, the pilot) | none: the initial mixture's mean |
//! | `obstacle` | no | the pop-up obstacle (plots, pilot success) | none |
//! | `lanes` | no | x positions of the lane lines (plots) | `[]` |
//! | `touch_pad` | no | the landing pad (plots) | none |
//!
//! Boxes are `{"dims": [..], "lower": [..], "upper": [..]}` with `dims` defaulting to
//! `[0, 1]`. Unknown fields are errors (a typo such as `danger-zone` would otherwise
//! silently drop the collision probability). Every error names its field
//! ([`DynamicsError`]).
//!
//! # Report times
//!
//! A time `T` after the start maps to the step `k = round(T / dt)`, ties rounded up
//! ([`step_of`]): with `dt = 0.04`, `T = 1.5` s is step 38, whose actual time is 1.52 s.
//! Outputs should print the actual time [`Scenario::time_of`].

use crate::error::{DynamicsError, Result};
use crate::linear::{BoxRegion, InputBounds, LinearSystem, check_box_dims, check_finite_vec, named_box};
use crate::multirotor::{INPUT_NAMES, Multirotor, PAPER_DT, STATE_NAMES};
use gmm_core::{Gaussian, Mixture};
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};

/// The fields a scenario file may have.
const FIELDS: &str = "dt, system, initial, horizon, max_components, start_time, position_dims, danger_zone, \
                      input_bounds, start_state, obstacle, lanes, touch_pad";
const FIELD_LIST: [&str; 13] = [
    "dt",
    "system",
    "initial",
    "horizon",
    "max_components",
    "start_time",
    "position_dims",
    "danger_zone",
    "input_bounds",
    "start_state",
    "obstacle",
    "lanes",
    "touch_pad",
];

/// Diagonal of each covariance of the paper's initial uncertainty (eq. 20):
/// `diag[1.5, 1.5, 0.05, 1, 2, 0.05]`.
pub const PAPER_INITIAL_COVARIANCE_DIAG: [f64; 6] = [1.5, 1.5, 0.05, 1.0, 2.0, 0.05];
/// Offsets of the three components of the paper's initial uncertainty (eq. 20), added to `x0`.
pub const PAPER_INITIAL_OFFSETS: [[f64; 6]; 3] =
    [[0.0; 6], [1.0, 1.0, 0.1, 1.0, 1.0, 0.05], [-1.0, 1.0, -0.1, -1.0, -1.0, -0.05]];
/// The default scenario's start state `x0 = [px, py, theta, vx, vy, omega]`: on the
/// centre line, 10 m up, level, descending at 2 m/s.
pub const PAPER_START_STATE: [f64; 6] = [0.0, 10.0, 0.0, 0.0, -2.0, 0.0];

/// The system of a scenario: the paper's multi-rotor (built for the scenario's `dt`) or
/// any discrete linear system given by its matrices.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemSpec {
    /// `{"multirotor": {...}}`: eqs. 1-3 with these parameters.
    Multirotor(Multirotor),
    /// `{"A": [[..]], "B": [[..]]}`: already discrete.
    Matrices(LinearSystem),
}

impl SystemSpec {
    /// The discrete system for step `dt`.
    pub fn linear_system(&self, dt: f64) -> Result<LinearSystem> {
        match self {
            SystemSpec::Multirotor(m) => {
                m.validate("system.multirotor")?;
                m.linear_system(dt)
            }
            SystemSpec::Matrices(s) => Ok(s.clone()),
        }
    }

    fn to_json_value(&self) -> Value {
        match self {
            SystemSpec::Multirotor(m) => json!({ "multirotor": m }),
            SystemSpec::Matrices(s) => json!({ "A": s.a_rows(), "B": s.b_rows() }),
        }
    }
}

/// The paper's initial-state mixture around `x0` (eqs. 19-20): three components of
/// weight 1/3, means `x0`, `x0 + [1, 1, 0.1, 1, 1, 0.05]` and
/// `x0 + [-1, 1, -0.1, -1, -1, -0.05]`, each with covariance
/// `diag[1.5, 1.5, 0.05, 1, 2, 0.05]` (position sd about 1.22 m).
pub fn paper_initial_mixture(x0: &[f64; 6]) -> Mixture {
    let mut cov = vec![0.0; 36];
    for (i, v) in PAPER_INITIAL_COVARIANCE_DIAG.iter().enumerate() {
        cov[i * 6 + i] = *v;
    }
    let comps = PAPER_INITIAL_OFFSETS
        .iter()
        .map(|off| {
            let mean = x0.iter().zip(off).map(|(a, b)| a + b).collect();
            Gaussian::new(mean, cov.clone()).expect("a positive diagonal covariance is valid")
        })
        .collect();
    Mixture::new(vec![1.0 / 3.0; 3], comps).expect("three weights of 1/3 sum to 1")
}

/// The step of a time `t` after the start: `round(t / dt)`, ties up.
///
/// `t / dt` is snapped to the nearest half-integer when within `1e-9` (relative) of it,
/// so that `1.5 / 0.04`, which is `37.49999999999999` in floating point, counts as the
/// tie 37.5 and gives 38. Negative or NaN times give step 0.
pub fn step_of(t: f64, dt: f64) -> usize {
    let r = t / dt;
    if !(r > 0.0) {
        return 0;
    }
    let twice = 2.0 * r;
    let nearest_half = twice.round();
    let snapped = if (twice - nearest_half).abs() <= 1e-9 * twice.max(1.0) { nearest_half / 2.0 } else { r };
    (snapped + 0.5).floor() as usize
}

/// A complete scenario: system, step, initial uncertainty, horizon, cap and geometry.
///
/// Fields are public so that a caller (the CLI) can override them; [`Scenario::validate`]
/// checks a hand-built value, and the JSON readers always validate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The step, s.
    pub dt: f64,
    /// The system.
    pub system: SystemSpec,
    /// The initial state distribution (absolute coordinates).
    pub initial: Mixture,
    /// Prediction horizon, s after `start_time`.
    pub horizon: f64,
    /// The component cap of the predicted mixture.
    pub max_components: usize,
    /// The time of step 0, s.
    pub start_time: f64,
    /// The two state dimensions that are the position (not checked for a one-state system).
    pub position_dims: [usize; 2],
    /// The danger zone; none means no collision probability.
    pub danger_zone: Option<BoxRegion>,
    /// The input box; none means unbounded.
    pub input_bounds: Option<InputBounds>,
    /// The nominal start state; none means the initial mixture's mean.
    pub start_state: Option<Vec<f64>>,
    /// The pop-up obstacle.
    pub obstacle: Option<BoxRegion>,
    /// x positions of the lane lines.
    pub lanes: Vec<f64>,
    /// The landing pad.
    pub touch_pad: Option<BoxRegion>,
}

impl Scenario {
    /// The default scenario (what `hilcps scenario` prints). Coordinates are metres, `y`
    /// up (the ground at `y = 0`), descent at `vy < 0`; the paper gives no coordinates,
    /// so these are ours:
    ///
    /// - Table 1: `dt = 0.04` s, the multi-rotor with Table 1 parameters, inputs in
    ///   `alpha` [-0.5, 0.5], `T` [-1.7, 1.7], at most 16 components.
    /// - Start state `[0, 10, 0, 0, -2, 0]`: on the centre line, 10 m up, level,
    ///   descending at 2 m/s when the obstacle appears (`start_time = 0`).
    /// - Initial uncertainty: eqs. 19-20 around the start state ([`paper_initial_mixture`]).
    /// - Horizon 4 s (the paper's last report time).
    /// - Lane lines at `x = -5, 0, 5`: two 5 m lanes either side of the dotted centre line
    ///   the pilot follows, wide against the initial position spread (sd 1.22 m).
    /// - Obstacle `x` in [-1, 1], `y` in [3, 4.5]: pops up on the centre line, 5.5 m
    ///   below the start, so the pilot passes it after about 3 s.
    /// - Danger zone `x` in [-1.5, 1.5], `y` in [2.5, 5]: the obstacle with a 0.5 m margin.
    /// - Touch pad `x` in [-1, 1], `y` in [-0.2, 0]: on the ground below the obstacle,
    ///   reached after the sidestep (beyond the logged 4.5 s).
    pub fn paper_default() -> Self {
        let x0 = PAPER_START_STATE;
        let b = |x: [f64; 2], y: [f64; 2]| Some(BoxRegion::xy(x, y).expect("valid default box"));
        Scenario {
            dt: PAPER_DT,
            system: SystemSpec::Multirotor(Multirotor::paper()),
            initial: paper_initial_mixture(&x0),
            horizon: 4.0,
            max_components: 16,
            start_time: 0.0,
            position_dims: [0, 1],
            danger_zone: b([-1.5, 1.5], [2.5, 5.0]),
            input_bounds: Some(InputBounds::paper()),
            start_state: Some(x0.to_vec()),
            obstacle: b([-1.0, 1.0], [3.0, 4.5]),
            lanes: vec![-5.0, 0.0, 5.0],
            touch_pad: b([-1.0, 1.0], [-0.2, 0.0]),
        }
    }

    /// The discrete system (built for `dt` when it is the multi-rotor).
    pub fn linear_system(&self) -> Result<LinearSystem> {
        if !(self.dt > 0.0) || !self.dt.is_finite() {
            return Err(DynamicsError::InvalidValue {
                field: "dt".into(),
                reason: format!("must be positive and finite, found {}", self.dt),
            });
        }
        self.system.linear_system(self.dt)
    }

    /// The multi-rotor parameters, when the system is the multi-rotor.
    pub fn multirotor(&self) -> Option<&Multirotor> {
        match &self.system {
            SystemSpec::Multirotor(m) => Some(m),
            SystemSpec::Matrices(_) => None,
        }
    }

    /// The step of a time `t` after `start_time` ([`step_of`]).
    pub fn step_of(&self, t: f64) -> usize {
        step_of(t, self.dt)
    }

    /// The number of steps `K` of the horizon: `step_of(horizon)`.
    pub fn horizon_steps(&self) -> usize {
        self.step_of(self.horizon)
    }

    /// The actual time of step `k`: `start_time + k dt` (computed, not accumulated).
    pub fn time_of(&self, k: usize) -> f64 {
        self.start_time + k as f64 * self.dt
    }

    /// The start state, or the initial mixture's mean when none is given.
    pub fn start_state_or_mean(&self) -> Vec<f64> {
        self.start_state.clone().unwrap_or_else(|| self.initial.mean())
    }

    /// State names: `px, py, theta, vx, vy, omega` for the multi-rotor, else `x0, x1, ...`.
    pub fn state_names(&self) -> Vec<String> {
        match &self.system {
            SystemSpec::Multirotor(_) => STATE_NAMES.iter().map(|s| (*s).to_string()).collect(),
            SystemSpec::Matrices(s) => (0..s.state_dim()).map(|i| format!("x{i}")).collect(),
        }
    }

    /// Input names: `alpha, thrust` for the multi-rotor, else `u0, u1, ...`.
    pub fn input_names(&self) -> Vec<String> {
        match &self.system {
            SystemSpec::Multirotor(_) => INPUT_NAMES.iter().map(|s| (*s).to_string()).collect(),
            SystemSpec::Matrices(s) => (0..s.input_dim()).map(|i| format!("u{i}")).collect(),
        }
    }

    /// Checks every invariant the JSON reader checks; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let sys = self.linear_system()?;
        let (n, m) = (sys.state_dim(), sys.input_dim());
        if self.initial.dim() != n {
            return Err(DynamicsError::Shape {
                field: "initial".into(),
                expected: format!("dimension {n} (the system's states)"),
                found: format!("dimension {}", self.initial.dim()),
            });
        }
        if !(self.horizon >= 0.0) || !self.horizon.is_finite() {
            return Err(DynamicsError::InvalidValue {
                field: "horizon".into(),
                reason: format!("must be finite and >= 0, found {}", self.horizon),
            });
        }
        if self.max_components == 0 {
            return Err(DynamicsError::InvalidValue {
                field: "max_components".into(),
                reason: "must be at least 1".into(),
            });
        }
        if !self.start_time.is_finite() {
            return Err(DynamicsError::NonFinite { field: "start_time".into(), index: "the value".into() });
        }
        let [p0, p1] = self.position_dims;
        if n >= 2 && (p0 >= n || p1 >= n || p0 == p1) {
            return Err(DynamicsError::InvalidValue {
                field: "position_dims".into(),
                reason: format!("need two distinct dimensions below {n}, found [{p0}, {p1}]"),
            });
        }
        for (field, region) in
            [("danger_zone", &self.danger_zone), ("obstacle", &self.obstacle), ("touch_pad", &self.touch_pad)]
        {
            if let Some(r) = region {
                check_box_dims(r, n, field)?;
            }
        }
        if let Some(b) = &self.input_bounds
            && b.dim() != m
        {
            return Err(DynamicsError::Shape {
                field: "input_bounds.lower".into(),
                expected: format!("{m} entries (the system's inputs)"),
                found: format!("{} entries", b.dim()),
            });
        }
        if let Some(x0) = &self.start_state {
            if x0.len() != n {
                return Err(DynamicsError::Shape {
                    field: "start_state".into(),
                    expected: format!("{n} entries"),
                    found: format!("{} entries", x0.len()),
                });
            }
            check_finite_vec(x0, "start_state")?;
        }
        check_finite_vec(&self.lanes, "lanes")
    }

    /// Parses and validates a scenario file.
    pub fn from_json_str(text: &str) -> Result<Self> {
        let v: Value = serde_json::from_str(text).map_err(|e| DynamicsError::Json { message: e.to_string() })?;
        Self::from_json_value(&v)
    }

    /// Reads and validates a scenario from a JSON value.
    pub fn from_json_value(v: &Value) -> Result<Self> {
        let obj = v.as_object().ok_or_else(|| DynamicsError::InvalidField {
            field: "(top level)".into(),
            message: format!("expected an object, found {}", type_name(v)),
        })?;
        if let Some(k) = obj.keys().find(|k| !FIELD_LIST.contains(&k.as_str())) {
            return Err(DynamicsError::UnknownField { field: k.clone(), expected: FIELDS });
        }
        let req = |f: &'static str| obj.get(f).ok_or(DynamicsError::MissingField { field: f });
        let dt: f64 = parse(req("dt")?, "dt")?;
        let system = parse_system(req("system")?)?;
        let initial = Mixture::from_json_value(req("initial")?.clone())
            .map_err(|source| DynamicsError::Mixture { field: "initial".into(), source })?;
        let horizon: f64 = parse(req("horizon")?, "horizon")?;
        let max_components: usize = parse(req("max_components")?, "max_components")?;
        let start_time: f64 = opt(obj, "start_time")?.unwrap_or(0.0);
        let position_dims: [usize; 2] = opt(obj, "position_dims")?.unwrap_or([0, 1]);
        let region = |f: &str| -> Result<Option<BoxRegion>> {
            opt::<BoxJson>(obj, f)?.map(|b| named_box(b.dims, b.lower, b.upper, f)).transpose()
        };
        let input_bounds = opt::<BoundsJson>(obj, "input_bounds")?
            .map(|b| InputBounds::named(b.lower, b.upper, "input_bounds"))
            .transpose()?;
        let s = Scenario {
            dt,
            system,
            initial,
            horizon,
            max_components,
            start_time,
            position_dims,
            danger_zone: region("danger_zone")?,
            input_bounds,
            start_state: opt(obj, "start_state")?,
            obstacle: region("obstacle")?,
            lanes: opt(obj, "lanes")?.unwrap_or_default(),
            touch_pad: region("touch_pad")?,
        };
        s.validate()?;
        Ok(s)
    }

    /// The JSON form (every field written, optional ones only when present).
    pub fn to_json_value(&self) -> Value {
        let mut o = Map::new();
        o.insert("dt".into(), json!(self.dt));
        o.insert("system".into(), self.system.to_json_value());
        o.insert("initial".into(), self.initial.to_json_value());
        o.insert("horizon".into(), json!(self.horizon));
        o.insert("max_components".into(), json!(self.max_components));
        o.insert("start_time".into(), json!(self.start_time));
        o.insert("position_dims".into(), json!(self.position_dims));
        let mut put = |k: &str, v: Option<Value>| {
            if let Some(v) = v {
                o.insert(k.into(), v);
            }
        };
        let boxed = |b: &Option<BoxRegion>| b.as_ref().map(|b| serde_json::to_value(b).expect("finite box"));
        put("danger_zone", boxed(&self.danger_zone));
        put("input_bounds", self.input_bounds.as_ref().map(|b| serde_json::to_value(b).expect("finite bounds")));
        put("start_state", self.start_state.as_ref().map(|x| json!(x)));
        put("obstacle", boxed(&self.obstacle));
        put("lanes", Some(json!(self.lanes)));
        put("touch_pad", boxed(&self.touch_pad));
        Value::Object(o)
    }

    /// The JSON form for a person to read and edit: fields in the documented order, one
    /// a line (the initial mixture's means and covariances one component a line);
    /// numbers round-trip exactly.
    pub fn to_json_string(&self) -> String {
        let c = |v: &Value| serde_json::to_string(v).expect("a JSON value always serialises");
        let v = self.to_json_value();
        let mut lines = Vec::new();
        for key in FIELD_LIST {
            let Some(val) = v.get(key) else { continue };
            let text = match key {
                "system" => match &self.system {
                    SystemSpec::Multirotor(m) => {
                        format!("{{\"multirotor\": {}}}", serde_json::to_string(m).expect("finite parameters"))
                    }
                    SystemSpec::Matrices(_) => c(val),
                },
                "initial" => {
                    let rows = |k: &str| {
                        val[k]
                            .as_array()
                            .expect("mixture JSON has arrays")
                            .iter()
                            .map(c)
                            .collect::<Vec<_>>()
                            .join(",\n      ")
                    };
                    format!(
                        "{{\n    \"weights\": {},\n    \"means\": [\n      {}\n    ],\n    \"covariances\": [\n      {}\n    ]\n  }}",
                        c(&val["weights"]),
                        rows("means"),
                        rows("covariances")
                    )
                }
                "danger_zone" | "obstacle" | "touch_pad" => {
                    let b = |k: &str| c(&val[k]);
                    format!("{{\"dims\": {}, \"lower\": {}, \"upper\": {}}}", b("dims"), b("lower"), b("upper"))
                }
                "input_bounds" => format!("{{\"lower\": {}, \"upper\": {}}}", c(&val["lower"]), c(&val["upper"])),
                _ => c(val),
            };
            lines.push(format!("  \"{key}\": {text}"));
        }
        format!("{{\n{}\n}}\n", lines.join(",\n"))
    }
}

impl serde::Serialize for Scenario {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_json_value().serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for Scenario {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Scenario::from_json_value(&v).map_err(serde::de::Error::custom)
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxJson {
    #[serde(default = "default_dims")]
    dims: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

fn default_dims() -> Vec<usize> {
    vec![0, 1]
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsJson {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn parse<T: DeserializeOwned>(v: &Value, field: &str) -> Result<T> {
    T::deserialize(v).map_err(|e| DynamicsError::InvalidField { field: field.into(), message: e.to_string() })
}

fn opt<T: DeserializeOwned>(obj: &Map<String, Value>, field: &str) -> Result<Option<T>> {
    obj.get(field).map(|v| parse(v, field)).transpose()
}

fn parse_system(v: &Value) -> Result<SystemSpec> {
    let Some(obj) = v.as_object() else {
        return Err(DynamicsError::UnknownSystemKind { found: type_name(v).into() });
    };
    let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    match keys.as_slice() {
        ["multirotor"] => {
            let m: Multirotor = parse(&obj["multirotor"], "system.multirotor")?;
            m.validate("system.multirotor")?;
            Ok(SystemSpec::Multirotor(m))
        }
        _ if obj.contains_key("A") || obj.contains_key("B") => {
            if let Some(k) = keys.iter().find(|k| **k != "A" && **k != "B") {
                return Err(DynamicsError::UnknownField { field: format!("system.{k}"), expected: "A, B" });
            }
            let a_v = obj.get("A").ok_or(DynamicsError::MissingField { field: "system.A" })?;
            let b_v = obj.get("B").ok_or(DynamicsError::MissingField { field: "system.B" })?;
            let a: Vec<Vec<f64>> = parse(a_v, "system.A")?;
            let b: Vec<Vec<f64>> = parse(b_v, "system.B")?;
            Ok(SystemSpec::Matrices(LinearSystem::from_rows_named(&a, &b, "system.A", "system.B")?))
        }
        [] => Err(DynamicsError::UnknownSystemKind { found: "an empty object".into() }),
        _ => Err(DynamicsError::UnknownSystemKind {
            found: format!("with keys {}", keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")),
        }),
    }
}
