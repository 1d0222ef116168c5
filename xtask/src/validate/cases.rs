//! The validation scenarios.

use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::{LinearSystem, Scenario};
use reach_predict::{HumanModel, PredictError, PredictParams, Predictor};
use std::path::Path;

/// One scenario: a system, a human model, an initial state and the steps to check.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub description: String,
    pub sys: LinearSystem,
    pub initial: Mixture,
    pub params: PredictParams,
    pub human: HumanModel,
    pub report_steps: Vec<usize>,
    /// A step at which the unreduced mixture is small enough to compare (NISE).
    pub nise_step: Option<usize>,
    pub position_dims: Vec<usize>,
    pub state_names: Vec<String>,
}

impl Case {
    pub fn n(&self) -> usize {
        self.sys.state_dim()
    }

    pub fn predictor(&self) -> Result<Predictor, PredictError> {
        Predictor::new(&self.sys, &self.human, &self.params.check()?, &self.initial)
    }

    /// A case from a scenario, reporting at `times` s after the start.
    fn from_scenario(
        name: &str,
        description: &str,
        scn: &Scenario,
        human: &HumanModel,
        times: &[f64],
    ) -> Result<Self, String> {
        let (sys, params) = reach_predict::scenario::setup(scn).map_err(|e| format!("{name}: {e}"))?;
        let report_steps = times.iter().map(|&t| scn.step_of(t)).collect();
        Ok(Case {
            name: name.into(),
            description: description.into(),
            sys,
            initial: scn.initial.clone(),
            params: params.params().clone(),
            human: human.clone(),
            report_steps,
            nise_step: None,
            position_dims: scn.position_dims.to_vec(),
            state_names: scn.state_names(),
        })
    }
}

/// The human model every case uses unless it says otherwise.
pub fn load_model(root: &Path) -> Result<Mixture, String> {
    let path = root.join("fixtures/model_m3.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    Mixture::from_json_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// A refit of the training fixture with `m` components (the default EM settings).
fn fit_model(root: &Path, m: usize) -> Result<Mixture, String> {
    let path = root.join("fixtures/pilot_train.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let rows = hilcps_dynamics::parse_log(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let data: Vec<f64> = rows.iter().flat_map(|r| [r.t, r.input[0], r.input[1]]).collect();
    let data = gmm_em::Dataset::from_rows(&data, 3).map_err(|e| e.to_string())?;
    let fit = gmm_em::GmmParams::new(m).seed(0).fit(&data).map_err(|e| e.to_string())?;
    Ok(fit.into_mixture())
}

/// The calibrated human model: `fixtures/model_m3_latent.json`, what `hilcps fit` writes
/// for the training fixture (M = 3 and the input process chosen from its trials).
pub fn load_latent(root: &Path) -> Result<HumanModel, String> {
    let path = root.join("fixtures/model_m3_latent.json");
    let model = hilcps::files::read_model(&path).map_err(|e| format!("{e:#}"))?;
    model.human(2).map_err(|e| format!("{}: {e:#}", path.display()))
}

/// `human`'s latent process with the trial scale's `classes`.
fn with_scale_classes(human: &HumanModel, classes: Vec<gmr::ScaleClass>) -> Result<HumanModel, String> {
    let process = human.process().latent().ok_or("the calibrated model has no latent process")?;
    let mut parts = process.parts().clone();
    parts.scale_classes = classes;
    let scaled = gmr::LatentProcess::new(parts).map_err(|e| e.to_string())?;
    human.clone().with_process(gmr::InputProcess::Latent(Box::new(scaled))).map_err(|e| e.to_string())
}

/// A car-like lateral/longitudinal model: state `[s, v, y, psi]` (along-track position,
/// speed, lateral offset, heading error) at 10 m/s, inputs `[steer, accel]`.
fn car(dt: f64) -> Scenario {
    let v0 = 10.0;
    let json = format!(
        r#"{{"dt": {dt}, "system": {{"A": [[1, {dt}, 0, 0], [0, 1, 0, 0], [0, 0, 1, {vdt}], [0, 0, 0, 1]],
            "B": [[0, 0], [0, {dt}], [0, 0], [{sdt}, 0]]}},
            "initial": {{"weights": [0.5, 0.5], "means": [[0, 10, 0, 0], [0, 9, 0.5, 0.01]],
              "covariances": [[[1, 0, 0, 0], [0, 0.25, 0, 0], [0, 0, 0.04, 0], [0, 0, 0, 0.0004]],
                              [[0.5, 0.1, 0, 0], [0.1, 0.3, 0, 0], [0, 0, 0.09, 0.001], [0, 0, 0.001, 0.0009]]]}},
            "horizon": 4.0, "max_components": 16, "position_dims": [0, 2],
            "danger_zone": {{"dims": [0, 2], "lower": [30, 0.5], "upper": [45, 3]}}}}"#,
        vdt = v0 * dt,
        sdt = 20.0 * dt,
    );
    Scenario::from_json_str(&json).expect("the car scenario is valid")
}

