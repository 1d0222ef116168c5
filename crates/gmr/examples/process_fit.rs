//! Fits the input process to the training fixture and prints the candidates' scores
//! (`cargo run --release -p gmr --example process_fit`).

use gmm_core::Mixture;
use gmr::{Conditioner, ProcessParams, TrialRow, Trials};

fn main() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/");
    let model = Mixture::from_json_str(&std::fs::read_to_string(format!("{root}model_m3.json")).unwrap()).unwrap();
    let gmr = Conditioner::new(&model, &[0]).unwrap();
    let text = std::fs::read_to_string(format!("{root}pilot_train.csv")).unwrap();
    let rows: Vec<(String, usize, f64, [f64; 2])> = text
        .lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].to_string(), i + 1, c[1].parse().unwrap(), [c[2].parse().unwrap(), c[3].parse().unwrap()])
        })
        .collect();
    let trials =
        Trials::new(2, rows.iter().map(|(id, line, t, u)| TrialRow { trial: id, line: *line, t: *t, u })).unwrap();
    let start = std::time::Instant::now();
    let fitted = ProcessParams::default().check().unwrap().fit(&gmr, &trials).unwrap();
    println!("fit: {:.3} s", start.elapsed().as_secs_f64());
    for (i, c) in fitted.report.candidates.iter().enumerate() {
        let mark = if i == fitted.report.chosen { "*" } else { " " };
        println!(
            "{mark} {:<50} {:>9.4} {:>9.4} {:>9.4}",
            c.name, c.cv_integral_score, c.cv_lookahead_score, c.cv_score
        );
    }
}
