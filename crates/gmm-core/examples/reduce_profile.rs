//! Runs `reduce_48_to_16_6d` many times, for profilers (`valgrind --tool=callgrind`).

use gmm_core::{Mixture, ReduceOptions, Reducer};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/bench/mix48_6d.json");
    let mix = Mixture::from_json_str(&std::fs::read_to_string(path).expect("fixture")).expect("valid");
    let weights: Vec<f64> = mix.weights().to_vec();
    let means: Vec<f64> = mix.components().iter().flat_map(|g| g.mean().to_vec()).collect();
    let covs: Vec<f64> = mix.components().iter().flat_map(|g| g.covariance().to_vec()).collect();
    let mut reducer = Reducer::new(6);
    let reps: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let start = std::time::Instant::now();
    for _ in 0..reps {
        let (mut w, mut m, mut s) = (weights.clone(), means.clone(), covs.clone());
        reducer.reduce_flat(&mut w, &mut m, &mut s, &ReduceOptions::new(16)).expect("valid");
        std::hint::black_box(&w);
    }
    println!("{:.1} us per reduction", start.elapsed().as_secs_f64() * 1e6 / reps as f64);
}
