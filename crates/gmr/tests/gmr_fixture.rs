//! Against the Python package gmr 2.0.3 and a 60-digit mpmath evaluation of the same
//! formulas (`fixtures/gmr/make_gmr_reference.py`): 113 times 0..4.48 s and t = -5, 10, 100.

use gmm_core::Mixture;
use gmr::Conditioner;
use serde_json::Value;

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{}/../../fixtures/gmr/{name}", env!("CARGO_MANIFEST_DIR"))).expect("fixture")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        other => vec![other.as_f64().expect("a number")],
    }
}

/// Relative 1e-12, with an absolute floor far below every value's scale.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs() + 1e-17
}

#[test]
fn conditionals_match_the_reference_at_1e_12() {
    let model = Mixture::from_json_str(&fixture("model.json")).unwrap();
    let reference: Value = serde_json::from_str(&fixture("gmr_reference.json")).unwrap();
    let gmr = Conditioner::new(&model, &[0]).unwrap();
    let cases = reference["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 116);
    for case in cases {
        let t = case["t"].as_f64().unwrap();
        let c = gmr.condition_flat(&[t]).unwrap();
        let mix = gmr.to_mixture(&c).unwrap();
        let (mean, cov) = gmr.moments(&c);
        let checks: [(&str, Vec<f64>); 5] = [
            ("weights", c.weights.clone()),
            ("means", c.means.clone()),
            ("covariances", mix.components().iter().flat_map(|g| g.covariance().to_vec()).collect()),
            ("mean", mean),
            ("covariance", cov),
        ];
        for (field, ours) in checks {
            let theirs = floats(&case[field]);
            assert_eq!(ours.len(), theirs.len(), "t = {t}: {field}");
            for (a, b) in ours.iter().zip(&theirs) {
                assert!(close(*a, *b), "t = {t}: {field}: {a:e} vs {b:e}");
            }
        }
    }
}

#[test]
fn naive_normalisation_fails_where_log_space_does_not() {
    // The fixture records where exp-then-normalise gives NaN; ours stays finite there.
    let reference: Value = serde_json::from_str(&fixture("gmr_reference.json")).unwrap();
    let model = Mixture::from_json_str(&fixture("model.json")).unwrap();
    let gmr = Conditioner::new(&model, &[0]).unwrap();
    let nan_at = floats(&reference["naive_nan_at"]);
    assert!(!nan_at.is_empty());
    for t in nan_at {
        let c = gmr.condition_flat(&[t]).unwrap();
        assert!(c.weights.iter().chain(&c.means).all(|v| v.is_finite()), "t = {t}");
        assert!((c.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }
}
