//! The CLI end to end: output forms, moments kept, bad input refused cleanly.

use std::path::{Path, PathBuf};
use std::process::Command;

fn hilcps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hilcps"))
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(rel)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilcps-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn reduces_to_the_asked_count_and_keeps_moments() {
    let dir = scratch("ok");
    let out = dir.join("reduced.json");
    let status = hilcps()
        .args(["reduce", "--input"])
        .arg(fixture("runnalls/mix12_6d.json"))
        .args(["--max-components", "4", "--output"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let reduced = gmm_core::Mixture::from_json_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let original =
        gmm_core::Mixture::from_json_str(&std::fs::read_to_string(fixture("runnalls/mix12_6d.json")).unwrap()).unwrap();
    assert_eq!(reduced.len(), 4);
    for (a, b) in reduced.covariance().iter().zip(original.covariance()) {
        assert!((a - b).abs() < 1e-12 * b.abs().max(1.0));
    }
    // Postcard output, and a threshold given in the `--flag=-x` form.
    let pc = dir.join("reduced.postcard");
    let status = hilcps()
        .args(["reduce", "--input"])
        .arg(&out)
        .args(["--max-components", "2", "--threshold=-1.5", "--output"])
        .arg(&pc)
        .status()
        .unwrap();
    assert!(status.success());
    // A negative threshold refuses every merge: the 4 components stay.
    assert_eq!(gmm_core::Mixture::from_postcard(&std::fs::read(&pc).unwrap()).unwrap().len(), 4);
}

#[test]
fn bad_input_fails_with_a_message_and_no_output_file() {
    let dir = scratch("bad");
    let cases = [
        ("nan.json", "{\"weights\": [1.0], \"means\": [[0, NaN]], \"covariances\": [[[1, 0], [0, 1]]]}", "line 1"),
        ("weights.json", "{\"weights\": [0.4, 0.4], \"means\": [[0], [1]], \"covariances\": [[[1]], [[1]]]}", "sum"),
        (
            "indefinite.json",
            "{\"weights\": [1.0], \"means\": [[0, 0]], \"covariances\": [[[1, 2], [2, 1]]]}",
            "semi-definite",
        ),
        ("shape.json", "{\"weights\": [1.0], \"means\": [[0, 0]], \"covariances\": [[[1, 0]]]}", "component 0"),
        ("empty.json", "", "JSON"),
    ];
    for (name, text, needle) in cases {
        let input = dir.join(name);
        std::fs::write(&input, text).unwrap();
        let out = dir.join(format!("{name}.out.json"));
        let o = hilcps()
            .args(["reduce", "--input"])
            .arg(&input)
            .args(["--max-components", "1", "--output"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{name} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(name), "{name}: error does not name the file: {err}");
        assert!(err.contains(needle), "{name}: error does not say `{needle}`: {err}");
        assert!(!out.exists(), "{name}: an output file was written");
    }
    let o = hilcps().args(["reduce", "--input", "/nonexistent.json", "--max-components", "0"]).output().unwrap();
    assert!(!o.status.success());
}

#[test]
fn condition_prints_one_object_per_value() {
    let o = hilcps()
        .args(["condition", "--model"])
        .arg(fixture("gmr/model.json"))
        .args(["--given", "0", "--at=-5,0.04,100"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 3);
    assert_eq!(arr[1]["at"][0].as_f64(), Some(0.04));
    let w: f64 = arr[2]["weights"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).sum();
    assert!((w - 1.0).abs() < 1e-15);
    assert_eq!(arr[0]["means"][0].as_array().unwrap().len(), 2);
    assert_eq!(arr[0]["covariance"].as_array().unwrap().len(), 2);
    // Conditioning on every dimension, or on one out of range, is refused.
    for given in ["0,1,2", "3"] {
        let o = hilcps()
            .args(["condition", "--model"])
            .arg(fixture("gmr/model.json"))
            .args(["--given", given, "--at", "1"])
            .output()
            .unwrap();
        assert!(!o.status.success(), "--given {given} accepted");
    }
}

#[test]
fn prob_prints_the_box_mass_and_refuses_bad_boxes() {
    let dir = scratch("prob");
    let mix = dir.join("g.json");
    std::fs::write(&mix, r#"{"weights": [1.0], "means": [[0.3, -0.2]], "covariances": [[[1.0, 0.6], [0.6, 2.0]]]}"#)
        .unwrap();
    let run = |args: &[&str]| hilcps().args(["prob", "--input"]).arg(&mix).args(args).output().unwrap();
    let o = run(&["--dims", "0,1", "--lower=-inf,-inf", "--upper=inf,inf"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["probability"].as_f64(), Some(1.0));
    assert!(v.get("error_estimate").is_none());
    let o = run(&["--dims", "0", "--lower=-7", "--upper=-6"]);
    let p = serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["probability"].as_f64().unwrap();
    // P(-7.3 < Z < -6.3) for the standardised first coordinate.
    assert!(p > 1e-11 && p < 2e-10, "{p}");
    for bad in [&["--dims", "0", "--lower=1", "--upper=0"][..], &["--dims", "2", "--lower=0", "--upper=1"][..]] {
        assert!(!run(bad).status.success(), "{bad:?} accepted");
    }
}

#[test]
fn scenario_predict_and_simulate_work_together() {
    let dir = scratch("predict");
    let scn = dir.join("scenario.json");
    assert!(hilcps().args(["scenario", "--output"]).arg(&scn).status().unwrap().success());
    let pred = dir.join("pred.json");
    let o = hilcps()
        .args(["predict", "--model"])
        .arg(fixture("gmr/model.json"))
        .arg("--scenario")
        .arg(&scn)
        .args(["--horizon", "0.4", "--max-components", "5", "--output"])
        .arg(&pred)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&pred).unwrap()).unwrap();
    let steps = v["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 11);
    assert_eq!(v["dt"].as_f64(), Some(0.04));
    assert!(steps[10]["mixture"]["weights"].as_array().unwrap().len() <= 5);
    assert!(steps[10]["collision_probability"].as_f64().unwrap() >= 0.0);
    gmm_core::Mixture::from_json_value(steps[10]["mixture"].clone()).unwrap();
    // Monte-Carlo CSV, model-consistent and uniform; the same seed gives the same file.
    let csv = dir.join("mc.csv");
    let sim = |out: &Path, extra: &[&str]| {
        hilcps()
            .args(["simulate", "--model"])
            .arg(fixture("gmr/model.json"))
            .args(["--samples", "50", "--horizon", "0.4", "--times", "0.2,0.4", "--seed", "9", "--output"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(sim(&csv, &[]).status.success());
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("sample,k,t,px,py,theta,vx,vy,omega\n"));
    assert_eq!(text.lines().count(), 1 + 50 * 2);
    let again = dir.join("mc2.csv");
    assert!(sim(&again, &[]).status.success());
    assert_eq!(std::fs::read(&again).unwrap(), text.as_bytes());
    assert!(sim(&dir.join("u.csv"), &["--uniform-inputs"]).status.success());
    // Errors: a report time beyond the horizon, no model without --uniform-inputs.
    let beyond = hilcps()
        .args(["simulate", "--samples", "5", "--uniform-inputs", "--horizon", "0.4", "--times", "1", "--output"])
        .arg(dir.join("x.csv"))
        .output()
        .unwrap();
    assert!(!beyond.status.success() && !dir.join("x.csv").exists());
    let no_model = hilcps().args(["simulate", "--samples", "5", "--output"]).arg(dir.join("y.csv")).output().unwrap();
    assert!(String::from_utf8_lossy(&no_model.stderr).contains("--model"));
    // A bad scenario file is named in the error.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"dt\": 0.04}").unwrap();
    let o = hilcps()
        .args(["predict", "--model"])
        .arg(fixture("gmr/model.json"))
        .arg("--scenario")
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("bad.json"));
}

#[test]
fn plot_draws_predictions_and_samples_and_names_bad_files() {
    let dir = scratch("plot");
    let pred = dir.join("pred.json");
    let ok = hilcps()
        .args(["predict", "--model"])
        .arg(fixture("model_m3.json"))
        .args(["--horizon", "1.6", "--output"])
        .arg(&pred)
        .status()
        .unwrap();
    assert!(ok.success());
    let o =
        hilcps().args(["plot", "--input"]).arg(&pred).args(["--times", "0,1.5", "--out"]).arg(&dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(&std::fs::read(dir.join("prediction.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let csv = dir.join("mc.csv");
    let ok = hilcps()
        .args(["simulate", "--uniform-inputs", "--samples", "200", "--horizon", "1.6", "--times", "1.5", "--output"])
        .arg(&csv)
        .status()
        .unwrap();
    assert!(ok.success());
    assert!(hilcps().args(["plot", "--input"]).arg(&csv).arg("--out").arg(&dir).status().unwrap().success());
    assert!(dir.join("samples.png").exists());
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "sample,k,t,px,py,theta,vx,vy,omega\n0,1,0.04,1,2,3\n").unwrap();
    let o = hilcps().args(["plot", "--input"]).arg(&bad).arg("--out").arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("bad.csv") && err.contains("line 2"), "{err}");
}

#[test]
fn condition_on_several_dimensions_reads_points_from_a_csv() {
    let dir = scratch("atfile");
    let points = dir.join("points.csv");
    std::fs::write(&points, "t,alpha\n0.5,0.01\n2.0,-0.02\n").unwrap();
    let o = hilcps()
        .args(["condition", "--model"])
        .arg(fixture("model_m3.json"))
        .args(["--given", "0,1", "--at-file"])
        .arg(&points)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 2);
    assert_eq!(v[1]["at"], serde_json::json!([2.0, -0.02]));
    assert_eq!(v[0]["mean"].as_array().unwrap().len(), 1);
    // A bad row is reported with its line.
    std::fs::write(&points, "0.5,0.01\n2.0\n").unwrap();
    let o = hilcps()
        .args(["condition", "--model"])
        .arg(fixture("model_m3.json"))
        .args(["--given", "0,1", "--at-file"])
        .arg(&points)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("points.csv: line 2"), "{err}");
}
