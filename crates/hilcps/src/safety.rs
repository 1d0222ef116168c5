//! What online predictions are worth as alarms: held-out trials replayed through a
//! predictor step by step (`hilcps watch`'s loop), the risk it reports at each step,
//! and over a threshold sweep the alarms' lead time before each true entry into the
//! danger zone and the false alarms on trials that never enter.
//!
//! Two kinds of predictor: a human model through [`reach_predict::OnlinePredictor`]
//! (the risk is the maximum collision probability over the horizon), and the
//! conventional reachable set, the convex hull of uniform-input Monte-Carlo samples
//! ("alarm when the hull meets the danger zone", a risk of 0 or 1). A trial's replay
//! stops at its entry: an alarm counts only if it came before.

use crate::calibration::{HeldOutTrial, Start};
use anyhow::{Context, Result, bail};
use gmm_core::BoxRegion;
use hilcps_dynamics::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use reach_predict::analysis::convex_hull;
use reach_predict::{
    HumanModel, InputLaw, MonteCarloParams, Observation, OnlineParams, OnlinePredictor, StateEstimate,
};

/// One trial's replay.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRisk {
    /// The trial's id.
    pub id: usize,
    /// The step and time of its first logged state inside the danger zone, if any.
    pub entry: Option<(usize, f64)>,
    /// The risk the predictor reported at each step `0..` up to the entry (exclusive)
    /// or the trial's end.
    pub risk: Vec<f64>,
}

/// The alarms at one threshold.
///
/// Per trial: an entering trial is *caught* when the alarm is on at its last step
/// before the entry, and its *lead* is the entry time minus the start of that
/// uninterrupted alarm (how long the safety layer had); a trial that never enters is
/// *alarmed* if any step alarms. Per step (the decision a safety layer makes each
/// step): a step is *positive* when the trial enters within the horizon from it; the
/// alarm's true- and false-positive rates over all steps are the ROC's axes.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmStats {
    /// The threshold: an alarm is a risk above it.
    pub threshold: f64,
    /// Trials that enter the danger zone.
    pub entering: usize,
    /// Those with the alarm on when they enter.
    pub caught: usize,
    /// Each caught trial's lead time, s.
    pub lead_times: Vec<f64>,
    /// Trials that never enter.
    pub quiet: usize,
    /// Those with an alarm at some step.
    pub quiet_alarmed: usize,
    /// Positive steps.
    pub positive_steps: usize,
    /// Alarmed positive steps.
    pub true_alarms: usize,
    /// Negative steps.
    pub negative_steps: usize,
    /// Alarmed negative steps.
    pub false_alarms: usize,
}

impl AlarmStats {
    /// The share of entering trials caught.
    pub fn catch_rate(&self) -> f64 {
        self.caught as f64 / self.entering.max(1) as f64
    }

    /// The share of positive steps alarmed.
    pub fn true_positive_rate(&self) -> f64 {
        self.true_alarms as f64 / self.positive_steps.max(1) as f64
    }

    /// The share of negative steps alarmed.
    pub fn false_positive_rate(&self) -> f64 {
        self.false_alarms as f64 / self.negative_steps.max(1) as f64
    }

    /// The median lead time (`None` without a caught trial).
    pub fn median_lead(&self) -> Option<f64> {
        let mut l = self.lead_times.clone();
        l.sort_by(f64::total_cmp);
        (!l.is_empty())
            .then(|| if l.len() % 2 == 1 { l[l.len() / 2] } else { 0.5 * (l[l.len() / 2 - 1] + l[l.len() / 2]) })
    }
}

/// The alarms of `risks` at `threshold`, steps `dt` apart, a horizon of `horizon` s.
pub fn alarms(risks: &[TrialRisk], threshold: f64, dt: f64, horizon: f64) -> AlarmStats {
    let mut s = AlarmStats {
        threshold,
        entering: 0,
        caught: 0,
        lead_times: Vec::new(),
        quiet: 0,
        quiet_alarmed: 0,
        positive_steps: 0,
        true_alarms: 0,
        negative_steps: 0,
        false_alarms: 0,
    };
    for r in risks {
        for (k, &p) in r.risk.iter().enumerate() {
            let positive = r.entry.is_some_and(|(_, te)| te - k as f64 * dt <= horizon + 1e-9);
            let alarm = p > threshold;
            if positive {
                s.positive_steps += 1;
                s.true_alarms += usize::from(alarm);
            } else {
                s.negative_steps += 1;
                s.false_alarms += usize::from(alarm);
            }
        }
        match r.entry {
            Some((_, t_entry)) => {
                s.entering += 1;
                if r.risk.last().is_some_and(|&p| p > threshold) {
                    s.caught += 1;
                    let run = r.risk.iter().rev().take_while(|&&p| p > threshold).count();
                    let first = r.risk.len() - run;
                    s.lead_times.push(t_entry - first as f64 * dt);
                }
            }
            None => {
                s.quiet += 1;
                s.quiet_alarmed += usize::from(r.risk.iter().any(|&p| p > threshold));
            }
        }
    }
    s
}

