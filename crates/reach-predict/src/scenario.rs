//! From a scenario file and a human model to a ready predictor.

use crate::error::PredictError;
use crate::predict::{Dynamics, HumanModel, PredictConfig, Predictor};
use gmm_core::Mixture;
use hilcps_dynamics::Scenario;

/// The system and prediction settings a scenario describes.
pub fn setup(scenario: &Scenario) -> Result<(Dynamics, PredictConfig), PredictError> {
    let sys = scenario.linear_system().map_err(|e| PredictError::Config(e.to_string()))?;
    let dynamics = Dynamics::new(sys.state_dim(), sys.input_dim(), sys.a().to_vec(), sys.b().to_vec())?;
    let config = PredictConfig {
        dt: scenario.dt,
        start_time: scenario.start_time,
        steps: scenario.horizon_steps(),
        max_components: scenario.max_components,
        danger_zone: scenario.danger_zone.clone(),
    };
    Ok((dynamics, config))
}

/// The time dimension of a joint model: the column named `t` when the column names
/// are known, else dimension 0.
pub fn time_dimension(columns: Option<&[String]>) -> usize {
    columns.and_then(|c| c.iter().position(|name| name == "t")).unwrap_or(0)
}

/// A predictor for `scenario` with the joint `[t, u]` model `joint`.
pub fn predictor(scenario: &Scenario, joint: &Mixture, columns: Option<&[String]>) -> Result<Predictor, PredictError> {
    let (sys, config) = setup(scenario)?;
    let human = HumanModel::new(joint, time_dimension(columns), sys.m)?;
    Predictor::new(sys, human, config, &scenario.initial)
}
