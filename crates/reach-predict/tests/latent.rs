//! The prediction with a latent input process, against a closed form, the exact moments
//! under reduction, and Monte-Carlo draws of the same process.

use gmm_core::{Gaussian, Mixture};
use gmr::{InputProcess, LatentProcess, LatentProcessParts, ScaleClass};
use hilcps_dynamics::{LinearSystem, TimeGrid};
use reach_predict::{HumanModel, InputLaw, MonteCarloParams, PredictParams, Predictor, simulate};

/// A joint [t, u] model whose u-mean rises with t (one component: `P(u | t)` is
/// Gaussian with mean `0.5 + 0.3 (t - 1)` and variance `0.2 - 0.09 = 0.11`).
fn scalar_joint() -> Mixture {
    Mixture::single(Gaussian::new(vec![1.0, 0.5], vec![1.0, 0.3, 0.3, 0.2]).unwrap())
}

fn grid(steps: usize) -> TimeGrid {
    TimeGrid::new(0.0, 0.1, steps).unwrap()
}

/// `x' = x + dt u` with `u = m(t) + s (lambda(t) f + sd(t) w)`: after `K` steps
/// `x_K = x0 + dt sum m + dt s (sum lambda) f + dt s sum sd w`, so its mean and
/// variance are sums by hand.
#[test]
fn a_single_factor_integrates_as_written_out_by_hand() {
    let process = LatentProcess::new(LatentProcessParts {
        knots: vec![0.0, 1.0],
        loadings: vec![0.5, 1.5],
        factors: 1,
        remainder_variance: vec![0.25, 0.04],
        ar_rate: vec![1.0],
        ar_share: vec![0.0],
        ar_slow_rate: vec![0.0],
        prior: Some(Mixture::single(Gaussian::new(vec![0.4], vec![2.0]).unwrap())),
        scale_classes: vec![],
        condition_interval: 0.0,
    })
    .unwrap();
    let human =
        HumanModel::new(&scalar_joint(), 0, 1).unwrap().with_process(InputProcess::Latent(Box::new(process))).unwrap();
    let sys = LinearSystem::new(1, 1, vec![1.0], vec![0.1]).unwrap();
    let k = 8;
    let params = PredictParams { grid: grid(k), max_components: 4, danger_zone: None, reduction: Default::default() }
        .check()
        .unwrap();
    let x0 = Mixture::single(Gaussian::new(vec![2.0], vec![0.3]).unwrap());
    let steps = Predictor::new(&sys, &human, &params, &x0).unwrap().predict().unwrap();
    let s = 0.11f64.sqrt();
    let (mut mean, mut lam_sum, mut white_var) = (2.0, 0.0, 0.0);
    for j in 0..k {
        let t = 0.1 * j as f64;
        mean += 0.1 * (0.5 + 0.3 * (t - 1.0));
        let lam = 0.5 + (1.5 - 0.5) * t;
        let var = 0.25 + (0.04 - 0.25) * t;
        lam_sum += lam;
        white_var += 0.01 * s * s * var;
    }
    mean += 0.1 * s * lam_sum * 0.4;
    let var = 0.3 + (0.1 * s * lam_sum).powi(2) * 2.0 + white_var;
    let got = &steps[k].mixture;
    assert_eq!(got.len(), 1);
    assert!((got.mean()[0] - mean).abs() < 1e-13, "{} vs {mean}", got.mean()[0]);
    assert!((got.covariance()[0] - var).abs() < 1e-13, "{} vs {var}", got.covariance()[0]);
}

