//! The benchmark suite run by `cargo xtask bench` (criterion).
//!
//! Each benchmark's criterion id is its name in `target/bench/results.json`.
//! Single-thread benchmarks run inside a one-thread rayon pool.

use criterion::{Criterion, criterion_group};
use gmm_core::{Mixture, ReduceOptions, Reducer};

/// Records that benchmark `name` runs on `threads` threads (for `cargo xtask bench`).
/// Single-thread benchmarks run on the calling thread, which `main` makes the only
/// thread of rayon's global pool; others get a pool of their own.
fn pool(name: &str, threads: usize) -> Option<rayon::ThreadPool> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), |d| root.join(d));
    let dir = target.join("bench/threads");
    // The record is informational: a failure to write it must not stop the benchmark.
    let _ = std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(dir.join(name), threads.to_string()));
    (threads > 1).then(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a rayon pool"))
}

fn fixture(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The 48-component 6-D mixture of `fixtures/bench/runnalls_peers.py` (seed 7), so the
/// peers and this benchmark time the same workload.
fn reduce_48_to_16_6d(c: &mut Criterion) {
    let mix = Mixture::from_json_str(&fixture("bench/mix48_6d.json")).expect("valid fixture");
    bench_reduce_to_16(c, "reduce_48_to_16_6d", &mix);
}

/// The 6-D mixture of `reduce_48_to_16_6d` with each state `x` augmented by two latent
/// coordinates `z = C x + e_k` (a calibrated model's augmented state): `C` a fixed
/// 2 x 6 coupling, `e_k` independent of `x` with mean `0.5 sin(k + a)` and a correlated
/// covariance that varies with `k`, so the covariance `[[S, S C^T], [C S, C S C^T + Q_k]]`
/// couples the latent block to the state and stays positive definite.
fn mix48_8d() -> Mixture {
    let mix = Mixture::from_json_str(&fixture("bench/mix48_6d.json")).expect("valid fixture");
    let c = [[0.5, -0.3, 0.2, 0.0, 0.4, -0.1], [-0.2, 0.1, 0.6, 0.3, -0.5, 0.2]];
    let components = mix
        .components()
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let (m, s) = (g.mean(), g.covariance());
            let q = [0.2 + 0.1 * (k % 3) as f64, 0.3 + 0.05 * (k % 5) as f64];
            let mut mean = m.to_vec();
            mean.extend((0..2).map(|a| (0..6).map(|x| c[a][x] * m[x]).sum::<f64>() + 0.5 * ((k + a) as f64).sin()));
            let mut cov = vec![0.0; 64];
            for a in 0..8 {
                for b in 0..=a {
                    let v = if a < 6 {
                        s[a * 6 + b]
                    } else if b < 6 {
                        (0..6).map(|x| c[a - 6][x] * s[x * 6 + b]).sum()
                    } else {
                        let csc: f64 =
                            (0..6).map(|x| (0..6).map(|y| c[a - 6][x] * s[x * 6 + y] * c[b - 6][y]).sum::<f64>()).sum();
                        csc + if a == b { q[a - 6] } else { 0.3 * (q[0] * q[1]).sqrt() }
                    };
                    cov[a * 8 + b] = v;
                    cov[b * 8 + a] = v;
                }
            }
            gmm_core::Gaussian::new(mean, cov).expect("positive definite by construction")
        })
        .collect();
    Mixture::new(mix.weights().to_vec(), components).expect("the fixture's weights")
}

/// Times one reduction of `mix` to 16 components through a warm [`Reducer`].
fn bench_reduce_to_16(c: &mut Criterion, name: &str, mix: &Mixture) {
    let weights: Vec<f64> = mix.weights().to_vec();
    let means: Vec<f64> = mix.components().iter().flat_map(|g| g.mean().to_vec()).collect();
    let covs: Vec<f64> = mix.components().iter().flat_map(|g| g.covariance().to_vec()).collect();
    let mut reducer = Reducer::new(mix.dim());
    let options = ReduceOptions::new(16);
    let (mut w, mut m, mut s) = (weights.clone(), means.clone(), covs.clone());
    pool(name, 1);
    c.bench_function(name, |b| {
        b.iter(|| {
            w.clone_from(&weights);
            m.clone_from(&means);
            s.clone_from(&covs);
            reducer.reduce_flat(&mut w, &mut m, &mut s, &options).expect("valid input");
            std::hint::black_box(&w);
        })
    });
}

