//! Times the Monte-Carlo benchmark's workload (1e6 samples, 100 steps, 2 threads) outside
//! criterion, for profiling.

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;
use reach_predict::{HumanModel, InputLaw, MonteCarlo, scenario, simulate};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
    let model = Mixture::from_json_str(&std::fs::read_to_string(path).expect("fixture")).expect("valid");
    let scn = Scenario::paper_default();
    let (sys, config) = scenario::setup(&scn).expect("valid scenario");
    let law = InputLaw::Model(HumanModel::new(&model, 0, sys.m).expect("valid model"));
    let samples: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1_000_000);
    let mc = MonteCarlo { samples, seed: 0, record: vec![config.steps], clip: None };
    let start = std::time::Instant::now();
    let s = simulate(&sys, &scn.initial, &config, &law, &mc, &|_| {}).expect("runs");
    println!("{samples} samples: {:.3} s ({} states)", start.elapsed().as_secs_f64(), s.len());
}