/// A two-input process with a kernel-density prior of several components, an AR(1)
/// remainder on one input, on a 3-state system.
fn rich() -> (LinearSystem, HumanModel, Mixture) {
    let a = Gaussian::new(vec![0.5, 0.1, -0.2], vec![0.3, 0.02, 0.01, 0.02, 0.04, 0.005, 0.01, 0.005, 0.09]).unwrap();
    let b = Gaussian::new(vec![2.0, -0.3, 0.4], vec![0.5, -0.03, 0.02, -0.03, 0.05, 0.0, 0.02, 0.0, 0.08]).unwrap();
    let joint = Mixture::new(vec![0.6, 0.4], vec![a, b]).unwrap();
    let prior = Mixture::new(
        vec![0.2, 0.3, 0.5],
        vec![
            Gaussian::new(vec![1.0, -0.5], vec![0.2, 0.05, 0.05, 0.1]).unwrap(),
            Gaussian::new(vec![-1.0, 0.2], vec![0.1, 0.0, 0.0, 0.3]).unwrap(),
            Gaussian::new(vec![0.1, 0.8], vec![0.3, -0.1, -0.1, 0.2]).unwrap(),
        ],
    )
    .unwrap();
    let process = LatentProcess::new(LatentProcessParts {
        knots: vec![0.0, 1.0, 2.0],
        // knots x inputs x factors
        loadings: vec![0.8, 0.1, -0.2, 0.5, 0.3, 0.6, 0.4, -0.3, 1.0, 0.0, 0.2, 0.7],
        factors: 2,
        remainder_variance: vec![0.3, 0.5, 0.2, 0.4, 0.25, 0.6],
        // An AR(1) on input 0, the increments on input 1.
        ar_rate: vec![3.0, 5.0],
        ar_share: vec![0.8, 0.6],
        ar_slow_rate: vec![0.0, 0.7],
        prior: Some(prior),
        scale_classes: vec![],
        condition_interval: 0.0,
    })
    .unwrap();
    let human = HumanModel::new(&joint, 0, 2).unwrap().with_process(InputProcess::Latent(Box::new(process))).unwrap();
    let sys = LinearSystem::new(
        3,
        2,
        vec![1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, -0.2, 0.9],
        vec![0.0, 0.0, 0.05, 0.0, 0.0, 0.1],
    )
    .unwrap();
    let x0 = Mixture::new(
        vec![0.5, 0.5],
        vec![
            Gaussian::new(vec![0.0, 1.0, 0.0], vec![0.2, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.05]).unwrap(),
            Gaussian::point_mass(vec![1.0, 0.0, 0.3]).unwrap(),
        ],
    )
    .unwrap();
    (sys, human, x0)
}

/// A latent process's components never multiply (one map moves them all), so nothing
/// is merged: the prediction is the same whatever the cap, 2 state times 3 prior
/// components at every step.
#[test]
fn the_components_never_multiply_and_nothing_is_merged() {
    let (sys, human, x0) = rich();
    let run = |cap| {
        let params =
            PredictParams { grid: grid(25), max_components: cap, danger_zone: None, reduction: Default::default() }
                .check()
                .unwrap();
        Predictor::new(&sys, &human, &params, &x0).unwrap().predict().unwrap()
    };
    let (wide, narrow) = (run(100), run(2));
    assert_eq!(wide, narrow);
    assert!(wide.iter().all(|s| s.mixture.len() == 6));
}

/// Monte-Carlo draws of the same process agree with the analytic mixture's moments.
#[test]
fn monte_carlo_of_the_same_process_agrees_with_the_mixture() {
    let (sys, human, x0) = rich();
    monte_carlo_agrees(&sys, human.clone(), &x0, 9);
    // Classes whose mean scale is 1.4: ignoring them would be seen.
    let classes = vec![ScaleClass { weight: 0.3, scale: 0.25 }, ScaleClass { weight: 0.7, scale: 1.9 }];
    monte_carlo_agrees(&sys, with_classes(&human, classes), &x0, 10);
}

/// `human` with the trial scale's `classes`.
fn with_classes(human: &HumanModel, classes: Vec<ScaleClass>) -> HumanModel {
    let mut parts = human.process().latent().unwrap().parts().clone();
    parts.scale_classes = classes;
    human.clone().with_process(InputProcess::Latent(Box::new(LatentProcess::new(parts).unwrap()))).unwrap()
}

