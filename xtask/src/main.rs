//! `cargo xtask`: the project's automation, in Rust so that it runs wherever cargo does.
//!
//! - `cargo xtask test`: everything CI checks about behaviour (layers, then the tests,
//!   the Python module's included).
//! - `cargo xtask python`: only the Python module's tests (see `python`).
//! - `cargo xtask layers`: fails when a crate depends on one at or above it in the stack.
//! - `cargo xtask bench [NAME...]`: runs criterion benchmarks, writes `target/bench/results.json`.
//! - `cargo xtask fixtures [--check]`: writes (or checks) the synthetic pilot logs under `fixtures/`.
//! - `cargo xtask validate [--quick]`: the analytic prediction against Monte-Carlo (see `validate`).
//! - `cargo xtask compare-reducers [--seeds N] [--paper]`: every reduction method on Crouse et al.'s
//!   random mixtures (and the paper's prediction), the table in `docs/reducers.md` (see `reducers`).

mod bench;
mod fixtures;
mod layers;
mod python;
mod reducers;
mod validate;

use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("layers") => layers::run(),
        Some("test") => test(),
        Some("python") => python::test(),
        Some("bench") => bench::run(&args[1..]),
        Some("fixtures") => fixtures::run(&args[1..]),
        Some("validate") => validate::run(&args[1..]),
        Some("calibrate") => validate::calibrate(&args[1..]),
        Some("compare-reducers") => reducers::run(&args[1..]),
        _ => Err(String::from(
            "usage: cargo xtask <command>\n  test          layer check, the workspace tests, the Python module's tests\n  python        only the Python module's tests (venv in target/pyenv)\n  layers        check the crate stack\n  bench [NAME]  run benchmarks (all without names)\n  fixtures [--check]  write (or check) the pilot fixtures\n  validate [--quick] [--samples N] [--seed S] [--figures DIR]\n                analytic prediction vs Monte-Carlo, calibration, figures\n  calibrate [MODEL]  one model file's held-out calibration (default fixtures/model_m3_latent.json)\n  compare-reducers [--seeds N] [--paper] [--output FILE]\n                every reduction method on Crouse et al.'s set-up, docs/reducers.md\n",
        )),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The project's test command: the layer check, the fixture check, every test of the
/// workspace, the quick validation suite, then the Python module's tests.
fn test() -> Result<(), String> {
    layers::run()?;
    fixtures::run(&[String::from("--check")])?;
    cargo(&["test", "--workspace", "--all-targets"])?;
    cargo(&["test", "--workspace", "--doc"])?;
    validate::run(&[String::from("--quick")])?;
    python::test()
}

/// Runs `cargo ARGS` in the workspace root, failing on a non-zero exit.
pub fn cargo(args: &[&str]) -> Result<(), String> {
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .current_dir(workspace_root())
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if status.success() { Ok(()) } else { Err(format!("`cargo {}` failed ({status})", args.join(" "))) }
}

/// The workspace root (the parent of this crate's directory).
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace root").to_path_buf()
}

/// Cargo's target directory: `CARGO_TARGET_DIR` when set (relative to the workspace
/// root), else the workspace's `target`.
pub fn target_dir() -> std::path::PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => workspace_root().join(dir),
        None => workspace_root().join("target"),
    }
}
