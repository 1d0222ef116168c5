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
