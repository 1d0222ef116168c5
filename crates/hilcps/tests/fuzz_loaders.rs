//! Every loader, fed arbitrary and mutated bytes, returns a typed error or a valid
//! value: never a panic.

use gmm_core::Mixture;
use hilcps_dynamics::Scenario;
use proptest::prelude::*;

fn valid_mixture_json() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/runnalls/mix12_6d.json")).unwrap()
}

fn valid_log() -> String {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/pilot_heldout.csv")).unwrap();
    text.lines().take(6).map(|l| format!("{l}\n")).collect()
}

/// Applies byte edits: `(position, kind, byte)` with kind 0 = overwrite, 1 = insert,
/// 2 = delete.
fn mutate(base: &[u8], edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut b = base.to_vec();
    for &(pos, kind, byte) in edits {
        if b.is_empty() {
            b.push(byte);
            continue;
        }
        let p = pos % b.len();
        match kind % 3 {
            0 => b[p] = byte,
            1 => b.insert(p, byte),
            _ => {
                b.remove(p);
            }
        }
    }
    b
}

/// A mixture that loaded must be valid: weights sum to 1, covariances symmetric.
fn check_mixture(m: &Mixture) {
    let s: f64 = m.weights().iter().sum();
    assert!((s - 1.0).abs() <= 1e-9);
    for g in m.components() {
        let d = g.dim();
        for i in 0..d {
            for j in 0..d {
                assert_eq!(g.cov_entry(i, j), g.cov_entry(j, i));
            }
        }
    }
}

fn edits() -> impl Strategy<Value = Vec<(usize, u8, u8)>> {
    prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn mixture_json_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200), e in edits()) {
        if let Ok(m) = Mixture::from_json_str(&String::from_utf8_lossy(&bytes)) { check_mixture(&m) }
        let mutated = mutate(valid_mixture_json().as_bytes(), &e);
        if let Ok(m) = Mixture::from_json_str(&String::from_utf8_lossy(&mutated)) { check_mixture(&m) }
    }

    #[test]
    fn mixture_postcard_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200), e in edits()) {
        if let Ok(m) = Mixture::from_postcard(&bytes) { check_mixture(&m) }
        let valid = Mixture::from_json_str(&valid_mixture_json()).unwrap().to_postcard();
        if let Ok(m) = Mixture::from_postcard(&mutate(&valid, &e)) { check_mixture(&m) }
    }

    #[test]
    fn scenario_json_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200), e in edits()) {
        let _ = Scenario::from_json_str(&String::from_utf8_lossy(&bytes));
        let valid = Scenario::paper_default().to_json_string();
        if let Ok(s) = Scenario::from_json_str(&String::from_utf8_lossy(&mutate(valid.as_bytes(), &e))) {
            prop_assert!(s.validate().is_ok());
            check_mixture(&s.initial);
        }
    }

    #[test]
    fn csv_logs_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200), e in edits()) {
        let _ = hilcps_dynamics::parse_log(&String::from_utf8_lossy(&bytes));
        let mutated = String::from_utf8_lossy(&mutate(valid_log().as_bytes(), &e)).into_owned();
        if let Ok(rows) = hilcps_dynamics::parse_log(&mutated) {
            prop_assert!(rows.iter().all(|r| r.t.is_finite() && r.state.iter().all(|v| v.is_finite())));
        }
        if let Ok(c) = hilcps::files::parse_csv_columns(&mutated, &["t", "alpha", "thrust"]) {
            prop_assert!(c.columns.iter().flatten().all(|v| v.is_finite()));
        }
    }
}
