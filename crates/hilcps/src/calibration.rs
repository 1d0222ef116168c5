//! Calibration on held-out trials: predict from each trial's logged start and ask how
//! often its true position lies inside each predicted highest-density region.
//!
//! For a trial and a report time, the prediction's position marginal `f` gives the
//! truth's HDR level `P_f(f(X) >= f(truth))` (estimated from draws of `f`): the truth
//! lies inside the `a`-HDR exactly when that level is at most `a`. A calibrated
//! prediction has levels uniform on `(0, 1)`, so that the `a`-HDR holds a fraction `a`
//! of the truths ([`Calibration::coverage`]; the reliability diagram plots it against
//! `a`). Beside coverage: the mean log score `ln f(truth)` (higher is better; it
//! rewards sharpness and calibration together) and the sharpness, the 90 % HDR's area
//! (`E_f[1{f(X) >= f_90} / f(X)]`, from the same draws; smaller is sharper).

use anyhow::{Context, Result};
use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::{LogRow, Scenario};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reach_predict::HumanModel;

/// The HDR levels reported.
pub const LEVELS: [f64; 4] = [0.5, 0.9, 0.95, 0.99];

/// Where each prediction starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// The paper's eq. 19-20 mixture around the trial's logged start state.
    Paper,
    /// The logged start state, known to these standard deviations (one per state).
    Known(Vec<f64>),
}

impl Start {
    /// A start known to a few centimetres: `[px, py, theta, vx, vy, omega]` to
    /// `[0.03, 0.03, 0.005, 0.03, 0.03, 0.005]` (the multi-rotor's state).
    pub fn tight() -> Self {
        Start::Known(vec![0.03, 0.03, 0.005, 0.03, 0.03, 0.005])
    }

    /// A name for reports.
    pub fn label(&self) -> &'static str {
        match self {
            Start::Paper => "eq. 19-20 around the logged start",
            Start::Known(_) => "start estimated to ~3 cm",
        }
    }

    /// A short name for figure keys.
    pub fn short(&self) -> &'static str {
        match self {
            Start::Paper => "eq. 19-20 start",
            Start::Known(_) => "known start",
        }
    }

    /// An honest estimate of the logged state `x`: with [`Start::Known`] the state plus
    /// an error drawn from the standard deviations (as a sensor's would be); the logged
    /// state itself for [`Start::Paper`].
    pub fn draw_estimate(&self, x: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
        match self {
            Start::Known(sd) => {
                x.iter().zip(sd).map(|(v, s)| v + s * Distribution::<f64>::sample(&StandardNormal, rng)).collect()
            }
            Start::Paper => x.to_vec(),
        }
    }

    /// The initial mixture around `x0`.
    pub fn mixture(&self, x0: &[f64]) -> Result<Mixture> {
        match self {
            Start::Paper => {
                let x: [f64; 6] = x0.try_into().context("the eq. 19-20 start needs the multi-rotor's 6 states")?;
                Ok(hilcps_dynamics::paper_initial_mixture(&x))
            }
            Start::Known(sd) => {
                let n = x0.len();
                if sd.len() != n {
                    anyhow::bail!("{} start standard deviations for {n} states", sd.len());
                }
                let mut cov = vec![0.0; n * n];
                for i in 0..n {
                    cov[i * n + i] = sd[i] * sd[i];
                }
                Ok(Mixture::single(Gaussian::new(x0.to_vec(), cov)?))
            }
        }
    }
}

/// One held-out trial: its states and inputs, row `k` at step `k` from its start.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOutTrial {
    /// The trial's id.
    pub id: usize,
    /// `x_0, x_1, ..`.
    pub states: Vec<Vec<f64>>,
    /// `u_0, u_1, ..` (`u_k` applied after `x_k`).
    pub inputs: Vec<Vec<f64>>,
}