/// The danger zone of a scenario, over its position dimensions.
fn zone(scenario: &Scenario) -> Result<&BoxRegion> {
    scenario.danger_zone.as_ref().context("the scenario has no danger zone")
}

/// The first step whose logged state lies in the danger zone.
fn entry(trial: &HeldOutTrial, zone: &BoxRegion, dt: f64) -> Option<(usize, f64)> {
    trial.states.iter().position(|x| zone.contains(x)).map(|k| (k, k as f64 * dt))
}

/// Replays every trial through the online predictor with `human`: at each step a state
/// estimate as `start` says and the input applied over the previous step; the risk is
/// the maximum collision probability over the scenario's horizon.
pub fn replay_model(
    human: &HumanModel,
    scenario: &Scenario,
    trials: &[HeldOutTrial],
    start: &Start,
    seed: u64,
) -> Result<Vec<TrialRisk>> {
    let zone = zone(scenario)?;
    let (sys, params) = reach_predict::scenario::setup(scenario)?;
    let params = OnlineParams { predict: params.params().clone(), ahead: vec![], threshold: 1.0 }.check()?;
    let online = OnlinePredictor::new(&sys, human, &params)?;
    let grid = scenario.time_grid();
    // Trials in parallel, each with its own predictor and seed: the same results for
    // any thread count.
    trials
        .par_iter()
        .enumerate()
        .map_init(
            || online.clone(),
            |online, (j, trial)| {
                let entry = entry(trial, zone, grid.dt);
                let end = entry.map_or(trial.states.len(), |(k, _)| k);
                let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((j as u64) << 32));
                online.reset();
                let mut risk = Vec::with_capacity(end);
                for k in 0..end {
                    let state = start.mixture(&start.draw_estimate(&trial.states[k], &mut rng))?;
                    let input = (k > 0).then(|| trial.inputs[k - 1].as_slice());
                    let obs = Observation { t: grid.time(k), state: StateEstimate::Mixture(&state), input };
                    let a = online.update(&obs).with_context(|| format!("trial {} at step {k}", trial.id))?;
                    risk.push(a.max_collision.unwrap_or(0.0));
                }
                Ok(TrialRisk { id: trial.id, entry, risk })
            },
        )
        .collect()
}

/// Replays every trial through the conventional reachable set: at each step `samples`
/// uniform-input Monte-Carlo trajectories from the state estimate over the horizon; the
/// risk is 1 when the convex hull of their positions meets the danger zone at some
/// step, else 0.
pub fn replay_hull(
    scenario: &Scenario,
    trials: &[HeldOutTrial],
    start: &Start,
    samples: usize,
    seed: u64,
) -> Result<Vec<TrialRisk>> {
    let zone = zone(scenario)?;
    let bounds = scenario.input_bounds.clone().context("the scenario has no input bounds for the uniform inputs")?;
    let sys = scenario.linear_system()?;
    let grid = scenario.time_grid();
    let dims = scenario.position_dims;
    if zone.dims() != dims {
        bail!("the hull is drawn over the positions {dims:?}, the danger zone is over {:?}", zone.dims());
    }
    let law = InputLaw::Uniform(bounds);
    trials
        .par_iter()
        .enumerate()
        .map(|(j, trial)| {
            let entry = entry(trial, zone, grid.dt);
            let end = entry.map_or(trial.states.len(), |(k, _)| k);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((j as u64) << 32));
            let mut risk = Vec::with_capacity(end);
            for k in 0..end {
                let initial = start.mixture(&start.draw_estimate(&trial.states[k], &mut rng))?;
                let mc = MonteCarloParams {
                    grid: hilcps_dynamics::TimeGrid { start_time: grid.time(k), ..grid },
                    samples,
                    seed: seed ^ ((j as u64) << 32) ^ k as u64,
                    record: (1..=grid.steps).collect(),
                    clip: None,
                }
                .check()?;
                let out = reach_predict::simulate(&sys, &initial, &law, &mc, &|_| {})?;
                let n = sys.state_dim();
                let meets = out.states.iter().any(|states| {
                    let pos = reach_predict::analysis::positions(states, n, dims);
                    hull_meets_box(&pos, zone)
                });
                risk.push(if meets { 1.0 } else { 0.0 });
            }
            Ok(TrialRisk { id: trial.id, entry, risk })
        })
        .collect()
}

