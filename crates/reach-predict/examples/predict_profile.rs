//! Runs the paper's 4 s prediction many times, for profilers (`valgrind --tool=callgrind`).

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;
use reach_predict::HumanModel;

fn main() {
    // `predict_profile [REPS] [MODEL]`: the fixture's model unless another is named.
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json").to_string();
    let path = std::env::args().nth(2).unwrap_or(fixture);
    let model = Mixture::from_json_str(&std::fs::read_to_string(path).expect("model file")).expect("valid");
    let scn = Scenario::paper_default();
    let human = HumanModel::new(&model, 0, 2).expect("valid model");
    let reps: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let mut p = reach_predict::scenario::predictor(&scn, &human).expect("valid setup");
    let start = std::time::Instant::now();
    let mut total = 0.0;
    for _ in 0..reps {
        p.run(|v| {
            total += v.collision_probability.unwrap_or(0.0);
            Ok(())
        })
        .expect("runs");
    }
    println!("{:.2} ms per prediction ({total:.3})", start.elapsed().as_secs_f64() * 1e3 / reps as f64);
}
