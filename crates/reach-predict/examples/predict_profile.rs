//! Runs the paper's 4 s prediction many times, for profilers (`valgrind --tool=callgrind`).

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
    let model = Mixture::from_json_str(&std::fs::read_to_string(path).expect("fixture")).expect("valid");
    let scn = Scenario::paper_default();
    let reps: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let start = std::time::Instant::now();
    let mut total = 0.0;
    for _ in 0..reps {
        let mut p = reach_predict::scenario::predictor(&scn, &model, None).expect("valid setup");
        p.run(|_, _, _, _, _, c| {
            total += c.unwrap_or(0.0);
            Ok(())
        })
        .expect("runs");
    }
    println!("{:.2} ms per prediction ({total:.3})", start.elapsed().as_secs_f64() * 1e3 / reps as f64);
}
