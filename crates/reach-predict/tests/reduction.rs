//! The prediction with each reduction method: every moment-preserving method predicts
//! the exact moments (those of the unreduced mixture), and Runnalls named is the default.

use gmm_core::{Gaussian, Method, Mixture};
use hilcps_dynamics::{LinearSystem, TimeGrid};
use reach_predict::{HumanModel, PredictParams, PredictedStep, Predictor};

fn predict(method: Method, cap: usize) -> Vec<PredictedStep> {
    let a = Gaussian::new(vec![0.2, 1.0], vec![0.5, 0.1, 0.1, 0.3]).unwrap();
    let b = Gaussian::new(vec![1.5, -0.5], vec![0.8, -0.2, -0.2, 0.4]).unwrap();
    let model = Mixture::new(vec![0.6, 0.4], vec![a, b]).unwrap();
    let x0 = Mixture::single(Gaussian::new(vec![2.0], vec![0.25]).unwrap());
    let sys = LinearSystem::new(1, 1, vec![0.9], vec![0.3]).unwrap();
    let human = HumanModel::new(&model, 0, 1).unwrap();
    let params = PredictParams {
        grid: TimeGrid::new(0.1, 0.5, 7).unwrap(),
        max_components: cap,
        danger_zone: None,
        reduction: method,
    }
    .check()
    .unwrap();
    Predictor::new(&sys, &human, &params, &x0).unwrap().predict().unwrap()
}

#[test]
fn every_merging_method_predicts_the_exact_moments() {
    let exact = predict(Method::Runnalls, 1000);
    assert_eq!(exact.last().unwrap().mixture.len(), 128);
    for m in Method::ALL.into_iter().filter(|m| m.merges_partition()) {
        let steps = predict(m, 3);
        for (s, e) in steps.iter().zip(&exact) {
            assert!(s.mixture.len() <= 3, "{m}: {}", s.mixture.len());
            let (mean, var) = (s.mixture.mean()[0], s.mixture.covariance()[0]);
            let (em, ev) = (e.mixture.mean()[0], e.mixture.covariance()[0]);
            assert!((mean - em).abs() <= 1e-12 * em.abs().max(1.0), "{m} step {}: {mean} vs {em}", s.k);
            assert!((var - ev).abs() <= 1e-12 * ev, "{m} step {}: {var} vs {ev}", s.k);
        }
    }
}

#[test]
fn west_predicts_otherwise_than_runnalls_and_runnalls_is_the_default() {
    let r = predict(Method::Runnalls, 3);
    assert_eq!(r, predict(Method::default(), 3));
    assert_ne!(r, predict(Method::West, 3));
    // COWA and GM-PHD change the weights, which still sum to 1 (a probability mixture).
    for m in [Method::Cowa, Method::GmPhd] {
        for s in predict(m, 3) {
            let total: f64 = s.mixture.weights().iter().sum();
            assert!((total - 1.0).abs() < 1e-9, "{m}: {total}");
        }
    }
}
