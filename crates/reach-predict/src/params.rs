//! Settings, the linfa way: plain parameters, checked once into validated parameters,
//! which the predictor and the Monte-Carlo run take.

use crate::error::PredictError;
use gmm_core::{BoxRegion, Method};
use hilcps_dynamics::{InputBounds, TimeGrid};

/// What to predict: the time grid, the component cap and the danger zone.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictParams {
    /// The steps `k = 0..=K` and their times.
    pub grid: TimeGrid,
    /// At most this many components after each step (Runnalls' reduction).
    pub max_components: usize,
    /// The danger zone over state dimensions; `None` means no collision probability.
    pub danger_zone: Option<BoxRegion>,
    /// How a step's mixture is reduced to the cap ([`Method::Runnalls`], the default,
    /// with its allocation-free workspace; the others through [`gmm_core::reduce_flat_by`]).
    pub reduction: Method,
}

/// [`PredictParams`] that passed [`PredictParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidPredictParams(PredictParams);

impl PredictParams {
    /// Checks the grid (`dt > 0`, finite start) and the cap (`>= 1`). The danger zone's
    /// dimensions are checked against the system by the predictor.
    pub fn check(&self) -> Result<ValidPredictParams, PredictError> {
        self.grid.check()?;
        if self.max_components == 0 {
            return Err(PredictError::Config("max_components must be at least 1".into()));
        }
        Ok(ValidPredictParams(self.clone()))
    }
}

impl ValidPredictParams {
    /// The parameters.
    pub fn params(&self) -> &PredictParams {
        &self.0
    }

    /// The time grid.
    pub fn grid(&self) -> &TimeGrid {
        &self.0.grid
    }
}

impl std::ops::Deref for ValidPredictParams {
    type Target = PredictParams;

    fn deref(&self) -> &PredictParams {
        &self.0
    }
}

/// A Monte-Carlo run's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloParams {
    /// The steps and their times.
    pub grid: TimeGrid,
    /// Number of samples.
    pub samples: usize,
    /// Seed of the sample streams.
    pub seed: u64,
    /// The steps whose states are kept (each in `0..=grid.steps`).
    pub record: Vec<usize>,
    /// Clip every input drawn from the human model to these bounds (uniform inputs are
    /// in their bounds already and are never clipped).
    pub clip: Option<InputBounds>,
}

/// [`MonteCarloParams`] that passed [`MonteCarloParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidMonteCarloParams(MonteCarloParams);

impl MonteCarloParams {
    /// Checks the grid, that there is at least one sample and one recorded step, and
    /// that every recorded step is within the horizon.
    pub fn check(&self) -> Result<ValidMonteCarloParams, PredictError> {
        self.grid.check()?;
        if self.samples == 0 {
            return Err(PredictError::Config("at least one sample is needed".into()));
        }
        if self.record.is_empty() {
            return Err(PredictError::Config("no step to record".into()));
        }
        if let Some(&k) = self.record.iter().find(|&&k| k > self.grid.steps) {
            return Err(PredictError::Config(format!(
                "recorded step {k} is beyond the horizon ({} steps)",
                self.grid.steps
            )));
        }
        Ok(ValidMonteCarloParams(self.clone()))
    }
}

impl std::ops::Deref for ValidMonteCarloParams {
    type Target = MonteCarloParams;

    fn deref(&self) -> &MonteCarloParams {
        &self.0
    }
}
