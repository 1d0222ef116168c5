//! The paper's planar multi-rotor (eqs. 1-3, Table 1).
//!
//! State `x = [px, py, theta, vx, vy, omega]` (position in m, attitude in rad, velocities
//! in m/s and rad/s), input `u = [alpha, T]` (angular acceleration command and thrust).
//! The discrete matrices are exactly as printed in the paper:
//!
//! ```text
//!          | 0 0 0  1 0  0  |            | 0     0   |
//!          | 0 0 0  0 1  0  |            | 0     0   |
//! A = I6 + | 0 0 0  0 0  1  | dt,    B = | 0     0   | dt
//!          | 0 0 g  0 0  0  |            | 0     0   |
//!          | 0 0 0  0 k1 0  |            | 0     1/m |
//!          | 0 0 k2 0 0  k3 |            | 1/Ix  0   |
//! ```
//!
//! # Behaviour of the model as printed
//!
//! - **Attitude loop.** `(theta, omega)` evolve by `[[1, dt], [k2 dt, 1 + k3 dt]]`. With
//!   Table 1 (`k2 = -1`, `k3 = -30`, `dt = 0.04`) its eigenvalues are `-0.19867` (close
//!   to `1 + k3 dt = -0.2`) and `0.99867`. The first is negative, so the fast part of
//!   `omega` alternates sign every step; the second is a slow mode with a time constant
//!   of about 30 s.
//! - **Steady attitude.** At rest `omega = 0` and `k2 theta + alpha / Ix = 0`, so
//!   `theta = -alpha / (k2 Ix) = 100 alpha` rad. Because the slow mode takes ~30 s, over
//!   a few seconds `theta` behaves like the integral of `alpha / (-k3 Ix) = 3.33 alpha`
//!   rad/s; with `vx' = vx + g theta dt` and `px' = px + vx dt` the lateral channel is
//!   nearly a triple integrator with gain ~33 m/s^3 per unit `alpha`. A pilot on this
//!   model therefore uses small `alpha` (order 1e-3 to 1e-1), far inside the bound 0.5.
//! - **No gravity on `vy`.** `vy' = (1 + k1 dt) vy + T dt / m`: `T` is a net vertical
//!   force and `vy` decays with rate `-k1 = 0.1` 1/s. Holding a descent speed `v < 0`
//!   takes the constant thrust `T = -k1 m v` (`-0.05` for `v = -2` m/s); `T = 0` is a
//!   slow drift towards hover, not a fall.

use crate::error::{DynamicsError, Result};
use crate::linear::LinearSystem;
use serde::{Deserialize, Serialize};

/// Index of `px` (lateral position, m) in the state.
pub const PX: usize = 0;
/// Index of `py` (altitude, m, up positive).
pub const PY: usize = 1;
/// Index of `theta` (attitude, rad).
pub const THETA: usize = 2;
/// Index of `vx` (lateral velocity, m/s).
pub const VX: usize = 3;
/// Index of `vy` (vertical velocity, m/s; descent is negative).
pub const VY: usize = 4;
/// Index of `omega` (angular velocity, rad/s).
pub const OMEGA: usize = 5;
/// Index of `alpha` (angular acceleration command) in the input.
pub const ALPHA: usize = 0;
/// Index of `T` (thrust) in the input.
pub const THRUST: usize = 1;

/// The state names, in order (also the log's column names).
pub const STATE_NAMES: [&str; 6] = ["px", "py", "theta", "vx", "vy", "omega"];
/// The input names, in order.
pub const INPUT_NAMES: [&str; 2] = ["alpha", "thrust"];
/// The paper's discretisation step (Table 1), s.
pub const PAPER_DT: f64 = 0.04;

/// The multi-rotor's parameters (Table 1 of the paper by default).
///
/// In scenario JSON: `{"multirotor": {"g": 9.8, "mass": 0.25, "inertia": 0.01, "k1": -0.1,
/// "k2": -1.0, "k3": -30.0}}`; an omitted parameter takes its Table 1 value and an unknown
/// one is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Multirotor {
    /// Gravitational acceleration `g`, m/s^2 (9.8).
    pub g: f64,
    /// Mass `m`, kg (0.25).
    pub mass: f64,
    /// Moment of inertia `Ix`, kg m^2 (0.01).
    pub inertia: f64,
    /// Controller parameter `k1` (damping of `vy`), 1/s (-0.1).
    pub k1: f64,
    /// Controller parameter `k2` (attitude stiffness), 1/s^2 (-1).
    pub k2: f64,
    /// Controller parameter `k3` (attitude-rate damping), 1/s (-30).
    pub k3: f64,
}

