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

criterion_group!(benches, reduce_48_to_16_6d);
criterion_main!(benches);
