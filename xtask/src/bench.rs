//! `cargo xtask bench [NAME...]`: runs the criterion suite (`crates/hilcps/benches`),
//! prints a table beside the measured peers (`fixtures/bench/peers.json`), and merges the medians into
//! `target/bench/results.json` as `[{"name", "median_ns", "samples", "threads"}]`.

use serde_json::{Value, json};
use std::path::Path;
use std::time::SystemTime;

/// Runs the named benchmarks (all without names).
pub fn run(names: &[String]) -> Result<(), String> {
    let root = crate::workspace_root();
    let start = SystemTime::now();
    let mut args = vec!["bench", "--package", "hilcps", "--bench", "suite", "--"];
    let filter = format!("^({})$", names.join("|"));
    if !names.is_empty() {
        args.push(&filter);
    }
    crate::cargo(&args)?;
    let criterion = crate::target_dir().join("criterion");
    let mut fresh = Vec::new();
    for entry in
        std::fs::read_dir(&criterion).map_err(|e| format!("no criterion output in {}: {e}", criterion.display()))?
    {
        let dir = entry.map_err(|e| e.to_string())?.path();
        let est = dir.join("new/estimates.json");
        let modified = std::fs::metadata(&est).and_then(|m| m.modified());
        if modified.is_ok_and(|t| t >= start) {
            fresh.push(read_result(&dir)?);
        }
    }
    if fresh.is_empty() {
        return Err("no benchmark matched".into());
    }
    fresh.sort_by(|a, b| a["name"].as_str().cmp(&b["name"].as_str()));
    print_table(&fresh, &load_peers(&root));
    merge_results(&crate::target_dir().join("bench/results.json"), fresh)
}

fn read_json(path: &Path) -> Result<Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// One benchmark's entry from criterion's files and the suite's thread record.
fn read_result(dir: &Path) -> Result<Value, String> {
    let name = dir.file_name().and_then(|n| n.to_str()).ok_or("bad benchmark directory")?.to_string();
    let est = read_json(&dir.join("new/estimates.json"))?;
    let median = est["median"]["point_estimate"].as_f64().ok_or("estimates.json has no median")?;
    let samples = read_json(&dir.join("new/sample.json"))?["iters"].as_array().map_or(0, Vec::len);
    let threads = std::fs::read_to_string(crate::target_dir().join("bench/threads").join(&name))
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok())
        .unwrap_or(1);
    Ok(json!({"name": name, "median_ns": median, "samples": samples, "threads": threads}))
}

/// `fixtures/bench/peers.json`: `[{"name", "peer", "median_ns"}]`, collected by
/// `fixtures/bench/run_all.py` from the committed peer scripts; missing means no
/// comparison column.
fn load_peers(root: &Path) -> Vec<Value> {
    read_json(&root.join("fixtures/bench/peers.json")).ok().and_then(|v| v.as_array().cloned()).unwrap_or_default()
}

fn human(ns: f64) -> String {
    match ns {
        n if n >= 1e9 => format!("{:.3} s", n / 1e9),
        n if n >= 1e6 => format!("{:.3} ms", n / 1e6),
        n if n >= 1e3 => format!("{:.3} us", n / 1e3),
        n => format!("{n:.1} ns"),
    }
}

fn print_table(results: &[Value], peers: &[Value]) {
    println!("\n{:<28} {:>12} {:>8} {:>8}   peer", "benchmark", "median", "samples", "threads");
    for r in results {
        let name = r["name"].as_str().unwrap_or_default();
        let median = r["median_ns"].as_f64().unwrap_or(f64::NAN);
        let peer_text: Vec<String> = peers
            .iter()
            .filter(|p| p["name"] == name)
            .filter_map(|p| {
                let pm = p["median_ns"].as_f64()?;
                let ratio = if pm >= median {
                    format!("{:.1}x faster", pm / median)
                } else {
                    format!("{:.1}x slower", median / pm)
                };
                Some(format!("{} {} ({ratio})", p["peer"].as_str().unwrap_or("?"), human(pm)))
            })
            .collect();
        println!(
            "{:<28} {:>12} {:>8} {:>8}   {}",
            name,
            human(median),
            r["samples"],
            r["threads"],
            peer_text.join("; ")
        );
    }
}

/// Merges by name into the results file, keeping entries of benchmarks not run now.
fn merge_results(path: &Path, fresh: Vec<Value>) -> Result<(), String> {
    let mut all: Vec<Value> = read_json(path).ok().and_then(|v| v.as_array().cloned()).unwrap_or_default();
    for r in fresh {
        all.retain(|e| e["name"] != r["name"]);
        all.push(r);
    }
    all.sort_by(|a, b| a["name"].as_str().cmp(&b["name"].as_str()));
    std::fs::create_dir_all(path.parent().expect("a results directory")).map_err(|e| e.to_string())?;
    let text = serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?;
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
    println!("\nwrote {}", path.display());
    Ok(())
}