/// The scenarios: all of them, or the quick subset.
pub fn all(root: &Path, quick: bool) -> Result<Vec<Case>, String> {
    let model = HumanModel::new(&load_model(root)?, 0, 2).map_err(|e| e.to_string())?;
    let latent = load_latent(root)?;
    let paper = Scenario::paper_default();
    let times = [1.5, 3.0, 4.0];
    let mut cases = Vec::new();
    let mut c = Case::from_scenario(
        "paper",
        "the paper's default: eq. 19-20 start, M = 3, cap 16, 4 s",
        &paper,
        &model,
        &times,
    )?;
    c.nise_step = Some(4);
    cases.push(c);
    let mut exact = paper.clone();
    let x0 = exact.start_state_or_mean();
    exact.initial = Mixture::single(Gaussian::point_mass(x0.clone()).map_err(|e| e.to_string())?);
    cases.push(Case::from_scenario(
        "point-mass start",
        "start state known exactly (zero covariance)",
        &exact,
        &model,
        &times,
    )?);
    let mut small = paper.clone();
    small.max_components = 4;
    let mut c = Case::from_scenario("cap 4", "component cap 4 instead of 16", &small, &model, &times)?;
    c.nise_step = Some(3);
    cases.push(c);
    cases.push(Case::from_scenario(
        "paper, latent process",
        "eq. 19-20 start with the input process fitted to the training trials (carried exactly)",
        &paper,
        &latent,
        &times,
    )?);
    cases.push(Case::from_scenario(
        "point-mass start, latent",
        "start known exactly, the fitted input process",
        &exact,
        &latent,
        &times,
    )?);
    cases.push(Case::from_scenario(
        "point-mass start, trial scales",
        "start known exactly, the fitted input process with two trial scale classes (0.3 and 1.7, equally likely; \
         set here, not fitted: the fixture's cross-validation keeps one class)",
        &exact,
        &with_scale_classes(&latent, gmr::ScaleClass::pair(0.7))?,
        &times,
    )?);
    if quick {
        return Ok(cases);
    }
    let mut tight = paper.clone();
    tight.initial = hilcps::calibration::Start::tight().mixture(&x0).map_err(|e| e.to_string())?;
    cases.push(Case::from_scenario(
        "known start, latent",
        "start known to ~3 cm, the fitted input process",
        &tight,
        &latent,
        &times,
    )?);
    let mut long = paper.clone();
    long.horizon = 40.0;
    cases.push(Case::from_scenario(
        "long horizon",
        "1000 steps (40 s), far beyond the training range",
        &long,
        &model,
        &[4.0, 20.0, 40.0],
    )?);
    cases.push(Case::from_scenario(
        "car-like system",
        "a 4-state lateral/longitudinal car model",
        &car(0.04),
        &model,
        &times,
    )?);
    let m5 = HumanModel::new(&fit_model(root, 5)?, 0, 2).map_err(|e| e.to_string())?;
    cases.push(Case::from_scenario(
        "M = 5",
        "a 5-component human model refitted on the training fixture",
        &paper,
        &m5,
        &times,
    )?);
    cases.push(Case::from_scenario(
        "car-like system, latent",
        "the 4-state car model with the fitted input process",
        &car(0.04),
        &latent,
        &times,
    )?);
    let mut mid = paper.clone();
    mid.start_time = 1.0;
    mid.horizon = 3.0;
    cases.push(Case::from_scenario(
        "start at 1 s",
        "prediction starting 1 s into the manoeuvre",
        &mid,
        &model,
        &[1.5, 3.0],
    )?);
    Ok(cases)
}
