//! The online predictor: the batch prediction at the start, the latent state
//! conditioned on the history against importance-weighted Monte-Carlo of the same
//! history, and bad observations.

use gmm_core::{BoxRegion, Gaussian, Mixture};
use gmr::{InputProcess, LatentProcess, LatentProcessParts, ScaleClass};
use hilcps_dynamics::{LinearSystem, Scenario, TimeGrid};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use reach_predict::{
    HumanModel, Observation, OnlineParams, OnlinePredictor, PredictError, PredictParams, StateEstimate, scenario,
};

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{}/../../fixtures/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// The paper's scenario with the fixture's calibrated model (`model_m3_latent.json`).
fn calibrated_human() -> HumanModel {
    let v: serde_json::Value = serde_json::from_str(&fixture("model_m3_latent.json")).unwrap();
    let mixture = Mixture::from_json_str(&fixture("model_m3_latent.json")).unwrap();
    let process = InputProcess::from_json_value(&v["input_process"]).unwrap();
    HumanModel::new(&mixture, 0, 2).unwrap().with_process(process).unwrap()
}

fn paper_human() -> HumanModel {
    HumanModel::new(&Mixture::from_json_str(&fixture("model_m3.json")).unwrap(), 0, 2).unwrap()
}

fn online_for(scenario: &Scenario, human: &HumanModel, ahead: Vec<f64>) -> OnlinePredictor {
    let (sys, params) = scenario::setup(scenario).unwrap();
    let params = OnlineParams { predict: params.params().clone(), ahead, threshold: 0.05 }.check().unwrap();
    OnlinePredictor::new(&sys, human, &params).unwrap()
}

/// At the scenario's start with no history, an update is the batch prediction from the
/// same state, for both processes, bit for bit.
#[test]
fn the_first_update_is_the_batch_prediction() {
    for human in [paper_human(), calibrated_human()] {
        let mut scenario = Scenario::paper_default();
        let x0 = [0.5, 0.2, 0.01, 0.1, 0.9, 0.0];
        let cov: Vec<f64> = (0..36).map(|e| if e % 7 == 0 { 1e-3 } else { 0.0 }).collect();
        scenario.initial = Mixture::single(Gaussian::new(x0.to_vec(), cov.clone()).unwrap());
        let steps = scenario::predictor(&scenario, &human).unwrap().predict().unwrap();
        let mut online = online_for(&scenario, &human, vec![1.0, 4.0]);
        let a = online
            .update(&Observation {
                t: scenario.start_time,
                state: StateEstimate::Gaussian { mean: &x0, covariance: &cov },
                input: None,
            })
            .unwrap();
        assert_eq!(a.collision.len(), steps.len());
        for (p, s) in a.collision.iter().zip(&steps) {
            assert_eq!(Some(*p), s.collision_probability, "step {}", s.k);
        }
        for (ahead, k) in a.ahead.iter().zip([25, 100]) {
            assert_eq!(ahead.mixture().unwrap(), steps[k].mixture, "{}", human.process().kind());
            assert_eq!(ahead.t, steps[k].t);
        }
        let max = steps.iter().filter_map(|s| s.collision_probability).fold(0.0, f64::max);
        assert_eq!(a.max_collision, Some(max));
        let first = steps.iter().find(|s| s.collision_probability.unwrap() > 0.05).map(|s| s.t);
        assert_eq!(a.first_risk_t, first);
        assert_eq!(a.alarm, first.is_some());
    }
}

/// A scalar joint [t, u] model: `P(u | t)` is Gaussian with mean `0.5 + 0.3 (t - 1)`
/// and variance `0.11`.
fn scalar_human(process: LatentProcess) -> HumanModel {
    let joint = Mixture::single(Gaussian::new(vec![1.0, 0.5], vec![1.0, 0.3, 0.3, 0.2]).unwrap());
    HumanModel::new(&joint, 0, 1).unwrap().with_process(InputProcess::Latent(Box::new(process))).unwrap()
}

fn u_moments(t: f64) -> (f64, f64) {
    (0.5 + 0.3 * (t - 1.0), 0.11f64.sqrt())
}

/// One factor with a two-component prior and an AR(1) half of the remainder.
fn scalar_process() -> LatentProcess {
    LatentProcess::new(LatentProcessParts {
        knots: vec![0.0, 1.0],
        loadings: vec![1.0, 2.0],
        factors: 1,
        remainder_variance: vec![0.5, 0.5],
        ar_rate: vec![2.0],
        ar_share: vec![0.5],
        ar_slow_rate: vec![0.0],
        prior: Some(
            Mixture::new(
                vec![0.3, 0.7],
                vec![Gaussian::new(vec![-1.0], vec![0.2]).unwrap(), Gaussian::new(vec![1.0], vec![0.5]).unwrap()],
            )
            .unwrap(),
        ),
        scale_classes: vec![],
        condition_interval: 0.0,
    })
    .unwrap()
}

