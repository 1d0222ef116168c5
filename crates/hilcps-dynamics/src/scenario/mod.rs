//! The near-collision landing scenario (paper section 2, Figs. 1 and 4) as a JSON file.
//!
//! `paper` holds the paper's constants and the default scenario, `json` the reader and
//! the printer; this file the type and its checks.

mod json;
mod paper;

pub use paper::{PAPER_INITIAL_COVARIANCE_DIAG, PAPER_INITIAL_OFFSETS, PAPER_START_STATE, paper_initial_mixture};

use crate::error::{DynamicsError, Result};
use crate::linear::{BoxRegion, InputBounds, LinearSystem, check_box_dims, check_finite_vec};
use crate::multirotor::{INPUT_NAMES, Multirotor, STATE_NAMES};
use crate::time::TimeGrid;
use gmm_core::{Method, Mixture};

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
}

/// The most steps a scenario's horizon may have.
pub const MAX_STEPS: usize = 1_000_000;

/// A complete scenario: system, step, initial uncertainty, horizon, cap and geometry.
///
/// Fields are public so that a caller (the CLI) can override them; [`Scenario::validate`]
/// checks a hand-built value, and the JSON readers always validate.
///
/// # JSON
///
/// ```json
/// {
///   "dt": 0.04,
///   "system": {"multirotor": {"g": 9.8, "mass": 0.25, "inertia": 0.01, "k1": -0.1, "k2": -1.0, "k3": -30.0}},
///   "initial": {"weights": [..], "means": [[..]], "covariances": [[[..]]]},
///   "horizon": 4.0,
///   "max_components": 16,
///   "start_time": 0.0,
///   "position_dims": [0, 1],
///   "danger_zone": {"dims": [0, 1], "lower": [-1.5, 2.5], "upper": [1.5, 5.0]},
///   "input_bounds": {"lower": [-0.5, -1.7], "upper": [0.5, 1.7]},
///   "start_state": [0.0, 10.0, 0.0, 0.0, -2.0, 0.0],
///   "obstacle": {"dims": [0, 1], "lower": [-1.0, 3.0], "upper": [1.0, 4.5]},
///   "lanes": [-5.0, 0.0, 5.0],
///   "touch_pad": {"dims": [0, 1], "lower": [-1.0, -0.2], "upper": [1.0, 0.0]}
/// }
/// ```
///
/// | field | required | meaning | default |
/// | --- | --- | --- | --- |
/// | `dt` | yes | step, s (> 0) | |
/// | `system` | yes | `{"multirotor": {..}}` (omitted parameters: Table 1) or `{"A": [[..]], "B": [[..]]}` (any discrete linear system, `A` `n x n`, `B` `n x m`) | |
/// | `initial` | yes | initial state mixture, absolute (mixture JSON of `gmm-core`, dimension `n`) | |
/// | `horizon` | yes | prediction horizon, s (>= 0) | |
/// | `max_components` | yes | component cap (>= 1) | |
/// | `start_time` | no | time of step 0, s (the obstacle's appearance) | `0` |
/// | `position_dims` | no | the two state dimensions plotted as position (ignored for a one-state system) | `[0, 1]` |
/// | `danger_zone` | no | box whose probability is the collision probability | none: no collision probability |
/// | `input_bounds` | no | input box (`m` entries each) | none: unbounded |
/// | `start_state` | no | nominal start state (`n` entries; plots, the pilot) | none: the initial mixture's mean |
/// | `obstacle` | no | the pop-up obstacle (plots, pilot success) | none |
/// | `lanes` | no | x positions of the lane lines (plots) | `[]` |
/// | `touch_pad` | no | the landing pad (plots) | none |
/// | `reduction` | no | the reduction method: `runnalls`, `west`, `salmond`, `williams`, `min-ise`, `cowa`, `gmrc`, `brute-force` or `gmphd` ([`Method`]) | `runnalls` |
///
/// Boxes are `{"dims": [..], "lower": [..], "upper": [..]}` with `dims` defaulting to
/// `[0, 1]`. Unknown fields are errors (a typo such as `danger-zone` would otherwise
/// silently drop the collision probability). Every error names its field
/// ([`DynamicsError`]).
///
/// # Report times
///
/// A time `T` after the start maps to the step `k = round(T / dt)`, ties rounded up
/// ([`crate::step_of`]): with `dt = 0.04`, `T = 1.5` s is step 38, whose actual time is
/// 1.52 s. Outputs should print the actual time, [`Scenario::time_grid`]'s
/// [`crate::TimeGrid::time`].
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
    /// The reduction method of the prediction (`runnalls` unless named).
    pub reduction: Method,
}

impl Scenario {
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

    /// The step of a time `t` after `start_time` ([`crate::step_of`]).
    pub fn step_of(&self, t: f64) -> usize {
        crate::step_of(t, self.dt)
    }

    /// The number of steps `K` of the horizon: `step_of(horizon)`.
    pub fn horizon_steps(&self) -> usize {
        self.step_of(self.horizon)
    }

    /// The scenario's time grid: `start_time`, `dt` and the horizon's steps.
    pub fn time_grid(&self) -> TimeGrid {
        TimeGrid { start_time: self.start_time, dt: self.dt, steps: self.horizon_steps() }
    }

    /// The actual time of step `k` ([`TimeGrid::time`]).
    pub fn time_of(&self, k: usize) -> f64 {
        self.time_grid().time(k)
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
        // Beyond this a step count no longer fits the buffers a prediction keeps per step.
        if self.horizon / self.dt > MAX_STEPS as f64 {
            return Err(DynamicsError::InvalidValue {
                field: "horizon".into(),
                reason: format!("{:e} s is more than {MAX_STEPS} steps of {} s", self.horizon, self.dt),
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
}