impl Default for Multirotor {
    fn default() -> Self {
        Self::paper()
    }
}

impl Multirotor {
    /// Table 1: `g = 9.8`, `m = 0.25`, `Ix = 0.01`, `k1 = -0.1`, `k2 = -1`, `k3 = -30`.
    pub const fn paper() -> Self {
        Multirotor { g: 9.8, mass: 0.25, inertia: 0.01, k1: -0.1, k2: -1.0, k3: -30.0 }
    }

    /// Checks that every parameter is finite and `mass`, `inertia` are positive; errors
    /// name `field.<parameter>`.
    pub fn validate(&self, field: &str) -> Result<()> {
        let params = [
            ("g", self.g),
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
        ];
        for (name, v) in params {
            if !v.is_finite() {
                return Err(DynamicsError::NonFinite { field: format!("{field}.{name}"), index: "the value".into() });
            }
        }
        for (name, v) in [("mass", self.mass), ("inertia", self.inertia)] {
            if !(v > 0.0) {
                return Err(DynamicsError::InvalidValue {
                    field: format!("{field}.{name}"),
                    reason: format!("must be positive, found {v}"),
                });
            }
        }
        Ok(())
    }

    /// `A = I6 + F dt` and `B = G dt` as printed in eqs. 2-3, for step `dt` (s).
    pub fn linear_system(&self, dt: f64) -> Result<LinearSystem> {
        self.validate("multirotor")?;
        if !(dt > 0.0) || !dt.is_finite() {
            return Err(DynamicsError::InvalidValue {
                field: "dt".into(),
                reason: format!("must be positive, found {dt}"),
            });
        }
        let mut a = vec![0.0; 36];
        for i in 0..6 {
            a[i * 6 + i] = 1.0;
        }
        let mut set = |r: usize, c: usize, v: f64| a[r * 6 + c] += v * dt;
        set(PX, VX, 1.0);
        set(PY, VY, 1.0);
        set(THETA, OMEGA, 1.0);
        set(VX, THETA, self.g);
        set(VY, VY, self.k1);
        set(OMEGA, THETA, self.k2);
        set(OMEGA, OMEGA, self.k3);
        let mut b = vec![0.0; 12];
        b[VY * 2 + THRUST] = dt / self.mass;
        b[OMEGA * 2 + ALPHA] = dt / self.inertia;
        LinearSystem::new(6, 2, a, b)
    }

    /// The thrust that holds the vertical speed at `vy` (m/s): `T = -k1 m vy`.
    pub fn hold_thrust(&self, vy: f64) -> f64 {
        -self.k1 * self.mass * vy
    }

    /// The steady attitude for a constant `alpha`: `-alpha / (k2 Ix)` (100 `alpha` for Table 1).
    pub fn steady_attitude(&self, alpha: f64) -> f64 {
        -alpha / (self.k2 * self.inertia)
    }

    /// Gains `(kp, kd, ka)` of a lateral feedback `alpha = -(kp e + kd vx + ka theta)`
    /// (`e` the lateral offset from a reference) that puts three poles of the
    /// continuous-time lateral loop at `-p` and the fourth at `k3 + 3 p`.
    ///
    /// The loop `px' = vx, vx' = g theta, theta' = omega, omega' = k2 theta + k3 omega +
    /// alpha / Ix` with that feedback has the characteristic polynomial
    /// `s^4 - k3 s^3 + (ka / Ix - k2) s^2 + (g kd / Ix) s + g kp / Ix`; matching it to
    /// `(s + p)^3 (s + a)` with `a = -k3 - 3 p` gives the gains. Needs `0 < p < -k3 / 3`.
    pub fn lateral_gains(&self, p: f64) -> (f64, f64, f64) {
        let a = -self.k3 - 3.0 * p;
        let ka = self.inertia * (3.0 * p * a + 3.0 * p * p + self.k2);
        let kd = self.inertia * (3.0 * p * p * a + p * p * p) / self.g;
        let kp = self.inertia * p * p * p * a / self.g;
        (kp, kd, ka)
    }
}
