//! The prediction's step loop allocates nothing once its buffers are warm. (Its own
//! test binary: `allocation-counter` replaces the global allocator here only.)

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;

#[test]
fn the_step_loop_does_not_allocate_after_warm_up() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
    let model = Mixture::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let human = reach_predict::HumanModel::new(&model, 0, 2).unwrap();
    let mut p = reach_predict::scenario::predictor(&Scenario::paper_default(), &human).unwrap();
    let mut total = 0.0;
    let mut visit = |v: &reach_predict::StepView<'_>| {
        total += v.weights[0] + v.collision_probability.unwrap_or(0.0);
        Ok(())
    };
    // The counter is live: one allocation is seen.
    let probe = allocation_counter::measure(|| drop(std::hint::black_box(vec![1u8; 10])));
    assert_eq!(probe.count_total, 1);
    // Warm-up: 100 steps size every buffer (48 -> 16 reductions from step 3 on).
    p.run(&mut visit).unwrap();
    let info = allocation_counter::measure(|| p.run(&mut visit).unwrap());
    assert_eq!(info.count_total, 0, "{info:?}");
    assert!(total.is_finite());
}

/// An online update with the calibrated model (`model_m3_latent.json`: 12 factors, a
/// 16-component prior), the latent state conditioned on an input, and a 4 s horizon
/// allocates nothing once its buffers are warm.
#[test]
fn an_online_update_does_not_allocate_after_warm_up() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3_latent.json");
    let text = std::fs::read_to_string(path).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let process = gmr::InputProcess::from_json_value(&v["input_process"]).unwrap();
    let human = reach_predict::HumanModel::new(&Mixture::from_json_str(&text).unwrap(), 0, 2)
        .unwrap()
        .with_process(process)
        .unwrap();
    let (sys, params) = reach_predict::scenario::setup(&Scenario::paper_default()).unwrap();
    let params =
        reach_predict::OnlineParams { predict: params.params().clone(), ahead: vec![0.52, 1.0], threshold: 0.05 }
            .check()
            .unwrap();
    let mut online = reach_predict::OnlinePredictor::new(&sys, &human, &params).unwrap();
    let x = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let cov: Vec<f64> = (0..36).map(|e| if e % 7 == 0 { 1e-3 } else { 0.0 }).collect();
    let obs = |k: usize| reach_predict::Observation {
        t: k as f64 * 0.04,
        state: reach_predict::StateEstimate::Gaussian { mean: &x, covariance: &cov },
        input: (k > 0).then_some(&[0.01, 0.02][..]),
    };
    online.update(&obs(0)).unwrap();
    online.update(&obs(1)).unwrap();
    let info = allocation_counter::measure(|| {
        let a = online.update(&obs(2)).unwrap();
        assert_eq!(a.ahead.len(), 2);
    });
    assert_eq!(info.count_total, 0, "{info:?}");
}
