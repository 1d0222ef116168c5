//! Times the Monte-Carlo benchmark's workload (1e6 samples, 100 steps, 2 threads) outside
//! criterion, for profiling.

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;
use reach_predict::{HumanModel, InputLaw, MonteCarloParams, simulate};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
    let model = Mixture::from_json_str(&std::fs::read_to_string(path).expect("fixture")).expect("valid");
    let scn = Scenario::paper_default();
    let sys = scn.linear_system().expect("valid scenario");
    let law = InputLaw::Model(HumanModel::new(&model, 0, sys.input_dim()).expect("valid model"));
    let samples: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1_000_000);
    let grid = scn.time_grid();
    let mc = MonteCarloParams { grid, samples, seed: 0, record: vec![grid.steps], clip: None }.check().expect("valid");
    let start = std::time::Instant::now();
    let s = simulate(&sys, &scn.initial, &law, &mc, &|_| {}).expect("runs");
    println!("{samples} samples: {:.3} s ({} states)", start.elapsed().as_secs_f64(), s.len());
}