/// The trials of a log, in order.
pub fn trials_of(rows: &[LogRow]) -> Vec<HeldOutTrial> {
    let mut out: Vec<HeldOutTrial> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some(t) if t.id == r.trial => {
                t.states.push(r.state.to_vec());
                t.inputs.push(r.input.to_vec());
            }
            _ => out.push(HeldOutTrial { id: r.trial, states: vec![r.state.to_vec()], inputs: vec![r.input.to_vec()] }),
        }
    }
    out
}

/// What one prediction says about one trial at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The truth's HDR level (the smallest `a` whose region holds it).
    pub level: f64,
    /// `ln f(truth)`.
    pub log_score: f64,
    /// The 90 % HDR's area.
    pub hdr90_area: f64,
}

/// Every trial's verdicts at each report time, for one model and start.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The report times, s after the start.
    pub times: Vec<f64>,
    /// Start estimates per trial ([`BatchPlan::estimates`]; 1 for [`Start::Paper`]).
    pub estimates: usize,
    /// `verdicts[time][trial * estimates + e]`: estimate `e` of each trial in turn.
    pub verdicts: Vec<Vec<Verdict>>,
}

impl Calibration {
    /// The fraction of truths inside the `a`-HDR at time index `ti` (all times pooled
    /// with `None`).
    pub fn coverage(&self, ti: Option<usize>, a: f64) -> f64 {
        let pick: Vec<&Verdict> = match ti {
            Some(i) => self.verdicts[i].iter().collect(),
            None => self.verdicts.iter().flatten().collect(),
        };
        pick.iter().filter(|v| v.level <= a).count() as f64 / pick.len().max(1) as f64
    }

    /// The mean of `f` over the verdicts at `ti` (all with `None`).
    pub fn mean(&self, ti: Option<usize>, f: impl Fn(&Verdict) -> f64) -> f64 {
        let pick: Vec<&Verdict> = match ti {
            Some(i) => self.verdicts[i].iter().collect(),
            None => self.verdicts.iter().flatten().collect(),
        };
        pick.iter().map(|v| f(v)).sum::<f64>() / pick.len().max(1) as f64
    }

    /// The standard error over trials of the pooled [`Calibration::coverage`] at level
    /// `a`: a trial's report times and start estimates are one correlated unit, so it
    /// is the spread of the per-trial coverages. `NaN` below two trials.
    pub fn coverage_standard_error(&self, a: f64) -> f64 {
        let k = self.estimates.max(1);
        let trials = self.verdicts.first().map_or(0, Vec::len) / k;
        if trials < 2 {
            return f64::NAN;
        }
        let per_trial: Vec<f64> = (0..trials)
            .map(|j| {
                let inside =
                    self.verdicts.iter().flat_map(|row| &row[j * k..(j + 1) * k]).filter(|v| v.level <= a).count();
                inside as f64 / (self.verdicts.len() * k) as f64
            })
            .collect();
        let mean = per_trial.iter().sum::<f64>() / trials as f64;
        let var = per_trial.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
        (var / trials as f64).sqrt()
    }
}

/// The verdict on `truth` of the 2-D density `f`, from `draws` draws (`seed`).
pub fn verdict(f: &Mixture, truth: &[f64; 2], draws: usize, seed: u64) -> Result<Verdict> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = f.sample_n(&mut rng, draws);
    let mut logs = f.log_pdf_many(&points)?;
    let log_score = f.log_pdf(truth)?;
    let above = logs.iter().filter(|&&l| l >= log_score).count();
    logs.sort_by(f64::total_cmp);
    // The 90 % threshold: a fraction 0.9 of the draws lies at or above it.
    let idx = ((0.1 * draws as f64).floor() as usize).min(draws - 1);
    let hdr90_area = logs[idx..].iter().map(|l| (-l).exp()).sum::<f64>() / draws as f64;
    Ok(Verdict { level: above as f64 / draws as f64, log_score, hdr90_area })
}

