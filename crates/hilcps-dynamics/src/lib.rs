//! # hilcps-dynamics
//!
//! The physical side of hilcps: discrete linear systems `x' = A x + B u`, the paper's
//! multi-rotor (eqs. 1-3, Table 1), the near-collision scenario and a synthetic pilot.
//! Work in progress: the dynamics issue fills this crate.
