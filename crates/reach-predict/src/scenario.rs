//! From a scenario file and a human model to a ready predictor.

use crate::error::PredictError;
use crate::human::HumanModel;
use crate::params::{PredictParams, ValidPredictParams};
use crate::predict::Predictor;
use hilcps_dynamics::{LinearSystem, Scenario};

/// The system and prediction settings a scenario describes.
pub fn setup(scenario: &Scenario) -> Result<(LinearSystem, ValidPredictParams), PredictError> {
    let sys = scenario.linear_system()?;
    let params = PredictParams {
        grid: scenario.time_grid(),
        max_components: scenario.max_components,
        danger_zone: scenario.danger_zone.clone(),
        reduction: scenario.reduction,
    };
    Ok((sys, params.check()?))
}

/// The time dimension of a joint model: the column named `t` when the column names
/// are known, else dimension 0.
pub fn time_dimension(columns: Option<&[String]>) -> usize {
    columns.and_then(|c| c.iter().position(|name| name == "t")).unwrap_or(0)
}

/// A predictor for `scenario` with the human model `human`, from the scenario's
/// initial state.
pub fn predictor(scenario: &Scenario, human: &HumanModel) -> Result<Predictor, PredictError> {
    let (sys, params) = setup(scenario)?;
    Predictor::new(&sys, human, &params, &scenario.initial)
}