/// Start estimates a trial in the held-out reports of the fixture's 60 trials (the
/// demo's and `cargo xtask validate`'s): with one, two draws of the estimates moved
/// the latent model's pooled 50 % coverage by 7 points (0.46 and 0.53).
pub const HELDOUT_ESTIMATES: usize = 8;

/// What [`evaluate`] predicts and how it judges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchPlan<'a> {
    /// The report times, s after the start.
    pub times: &'a [f64],
    /// Draws for each verdict.
    pub draws: usize,
    /// The seed of the draws and of the start estimates.
    pub seed: u64,
    /// With [`Start::Known`], how many start estimates each trial is predicted from
    /// (each its own prediction and verdicts; at least 1). The estimate's error moves a
    /// trial's verdicts as much as the trial does at short horizons, so one estimate a
    /// trial makes a coverage of 60 trials depend on the draws by several points;
    /// several estimates average that out. [`Start::Paper`] has one start.
    pub estimates: usize,
}

/// Predicts every trial from its logged start (`start`) with `human` on `scenario`,
/// and judges the prediction at each of `plan`'s times (s after the start). With
/// [`Start::Known`] each prediction starts from an honest estimate of the logged state
/// ([`Start::draw_estimate`], seeded by the plan's seed and the trial's index),
/// `plan.estimates` of them a trial.
pub fn evaluate(
    human: &HumanModel,
    scenario: &Scenario,
    trials: &[HeldOutTrial],
    start: &Start,
    plan: &BatchPlan<'_>,
) -> Result<Calibration> {
    let BatchPlan { times, draws, seed, estimates } = *plan;
    let estimates = if matches!(start, Start::Paper) { 1 } else { estimates.max(1) };
    let steps: Vec<usize> = times.iter().map(|&t| scenario.step_of(t)).collect();
    let dims = scenario.position_dims;
    let mut verdicts = vec![Vec::with_capacity(trials.len() * estimates); times.len()];
    for (j, trial) in trials.iter().enumerate() {
        // The start estimate is honest, as in `evaluate_online`: a predictor told its
        // start to a few centimetres is centred on an estimate that is off by as much.
        // Centred on the logged state itself, the prediction would carry the start's
        // spread while the truth never does (0.65 / 0.95 at 50 / 90 % at 1.5 s on 600
        // fresh pilot trials, against 0.56 / 0.94 with an exact start).
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed ^ ((j as u64) << 32));
        for e in 0..estimates {
            let estimate = start.draw_estimate(&trial.states[0], &mut rng);
            let mut scn = scenario.clone();
            scn.initial = start.mixture(&estimate)?;
            scn.start_state = Some(estimate);
            scn.horizon = scn.horizon.max(times.iter().copied().fold(0.0, f64::max));
            let pred = reach_predict::scenario::predictor(&scn, human)?.predict()?;
            for (ti, &k) in steps.iter().enumerate() {
                let truth =
                    trial.states.get(k).with_context(|| format!("trial {} is shorter than step {k}", trial.id))?;
                let pos = pred[k].mixture.marginal(&dims)?;
                let seed = seed ^ ((j as u64) << 20) ^ k as u64 ^ ((e as u64) << 44);
                verdicts[ti].push(verdict(&pos, &[truth[dims[0]], truth[dims[1]]], draws, seed)?);
            }
        }
    }
    let times = times.iter().map(|&t| scenario.time_of(scenario.step_of(t))).collect();
    Ok(Calibration { times, estimates, verdicts })
}

/// Look-ahead predictions issued mid-trial by the online predictor: `verdicts[issue][ahead][trial]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LookAhead {
    /// The times the predictions are issued at (on the step grid), s.
    pub issue_times: Vec<f64>,
    /// How far ahead each looks (on the step grid), s.
    pub aheads: Vec<f64>,
    /// The verdicts.
    pub verdicts: Vec<Vec<Vec<Verdict>>>,
}

