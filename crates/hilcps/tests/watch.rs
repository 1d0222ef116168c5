//! `hilcps watch`: the online predictor over JSON lines, against `hilcps predict`, and
//! what it does with lines it cannot use.

use serde_json::{Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilcps-watch-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `hilcps watch` with `args` on `input`; returns the exit status and the lines.
fn watch(args: &[&str], input: &[u8]) -> (std::process::ExitStatus, Vec<Value>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hilcps"))
        .arg("watch")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect();
    (out.status, lines, String::from_utf8_lossy(&out.stderr).into_owned())
}

const X0: [f64; 6] = [0.2, 0.1, 0.01, 0.05, 1.1, 0.0];

/// The first line at the start time with no history is `hilcps predict` from that state
/// (a scenario whose initial state is the same point mass), to 1e-12.
#[test]
fn the_first_line_is_the_batch_prediction() {
    let dir = scratch("consistency");
    for model in ["model_m3.json", "model_m3_latent.json"] {
        let model = root().join("fixtures").join(model);
        let scenario_text = Command::new(env!("CARGO_BIN_EXE_hilcps")).arg("scenario").output().unwrap().stdout;
        let mut scenario: Value = serde_json::from_slice(&scenario_text).unwrap();
        scenario["initial"] = json!({"weights": [1.0], "means": [X0], "covariances": [vec![vec![0.0; 6]; 6]]});
        let scn = dir.join("scenario.json");
        std::fs::write(&scn, scenario.to_string()).unwrap();
        let pred = dir.join("pred.json");
        let o = Command::new(env!("CARGO_BIN_EXE_hilcps"))
            .args(["predict", "--model", model.to_str().unwrap(), "--scenario", scn.to_str().unwrap()])
            .args(["--output", pred.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let pred: Value = serde_json::from_str(&std::fs::read_to_string(&pred).unwrap()).unwrap();
        let steps = pred["steps"].as_array().unwrap();
        let line = json!({"t": 0.0, "state": X0}).to_string() + "\n";
        let args = ["--model", model.to_str().unwrap(), "--scenario", scn.to_str().unwrap(), "--ahead", "1,4"];
        let (status, lines, err) = watch(&args, line.as_bytes());
        assert!(status.success(), "{err}");
        assert_eq!(lines.len(), 1);
        let l = &lines[0];
        let max = steps.iter().map(|s| s["collision_probability"].as_f64().unwrap()).fold(0.0, f64::max);
        assert!((l["collision_probability"].as_f64().unwrap() - max).abs() <= 1e-12);
        let first = steps.iter().find(|s| s["collision_probability"].as_f64().unwrap() > 0.05).map(|s| s["t"].clone());
        assert_eq!(l["first_risk_t"], first.unwrap_or(Value::Null));
        assert_eq!(l["alarm"], json!(l["first_risk_t"] != Value::Null));
        for (ahead, k) in l["ahead"].as_array().unwrap().iter().zip([25, 100]) {
            assert_eq!(ahead["t"], steps[k]["t"]);
            close(&ahead["mixture"], &steps[k]["mixture"], 1e-12);
            let (a, b) =
                (ahead["collision_probability"].as_f64().unwrap(), steps[k]["collision_probability"].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12);
        }
        assert!(l["latency_us"].as_f64().unwrap() > 0.0);
    }
}

/// Every number of two JSON values of the same shape within `tol`.
fn close(a: &Value, b: &Value, tol: f64) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= tol * (1.0 + y.abs()), "{x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).for_each(|(x, y)| close(x, y, tol));
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len());
            for (k, v) in x {
                close(v, &y[k], tol);
            }
        }
        _ => assert_eq!(a, b),
    }
}

/// Lines it cannot use get an error line naming the line, the stream goes on, and the
/// run ends with exit 0 at the end of the input.
#[test]
fn bad_lines_get_error_lines_and_the_stream_goes_on() {
    let model = root().join("fixtures/model_m3_latent.json");
    let good = |t: f64, input: bool| {
        let mut v = json!({"t": t, "state": X0});
        if input {
            v["input"] = json!([0.01, 0.02]);
        }
        v.to_string()
    };
    let mut input = Vec::new();
    for line in [
        good(0.0, false),
        "garbage".into(),
        "[1, 2]".into(),
        json!({"t": 0.04}).to_string(),
        json!({"t": 0.05, "state": X0}).to_string(),
        json!({"t": 0.04, "state": [1.0, 2.0]}).to_string(),
        json!({"t": 0.04, "state": X0, "covariance": [[1.0]]}).to_string(),
        json!({"t": 0.04, "state": X0, "input": [0.1]}).to_string(),
        json!({"t": 0.04, "state": X0, "speed": 3}).to_string(),
        r#"{"t": 0.04, "state": [1e400, 0, 0, 0, 0, 0]}"#.into(),
        String::new(),
        good(0.04, true),
        good(0.04, true),
    ] {
        input.extend_from_slice(line.as_bytes());
        input.push(b'\n');
    }
    input.extend_from_slice(b"\xff\xfe not utf-8\n");
    input.extend_from_slice(good(0.08, true).as_bytes()); // no final newline
    let (status, lines, err) = watch(&["--model", model.to_str().unwrap(), "--ahead", "0.5"], &input);
    assert!(status.success(), "{err}");
    assert_eq!(lines.len(), 15, "one reply per line");
    let errors: Vec<(u64, String)> =
        lines.iter().filter_map(|l| Some((l.get("line")?.as_u64()?, l.get("error")?.as_str()?.to_string()))).collect();
    let expect = [
        (2, "not a JSON object"),
        (3, "not a JSON object"),
        (4, "\"state\" is required"),
        (5, "not on the scenario's grid"),
        (6, "state has 2 values"),
        (7, "has 1 rows"),
        (8, "the input has 1 values"),
        (9, "unknown field \"speed\""),
        (10, "not a JSON object"),
        (11, "not a JSON object"),
        (13, "is not after"),
        (14, "not UTF-8"),
    ];
    assert_eq!(errors.len(), expect.len(), "{errors:?}");
    for ((line, msg), (want_line, want)) in errors.iter().zip(expect) {
        assert_eq!(*line, want_line);
        assert!(msg.contains(want), "line {line}: {msg:?} lacks {want:?}");
    }
    for i in [0, 11, 14] {
        assert!(lines[i]["ahead"][0]["mixture"]["weights"].is_array(), "line {}: {}", i + 1, lines[i]);
        let (ahead, t) = (lines[i]["ahead"][0]["t"].as_f64().unwrap(), lines[i]["t"].as_f64().unwrap());
        assert!((ahead - t - 0.52).abs() < 1e-9, "0.5 s ahead is 13 steps: {ahead} from {t}");
    }
}

/// Settings it cannot use are errors before any line is read.
#[test]
fn bad_settings_are_errors() {
    let model = root().join("fixtures/model_m3_latent.json");
    for (args, want) in [
        (vec!["--ahead", "5"], "at most the horizon"),
        (vec!["--ahead", "0"], "at least one step"),
        (vec!["--threshold", "1.5"], "--threshold"),
    ] {
        let mut all = vec!["--model", model.to_str().unwrap()];
        all.extend(args);
        let (status, lines, err) = watch(&all, b"");
        assert!(!status.success());
        assert!(lines.is_empty());
        assert!(err.contains(want), "{err}");
    }
}
