//! `hilcps fit` with trials: the input process on a generic system (a 2-D single
//! integrator whose inputs are velocities, logs with their own column names), and the
//! errors for trials it cannot use.

use std::path::{Path, PathBuf};
use std::process::Command;

fn hilcps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hilcps"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilcps-process-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Hand-drawn-like demonstrations: each trial's velocity is a smooth curve with its own
/// amplitude and phase plus correlated noise, integrated into positions.
fn demonstrations(trials: usize) -> String {
    let dt = 0.05;
    let mut out = String::from("demo,t,vx,vy,x,y\n");
    let mut state = 12345u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for j in 0..trials {
        let (amp, phase) = (0.8 + 0.4 * uniform(), 0.5 * (uniform() - 0.5));
        let (mut x, mut y) = (uniform() - 0.5, uniform() - 0.5);
        let (mut nx, mut ny) = (0.0, 0.0);
        for k in 0..60 {
            let t = k as f64 * dt;
            nx = 0.8 * nx + 0.05 * (uniform() - 0.5);
            ny = 0.8 * ny + 0.05 * (uniform() - 0.5);
            let vx = amp * (t + phase).cos() + nx;
            let vy = 1.0 - 0.5 * amp * t + ny;
            out.push_str(&format!("d{j},{t},{vx},{vy},{x},{y}\n"));
            x += dt * vx;
            y += dt * vy;
        }
    }
    out
}

fn fit(data: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    hilcps()
        .args(["fit", "--data"])
        .arg(data)
        .args(["--columns", "t,vx,vy", "--components", "2", "--output"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_single_integrator_gets_a_fitted_process_and_predicts_with_it() {
    let dir = scratch("integrator");
    let data = dir.join("demos.csv");
    std::fs::write(&data, demonstrations(12)).unwrap();
    let model = dir.join("model.json");
    let o = fit(&data, &model, &["--trial-column", "demo"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let p = &v["input_process"];
    let sel = &p["selection"];
    assert_eq!(sel["trials"], 12);
    let candidates = sel["candidates"].as_array().unwrap();
    assert_eq!(candidates[0]["name"], "independent");
    for key in ["cv_integral_score", "cv_lookahead_score", "cv_score"] {
        assert!(candidates.iter().all(|c| c[key].as_f64().is_some_and(f64::is_finite)), "{key}");
    }
    // The chosen candidate has the best held-out score, the mean of the two, among the
    // candidates; or, among the variants of the best one (scale classes, a condition
    // interval) whose gain over it is more than its standard error, the best.
    let num = |c: &serde_json::Value, k: &str| c[k].as_f64().unwrap();
    let is_variant = |c: &&serde_json::Value| num(c, "scale_spread") > 0.0 || num(c, "condition_interval") > 0.0;
    let plain =
        candidates.iter().filter(|c| !is_variant(c)).map(|c| num(c, "cv_score")).fold(f64::NEG_INFINITY, f64::max);
    let variants: Vec<&serde_json::Value> = candidates.iter().filter(is_variant).collect();
    assert!(!variants.is_empty(), "the best candidate is latent: its variants are tried");
    for c in &variants {
        let gain = num(c, "cv_gain");
        assert!((gain - (num(c, "cv_score") - plain)).abs() < 1e-9, "{}: gain {gain}", c["name"]);
        assert!(num(c, "cv_gain_se") > 0.0);
    }
    let kept = variants.iter().filter(|c| num(c, "cv_gain") > num(c, "cv_gain_se")).map(|c| num(c, "cv_score"));
    let best = kept.fold(None, |b: Option<f64>, x| Some(b.map_or(x, |b| b.max(x)))).unwrap_or(plain);
    let chosen = candidates.iter().find(|c| c["name"] == sel["chosen"]).unwrap();
    assert_eq!(num(chosen, "cv_score"), best);
    let (a, b) = (num(chosen, "cv_integral_score"), num(chosen, "cv_lookahead_score"));
    assert!((best - 0.5 * (a + b)).abs() < 1e-12);
    // A 2-D single integrator x' = x + dt u, from the first demonstration's start.
    let scn = dir.join("scenario.json");
    std::fs::write(
        &scn,
        r#"{"dt": 0.05, "system": {"A": [[1, 0], [0, 1]], "B": [[0.05, 0], [0, 0.05]]},
            "initial": {"weights": [1], "means": [[0.1, -0.2]], "covariances": [[[1e-4, 0], [0, 1e-4]]]},
            "horizon": 2.0, "max_components": 8,
            "danger_zone": {"dims": [0, 1], "lower": [0.5, 1.0], "upper": [2.0, 3.0]}}"#,
    )
    .unwrap();
    let pred = dir.join("pred.json");
    let o = hilcps()
        .args(["predict", "--model"])
        .arg(&model)
        .arg("--scenario")
        .arg(&scn)
        .arg("--output")
        .arg(&pred)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pred).unwrap()).unwrap();
    assert_eq!(v["input_process"], p["kind"]);
    let steps = v["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 41);
    let last = gmm_core::Mixture::from_json_value(steps[40]["mixture"].clone()).unwrap();
    assert_eq!(last.dim(), 2, "the state's mixture, the latent state marginalised out");
    assert!(last.len() <= 8);
    assert!(last.covariance().iter().all(|c| c.is_finite()));
    let pc = steps[40]["collision_probability"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&pc));
    // The paper's model on request, from the same log.
    let ind = dir.join("independent.json");
    assert!(fit(&data, &ind, &["--trial-column", "demo", "--input-model", "independent"]).status.success());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&ind).unwrap()).unwrap();
    assert_eq!(v["input_process"]["kind"], "independent");
}

