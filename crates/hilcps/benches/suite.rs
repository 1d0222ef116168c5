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
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench/threads");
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
    let d = 6;
    let weights: Vec<f64> = mix.weights().to_vec();
    let means: Vec<f64> = mix.components().iter().flat_map(|g| g.mean().to_vec()).collect();
    let covs: Vec<f64> = mix.components().iter().flat_map(|g| g.covariance().to_vec()).collect();
    let mut reducer = Reducer::new(d);
    let options = ReduceOptions::new(16);
    let (mut w, mut m, mut s) = (weights.clone(), means.clone(), covs.clone());
    pool("reduce_48_to_16_6d", 1);
    c.bench_function("reduce_48_to_16_6d", |b| {
        b.iter(|| {
            w.clone_from(&weights);
            m.clone_from(&means);
            s.clone_from(&covs);
            reducer.reduce_flat(&mut w, &mut m, &mut s, &options).expect("valid input");
            std::hint::black_box(&w);
        })
    });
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

criterion_group!(benches, reduce_48_to_16_6d, gmr_condition_113, rect_prob_2d);

fn main() {
    // One rayon thread, the bench thread itself: single-thread benchmarks pay no
    // hand-off to a worker.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global()
        .expect("the global pool is configured once");
    benches();
    Criterion::default().configure_from_args().final_summary();
}