/// Whether the convex hull of `points` meets the 2-D box `zone` (over its first two
/// dimensions' bounds): a point inside, a box corner inside the hull, or crossing edges.
pub fn hull_meets_box(points: &[[f64; 2]], zone: &BoxRegion) -> bool {
    let (lo, hi) = (zone.lower(), zone.upper());
    let inside = |p: &[f64; 2]| p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1];
    if points.iter().any(inside) {
        return true;
    }
    // Bounding boxes apart: no hull can meet it.
    let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for d in 0..2 {
            min[d] = min[d].min(p[d]);
            max[d] = max[d].max(p[d]);
        }
    }
    if max[0] < lo[0] || min[0] > hi[0] || max[1] < lo[1] || min[1] > hi[1] {
        return false;
    }
    let hull = convex_hull(points);
    if hull.len() < 3 {
        // A segment or a point: the corners cannot lie inside; check crossings below.
        if hull.len() < 2 {
            return false;
        }
    }
    let corners = [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]];
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    if hull.len() >= 3 {
        let orientation = cross(hull[0], hull[1], hull[2]).signum();
        let in_hull =
            |c: [f64; 2]| (0..hull.len()).all(|i| cross(hull[i], hull[(i + 1) % hull.len()], c) * orientation >= 0.0);
        if corners.iter().any(|&c| in_hull(c)) {
            return true;
        }
    }
    let segments_cross = |p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]| {
        let (d1, d2) = (cross(q1, q2, p1), cross(q1, q2, p2));
        let (d3, d4) = (cross(p1, p2, q1), cross(p1, p2, q2));
        d1 * d2 <= 0.0 && d3 * d4 <= 0.0
    };
    (0..hull.len()).any(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        (0..4).any(|e| segments_cross(a, b, corners[e], corners[(e + 1) % 4]))
    })
}

/// The thresholds of the sweep.
pub const THRESHOLDS: [f64; 12] = [1e-6, 1e-4, 1e-3, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8];

/// Checks that a replay has both kinds of trial, so that its rates mean something.
pub fn check_mix(risks: &[TrialRisk]) -> Result<()> {
    let entering = risks.iter().filter(|r| r.entry.is_some()).count();
    if entering == 0 || entering == risks.len() {
        bail!("{entering} of {} trials enter the danger zone: the alarm rates need both kinds", risks.len());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> BoxRegion {
        BoxRegion::new(vec![0, 1], vec![0.0, 0.0], vec![1.0, 1.0]).unwrap()
    }

    #[test]
    fn a_hull_meets_the_box_by_a_point_a_corner_or_an_edge() {
        let z = unit_box();
        assert!(hull_meets_box(&[[0.5, 0.5], [3.0, 3.0]], &z), "a point inside");
        // A big triangle around the box: no point inside, every corner inside the hull.
        assert!(hull_meets_box(&[[-5.0, -5.0], [10.0, -5.0], [-5.0, 10.0]], &z));
        // A thin band crossing the box: edges cross, no point or corner inside.
        assert!(hull_meets_box(&[[-1.0, 0.4], [2.0, 0.4], [2.0, 0.6], [-1.0, 0.6]], &z));
        // Beside it.
        assert!(!hull_meets_box(&[[2.0, 2.0], [3.0, 2.0], [2.0, 3.0]], &z));
        // A triangle whose bounding box overlaps the box but which misses it.
        assert!(!hull_meets_box(&[[1.2, -1.0], [3.0, -1.0], [3.0, 3.0]], &z));
    }

    #[test]
    fn alarms_count_catches_leads_and_false_alarms() {
        let risks = vec![
            // Enters at 0.16 s (step 4): alarm on from step 2, caught, lead 0.08 s.
            TrialRisk { id: 0, entry: Some((4, 0.16)), risk: vec![0.3, 0.0, 0.6, 0.9] },
            // Enters at 0.12 s with the alarm off: missed.
            TrialRisk { id: 1, entry: Some((3, 0.12)), risk: vec![0.0, 0.2, 0.1] },
            TrialRisk { id: 2, entry: None, risk: vec![0.0, 0.3, 0.0] },
            TrialRisk { id: 3, entry: None, risk: vec![0.0; 5] },
        ];
        let s = alarms(&risks, 0.15, 0.04, 4.0);
        assert_eq!((s.entering, s.caught, s.quiet, s.quiet_alarmed), (2, 1, 2, 1));
        assert!((s.lead_times[0] - 0.08).abs() < 1e-12);
        assert_eq!(s.catch_rate(), 0.5);
        assert_eq!((s.positive_steps, s.true_alarms, s.negative_steps, s.false_alarms), (7, 4, 8, 1));
        assert_eq!(s.false_positive_rate(), 1.0 / 8.0);
        // A short horizon: only the steps within 0.05 s of an entry are positive.
        let short = alarms(&risks, 0.15, 0.04, 0.05);
        assert_eq!((short.positive_steps, short.true_alarms), (2, 1));
        let strict = alarms(&risks, 0.5, 0.04, 4.0);
        assert_eq!((strict.caught, strict.quiet_alarmed), (1, 0));
        assert!((strict.median_lead().unwrap() - 0.08).abs() < 1e-12);
    }
}