/// Every other reduction method on the workload of `reduce_48_to_16_6d`
/// (`reduce_48_to_16_6d_west`, ..), through [`gmm_core::reduce_by`]; brute force
/// enumerates partitions and takes at most 12 components, so it reduces the 12-component
/// 6-D fixture to 4 (`reduce_12_to_4_6d_brute_force`).
fn reduce_methods(c: &mut Criterion) {
    let mix = Mixture::from_json_str(&fixture("bench/mix48_6d.json")).expect("valid fixture");
    let small = Mixture::from_json_str(&fixture("runnalls/mix12_6d.json")).expect("valid fixture");
    for method in gmm_core::Method::ALL.into_iter().filter(|&m| m != gmm_core::Method::Runnalls) {
        let (mix, target, size) =
            if method == gmm_core::Method::BruteForce { (&small, 4, "12_to_4") } else { (&mix, 16, "48_to_16") };
        let name = format!("reduce_{size}_6d_{}", method.name().replace('-', "_"));
        let options = ReduceOptions::new(target);
        pool(&name, 1);
        c.bench_function(&name, |b| {
            b.iter(|| std::hint::black_box(gmm_core::reduce_by(method, mix.weights(), mix.components(), &options)))
        });
    }
}

/// Runnalls 48 -> 16 in 8-D: [`mix48_8d`].
fn reduce_48_to_16_8d(c: &mut Criterion) {
    bench_reduce_to_16(c, "reduce_48_to_16_8d", &mix48_8d());
}

/// The conditionals `P(u | t)` at the 113 times 0..4.48 s of the 3-component
/// `[t, u1, u2]` model of `fixtures/gmr` (the gmr 2.0.3 peer times the same loop).
fn gmr_condition_113(c: &mut Criterion) {
    let model = Mixture::from_json_str(&fixture("gmr/model.json")).expect("valid fixture");
    let gmr = gmr::Conditioner::new(&model, &[0]).expect("conditionable");
    let times: Vec<f64> = (0..113).map(|k| k as f64 * 0.04).collect();
    let mut out = gmr.condition_flat(&[0.0]).expect("finite");
    let mut scratch = [0.0];
    pool("gmr_condition_113", 1);
    c.bench_function("gmr_condition_113", |b| {
        b.iter(|| {
            for t in &times {
                gmr.condition_into(&[*t], &mut scratch, &mut out).expect("finite");
                std::hint::black_box(&out);
            }
        })
    });
}

/// The box [-0.5, 1.0] x [-1.0, 1.5] under mean [0.3, -0.2], covariance
/// [[1.0, 0.6], [0.6, 2.0]] (scipy: 45 us through a frozen distribution, 3 us bare Genz).
fn rect_prob_2d(c: &mut Criterion) {
    let g = gmm_core::Gaussian::new(vec![0.3, -0.2], vec![1.0, 0.6, 0.6, 2.0]).expect("SPD");
    let region = gmm_core::BoxRegion::new(vec![0, 1], vec![-0.5, -1.0], vec![1.0, 1.5]).expect("a box");
    pool("rect_prob_2d", 1);
    c.bench_function("rect_prob_2d", |b| {
        b.iter(|| std::hint::black_box(g.box_probability(std::hint::black_box(&region))))
    });
}

/// The paper's prediction: 4 s (100 steps), M = 3, cap 16, 6-D, collision probability
/// at every step, model `fixtures/model_m3.json`.
fn predict_paper_100_steps(c: &mut Criterion) {
    let model = Mixture::from_json_str(&fixture("model_m3.json")).expect("valid model");
    let human = reach_predict::HumanModel::new(&model, 0, 2).expect("valid model");
    let scn = hilcps_dynamics::Scenario::paper_default();
    pool("predict_paper_100_steps", 1);
    c.bench_function("predict_paper_100_steps", |b| b.iter(|| std::hint::black_box(predict_once(&scn, &human))));
}

/// One prediction: set up from the scenario, then 100 steps with collision
/// probabilities.
fn predict_once(scn: &hilcps_dynamics::Scenario, human: &reach_predict::HumanModel) -> f64 {
    let mut p = reach_predict::scenario::predictor(scn, human).expect("valid setup");
    let mut total = 0.0;
    p.run(|v| {
        total += v.collision_probability.unwrap_or(0.0);
        Ok(())
    })
    .expect("prediction runs");
    total
}

