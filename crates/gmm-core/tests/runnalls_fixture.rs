//! The merge sequence on a committed 12-component 6-D mixture against an independent
//! numpy reference (`fixtures/runnalls/make_runnalls_reference.py`).

use gmm_core::{Mixture, ReduceOptions};
use serde_json::Value;

fn fixture(name: &str) -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/runnalls/");
    std::fs::read_to_string(format!("{path}{name}")).expect("fixture present")
}

#[test]
fn merge_sequence_matches_numpy_reference() {
    let mix = Mixture::from_json_str(&fixture("mix12_6d.json")).unwrap();
    let reference: Value = serde_json::from_str(&fixture("runnalls_reference.json")).unwrap();
    let ours = mix.reduce_with(&ReduceOptions::new(1)).unwrap();
    let theirs = reference["merges"].as_array().unwrap();
    assert_eq!(ours.merges.len(), theirs.len());
    for (k, (m, r)) in ours.merges.iter().zip(theirs).enumerate() {
        assert_eq!((m.i as u64, m.j as u64), (r["i"].as_u64().unwrap(), r["j"].as_u64().unwrap()), "merge {k}");
        let want = r["cost"].as_f64().unwrap();
        assert!((m.cost - want).abs() <= 1e-9 * want.abs(), "merge {k}: cost {} vs {want}", m.cost);
    }
}

#[test]
fn reduced_mixture_matches_numpy_reference() {
    let mix = Mixture::from_json_str(&fixture("mix12_6d.json")).unwrap();
    let reference: Value = serde_json::from_str(&fixture("runnalls_reference.json")).unwrap();
    let want = Mixture::from_json_value(reference["reduced"]["4"].clone()).unwrap();
    let r = mix.reduce_with(&ReduceOptions::new(4)).unwrap();
    let labels: Vec<u64> =
        reference["reduced_labels"]["4"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(r.labels.iter().map(|&l| l as u64).collect::<Vec<_>>(), labels);
    let got = r.into_mixture();
    for (a, b) in got.weights().iter().zip(want.weights()) {
        assert!((a - b).abs() < 1e-14);
    }
    for (ga, gb) in got.components().iter().zip(want.components()) {
        for (x, y) in ga.mean().iter().zip(gb.mean()).chain(ga.covariance().iter().zip(gb.covariance())) {
            assert!((x - y).abs() < 1e-12 * x.abs().max(1.0), "{x} vs {y}");
        }
    }
}