/// After observing inputs over the first `k` steps, the predicted state `h` steps on
/// matches Monte-Carlo of the same process conditioned on the same inputs (importance
/// weights: the likelihood of the observed inputs along each sampled latent path),
/// within 4.5 standard errors of the weighted estimates; and the unconditioned
/// prediction is far from it, so the conditioning is what the test sees.
#[test]
fn the_conditioned_prediction_matches_weighted_monte_carlo() {
    conditioned_prediction_matches(&[], 0.0);
}

/// The same with the trial scale's classes: the filter's class posterior (each class
/// observes `eps / sqrt(s)`) against Monte-Carlo that draws the class too.
#[test]
fn the_conditioned_prediction_with_scale_classes_matches_weighted_monte_carlo() {
    conditioned_prediction_matches(
        &[ScaleClass { weight: 0.4, scale: 0.5 }, ScaleClass { weight: 0.6, scale: 1.8 }],
        0.0,
    );
}

/// With a condition interval of 0.35 s the filter takes the inputs at 0 and 0.4 s of
/// the six seen, and the latest (0.5 s): Monte-Carlo weights by those three alone.
#[test]
fn the_prediction_conditioned_every_interval_matches_weighted_monte_carlo() {
    conditioned_prediction_matches(&[], 0.35);
    conditioned_prediction_matches(
        &[ScaleClass { weight: 0.4, scale: 0.5 }, ScaleClass { weight: 0.6, scale: 1.8 }],
        0.35,
    );
}

