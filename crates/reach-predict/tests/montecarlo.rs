//! Model-consistent Monte-Carlo against the analytic mixture, and determinism.

use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::{InputBounds, Scenario};
use reach_predict::{InputLaw, MonteCarlo, analysis, scenario, simulate};

fn fixture_model() -> Mixture {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/gmr/model.json");
    Mixture::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn paper_setup(horizon: f64) -> (Scenario, Mixture) {
    let mut s = Scenario::paper_default();
    s.horizon = horizon;
    (s, fixture_model())
}

#[test]
fn sample_moments_agree_with_the_analytic_mixture() {
    let (scn, model) = paper_setup(1.0);
    let (sys, config) = scenario::setup(&scn).unwrap();
    let pred = scenario::predictor(&scn, &model, None).unwrap().predict().unwrap();
    let human = reach_predict::HumanModel::new(&model, 0, 2).unwrap();
    let steps = vec![config.steps / 2, config.steps];
    let mc = MonteCarlo { samples: 40_000, seed: 7, record: steps.clone(), clip: None };
    let samples = simulate(&sys, &scn.initial, &config, &InputLaw::Model(human), &mc, &|_| {}).unwrap();
    let n = sys.n;
    for &k in &steps {
        let mix = &pred[k].mixture;
        let (mean, cov) = (mix.mean(), mix.covariance());
        let x = samples.at_step(k).unwrap();
        let count = (x.len() / n) as f64;
        for d in 0..n {
            let sm: f64 = x.chunks_exact(n).map(|s| s[d]).sum::<f64>() / count;
            // 5 standard errors: 6 coordinates x 2 steps, so a false alarm is ~1e-5.
            let se = (cov[d * n + d] / count).sqrt();
            assert!((sm - mean[d]).abs() < 5.0 * se, "step {k} dim {d}: {sm} vs {} (se {se})", mean[d]);
            let sv: f64 = x.chunks_exact(n).map(|s| (s[d] - sm).powi(2)).sum::<f64>() / (count - 1.0);
            // Variance of the sample variance is about 2 s^4 / N for light tails; allow
            // 6 of those standard errors (the mixture is not Gaussian).
            let var_se = (2.0 / count).sqrt() * cov[d * n + d];
            assert!((sv - cov[d * n + d]).abs() < 6.0 * var_se, "step {k} dim {d}: var {sv} vs {}", cov[d * n + d]);
        }
    }
}

#[test]
fn results_are_bit_identical_for_any_thread_count() {
    let (scn, model) = paper_setup(0.4);
    let (sys, config) = scenario::setup(&scn).unwrap();
    let mc = MonteCarlo { samples: 3000, seed: 3, record: vec![0, config.steps], clip: Some(InputBounds::paper()) };
    let run = |threads: usize| {
        let human = reach_predict::HumanModel::new(&model, 0, 2).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| simulate(&sys, &scn.initial, &config, &InputLaw::Model(human), &mc, &|_| {}).unwrap())
    };
    assert_eq!(run(1), run(2));
    let uniform = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            simulate(&sys, &scn.initial, &config, &InputLaw::Uniform(InputBounds::paper()), &mc, &|_| {}).unwrap()
        })
    };
    let (a, b) = (uniform(1), uniform(3));
    assert_eq!(a, b);
}

#[test]
fn uniform_inputs_spread_wider_than_the_human_model() {
    // The paper's claim as a number: the 99 % HDR is smaller than the hull of
    // uniform-input samples.
    let (scn, model) = paper_setup(1.5);
    let (sys, config) = scenario::setup(&scn).unwrap();
    let pred = scenario::predictor(&scn, &model, None).unwrap().predict().unwrap();
    let k = config.steps;
    let pos = pred[k].mixture.marginal(&[0, 1]).unwrap();
    let t = analysis::hdr_log_thresholds(&pos, &[0.99], 20_000, 1).unwrap();
    let hdr = analysis::DensityGrid::around(&pos, 256, 256, 6.0).unwrap().area_above(t[0]);
    let mc = MonteCarlo { samples: 5000, seed: 11, record: vec![k], clip: None };
    let s = simulate(&sys, &scn.initial, &config, &InputLaw::Uniform(InputBounds::paper()), &mc, &|_| {}).unwrap();
    let hull = analysis::convex_hull(&analysis::positions(s.at_step(k).unwrap(), sys.n, [0, 1]));
    let area = analysis::polygon_area(&hull);
    assert!(hdr < area, "HDR-99 {hdr} m^2 vs hull {area} m^2");
}

#[test]
fn bad_settings_are_errors() {
    let (scn, model) = paper_setup(0.2);
    let (sys, config) = scenario::setup(&scn).unwrap();
    let human = reach_predict::HumanModel::new(&model, 0, 2).unwrap();
    let law = InputLaw::Model(human);
    let bad = |mc: MonteCarlo| simulate(&sys, &scn.initial, &config, &law, &mc, &|_| {}).is_err();
    assert!(bad(MonteCarlo { samples: 0, seed: 0, record: vec![0], clip: None }));
    assert!(bad(MonteCarlo { samples: 10, seed: 0, record: vec![config.steps + 1], clip: None }));
    assert!(bad(MonteCarlo { samples: 10, seed: 0, record: vec![], clip: None }));
    let wrong = Mixture::single(Gaussian::point_mass(vec![0.0; 3]).unwrap());
    assert!(
        simulate(
            &sys,
            &wrong,
            &config,
            &law,
            &MonteCarlo { samples: 1, seed: 0, record: vec![0], clip: None },
            &|_| {}
        )
        .is_err()
    );
}

#[test]
fn the_general_loop_agrees_with_the_analytic_mean_too() {
    // A 3-state system: neither fixed-size path (6 x 2, 4 x 2) applies.
    use reach_predict::{Dynamics, HumanModel, PredictConfig, Predictor};
    let model = fixture_model();
    let sys =
        Dynamics::new(3, 2, vec![1.0, 0.04, 0.0, 0.0, 1.0, 0.04, 0.0, 0.0, 0.9], vec![0.0, 0.0, 0.0, 0.04, 0.04, 0.0])
            .unwrap();
    let config = PredictConfig { dt: 0.04, start_time: 0.0, steps: 50, max_components: 8, danger_zone: None };
    let x0 =
        Mixture::single(Gaussian::new(vec![0.0, 1.0, 0.0], vec![0.1, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.1]).unwrap());
    let pred = Predictor::new(sys.clone(), HumanModel::new(&model, 0, 2).unwrap(), config.clone(), &x0)
        .unwrap()
        .predict()
        .unwrap();
    let mc = MonteCarlo { samples: 20_000, seed: 5, record: vec![50], clip: None };
    let law = InputLaw::Model(HumanModel::new(&model, 0, 2).unwrap());
    let s = simulate(&sys, &x0, &config, &law, &mc, &|_| {}).unwrap();
    let (mean, cov) = (pred[50].mixture.mean(), pred[50].mixture.covariance());
    let x = s.at_step(50).unwrap();
    for d in 0..3 {
        let sm: f64 = x.chunks_exact(3).map(|r| r[d]).sum::<f64>() / 20_000.0;
        let se = (cov[d * 3 + d] / 20_000.0).sqrt();
        assert!((sm - mean[d]).abs() < 5.0 * se, "dim {d}: {sm} vs {} (se {se})", mean[d]);
    }
}
