//! `hilcps fit` end to end, and the default fit on the project's training fixture.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn fit_writes_the_model_and_its_report() {
    let out = std::env::temp_dir().join(format!("hilcps_fit_{}.json", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_hilcps"))
        .args(["fit", "--data"])
        .arg(root().join("fixtures/em/trap_data.csv"))
        .args(["--columns", "t,alpha,thrust", "--components", "3", "--output"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let _ = std::fs::remove_file(&out);
    let mix = gmm_core::Mixture::from_json_value(v.clone()).unwrap();
    assert_eq!(mix.len(), 3);
    assert!(v["log_likelihood"].as_f64().unwrap() > 2.8);
    assert!(v["converged"].as_bool().unwrap());
    assert!(v["n_iter"].as_u64().unwrap() >= 1);
    assert!(v["bic"].is_f64() && v["aic"].is_f64());
    assert_eq!(v["columns"], serde_json::json!(["t", "alpha", "thrust"]));
    assert_eq!(v["data_range"]["min"].as_array().unwrap().len(), 3);
    assert_eq!(v["covariance_type"], "full");
}

/// `--covariance-type`: the file records the type and stores full matrices of that
/// shape; BIC counts the type's parameters; an unknown type is an error naming the flag.
#[test]
fn fit_with_each_covariance_type() {
    let run = |ct: &str| {
        let out = std::env::temp_dir().join(format!("hilcps_fit_{ct}_{}.json", std::process::id()));
        let o = Command::new(env!("CARGO_BIN_EXE_hilcps"))
            .args(["fit", "--data"])
            .arg(root().join("fixtures/em/trap_data.csv"))
            .args(["--columns", "t,alpha,thrust", "--components", "3", "--covariance-type", ct, "--output"])
            .arg(&out)
            .output()
            .unwrap();
        let text = std::fs::read_to_string(&out).ok();
        let _ = std::fs::remove_file(&out);
        (o, text)
    };
    for (ct, n_params) in [("diag", 20usize), ("spherical", 14), ("tied", 17)] {
        let (o, text) = run(ct);
        assert!(o.status.success(), "{ct}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(&text.unwrap()).unwrap();
        assert_eq!(v["covariance_type"], ct);
        let mix = gmm_core::Mixture::from_json_value(v.clone()).unwrap();
        let c: Vec<&gmm_core::Gaussian> = mix.components().iter().collect();
        for g in &c {
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                match ct {
                    "tied" => assert_eq!(g.cov_entry(a, b), c[0].cov_entry(a, b)),
                    _ => assert_eq!(g.cov_entry(a, b), 0.0, "{ct}"),
                }
            }
            if ct == "spherical" {
                assert!((g.cov_entry(1, 1) - g.cov_entry(0, 0)).abs() <= 1e-12 * g.cov_entry(0, 0));
            }
        }
        let (ll, n) = (v["log_likelihood"].as_f64().unwrap(), v["n_samples"].as_f64().unwrap());
        let bic = -2.0 * ll * n + n_params as f64 * n.ln();
        assert!((v["bic"].as_f64().unwrap() - bic).abs() < 1e-6 * bic.abs(), "{ct}: bic");
    }
    let (o, _) = run("banana");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--covariance-type must be full, diag, spherical or tied, not \"banana\""), "{err}");
}

#[test]
fn fit_reports_the_bad_line() {
    let csv = std::env::temp_dir().join(format!("hilcps_bad_{}.csv", std::process::id()));
    std::fs::write(&csv, "t,alpha\n0,1\n1,2\n2,nan\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hilcps"))
        .args(["fit", "--data"])
        .arg(&csv)
        .args(["--columns", "t,alpha", "--components", "1", "--output", "/nonexistent/x.json"])
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&csv);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 4: column alpha"), "{err}");
}

/// The default fit on the training fixture reproduces `fixtures/model_m3.json` and is at
/// least as good as scikit-learn-style k-means on the raw data.
///
/// `fixtures/model_m3.json` is `hilcps fit --data fixtures/pilot_train.csv --columns
/// t,alpha,thrust --components 3 --input-model independent --output
/// fixtures/model_m3.json` (the paper's model: the same mixture, no input process). The good optimum,
/// 2.214362 nats/sample, is scikit-learn's best of 20 standardised k-means fits
/// (`fixtures/scale_trap.py`, recorded in `fixtures/README.md`).
#[test]
fn default_fit_on_the_training_fixture() {
    let csv = root().join("fixtures/pilot_train.csv");
    let cols = hilcps::files::read_csv_columns(&csv, &["t", "alpha", "thrust"]).expect("fixtures/pilot_train.csv");
    let data = gmm_em::Dataset::from_columns(&cols.columns).unwrap();
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("fixtures/model_m3.json")).expect("model_m3.json"))
            .unwrap();
    let fit = gmm_em::GmmParams::new(3).fit(&data).unwrap();
    let ll = fit.report().log_likelihood;
    assert!((ll - model["log_likelihood"].as_f64().unwrap()).abs() < 1e-9, "{ll} vs model_m3.json");
    let raw = gmm_em::GmmParams::sklearn_like(3).fit(&data).unwrap().report().log_likelihood;
    println!("default {ll}, k-means on raw data {raw}");
    assert!(ll >= 2.214362 - 1e-4, "default {ll} misses the good optimum 2.214362");
    assert!(raw <= ll - 0.1, "k-means on the raw data ({raw}) is not in the scale trap");
}