/// The same prediction with the calibrated human model of the training fixture
/// (`fixtures/model_m3_latent.json`: its fitted input process rides along as latent
/// state; the eq. 19-20 start).
fn predict_calibrated_100_steps(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/model_m3_latent.json");
    let human = hilcps::files::read_model(&path).expect("the latent fixture").human(2).expect("valid model");
    let scn = hilcps_dynamics::Scenario::paper_default();
    pool("predict_calibrated_100_steps", 1);
    c.bench_function("predict_calibrated_100_steps", |b| b.iter(|| std::hint::black_box(predict_once(&scn, &human))));
}

/// One online update with the calibrated model and a 4 s horizon (100 steps): the
/// latent state conditioned on the input just applied, then the collision probability
/// at every step and two look-ahead mixtures, after warm-up. Each iteration starts a
/// trial afresh and updates at its first step with an input, so every one does the
/// same work (a Kalman update of the 16 latent components and the prediction).
fn watch_update_4s(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/model_m3_latent.json");
    let human = hilcps::files::read_model(&path).expect("the latent fixture").human(2).expect("valid model");
    let (sys, params) = reach_predict::scenario::setup(&hilcps_dynamics::Scenario::paper_default()).expect("scenario");
    let params =
        reach_predict::OnlineParams { predict: params.params().clone(), ahead: vec![0.52, 1.0], threshold: 0.05 }
            .check()
            .expect("valid settings");
    let mut online = reach_predict::OnlinePredictor::new(&sys, &human, &params).expect("online predictor");
    let x = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let cov: Vec<f64> = (0..36).map(|e| if e % 7 == 0 { 1e-3 } else { 0.0 }).collect();
    let obs = reach_predict::Observation {
        t: 0.04,
        state: reach_predict::StateEstimate::Gaussian { mean: &x, covariance: &cov },
        input: Some(&[0.01, 0.02]),
    };
    pool("watch_update_4s", 1);
    c.bench_function("watch_update_4s", |b| {
        b.iter(|| {
            online.reset();
            std::hint::black_box(online.update(&obs).expect("update").max_collision)
        })
    });
}

/// 1e6 model-consistent Monte-Carlo samples over 100 steps, final positions only, on
/// two threads.
fn mc_1e6_100_steps(c: &mut Criterion) {
    let model = Mixture::from_json_str(&fixture("model_m3.json")).expect("valid model");
    let scn = hilcps_dynamics::Scenario::paper_default();
    let sys = scn.linear_system().expect("valid scenario");
    let human = reach_predict::HumanModel::new(&model, 0, sys.input_dim()).expect("valid model");
    let law = reach_predict::InputLaw::Model(human);
    let grid = scn.time_grid();
    let mc =
        reach_predict::MonteCarloParams { grid, samples: 1_000_000, seed: 0, record: vec![grid.steps], clip: None }
            .check()
            .expect("valid settings");
    let pool = pool("mc_1e6_100_steps", 2).expect("a two-thread pool");
    c.bench_function("mc_1e6_100_steps", |b| {
        b.iter(|| pool.install(|| reach_predict::simulate(&sys, &scn.initial, &law, &mc, &|_| {}).expect("runs")))
    });
}

/// A closed-form 3-component 10-D mixture (the same in `fixtures/bench/em_peers.py`):
/// weights 0.5, 0.3, 0.2, means `2 c + 0.5 sin(j + c)`, covariances `s_c rho_c^|i-j|`.
fn em_bench_mixture_10d() -> Mixture {
    let d = 10;
    let (s, rho) = ([1.0, 0.5, 2.0], [0.5f64, -0.3, 0.2]);
    let comps = (0..3)
        .map(|c| {
            let mean = (0..d).map(|j| 2.0 * c as f64 + 0.5 * ((j + c) as f64).sin()).collect();
            let cov = (0..d * d).map(|e| s[c] * rho[c].powi((e / d).abs_diff(e % d) as i32)).collect();
            gmm_core::Gaussian::new(mean, cov).expect("SPD")
        })
        .collect();
    Mixture::new(vec![0.5, 0.3, 0.2], comps).expect("valid")
}

/// `n` draws from `mix` with seed 0.
fn em_data(mix: &Mixture, n: usize) -> gmm_em::Dataset {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    gmm_em::Dataset::from_rows(&mix.sample_n(&mut rng, n), mix.dim()).expect("finite")
}