impl LookAhead {
    /// The verdicts at issue time `issue` and look-ahead `ahead` (`None`: all pooled).
    fn pick(&self, issue: Option<usize>, ahead: Option<usize>) -> Vec<&Verdict> {
        let issues: Vec<usize> = issue.map_or_else(|| (0..self.issue_times.len()).collect(), |i| vec![i]);
        let aheads: Vec<usize> = ahead.map_or_else(|| (0..self.aheads.len()).collect(), |a| vec![a]);
        issues.iter().flat_map(|&i| aheads.iter().flat_map(move |&a| self.verdicts[i][a].iter())).collect()
    }

    /// The fraction of truths inside the `a`-HDR.
    pub fn coverage(&self, issue: Option<usize>, ahead: Option<usize>, a: f64) -> f64 {
        let pick = self.pick(issue, ahead);
        pick.iter().filter(|v| v.level <= a).count() as f64 / pick.len().max(1) as f64
    }

    /// The mean of `f` over the verdicts.
    pub fn mean(&self, issue: Option<usize>, ahead: Option<usize>, f: impl Fn(&Verdict) -> f64) -> f64 {
        let pick = self.pick(issue, ahead);
        pick.iter().map(|v| f(v)).sum::<f64>() / pick.len().max(1) as f64
    }
}

/// What [`evaluate_online`] issues and how it judges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookAheadPlan<'a> {
    /// When the predictions are issued, s after the start (rounded to the step grid).
    pub issue_times: &'a [f64],
    /// How far ahead each looks, s (rounded to the step grid).
    pub aheads: &'a [f64],
    /// Draws for each verdict.
    pub draws: usize,
    /// The draws' seed.
    pub seed: u64,
}

