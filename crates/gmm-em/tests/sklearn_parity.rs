//! Parity with scikit-learn 1.9 (`fixtures/em/make_em_reference.py`): from the same
//! initial parameters, in the parity mode (absolute reg_covar, no standardisation),
//! the same iterates and the same final `score(X)`; and on the scale-trap data the
//! default fit beats scikit-learn's default fit.

use gmm_core::Mixture;
use gmm_em::{CovarianceType, Dataset, GmmParams, Init};
use serde_json::Value;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/em").join(name)
}

fn read_csv(name: &str) -> Dataset {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let mut lines = text.lines();
    let d = lines.next().unwrap().split(',').count();
    let rows: Vec<f64> = lines.flat_map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap())).collect();
    Dataset::from_rows(&rows, d).unwrap()
}

fn reference() -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture("em_reference.json")).unwrap()).unwrap()
}

fn mixture(v: &Value) -> Mixture {
    Mixture::from_json_str(&v.to_string()).unwrap()
}

/// Largest absolute difference of weights, means and covariances.
fn max_diff(a: &Mixture, b: &Mixture) -> f64 {
    let mut m = 0.0f64;
    for (x, y) in a.weights().iter().zip(b.weights()) {
        m = m.max((x - y).abs());
    }
    for (g, h) in a.components().iter().zip(b.components()) {
        for (x, y) in g.mean().iter().chain(g.covariance()).zip(h.mean().iter().chain(h.covariance())) {
            m = m.max((x - y).abs());
        }
    }
    m
}

fn parity(cov_key: &str, cov: CovarianceType) {
    let r = reference();
    let data = read_csv("parity_data.csv");
    let entry = &r[cov_key];
    let init = mixture(&entry["init"]);
    let base = GmmParams::sklearn_like(3).covariance_type(cov).init(Init::Params(init));
    let mut worst = 0.0f64;
    for it in entry["iterates"].as_array().unwrap() {
        let n = it["n_iter"].as_u64().unwrap() as usize;
        let fit = base.clone().max_iter(n).tol(0.0).fit(&data).unwrap();
        let diff = max_diff(fit.mixture(), &mixture(&it["mixture"]));
        worst = worst.max(diff);
        assert!(diff < 1e-10, "{cov_key}, iteration {n}: max difference {diff:e}");
        for (a, b) in fit.report().history.iter().zip(it["lower_bounds"].as_array().unwrap()) {
            assert!((a - b.as_f64().unwrap()).abs() < 1e-12, "{cov_key}, iteration {n}: lower bound {a} vs {b}");
        }
        let score = it["score"].as_f64().unwrap();
        assert!((fit.report().log_likelihood - score).abs() < 1e-12, "{cov_key} {n}: score");
    }
    let fin = &entry["final"];
    let fit = base.clone().fit(&data).unwrap();
    let rep = fit.report();
    assert_eq!(rep.n_iter as u64, fin["n_iter"].as_u64().unwrap());
    assert_eq!(rep.converged, fin["converged"].as_bool().unwrap());
    let final_diff = max_diff(fit.mixture(), &mixture(&fin["mixture"]));
    let score_diff = (rep.log_likelihood - fin["score"].as_f64().unwrap()).abs();
    let bic_diff = (rep.bic - fin["bic"].as_f64().unwrap()).abs();
    let aic_diff = (rep.aic - fin["aic"].as_f64().unwrap()).abs();
    println!(
        "{cov_key}: iterates max |diff| {worst:e}; final params {final_diff:e}, score {score_diff:e}, \
         bic {bic_diff:e}, aic {aic_diff:e}"
    );
    assert!(final_diff < 1e-10 && score_diff < 1e-12);
    assert!(bic_diff < 1e-8 && aic_diff < 1e-8);
    assert_eq!(rep.n_parameters as u64, fin["n_parameters"].as_u64().unwrap(), "{cov_key}: parameter count");
    assert_eq!(fit.covariance_type(), cov);
}

#[test]
fn full_covariance_matches_sklearn() {
    parity("full", CovarianceType::Full);
}

#[test]
fn diagonal_covariance_matches_sklearn() {
    parity("diag", CovarianceType::Diagonal);
}

#[test]
fn spherical_covariance_matches_sklearn() {
    parity("spherical", CovarianceType::Spherical);
}

#[test]
fn tied_covariance_matches_sklearn() {
    parity("tied", CovarianceType::Tied);
}

#[test]
fn default_beats_sklearn_default_on_the_trap_data() {
    let r = reference();
    let data = read_csv("trap_data.csv");
    let sk_best = r["trap"]["sklearn_default_scores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .fold(f64::MIN, f64::max);
    let good = r["trap"]["best_of_20_kmeanspp_standardised"].as_f64().unwrap();
    let ours = GmmParams::new(3).fit(&data).unwrap().report().log_likelihood;
    println!(
        "default {ours}; sklearn default (best of 5 seeds) {sk_best}; sklearn best of 20 standardised k-means++ {good}"
    );
    assert!(ours > sk_best + 0.3);
    assert!(ours > good - 1e-3);
}
