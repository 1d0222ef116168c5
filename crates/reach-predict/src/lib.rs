//! # reach-predict
//!
//! The paper's algorithm end to end (Choi, Byeon & Hwang, eqs. 11-18): the state
//! distribution of a human-piloted linear system `x' = A x + B u` as a Gaussian
//! mixture, propagated exactly with the human model's input distribution `P(u | t_k)`
//! (itself a mixture, from Gaussian mixture regression) and reduced each step with
//! Runnalls' method, plus the collision probability (the mass in a danger zone).
//!
//! With `L` state components and `M` input components, step `k` gives `M L`
//! components with weights `pi_i(t_k) pi_j`, means `A mu_j + B mu_i(t_k)` and
//! covariances `A S_j A^T + B S_i B^T`. Because merges preserve moments, the
//! mixture's mean and covariance follow the exact moment recursion however often it
//! is reduced; only its shape is approximated. (To rounding: before Runnalls'
//! reduction, the products whose weight is below half an ulp of the heaviest are left
//! out, which it would have absorbed.)
//!
//! ```
//! use gmm_core::{Gaussian, Mixture};
//! use hilcps_dynamics::{LinearSystem, TimeGrid};
//! use reach_predict::{HumanModel, PredictParams, Predictor};
//!
//! # fn main() -> Result<(), reach_predict::PredictError> {
//! // A 1-D integrator x' = x + 0.1 u whose input mean grows with time.
//! let sys = LinearSystem::new(1, 1, vec![1.0], vec![0.1])?;
//! let joint = Mixture::single(Gaussian::new(vec![1.0, 0.0], vec![1.0, 0.5, 0.5, 1.0])?);
//! let human = HumanModel::new(&joint, 0, 1)?;
//! let params = PredictParams { grid: TimeGrid::new(0.0, 0.1, 10)?, max_components: 4, danger_zone: None, reduction: Default::default() }.check()?;
//! let x0 = Mixture::single(Gaussian::point_mass(vec![0.0])?);
//! let mut predictor = Predictor::new(&sys, &human, &params, &x0)?;
//! let steps = predictor.predict()?;
//! assert_eq!(steps.len(), 11);
//! assert!(steps[10].mixture.covariance()[0] > 0.0);
//! // Every run starts again from the initial state.
//! assert_eq!(predictor.predict()?, steps);
//! # Ok(())
//! # }
//! ```

// Modules are private and re-exported here (one path per item), except `analysis` and
// `scenario`, namespaces of free functions.
pub mod analysis;
mod error;
mod human;
mod montecarlo;
mod online;
mod params;
mod predict;
pub mod scenario;

pub use error::PredictError;
pub use human::HumanModel;
pub use montecarlo::{CHUNK, InputLaw, Samples, simulate};
pub use online::{Ahead, Assessment, Observation, OnlineParams, OnlinePredictor, StateEstimate, ValidOnlineParams};
pub use params::{MonteCarloParams, PredictParams, ValidMonteCarloParams, ValidPredictParams};
pub use predict::{PredictedStep, Predictor, StepView};