/// `fixtures/model_m3_latent.json` is `hilcps fit --data fixtures/pilot_train.csv
/// --columns t,alpha,thrust --components 3 --output fixtures/model_m3_latent.json`
/// (the default fit with the input process chosen from the trials): the command
/// reproduces it.
#[test]
fn the_latent_fixture_is_what_the_default_fit_writes() {
    let out = std::env::temp_dir().join(format!("hilcps_latent_{}.json", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_hilcps"))
        .args(["fit", "--data"])
        .arg(root().join("fixtures/pilot_train.csv"))
        .args(["--columns", "t,alpha,thrust", "--components", "3", "--output"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (got, want) = (read(&out), read(&root().join("fixtures/model_m3_latent.json")));
    let _ = std::fs::remove_file(&out);
    assert_eq!(got["input_process"]["selection"]["chosen"], want["input_process"]["selection"]["chosen"]);
    fn close(a: &serde_json::Value, b: &serde_json::Value, path: &str) {
        match (a, b) {
            (serde_json::Value::Number(x), serde_json::Value::Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{path}: {x} vs {y}");
            }
            (serde_json::Value::Array(x), serde_json::Value::Array(y)) => {
                assert_eq!(x.len(), y.len(), "{path}");
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    close(p, q, &format!("{path}[{i}]"));
                }
            }
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                assert_eq!(x.len(), y.len(), "{path}");
                for (k, p) in x {
                    close(p, &y[k], &format!("{path}.{k}"));
                }
            }
            _ => assert_eq!(a, b, "{path}"),
        }
    }
    close(&got, &want, "model");
}

/// `--components auto` (and a range) fits every count and keeps the smallest BIC, with
/// the table in the report; bad ranges and ranges the data cannot support are errors
/// that write nothing.
#[test]
fn components_by_bic_from_a_range() {
    let out = std::env::temp_dir().join(format!("hilcps_auto_{}.json", std::process::id()));
    let _ = std::fs::remove_file(&out);
    let data = root().join("fixtures/pilot_train.csv");
    let run = |components: &str, data: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_hilcps"))
            .args(["fit", "--data", data.to_str().unwrap(), "--columns", "t,alpha,thrust", "--components", components])
            .args(["--input-model", "independent", "--output", out.to_str().unwrap()])
            .output()
            .unwrap()
    };
    let o = run("2..4", &data);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let sel = &v["component_selection"];
    let table = sel["candidates"].as_array().unwrap();
    assert_eq!(table.iter().map(|c| c["components"].as_u64().unwrap()).collect::<Vec<_>>(), vec![2, 3, 4]);
    let best = table.iter().min_by(|a, b| a["bic"].as_f64().unwrap().total_cmp(&b["bic"].as_f64().unwrap())).unwrap();
    assert_eq!(sel["chosen"], best["components"]);
    assert_eq!(v["weights"].as_array().unwrap().len() as u64, sel["chosen"].as_u64().unwrap());
    assert_eq!(v["bic"], best["bic"]);
    // The single count gives the same fit as before, without a table.
    let o = run("3", &data);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(v.get("component_selection").is_none());
    std::fs::remove_file(&out).unwrap();
    let tiny = std::env::temp_dir().join(format!("hilcps_tiny_{}.csv", std::process::id()));
    std::fs::write(&tiny, "t,alpha,thrust\n0,1,2\n1,2,1\n2,2.5,0\n").unwrap();
    for (components, data, want) in [
        ("0..3", data.as_path(), "--components must be"),
        ("4..2", data.as_path(), "--components must be"),
        ("many", data.as_path(), "--components must be"),
        ("5..8", tiny.as_path(), "3 distinct rows are fewer than the smallest model's 5 components"),
    ] {
        let o = run(components, data);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{components}: {err}");
        assert!(!out.exists(), "{components}: an output was written");
    }
    std::fs::remove_file(&tiny).unwrap();
}

/// More components than distinct rows, and a constant column under full covariances:
/// errors that say what is wrong (the column by its name); diag fits the constant column.
#[test]
fn fit_rejects_duplicates_and_a_constant_column() {
    let id = std::process::id();
    let fit = |csv: &str, name: &str, extra: &[&str]| {
        let (data, out) = (
            std::env::temp_dir().join(format!("hilcps_{name}_{id}.csv")),
            std::env::temp_dir().join(format!("hilcps_{name}_{id}.json")),
        );
        std::fs::write(&data, csv).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_hilcps"))
            .args(["fit", "--data"])
            .arg(&data)
            .args(["--columns", "t,alpha,thrust", "--output"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        let written = out.exists();
        let _ = (std::fs::remove_file(&data), std::fs::remove_file(&out));
        (o.status.success(), String::from_utf8_lossy(&o.stderr).into_owned(), written)
    };
    let dup = "t,alpha,thrust\n0,1,2\n0,1,2\n1,2,1\n1,2,1\n0,1,2\n";
    let (ok, err, written) = fit(dup, "dup", &["--components", "3"]);
    assert!(!ok && !written);
    assert!(err.contains("the data has only 2 distinct rows, fewer than the 3 components asked for"), "{err}");
    let mut constant = String::from("t,alpha,thrust\n");
    for i in 0..50 {
        constant.push_str(&format!("{},{},0.25\n", i as f64 * 0.1, (i as f64 * 0.7).sin()));
    }
    let (ok, err, written) = fit(&constant, "const", &["--components", "2"]);
    assert!(!ok && !written);
    assert!(err.contains("column thrust is constant (every value is 0.25)"), "{err}");
    assert!(err.contains("--covariance-type diag"), "{err}");
    let (ok, err, _) = fit(&constant, "const_diag", &["--components", "2", "--covariance-type", "diag"]);
    assert!(ok, "{err}");
}