/// A scale class is the unit process with its loadings `sqrt(s)` and its remainder's
/// variances `s` times as large: the prediction with classes is each class's
/// prediction of that process, weighted by the class (class-major within each state
/// component), to rounding.
#[test]
fn a_scale_class_is_the_process_with_a_scaled_residual() {
    let (sys, human, x0) = rich();
    let classes = vec![ScaleClass { weight: 0.3, scale: 0.25 }, ScaleClass { weight: 0.7, scale: 1.9 }];
    let params =
        PredictParams { grid: grid(25), max_components: 100, danger_zone: None, reduction: Default::default() }
            .check()
            .unwrap();
    let run = |h: &HumanModel| Predictor::new(&sys, h, &params, &x0).unwrap().predict().unwrap();
    let mixed = run(&with_classes(&human, classes.clone()));
    let unit = human.process().latent().unwrap().parts().clone();
    let per_class: Vec<_> = classes
        .iter()
        .map(|c| {
            let mut parts = unit.clone();
            parts.loadings.iter_mut().for_each(|v| *v *= c.scale.sqrt());
            parts.remainder_variance.iter_mut().for_each(|v| *v *= c.scale);
            run(&human
                .clone()
                .with_process(InputProcess::Latent(Box::new(LatentProcess::new(parts).unwrap())))
                .unwrap())
        })
        .collect();
    let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{what}: {a} vs {b}");
    for (k, step) in mixed.iter().enumerate() {
        assert_eq!(step.mixture.len(), 2 * 2 * 3, "2 state x 2 classes x 3 prior components");
        for (i, g) in step.mixture.components().iter().enumerate() {
            let (state, class, prior) = (i / 6, (i / 3) % 2, i % 3);
            let reference = &per_class[class][k].mixture;
            let j = state * 3 + prior;
            close(step.mixture.weights()[i], classes[class].weight * reference.weights()[j], "weight");
            for (a, b) in g.mean().iter().zip(reference.components()[j].mean()) {
                close(*a, *b, &format!("step {k} component {i} mean"));
            }
            for (a, b) in g.covariance().iter().zip(reference.components()[j].covariance()) {
                close(*a, *b, &format!("step {k} component {i} covariance"));
            }
        }
    }
}

/// Monte-Carlo draws of `human`'s process agree with the analytic mixture's mean and
/// variances (standard errors from the draws' own fourth moments).
fn monte_carlo_agrees(sys: &LinearSystem, human: HumanModel, x0: &Mixture, seed: u64) {
    let g = grid(25);
    let params = PredictParams { grid: g, max_components: 100, danger_zone: None, reduction: Default::default() }
        .check()
        .unwrap();
    let pred = Predictor::new(sys, &human, &params, x0).unwrap().predict().unwrap();
    let samples = 40_000;
    let mc = MonteCarloParams { grid: g, samples, seed, record: vec![10, 25], clip: None }.check().unwrap();
    let s = simulate(sys, x0, &InputLaw::Model(human), &mc, &|_| {}).unwrap();
    for k in [10, 25] {
        let (mean, cov) = (pred[k].mixture.mean(), pred[k].mixture.covariance());
        let x = s.at_step(k).unwrap();
        let count = samples as f64;
        for d in 0..3 {
            let sm: f64 = x.chunks_exact(3).map(|r| r[d]).sum::<f64>() / count;
            let se = (cov[d * 3 + d] / count).sqrt();
            assert!((sm - mean[d]).abs() < 5.0 * se, "step {k} dim {d}: {sm} vs {} (se {se})", mean[d]);
            let sv: f64 = x.chunks_exact(3).map(|r| (r[d] - sm).powi(2)).sum::<f64>() / (count - 1.0);
            let m4: f64 = x.chunks_exact(3).map(|r| (r[d] - sm).powi(4)).sum::<f64>() / count;
            let var_se = ((m4 - sv * sv) / count).sqrt();
            assert!((sv - cov[d * 3 + d]).abs() < 6.0 * var_se, "step {k} dim {d}: var {sv} vs {}", cov[d * 3 + d]);
        }
    }
}
