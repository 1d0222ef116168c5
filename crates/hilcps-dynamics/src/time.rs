//! The time grid of a prediction or a simulation: one formula for the time of a step.

use crate::error::{DynamicsError, Result};

/// Steps `k = 0..=steps` at times `start_time + k dt` (seconds since the pop-up
/// obstacle appeared). Every time is computed from `k`, never accumulated, so step 100
/// is exactly `start_time + 100 dt` however long the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    /// The time of step 0, s.
    pub start_time: f64,
    /// The step, s (> 0).
    pub dt: f64,
    /// The number of steps `K` after step 0.
    pub steps: usize,
}

impl TimeGrid {
    /// A grid, checked: `dt` positive and finite, `start_time` finite (errors name the
    /// field).
    pub fn new(start_time: f64, dt: f64, steps: usize) -> Result<Self> {
        let grid = TimeGrid { start_time, dt, steps };
        grid.check()?;
        Ok(grid)
    }

    /// Checks a hand-built grid.
    pub fn check(&self) -> Result<()> {
        if !(self.dt > 0.0) || !self.dt.is_finite() {
            return Err(DynamicsError::InvalidValue {
                field: "dt".into(),
                reason: format!("must be positive and finite, found {}", self.dt),
            });
        }
        if !self.start_time.is_finite() {
            return Err(DynamicsError::NonFinite { field: "start_time".into(), index: "the value".into() });
        }
        Ok(())
    }

    /// The time of step `k`: `start_time + k dt`.
    pub fn time(&self, k: usize) -> f64 {
        self.start_time + k as f64 * self.dt
    }

    /// The step of a time `t` after `start_time` ([`step_of`]).
    pub fn step_of(&self, t: f64) -> usize {
        step_of(t, self.dt)
    }

    /// The step nearest to the absolute time `t` (s since the obstacle appeared), if it
    /// lies on the grid (within `1e-6 dt`) and within `0..=steps`.
    pub fn step_at(&self, t: f64) -> Option<usize> {
        let r = (t - self.start_time) / self.dt;
        let k = r.round();
        ((r - k).abs() <= 1e-6 && k >= 0.0 && k <= self.steps as f64).then_some(k as usize)
    }
}

/// The step of a time `t` after the start: `round(t / dt)`, ties up.
///
/// `t / dt` is snapped to the nearest half-integer when within `1e-9` (relative) of it,
/// so that `1.5 / 0.04`, which is `37.49999999999999` in floating point, counts as the
/// tie 37.5 and gives 38. Negative or NaN times give step 0.
pub fn step_of(t: f64, dt: f64) -> usize {
    let r = t / dt;
    if !(r > 0.0) {
        return 0;
    }
    let twice = 2.0 * r;
    let nearest_half = twice.round();
    let snapped = if (twice - nearest_half).abs() <= 1e-9 * twice.max(1.0) { nearest_half / 2.0 } else { r };
    (snapped + 0.5).floor() as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_computed_and_steps_found_on_the_grid() {
        let g = TimeGrid::new(1.0, 0.04, 100).unwrap();
        assert_eq!(g.time(100), 1.0 + 100.0 * 0.04);
        assert_eq!(g.step_at(1.52), Some(13));
        assert_eq!(g.step_at(1.53), None, "off the grid");
        assert_eq!(g.step_at(0.96), None, "before the start");
        assert_eq!(g.step_at(g.time(101)), None, "beyond the horizon");
        assert_eq!(g.step_of(1.5), 38);
        assert!(matches!(TimeGrid::new(0.0, 0.0, 1), Err(DynamicsError::InvalidValue { .. })));
        assert!(matches!(TimeGrid::new(f64::NAN, 0.1, 1), Err(DynamicsError::NonFinite { .. })));
    }
}