/// Runs the online predictor along every trial (`hilcps watch`'s loop): at each step
/// a state estimate as `start` says, and the input applied over the previous step; at
/// each issue time the predictions ahead are judged against the trial's true position
/// then. With [`Start::Known`] the estimate is honest: its mean is the logged state
/// plus an error drawn from its own covariance (seeded), as a sensor's would be, so
/// that the estimate's spread is neither missing nor free ([`evaluate`] starts the same
/// way).
pub fn evaluate_online(
    human: &HumanModel,
    scenario: &Scenario,
    trials: &[HeldOutTrial],
    start: &Start,
    plan: &LookAheadPlan<'_>,
) -> Result<LookAhead> {
    let LookAheadPlan { issue_times, aheads, draws, seed } = *plan;
    let grid = scenario.time_grid();
    let issue_steps: Vec<usize> = issue_times.iter().map(|&t| grid.step_of(t)).collect();
    let ahead_steps: Vec<usize> = aheads.iter().map(|&a| grid.step_of(a)).collect();
    let sys = scenario.linear_system()?;
    let predict = reach_predict::PredictParams {
        grid: hilcps_dynamics::TimeGrid { steps: ahead_steps.iter().copied().max().unwrap_or(1), ..grid },
        max_components: scenario.max_components,
        danger_zone: None,
        reduction: scenario.reduction,
    };
    let params = reach_predict::OnlineParams {
        predict,
        ahead: ahead_steps.iter().map(|&k| k as f64 * grid.dt).collect(),
        threshold: 1.0,
    }
    .check()?;
    let mut online = reach_predict::OnlinePredictor::new(&sys, human, &params)?;
    let dims = scenario.position_dims;
    let last = issue_steps.iter().copied().max().unwrap_or(0);
    let mut verdicts = vec![vec![Vec::with_capacity(trials.len()); aheads.len()]; issue_times.len()];
    for (j, trial) in trials.iter().enumerate() {
        online.reset();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed ^ ((j as u64) << 32));
        for k in 0..=last {
            let logged = trial.states.get(k).with_context(|| format!("trial {} ends before step {k}", trial.id))?;
            let state = start.mixture(&start.draw_estimate(logged, &mut rng))?;
            let input = (k > 0).then(|| trial.inputs[k - 1].as_slice());
            let obs = reach_predict::Observation {
                t: grid.time(k),
                state: reach_predict::StateEstimate::Mixture(&state),
                input,
            };
            let a = online.update(&obs).with_context(|| format!("trial {} at step {k}", trial.id))?;
            for (ii, _) in issue_steps.iter().enumerate().filter(|(_, s)| **s == k) {
                for (ai, &h) in ahead_steps.iter().enumerate() {
                    let truth = trial
                        .states
                        .get(k + h)
                        .with_context(|| format!("trial {} ends before step {}", trial.id, k + h))?;
                    let pos = a.ahead[ai].mixture()?.marginal(&dims)?;
                    let seed = seed ^ ((j as u64) << 20) ^ ((k as u64) << 8) ^ h as u64;
                    verdicts[ii][ai].push(verdict(&pos, &[truth[dims[0]], truth[dims[1]]], draws, seed)?);
                }
            }
        }
    }
    Ok(LookAhead {
        issue_times: issue_steps.iter().map(|&k| grid.time(k)).collect(),
        aheads: ahead_steps.iter().map(|&k| k as f64 * grid.dt).collect(),
        verdicts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For a standard 2-D Gaussian the truth's level is `1 - exp(-r^2 / 2)` and the 90 %
    /// HDR's area is `-2 pi ln(0.1)`.
    #[test]
    fn a_verdict_matches_the_closed_form() {
        let f = Mixture::single(Gaussian::new(vec![0.0, 0.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap());
        let v = verdict(&f, &[1.0, 1.0], 200_000, 3).unwrap();
        let want = 1.0 - (-1.0f64).exp();
        assert!((v.level - want).abs() < 0.005, "{} vs {want}", v.level);
        let area = -2.0 * std::f64::consts::PI * 0.1f64.ln();
        assert!((v.hdr90_area / area - 1.0).abs() < 0.02, "{} vs {area}", v.hdr90_area);
        assert!((v.log_score - (-1.0 - (2.0 * std::f64::consts::PI).ln())).abs() < 1e-12);
    }

    /// At the start the prediction is the start estimate's own Gaussian. Centred on the
    /// logged state, every truth would sit at its mode (level 0); an honest estimate puts
    /// the truth's level uniform on [0, 1] (for a 2-D Gaussian, `1 - exp(-r^2 / 2)` with
    /// `r^2` chi-squared), and the same seed gives the same verdicts.
    #[test]
    fn the_known_start_is_an_honest_estimate() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
        let model = crate::files::read_model(std::path::Path::new(path)).unwrap();
        let human = model.human(2).unwrap();
        let held = trials_of(&hilcps_dynamics::parse_log(crate::demo::HELDOUT_CSV).unwrap());
        let start = Start::Known(vec![0.3, 0.3, 0.005, 0.3, 0.3, 0.005]);
        let plan = BatchPlan { times: &[0.0], draws: 4000, seed: 7, estimates: 1 };
        let c = evaluate(&human, &Scenario::paper_default(), &held, &start, &plan).unwrap();
        let levels: Vec<f64> = c.verdicts[0].iter().map(|v| v.level).collect();
        let mean = levels.iter().sum::<f64>() / levels.len() as f64;
        // 60 uniform levels: mean 0.5 with standard error 0.037.
        assert!((mean - 0.5).abs() < 0.15, "mean level {mean} of {levels:?}");
        assert!(levels.iter().filter(|&&l| l > 0.5).count() >= 15, "{levels:?}");
        let again = evaluate(&human, &Scenario::paper_default(), &held, &start, &plan).unwrap();
        assert_eq!(c, again);
        // More estimates a trial: the first estimate's verdicts are the same, each
        // trial's come together, and there are as many more.
        let more =
            evaluate(&human, &Scenario::paper_default(), &held, &start, &BatchPlan { estimates: 3, ..plan }).unwrap();
        assert_eq!(more.estimates, 3);
        assert_eq!(more.verdicts[0].len(), 3 * held.len());
        assert_eq!(more.verdicts[0][3], c.verdicts[0][1]);
    }
}
