//! # hilcps-dynamics
//!
//! The physical side of hilcps: discrete linear systems `x' = A x + B u`, the paper's
//! multi-rotor (eqs. 1-3, Table 1), the near-collision scenario and a synthetic pilot.
pub mod error;
pub mod linear;
pub mod log;
pub mod multirotor;
pub mod pilot;
pub mod scenario;

pub use error::{DynamicsError, Result};
pub use linear::{BoxRegion, InputBounds, LinearSystem};
pub use log::{Fixture, LOG_HEADER, LOG_STEPS, LogRow, parse_log, write_log};
pub use multirotor::Multirotor;
pub use pilot::{NoiseLevel, Pilot, PilotConfig, Trial, TrialParams, Uniform};
pub use scenario::{Scenario, SystemSpec, paper_initial_mixture, step_of};
