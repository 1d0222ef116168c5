//! Rough timing of EM at 1e6 x 3 (the criterion suite has the real numbers).
//! `cargo run --release -p gmm-em --example em_timing [threads]`
use gmm_em::{Dataset, GmmParams, Init};
use rand::SeedableRng;
use std::time::{Duration, Instant};

fn min_time(reps: usize, mut f: impl FnMut()) -> Duration {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap()
}

fn main() {
    let a = gmm_core::Gaussian::new(vec![1.0, 0.0, 0.5], vec![0.4, 0.01, 0.0, 0.01, 0.01, 0.002, 0.0, 0.002, 0.02])
        .unwrap();
    let b = gmm_core::Gaussian::new(vec![2.5, 0.1, 0.6], vec![0.3, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01]).unwrap();
    let c =
        gmm_core::Gaussian::new(vec![3.5, -0.1, 0.4], vec![0.2, 0.0, 0.01, 0.0, 0.01, 0.0, 0.01, 0.0, 0.01]).unwrap();
    let truth = gmm_core::Mixture::new(vec![0.3, 0.4, 0.3], vec![a, b, c]).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let data = Dataset::from_rows(&truth.sample_n(&mut rng, 1_000_000), 3).unwrap();
    let threads: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let score = min_time(10, || {
            std::hint::black_box(gmm_em::score(&truth, gmm_em::CovarianceType::Full, &data).unwrap());
        });
        let warm = GmmParams::new(3).init(Init::Params(truth.clone())).tol(0.0);
        let one = min_time(10, || {
            std::hint::black_box(warm.clone().max_iter(1).fit(&data).unwrap());
        });
        let three = min_time(5, || {
            std::hint::black_box(warm.clone().max_iter(3).fit(&data).unwrap());
        });
        println!("score pass {score:?}; one EM iteration {:?}", (three - one) / 2);
        let t = Instant::now();
        let f = GmmParams::new(3).n_init(1).fit(&data).unwrap();
        println!(
            "fit (n_init 1): {:?}, {} iterations, ll {}",
            t.elapsed(),
            f.report().n_iter,
            f.report().log_likelihood
        );
    });
}
