//! The benchmark suite run by `cargo xtask bench` (criterion).
//!
//! Each benchmark's criterion id is its name in `target/bench/results.json`.
//! Single-thread benchmarks run inside a one-thread rayon pool.

use criterion::{Criterion, criterion_group, criterion_main};
use gmm_core::{Gaussian, Mixture, ReduceOptions, Reducer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A random `n`-component `d`-dimensional mixture with random SPD covariances
/// `C = G G^T / d + 0.1 I` (G standard normal), means 3 x standard normal.
fn random_mixture(n: usize, d: usize, seed: u64) -> Mixture {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut weights = Vec::with_capacity(n);
    let mut comps = Vec::with_capacity(n);
    for _ in 0..n {
        let w: f64 = 0.5 + rand::RngExt::random::<f64>(&mut rng);
        weights.push(w);
        let mean: Vec<f64> = (0..d).map(|_| 3.0 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
        let g: Vec<f64> = (0..d * d).map(|_| StandardNormal.sample(&mut rng)).collect();
        let mut c = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                c[i * d + j] = (0..d).map(|k| g[i * d + k] * g[j * d + k]).sum::<f64>() / d as f64;
            }
            c[i * d + i] += 0.1;
        }
        comps.push(Gaussian::new(mean, c).expect("SPD by construction"));
    }
    Mixture::normalised(weights, comps).expect("positive weights")
}

/// A rayon pool of `threads` threads, recorded for `cargo xtask bench` under `name`.
fn pool(name: &str, threads: usize) -> rayon::ThreadPool {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench/threads");
    // The record is informational: a failure to write it must not stop the benchmark.
    let _ = std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(dir.join(name), threads.to_string()));
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a rayon pool")
}

fn reduce_48_to_16_6d(c: &mut Criterion) {
    let mix = random_mixture(48, 6, 7);
    let d = 6;
    let weights: Vec<f64> = mix.weights().to_vec();
    let means: Vec<f64> = mix.components().iter().flat_map(|g| g.mean().to_vec()).collect();
    let covs: Vec<f64> = mix.components().iter().flat_map(|g| g.covariance().to_vec()).collect();
    let mut reducer = Reducer::new(d);
    let options = ReduceOptions::new(16);
    let (mut w, mut m, mut s) = (weights.clone(), means.clone(), covs.clone());
    let pool = pool("reduce_48_to_16_6d", 1);
    c.bench_function("reduce_48_to_16_6d", |b| {
        b.iter(|| {
            pool.install(|| {
                w.clone_from(&weights);
                m.clone_from(&means);
                s.clone_from(&covs);
                reducer.reduce_flat(&mut w, &mut m, &mut s, &options).expect("valid input");
                std::hint::black_box(&w);
            })
        })
    });
}

/// The `[t, alpha, thrust]`-like 3-component mixture the 1e6 x 3 EM benchmarks draw
/// from until `fixtures/model_m3.json` exists (the issue asks for that file, seed 0).
/// `fixtures/bench/em_peers.py` defines the same mixture.
fn em_bench_mixture_3d() -> Mixture {
    let a = Gaussian::new(vec![1.0, 0.0, 0.5], vec![0.4, 0.01, 0.0, 0.01, 0.01, 0.002, 0.0, 0.002, 0.02]);
    let b = Gaussian::new(vec![2.5, 0.1, 0.6], vec![0.3, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01]);
    let c = Gaussian::new(vec![3.5, -0.1, 0.4], vec![0.2, 0.0, 0.01, 0.0, 0.01, 0.0, 0.01, 0.0, 0.01]);
    Mixture::new(vec![0.3, 0.4, 0.3], vec![a.unwrap(), b.unwrap(), c.unwrap()]).expect("valid")
}

/// A closed-form 3-component 10-D mixture (same in `em_peers.py`): weights 0.5, 0.3, 0.2,
/// means `2 c + 0.5 sin(j + c)`, covariances `s_c rho_c^|i-j|`.
fn em_bench_mixture_10d() -> Mixture {
    let d = 10;
    let (s, rho) = ([1.0, 0.5, 2.0], [0.5f64, -0.3, 0.2]);
    let comps = (0..3)
        .map(|c| {
            let mean = (0..d).map(|j| 2.0 * c as f64 + 0.5 * ((j + c) as f64).sin()).collect();
            let cov = (0..d * d).map(|e| s[c] * rho[c].powi((e / d).abs_diff(e % d) as i32)).collect();
            Gaussian::new(mean, cov).expect("SPD")
        })
        .collect();
    Mixture::new(vec![0.5, 0.3, 0.2], comps).expect("valid")
}

fn em_data(mix: &Mixture, n: usize) -> gmm_em::Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    gmm_em::Dataset::from_rows(&mix.sample_n(&mut rng, n), mix.dim()).expect("finite")
}

/// One EM iteration (E-step with the M-step's sums, then the M-step) at 1e6 x 3, one thread.
fn em_iter_1m_3d(c: &mut Criterion) {
    let mix = em_bench_mixture_3d();
    let data = em_data(&mix, 1_000_000);
    let params = gmm_em::GmmParams::new(3);
    let pool = pool("em_iter_1m_3d", 1);
    c.bench_function("em_iter_1m_3d", |b| {
        b.iter_batched_ref(
            || gmm_em::Em::new(&params, &data, &mix).expect("valid start"),
            |em| pool.install(|| std::hint::black_box(em.step().expect("finite"))),
            criterion::BatchSize::LargeInput,
        )
    });
}

/// A whole fit at 1e6 x 3: n_init 1, k-means++, tol 1e-3, one thread.
fn em_fit_1m_3d(c: &mut Criterion) {
    let data = em_data(&em_bench_mixture_3d(), 1_000_000);
    let params = gmm_em::GmmParams::new(3).n_init(1).tol(1e-3);
    let pool = pool("em_fit_1m_3d", 1);
    c.bench_function("em_fit_1m_3d", |b| {
        b.iter(|| pool.install(|| std::hint::black_box(params.fit(&data).expect("fit"))))
    });
}

/// A whole fit at 1e5 x 10, 3 components: n_init 1, k-means++, tol 1e-3, one thread.
// em_fit_13k_3d (the training fixture, default settings) waits for fixtures/pilot_train.csv.
fn em_fit_100k_10d(c: &mut Criterion) {
    let data = em_data(&em_bench_mixture_10d(), 100_000);
    let params = gmm_em::GmmParams::new(3).n_init(1).tol(1e-3);
    let pool = pool("em_fit_100k_10d", 1);
    c.bench_function("em_fit_100k_10d", |b| {
        b.iter(|| pool.install(|| std::hint::black_box(params.fit(&data).expect("fit"))))
    });
}

criterion_group!(benches, reduce_48_to_16_6d);
criterion_group! {
    name = em;
    config = Criterion::default().sample_size(10);
    targets = em_iter_1m_3d, em_fit_1m_3d, em_fit_100k_10d
}
criterion_main!(benches, em);