/// One EM iteration (E-step with the M-step's sums, then the M-step) at 1e6 x 3 drawn
/// from `fixtures/model_m3.json`, one thread.
fn em_iter_1m_3d(c: &mut Criterion) {
    let mix = Mixture::from_json_str(&fixture("model_m3.json")).expect("valid model");
    let data = em_data(&mix, 1_000_000);
    let params = gmm_em::GmmParams::new(3).check().expect("valid settings");
    pool("em_iter_1m_3d", 1);
    c.bench_function("em_iter_1m_3d", |b| {
        b.iter_batched_ref(
            || gmm_em::Em::new(&params, &data, &mix).expect("valid start"),
            |em| std::hint::black_box(em.step().expect("finite")),
            criterion::BatchSize::LargeInput,
        )
    });
}

/// A whole fit at 1e6 x 3 drawn from `fixtures/model_m3.json` (seed 0): n_init 1,
/// k-means++, tol 1e-3, one thread.
fn em_fit_1m_3d(c: &mut Criterion) {
    let data = em_data(&Mixture::from_json_str(&fixture("model_m3.json")).expect("valid model"), 1_000_000);
    let params = gmm_em::GmmParams::new(3).n_init(1).tol(1e-3);
    pool("em_fit_1m_3d", 1);
    c.bench_function("em_fit_1m_3d", |b| b.iter(|| std::hint::black_box(params.fit(&data).expect("fit"))));
}

/// The default fit (M = 3) of the training fixture, 13,673 x 3, one thread.
fn em_fit_13k_3d(c: &mut Criterion) {
    let rows = hilcps_dynamics::parse_log(&fixture("pilot_train.csv")).expect("the training fixture");
    let flat: Vec<f64> = rows.iter().flat_map(|r| [r.t, r.input[0], r.input[1]]).collect();
    let data = gmm_em::Dataset::from_rows(&flat, 3).expect("finite");
    let params = gmm_em::GmmParams::new(3);
    pool("em_fit_13k_3d", 1);
    c.bench_function("em_fit_13k_3d", |b| b.iter(|| std::hint::black_box(params.fit(&data).expect("fit"))));
}

/// The default fit at K = 10 of scikit-learn's digits on their first 10 principal
/// components (`fixtures/bench/digits_pca10.csv`, 1,797 x 10, written by
/// `fixtures/bench/em_peers.py`), one thread; the peers are scikit-learn's default fit
/// and its best of 20 k-means starts.
fn em_fit_digits_pca10_k10(c: &mut Criterion) {
    let text = fixture("bench/digits_pca10.csv");
    let rows: Vec<f64> =
        text.lines().skip(1).flat_map(|l| l.split(',').map(|v| v.parse::<f64>().expect("a number"))).collect();
    let data = gmm_em::Dataset::from_rows(&rows, 10).expect("finite");
    let params = gmm_em::GmmParams::new(10);
    pool("em_fit_digits_pca10_k10", 1);
    c.bench_function("em_fit_digits_pca10_k10", |b| b.iter(|| std::hint::black_box(params.fit(&data).expect("fit"))));
}

/// A whole fit at 1e5 x 10, 3 components: n_init 1, k-means++, tol 1e-3, one thread.
fn em_fit_100k_10d(c: &mut Criterion) {
    let data = em_data(&em_bench_mixture_10d(), 100_000);
    let params = gmm_em::GmmParams::new(3).n_init(1).tol(1e-3);
    pool("em_fit_100k_10d", 1);
    c.bench_function("em_fit_100k_10d", |b| b.iter(|| std::hint::black_box(params.fit(&data).expect("fit"))));
}

criterion_group!(
    benches,
    reduce_48_to_16_6d,
    reduce_48_to_16_8d,
    gmr_condition_113,
    rect_prob_2d,
    predict_paper_100_steps,
    predict_calibrated_100_steps,
    watch_update_4s,
    em_fit_13k_3d
);
criterion_group! {
    name = slow;
    config = Criterion::default().sample_size(10);
    targets = mc_1e6_100_steps, em_iter_1m_3d, em_fit_1m_3d, em_fit_100k_10d, em_fit_digits_pca10_k10
}

criterion_group! {
    name = reducers;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = reduce_methods
}

fn main() {
    // One rayon thread, the bench thread itself: single-thread benchmarks pay no
    // hand-off to a worker.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global()
        .expect("the global pool is configured once");
    benches();
    reducers();
    slow();
    Criterion::default().configure_from_args().final_summary();
}