#[test]
fn a_log_without_trials_gets_the_independent_model_and_a_warning() {
    let dir = scratch("notrial");
    let data = dir.join("demos.csv");
    std::fs::write(&data, demonstrations(4)).unwrap();
    let model = dir.join("model.json");
    // The trials are in column "demo"; the default trial column "trial" is absent.
    let o = fit(&data, &model, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no `trial` column"));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(v["input_process"]["kind"], "independent");
    assert!(v["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("independent")));
}

#[test]
fn trials_it_cannot_use_are_named_with_their_line() {
    let dir = scratch("bad");
    let good = demonstrations(4);
    let lines: Vec<&str> = good.lines().collect();
    let cases: Vec<(&str, String, &str)> = vec![
        // Line 62 starts trial d1; swap two of its rows' times.
        (
            "unsorted.csv",
            {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[63] = l[63].replacen("0.1,", "0.01,", 1);
                l.join("\n") + "\n"
            },
            "trial d1, line 64: time 0.01 is not after the trial's previous time 0.05",
        ),
        (
            "short.csv",
            {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l.push("d9,0,1,1,0,0".into());
                l.push("d9,0.05,1,1,0,0".into());
                l.join("\n") + "\n"
            },
            "trial d9, line 242: 2 rows; the input process needs at least 3",
        ),
        (
            "nan.csv",
            {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                let mut f: Vec<&str> = l[10].split(',').collect();
                f[2] = "NaN";
                l[10] = f.join(",");
                l.join("\n") + "\n"
            },
            "line 11: column vx: \"NaN\" is not a finite number",
        ),
        (
            "constant.csv",
            {
                let mut out = String::from("demo,t,vx,vy\n");
                for j in 0..4 {
                    for k in 0..10 {
                        // vx constant within each trial, not over all of them (a column
                        // constant over the whole file is the EM fit's error).
                        let vx = 0.5 * (j + 1) as f64;
                        out.push_str(&format!("d{j},{},{vx},{}\n", k as f64 * 0.1, k as f64 * 0.01 * (j + 1) as f64));
                    }
                }
                out
            },
            "input 0 never changes within a trial: it has zero residual variance",
        ),
    ];
    for (name, text, needle) in cases {
        let data = dir.join(name);
        std::fs::write(&data, text).unwrap();
        let model = dir.join(format!("{name}.json"));
        let o = fit(&data, &model, &["--trial-column", "demo"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name} accepted");
        assert!(err.contains(name), "{name}: the error does not name the file: {err}");
        assert!(err.contains(needle), "{name}: the error does not say `{needle}`: {err}");
        assert!(!model.exists(), "{name}: a model was written");
    }
}

/// `--process-*` narrow the candidates (every one scored is of the kinds asked), and
/// settings no candidate survives, or that name nothing, are errors naming the option.
#[test]
fn the_process_options_narrow_the_candidates() {
    let dir = scratch("narrow");
    let data = dir.join("demos.csv");
    std::fs::write(&data, demonstrations(8)).unwrap();
    let model = dir.join("model.json");
    let o = fit(
        &data,
        &model,
        &[
            "--trial-column",
            "demo",
            "--process-factors",
            "1",
            "--process-priors",
            "clusters:2",
            "--process-remainders",
            "increments",
            "--process-scales",
            "0.5",
            "--condition-rows",
            "4",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let names: Vec<&str> = v["input_process"]["selection"]["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    // The scale classes and the condition interval are tried on the best candidate
    // when it is a latent one: each alone and together.
    let latent = "factors 1, prior clusters(2), remainder increments";
    let candidates = v["input_process"]["selection"]["candidates"].as_array().unwrap();
    let first_two = candidates[1]["cv_score"].as_f64().unwrap() > candidates[0]["cv_score"].as_f64().unwrap();
    assert_eq!(names.len(), if first_two { 5 } else { 2 }, "{names:?}");
    assert_eq!(names[..2], ["independent", latent]);
    if first_two {
        let every = candidates[2]["condition_interval"].as_f64().unwrap();
        assert!(every > 0.0, "{names:?}");
        let interval = format!("conditioned every {every:.4} s");
        let want = [
            format!("{latent}, {interval}"),
            format!("{latent}, scales pair(0.5)"),
            format!("{latent}, scales pair(0.5), {interval}"),
        ];
        assert_eq!(names[2..], want, "{names:?}");
        let chosen = v["input_process"]["selection"]["chosen"].as_str().unwrap();
        let written = v["input_process"].get("condition_interval").and_then(|x| x.as_f64()).unwrap_or(0.0);
        assert_eq!(written > 0.0, chosen.contains("conditioned every"), "{chosen}");
    }
    for (extra, needle) in [
        (["--process-factors", "500"], "no candidate factor count is below"),
        (["--process-priors", "kde:2"], "prior bandwidth 2 is not a number in [0, 1]"),
        (["--process-priors", "uniform"], "--process-priors: \"uniform\" is not gaussian, kde:H or clusters:K"),
        (["--process-remainders", "pink"], "--process-remainders: \"pink\" is not white, ar1 or increments"),
        (["--process-scales", "1.5"], "--process-scales: \"1.5\" is not a number in (0, 1) (or none)"),
        (["--condition-rows", "0"], "--condition-rows: \"0\" is not a whole number >= 1 (or none)"),
    ] {
        let out = dir.join("bad.json");
        let o = fit(&data, &out, &[&["--trial-column", "demo"][..], &extra[..]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(needle), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}: a model was written");
    }
}
