//! The paper's constants (eqs. 19-20, Table 1) and the default scenario.

use super::{Scenario, SystemSpec};
use crate::linear::{BoxRegion, InputBounds};
use crate::multirotor::{Multirotor, PAPER_DT};
use gmm_core::{Gaussian, Mixture};

/// Diagonal of each covariance of the paper's initial uncertainty (eq. 20):
/// `diag[1.5, 1.5, 0.05, 1, 2, 0.05]`.
pub const PAPER_INITIAL_COVARIANCE_DIAG: [f64; 6] = [1.5, 1.5, 0.05, 1.0, 2.0, 0.05];
/// Offsets of the three components of the paper's initial uncertainty (eq. 20), added to `x0`.
pub const PAPER_INITIAL_OFFSETS: [[f64; 6]; 3] =
    [[0.0; 6], [1.0, 1.0, 0.1, 1.0, 1.0, 0.05], [-1.0, 1.0, -0.1, -1.0, -1.0, -0.05]];
/// The default scenario's start state `x0 = [px, py, theta, vx, vy, omega]`: on the
/// centre line, 10 m up, level, descending at 2 m/s.
pub const PAPER_START_STATE: [f64; 6] = [0.0, 10.0, 0.0, 0.0, -2.0, 0.0];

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
            reduction: gmm_core::Method::Runnalls,
        }
    }
}
