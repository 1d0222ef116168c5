//! Accuracy against the mpmath references in
//! `fixtures/region/region_reference.json` (made by
//! `fixtures/region/make_region_fixtures.py`).
//!
//! Targets: bivariate absolute error <= 1e-15 everywhere and relative error
//! <= 1e-10 wherever P >= 1e-300 (and the same 1e-10 on `ln P` for the log
//! form, including cases that underflow); 1-D functions to ~1e-14 relative.

use gmm_core::region::{
    BVN_FAST_ABS_ERROR, bvn_rect, bvn_rect_within, log_bvn_rect, log_norm_cdf, log_norm_interval, mvn_rect_qmc,
    norm_cdf, norm_interval,
};
use serde_json::Value;

fn load() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/region/region_reference.json");
    let text = std::fs::read_to_string(path).expect("fixture file missing: run the generator");
    serde_json::from_str(&text).expect("fixture file is not valid JSON")
}

/// A bound or reference: a JSON number, or a string (decimal, "inf", "-inf").
fn num(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().expect("number"),
        Value::String(s) => match s.as_str() {
            "inf" => f64::INFINITY,
            "-inf" => f64::NEG_INFINITY,
            // Rust's float parsing is correctly rounded.
            s => s.parse().expect("decimal string"),
        },
        other => panic!("unexpected JSON value {other}"),
    }
}

fn pair(v: &Value) -> [f64; 2] {
    [num(&v[0]), num(&v[1])]
}

fn rel(got: f64, want: f64) -> f64 {
    if got == want { 0.0 } else { ((got - want) / want).abs() }
}

#[test]
fn normal_cdf_matches_reference() {
    let data = load();
    let mut worst = 0.0_f64;
    for c in data["cdf"].as_array().expect("cdf cases") {
        let x = num(&c["x"]);
        let p = num(&c["cdf"]);
        let lp = num(&c["ln_cdf"]);
        if p >= 1e-300 {
            let e = rel(norm_cdf(x), p);
            worst = worst.max(e);
            assert!(e < 1e-14, "Phi({x}) = {} want {p} (rel {e:e})", norm_cdf(x));
        }
        let e = rel(log_norm_cdf(x), lp);
        assert!(e < 1e-14, "ln Phi({x}) = {} want {lp} (rel {e:e})", log_norm_cdf(x));
    }
    eprintln!("norm_cdf worst relative error: {worst:e}");
}

#[test]
fn normal_interval_matches_reference() {
    let data = load();
    let mut worst = 0.0_f64;
    for c in data["interval"].as_array().expect("interval cases") {
        let (a, b) = (num(&c["a"]), num(&c["b"]));
        let p = num(&c["p"]);
        let lp = num(&c["ln_p"]);
        if p >= 1e-300 {
            let got = norm_interval(a, b);
            let e = rel(got, p);
            worst = worst.max(e);
            assert!(e < 1e-13, "P({a} < Z < {b}) = {got} want {p} (rel {e:e})");
        }
        // ln P to 1e-13 absolute, i.e. P to 1e-13 relative, at any scale.
        let got = log_norm_interval(a, b);
        let d = if got == lp { 0.0 } else { (got - lp).abs() };
        assert!(d < 1e-13 * lp.abs().max(1.0), "ln P({a},{b}) = {got} want {lp}");
    }
    eprintln!("norm_interval worst relative error: {worst:e}");
}

#[test]
fn bivariate_matches_reference() {
    let data = load();
    let cases = data["bvn"].as_array().expect("bvn cases");
    assert!(cases.len() > 100, "too few bivariate cases");
    let (mut worst_rel, mut worst_abs, mut worst_log) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut failures = Vec::new();
    for c in cases {
        let (lo, hi, rho) = (pair(&c["lower"]), pair(&c["upper"]), num(&c["rho"]));
        let p = num(&c["p"]);
        let got = bvn_rect(lo, hi, rho);
        let abs = (got - p).abs();
        worst_abs = worst_abs.max(abs);
        let r = if p >= 1e-300 { rel(got, p) } else { 0.0 };
        worst_rel = worst_rel.max(r);
        if r > 1e-12 {
            eprintln!("  rel {r:.1e}: {lo:?} {hi:?} rho={rho} p={p:e}");
        }
        if abs > 1e-15 || r > 1e-10 {
            failures.push(format!("{lo:?} {hi:?} rho={rho}: got {got:e} want {p:e} rel {r:e}"));
        }
        let lp = num(&c["ln_p"]);
        if lp.is_finite() {
            let lgot = log_bvn_rect(lo, hi, rho);
            let d = (lgot - lp).abs();
            worst_log = worst_log.max(d);
            if d.is_nan() || d > 1e-10 {
                failures.push(format!("ln {lo:?} {hi:?} rho={rho}: got {lgot} want {lp}"));
            }
        }
    }
    eprintln!(
        "bvn_rect: {} cases, worst rel {worst_rel:e}, worst abs {worst_abs:e}, worst |d ln P| {worst_log:e}",
        cases.len()
    );
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

/// Asked only for an absolute error of [`BVN_FAST_ABS_ERROR`], a box takes Genz's
/// inclusion-exclusion at any size, tails and strong correlations included: it is
/// within that of every reference (its worst is 3.3e-16), and asked for nothing (`0`)
/// it is [`bvn_rect`] to the bit.
#[test]
fn the_fast_path_is_within_its_absolute_error_of_every_reference() {
    let data = load();
    let mut worst = 0.0_f64;
    for c in data["bvn"].as_array().expect("bvn cases") {
        let (lo, hi, rho) = (pair(&c["lower"]), pair(&c["upper"]), num(&c["rho"]));
        let p = num(&c["p"]);
        let got = bvn_rect_within(lo, hi, rho, BVN_FAST_ABS_ERROR);
        let abs = (got - p).abs();
        worst = worst.max(abs);
        assert!(abs <= BVN_FAST_ABS_ERROR, "{lo:?} {hi:?} rho={rho}: got {got:e} want {p:e}");
        assert_eq!(bvn_rect_within(lo, hi, rho, 0.0).to_bits(), bvn_rect(lo, hi, rho).to_bits());
    }
    eprintln!("fast path: worst abs {worst:e}");
}

#[test]
fn qmc_within_error_estimate_of_reference() {
    let data = load();
    for c in data["mvn"].as_array().expect("mvn cases") {
        let lo: Vec<f64> = c["lower"].as_array().expect("lower").iter().map(num).collect();
        let hi: Vec<f64> = c["upper"].as_array().expect("upper").iter().map(num).collect();
        let l: Vec<f64> = c["chol"].as_array().expect("chol").iter().map(num).collect();
        let p = num(&c["p"]);
        let (est, err) = mvn_rect_qmc(&lo, &hi, &l, 4000, 12, 2024);
        let name = c["name"].as_str().unwrap_or("?");
        eprintln!("{name}: est {est} ref {p} |diff| {:e} err {err:e}", (est - p).abs());
        assert!(err > 0.0 && err < 2e-3, "{name}: error estimate {err}");
        assert!((est - p).abs() <= err, "{name}: est {est} ref {p} err {err}");
    }
}