fn conditioned_prediction_matches(classes: &[ScaleClass], interval: f64) {
    let (dt, k, h) = (0.1, 6usize, 5usize);
    // x' = A x + B u: position and velocity driven by u.
    let sys = LinearSystem::new(2, 1, vec![1.0, dt, 0.0, 1.0], vec![0.5 * dt * dt, dt]).unwrap();
    let mut parts = scalar_process().parts().clone();
    parts.scale_classes = classes.to_vec();
    parts.condition_interval = interval;
    let human = scalar_human(LatentProcess::new(parts).unwrap());
    let grid = TimeGrid::new(0.0, dt, h).unwrap();
    let params = OnlineParams {
        predict: PredictParams { grid, max_components: 16, danger_zone: None, reduction: Default::default() },
        ahead: vec![h as f64 * dt],
        threshold: 0.5,
    }
    .check()
    .unwrap();
    let mut online = OnlinePredictor::new(&sys, &human, &params).unwrap();
    // An observed history: a late-rising operator (inputs above the mean).
    // With an interval, the rows left out are far below: the test sees it if any were used.
    let left_out = |j: usize| if interval > 0.0 && (1..=3).contains(&j) { -1.2 } else { 0.0 };
    let inputs: Vec<f64> =
        (0..k).map(|j| u_moments(j as f64 * dt).0 + 0.45 + 0.05 * (j as f64) + left_out(j)).collect();
    let x_now = [0.3, 0.8];
    let seen: Vec<usize> = if interval > 0.0 { vec![0, 4, 5] } else { (0..k).collect() };
    let mut last = None;
    for j in 0..=k {
        let input = (j > 0).then(|| &inputs[j - 1..j]);
        let a = online
            .update(&Observation { t: j as f64 * dt, state: StateEstimate::Known(&x_now), input })
            .unwrap()
            .clone();
        last = Some(a);
    }
    let predicted = last.unwrap().ahead[0].mixture().unwrap();
    let (mean, cov) = (predicted.mean(), predicted.covariance());

    // Monte-Carlo: the latent path from the prior, weighted by the observed inputs'
    // likelihood, then the future drawn from the model.
    let (lam, sd2, c, theta) = (|t: f64| 1.0 + t.min(1.0), 0.5f64, 0.5f64, 2.0f64);
    let rho = (-theta * dt).exp();
    let q = (1.0 - rho * rho).sqrt();
    let white = (sd2 * (1.0 - c)).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 200_000;
    let (mut sw, mut sw2) = (0.0, 0.0);
    let mut s1 = [0.0; 2];
    let mut s2 = [0.0; 3];
    for _ in 0..n {
        let scale = match classes {
            [] => 1.0,
            _ => {
                let v = rng.random::<f64>();
                if v < classes[0].weight { classes[0].scale } else { classes[1].scale }
            }
        };
        let root = f64::sqrt(scale);
        let (mu, var) = if rng.random::<f64>() < 0.3 { (-1.0, 0.2) } else { (1.0, 0.5) };
        let f = mu + f64::sqrt(var) * rng.sample::<f64, _>(StandardNormal);
        let mut a = rng.sample::<f64, _>(StandardNormal);
        let mut logw = 0.0;
        for (j, &u) in inputs.iter().enumerate() {
            let t = j as f64 * dt;
            let (m, s) = u_moments(t);
            let eps = (u - m) / s;
            let r = eps - root * (lam(t) * f + (sd2 * c).sqrt() * a);
            if seen.contains(&j) {
                logw += -0.5 * r * r / (scale * white * white) - 0.5 * scale.ln();
            }
            a = rho * a + q * rng.sample::<f64, _>(StandardNormal);
        }
        let w = logw.exp();
        let mut x = x_now;
        for j in 0..h {
            let t = (k + j) as f64 * dt;
            let (m, s) = u_moments(t);
            let eps = root * (lam(t) * f + (sd2 * c).sqrt() * a + white * rng.sample::<f64, _>(StandardNormal));
            let u = m + s * eps;
            x = [x[0] + dt * x[1] + 0.5 * dt * dt * u, x[1] + dt * u];
            a = rho * a + q * rng.sample::<f64, _>(StandardNormal);
        }
        sw += w;
        sw2 += w * w;
        s1[0] += w * x[0];
        s1[1] += w * x[1];
        s2[0] += w * x[0] * x[0];
        s2[1] += w * x[0] * x[1];
        s2[2] += w * x[1] * x[1];
    }
    let ess = sw * sw / sw2;
    assert!(ess > 5_000.0, "effective sample size {ess}");
    let mc_mean = [s1[0] / sw, s1[1] / sw];
    let mc_cov =
        [s2[0] / sw - mc_mean[0].powi(2), s2[1] / sw - mc_mean[0] * mc_mean[1], s2[2] / sw - mc_mean[1].powi(2)];
    for d in 0..2 {
        let var = mc_cov[if d == 0 { 0 } else { 2 }];
        let z = (mean[d] - mc_mean[d]) / (var / ess).sqrt();
        assert!(z.abs() < 4.5, "mean[{d}]: analytic {} against {} (z = {z})", mean[d], mc_mean[d]);
    }
    for (e, (a, b)) in [(0, 0), (0, 1), (1, 1)].into_iter().enumerate() {
        let var_a = mc_cov[if a == 0 { 0 } else { 2 }];
        let var_b = mc_cov[if b == 0 { 0 } else { 2 }];
        // Standard error of a (co)variance of near-Gaussian draws.
        let se = ((var_a * var_b + mc_cov[e].powi(2)) / ess).sqrt();
        let z = (cov[a * 2 + b] - mc_cov[e]) / se;
        assert!(z.abs() < 4.5, "cov[{a}][{b}]: analytic {} against {} (z = {z})", cov[a * 2 + b], mc_cov[e]);
    }
    // Without the history (a new trial at step k), the prediction is much further off.
    let mut fresh = OnlinePredictor::new(&sys, &human, &params).unwrap();
    let a = fresh.update(&Observation { t: k as f64 * dt, state: StateEstimate::Known(&x_now), input: None }).unwrap();
    let blind = a.ahead[0].mixture().unwrap().mean();
    let z = (blind[1] - mc_mean[1]) / (mc_cov[2] / ess).sqrt();
    assert!(z.abs() > 20.0, "the history should move the prediction: z = {z}");
}

