//! The synthetic pilot, its logs and the committed fixtures.

use hilcps_dynamics::multirotor::{PX, VY};
use hilcps_dynamics::{
    DynamicsError, Fixture, LOG_HEADER, LOG_STEPS, LinearSystem, Pilot, PilotConfig, Scenario, parse_log, write_log,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn pilot() -> (Scenario, Pilot) {
    let s = Scenario::paper_default();
    let p = Pilot::new(PilotConfig::default(), &s).unwrap();
    (s, p)
}

fn fixture_path(f: Fixture) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(f.file_name())
}

/// `x_{k+1} = A x_k + B u_k` between consecutive rows of each trial, bit for bit.
fn assert_recurrence(sys: &LinearSystem, states: &[[f64; 6]], inputs: &[[f64; 2]]) {
    for k in 0..states.len() - 1 {
        assert_eq!(sys.step(&states[k], &inputs[k]), states[k + 1].to_vec(), "step {k}");
    }
}

#[test]
fn inputs_stay_in_bounds_and_most_trials_avoid_the_obstacle() {
    let (s, p) = pilot();
    let obstacle = s.obstacle.clone().unwrap();
    let bounds = s.input_bounds.clone().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = 400;
    let mut avoided = 0;
    let (mut left, mut right) = (0, 0);
    for _ in 0..n {
        let t = p.run_trial(&mut rng, LOG_STEPS);
        assert_eq!(t.states.len(), LOG_STEPS);
        assert!(t.inputs.iter().all(|u| bounds.contains(u)));
        assert!((0.2..=0.6).contains(&t.params.reaction_time));
        if !t.enters(&obstacle) {
            avoided += 1;
        }
        // It evades to its side: the final offset has the side's sign in nearly all trials.
        if t.states.last().unwrap()[PX] * t.params.side > 0.0 {
            if t.params.side > 0.0 { right += 1 } else { left += 1 }
        }
    }
    assert!(avoided as f64 >= 0.85 * n as f64, "only {avoided} of {n} avoid the obstacle");
    assert!(left + right >= n * 95 / 100 && left > n / 3 && right > n / 3, "left {left}, right {right}");
}

#[test]
fn trajectories_follow_the_dynamics_and_look_like_a_landing() {
    let (s, p) = pilot();
    let sys = s.linear_system().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..20 {
        let t = p.run_trial(&mut rng, LOG_STEPS);
        assert_recurrence(&sys, &t.states, &t.inputs);
        let first = t.states[0];
        let last = t.states[LOG_STEPS - 1];
        // Descending all along, a few metres lower at the end, sidestepped by ~1-7 m.
        assert!(t.states.iter().all(|x| x[VY] < 0.0));
        assert!(first[1] - last[1] > 4.0 && first[1] - last[1] < 9.0, "{} -> {}", first[1], last[1]);
        assert!((last[PX] - first[PX]).abs() < 8.0);
        // Small attitude inputs: |alpha| inside its bound without saturating.
        assert!(t.inputs.iter().all(|u| u[0].abs() < 0.4));
    }
}

#[test]
fn the_pilot_is_deterministic_and_needs_a_multirotor() {
    let (_, p) = pilot();
    let a = p.run_trial(&mut ChaCha8Rng::seed_from_u64(9), 50);
    let b = p.run_trial(&mut ChaCha8Rng::seed_from_u64(9), 50);
    assert_eq!(a, b);
    let s = Scenario::from_json_str(
        r#"{"dt": 0.1, "system": {"A": [[1.0]], "B": [[1.0]]},
            "initial": {"weights": [1.0], "means": [[0.0]], "covariances": [[[1.0]]]},
            "horizon": 1.0, "max_components": 2}"#,
    )
    .unwrap();
    assert!(matches!(Pilot::new(PilotConfig::default(), &s), Err(DynamicsError::NotMultirotor { .. })));
}

#[test]
fn logs_round_trip_exactly() {
    let (s, p) = pilot();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let trials: Vec<_> = (0..3).map(|_| p.run_trial(&mut rng, 10)).collect();
    let text = write_log(&trials, 5, s.dt);
    assert!(text.starts_with(&format!("{LOG_HEADER}\n")));
    let rows = parse_log(&text).unwrap();
    assert_eq!(rows.len(), 30);
    for (i, r) in rows.iter().enumerate() {
        let (trial, k) = (i / 10, i % 10);
        assert_eq!(r.trial, 5 + trial);
        assert_eq!(r.t, k as f64 * s.dt);
        assert_eq!(r.state, trials[trial].states[k]);
        assert_eq!(r.input, trials[trial].inputs[k]);
    }
    let e = parse_log("trial,t\n").unwrap_err();
    assert!(e.to_string().contains("line 1"), "{e}");
    let e = parse_log(&format!("{LOG_HEADER}\n0,0,1,2,3,4,5,6,7,x\n")).unwrap_err();
    assert!(e.to_string().contains("line 2") && e.to_string().contains("omega"), "{e}");
}

#[test]
fn committed_fixtures_have_the_documented_form() {
    let (s, _) = pilot();
    let sys = s.linear_system().unwrap();
    let obstacle = s.obstacle.clone().unwrap();
    let bounds = s.input_bounds.clone().unwrap();
    for f in Fixture::ALL {
        let text = std::fs::read_to_string(fixture_path(f)).unwrap();
        let rows = parse_log(&text).unwrap();
        assert_eq!(rows.len(), f.trials() * LOG_STEPS);
        for (i, chunk) in rows.chunks(LOG_STEPS).enumerate() {
            assert!(chunk.iter().all(|r| r.trial == f.first_id() + i));
            for (k, r) in chunk.iter().enumerate() {
                assert_eq!(r.t, k as f64 * 0.04, "t is k dt, computed");
                assert!(bounds.contains(&r.input));
                assert!(!obstacle.contains(&r.state), "fixture trials are successful landings");
            }
            let states: Vec<[f64; 6]> = chunk.iter().map(|r| r.state).collect();
            let inputs: Vec<[f64; 2]> = chunk.iter().map(|r| r.input).collect();
            assert_recurrence(&sys, &states, &inputs);
        }
    }
}

#[test]
fn heldout_fixture_matches_the_generator() {
    // `cargo xtask fixtures --check` checks both; this keeps `cargo test` honest too.
    let (text, _) = Fixture::Heldout.generate();
    let committed = std::fs::read_to_string(fixture_path(Fixture::Heldout)).unwrap();
    assert!(text == committed, "fixtures/pilot_heldout.csv is stale: run `cargo xtask fixtures`");
}
