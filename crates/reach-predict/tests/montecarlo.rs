//! Model-consistent Monte-Carlo against the analytic mixture, and determinism.

use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::{InputBounds, Scenario};
use hilcps_dynamics::{LinearSystem, TimeGrid};
use reach_predict::{
    HumanModel, InputLaw, MonteCarloParams, PredictError, PredictParams, Predictor, ValidMonteCarloParams, analysis,
    scenario, simulate,
};

fn mc(
    grid: TimeGrid,
    samples: usize,
    seed: u64,
    record: Vec<usize>,
    clip: Option<InputBounds>,
) -> ValidMonteCarloParams {
    MonteCarloParams { grid, samples, seed, record, clip }.check().unwrap()
}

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
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let pred = scenario::predictor(&scn, &human).unwrap().predict().unwrap();
    let grid = *config.grid();
    let steps = vec![grid.steps / 2, grid.steps];
    let mc = mc(grid, 40_000, 7, steps.clone(), None);
    let samples = simulate(&sys, &scn.initial, &InputLaw::Model(human), &mc, &|_| {}).unwrap();
    let n = sys.state_dim();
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
    let sys = scn.linear_system().unwrap();
    let grid = scn.time_grid();
    let mc = mc(grid, 3000, 3, vec![0, grid.steps], Some(InputBounds::paper()));
    let run = |threads: usize| {
        let human = HumanModel::new(&model, 0, 2).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| simulate(&sys, &scn.initial, &InputLaw::Model(human), &mc, &|_| {}).unwrap())
    };
    assert_eq!(run(1), run(2));
    let uniform = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| simulate(&sys, &scn.initial, &InputLaw::Uniform(InputBounds::paper()), &mc, &|_| {}).unwrap())
    };
    let (a, b) = (uniform(1), uniform(3));
    assert_eq!(a, b);
}

#[test]
fn uniform_inputs_spread_wider_than_the_human_model() {
    // The paper's claim as a number: the 99 % HDR is smaller than the hull of
    // uniform-input samples.
    let (scn, model) = paper_setup(1.5);
    let sys = scn.linear_system().unwrap();
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let pred = scenario::predictor(&scn, &human).unwrap().predict().unwrap();
    let k = scn.time_grid().steps;
    let pos = pred[k].mixture.marginal(&[0, 1]).unwrap();
    let t = analysis::hdr_log_thresholds(&pos, &[0.99], 20_000, 1).unwrap();
    let hdr = analysis::DensityGrid::around(&pos, 256, 256, 6.0).unwrap().area_above(t[0]);
    let mc = mc(scn.time_grid(), 5000, 11, vec![k], None);
    let s = simulate(&sys, &scn.initial, &InputLaw::Uniform(InputBounds::paper()), &mc, &|_| {}).unwrap();
    let hull = analysis::convex_hull(&analysis::positions(s.at_step(k).unwrap(), 6, [0, 1]));
    let area = analysis::polygon_area(&hull);
    assert!(hdr < area, "HDR-99 {hdr} m^2 vs hull {area} m^2");
}

#[test]
fn bad_settings_are_errors() {
    let (scn, model) = paper_setup(0.2);
    let sys = scn.linear_system().unwrap();
    let grid = scn.time_grid();
    let check = |samples, record: Vec<usize>| MonteCarloParams { grid, samples, seed: 0, record, clip: None }.check();
    assert_eq!(check(0, vec![0]).unwrap_err(), PredictError::Config("at least one sample is needed".into()));
    assert_eq!(
        check(10, vec![grid.steps + 1]).unwrap_err(),
        PredictError::Config(format!("recorded step {} is beyond the horizon ({} steps)", grid.steps + 1, grid.steps))
    );
    assert_eq!(check(10, vec![]).unwrap_err(), PredictError::Config("no step to record".into()));
    let law = InputLaw::Model(HumanModel::new(&model, 0, 2).unwrap());
    let wrong = Mixture::single(Gaussian::point_mass(vec![0.0; 3]).unwrap());
    let e = simulate(&sys, &wrong, &law, &check(1, vec![0]).unwrap(), &|_| {}).unwrap_err();
    assert_eq!(e, PredictError::Shape("the initial state has 3 dimensions, the system 6".into()));
    let bounds = InputLaw::Uniform(InputBounds::new(vec![0.0], vec![1.0]).unwrap());
    let e = simulate(&sys, &scn.initial, &bounds, &check(1, vec![0]).unwrap(), &|_| {}).unwrap_err();
    assert_eq!(e, PredictError::Shape("the input bounds have 1 entries, B has 2 columns".into()));
}

#[test]
fn the_general_loop_agrees_with_the_analytic_mean_too() {
    // A 3-state system: neither fixed-size path (6 x 2, 4 x 2) applies.
    let model = fixture_model();
    let sys = LinearSystem::new(
        3,
        2,
        vec![1.0, 0.04, 0.0, 0.0, 1.0, 0.04, 0.0, 0.0, 0.9],
        vec![0.0, 0.0, 0.0, 0.04, 0.04, 0.0],
    )
    .unwrap();
    let grid = TimeGrid::new(0.0, 0.04, 50).unwrap();
    let params =
        PredictParams { grid, max_components: 8, danger_zone: None, reduction: Default::default() }.check().unwrap();
    let x0 =
        Mixture::single(Gaussian::new(vec![0.0, 1.0, 0.0], vec![0.1, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.1]).unwrap());
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let pred = Predictor::new(&sys, &human, &params, &x0).unwrap().predict().unwrap();
    let s = simulate(&sys, &x0, &InputLaw::Model(human), &mc(grid, 20_000, 5, vec![50], None), &|_| {}).unwrap();
    let (mean, cov) = (pred[50].mixture.mean(), pred[50].mixture.covariance());
    let x = s.at_step(50).unwrap();
    for d in 0..3 {
        let sm: f64 = x.chunks_exact(3).map(|r| r[d]).sum::<f64>() / 20_000.0;
        let se = (cov[d * 3 + d] / 20_000.0).sqrt();
        assert!((sm - mean[d]).abs() < 5.0 * se, "dim {d}: {sm} vs {} (se {se})", mean[d]);
    }
}