/// A skipped step is predicted through: updating at step 3 with the input of step 2
/// equals updating at 1, 2, 3 with no input at 1 and 2.
#[test]
fn a_skipped_step_is_the_same_as_steps_without_inputs() {
    let human = scalar_human(scalar_process());
    let sys = LinearSystem::new(1, 1, vec![1.0], vec![0.1]).unwrap();
    let params = OnlineParams {
        predict: PredictParams {
            grid: TimeGrid::new(0.0, 0.1, 4).unwrap(),
            max_components: 8,
            danger_zone: None,
            reduction: Default::default(),
        },
        ahead: vec![0.4],
        threshold: 0.5,
    }
    .check()
    .unwrap();
    let x = [0.0];
    let obs = |t: f64, input: Option<&'static [f64]>| Observation { t, state: StateEstimate::Known(&[0.0]), input };
    let mut a = OnlinePredictor::new(&sys, &human, &params).unwrap();
    a.update(&Observation { t: 0.0, state: StateEstimate::Known(&x), input: None }).unwrap();
    let skipped = a.update(&obs(0.30000000000000004, Some(&[1.2]))).unwrap().clone();
    let mut b = OnlinePredictor::new(&sys, &human, &params).unwrap();
    for t in [0.0, 0.1, 0.2] {
        b.update(&obs(t, None)).unwrap();
    }
    let stepped = b.update(&obs(0.3, Some(&[1.2]))).unwrap().clone();
    let (ma, mb) = (skipped.ahead[0].mixture().unwrap(), stepped.ahead[0].mixture().unwrap());
    assert!((ma.mean()[0] - mb.mean()[0]).abs() < 1e-12);
    assert!((ma.covariance()[0] - mb.covariance()[0]).abs() < 1e-12);
    // And the input did move it, against no input at all.
    let mut c = OnlinePredictor::new(&sys, &human, &params).unwrap();
    let none = c.update(&obs(0.3, None)).unwrap().ahead[0].mixture().unwrap();
    assert!((none.mean()[0] - ma.mean()[0]).abs() > 1e-3);
}

/// Bad observations are typed errors, and leave the history as it was.
#[test]
fn bad_observations_are_errors_that_change_nothing() {
    let human = calibrated_human();
    let mut scenario = Scenario::paper_default();
    scenario.danger_zone = Some(BoxRegion::new(vec![0, 1], vec![-1.0, 5.0], vec![1.0, 7.0]).unwrap());
    let mut online = online_for(&scenario, &human, vec![0.52]);
    let x = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let good = |t: f64| Observation { t, state: StateEstimate::Known(&x), input: Some(&[0.01, 0.0]) };
    online.update(&Observation { t: 0.0, state: StateEstimate::Known(&x), input: None }).unwrap();
    online.update(&good(0.04)).unwrap();
    let mut reference = online.clone();
    let expected = reference.update(&good(0.08)).unwrap().clone();
    // Unit variances, every correlation -1: not positive semi-definite.
    let indefinite: Vec<f64> = (0..36).map(|e| if e % 7 == 0 { 1.0 } else { -1.0 }).collect();
    let mut asym = [0.0; 36];
    asym[1] = 0.5;
    let cases: Vec<(Observation<'_>, &str)> = vec![
        (Observation { t: 0.05, state: StateEstimate::Known(&x), input: None }, "not on the scenario's grid"),
        (Observation { t: 0.04, state: StateEstimate::Known(&x), input: None }, "is not after"),
        (Observation { t: f64::NAN, state: StateEstimate::Known(&x), input: None }, "not on the scenario's grid"),
        (Observation { t: 0.0, state: StateEstimate::Known(&x), input: Some(&[0.0, 0.0]) }, "no previous step"),
        (Observation { t: 0.08, state: StateEstimate::Known(&x[..5]), input: None }, "state has 5 values"),
        (Observation { t: 0.08, state: StateEstimate::Known(&x), input: Some(&[0.0]) }, "the input has 1 values"),
        (Observation { t: 0.08, state: StateEstimate::Known(&x), input: Some(&[f64::NAN, 0.0]) }, "input[0]"),
        (
            Observation { t: 0.08, state: StateEstimate::Gaussian { mean: &x, covariance: &asym }, input: None },
            "not symmetric",
        ),
        (
            Observation { t: 0.08, state: StateEstimate::Gaussian { mean: &x, covariance: &indefinite }, input: None },
            "not positive semi-definite",
        ),
    ];
    for (obs, needle) in &cases {
        let err = online.update(obs).unwrap_err();
        assert!(
            matches!(err, PredictError::Config(_) | PredictError::Shape(_) | PredictError::NonFinite(_)),
            "{err:?}"
        );
        assert!(err.to_string().contains(needle), "{err} lacks {needle:?}");
    }
    assert_eq!(online.update(&good(0.08)).unwrap(), &expected, "the errors changed the history");
}

/// A new trial: an update at the start time forgets the history.
#[test]
fn an_update_at_the_start_time_begins_a_new_trial() {
    let human = calibrated_human();
    let scenario = Scenario::paper_default();
    let x = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let start = Observation { t: 0.0, state: StateEstimate::Known(&x), input: None };
    let mut online = online_for(&scenario, &human, vec![1.0]);
    let first = online.update(&start).unwrap().clone();
    online.update(&Observation { t: 0.04, state: StateEstimate::Known(&x), input: Some(&[0.05, 0.1]) }).unwrap();
    assert_eq!(online.update(&start).unwrap(), &first);
}
