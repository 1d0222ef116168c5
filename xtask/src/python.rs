//! The Python module's tests: `hilcps-py` built into a virtual environment under
//! `target/pyenv` (created on first use and reused), then its pytest suite.
//!
//! Needs `python3` with the `venv` module (Debian: `apt-get install python3-venv`) and,
//! the first time, network access to PyPI for `crates/hilcps-py/requirements-test.txt`
//! (maturin, numpy, pytest, scikit-learn, gmr). `HILCPS_PYTHON` names another interpreter.

use crate::workspace_root;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The virtual environment, under the workspace's target directory.
pub fn venv() -> PathBuf {
    crate::target_dir().join("pyenv")
}

/// The environment's interpreter.
pub fn venv_python() -> PathBuf {
    venv().join("bin").join("python")
}

fn run(cmd: &mut Command, what: &str) -> Result<(), String> {
    let status = cmd.status().map_err(|e| format!("{what}: cannot start {:?}: {e}", cmd.get_program()))?;
    if status.success() { Ok(()) } else { Err(format!("{what} failed ({status})")) }
}

/// Creates the environment if needed and installs the pinned requirements when they
/// changed since the last install (a stamp file holds the installed list).
pub fn ensure_venv() -> Result<(), String> {
    let root = workspace_root();
    let python = std::env::var("HILCPS_PYTHON").unwrap_or_else(|_| "python3".into());
    if !venv_python().exists() {
        println!("python: creating {}", venv().display());
        run(Command::new(&python).args(["-m", "venv"]).arg(venv()), "creating the virtual environment").map_err(
            |e| {
                format!(
                    "{e}\n  the Python tests need `{python}` with the venv module (Debian: apt-get install python3 \
                     python3-venv); set HILCPS_PYTHON to use another interpreter"
                )
            },
        )?;
    }
    let requirements = root.join("crates/hilcps-py/requirements-test.txt");
    let wanted =
        std::fs::read_to_string(&requirements).map_err(|e| format!("cannot read {}: {e}", requirements.display()))?;
    let stamp = venv().join(".hilcps-requirements");
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        println!("python: installing {}", requirements.display());
        run(
            Command::new(venv_python())
                .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-r"])
                .arg(&requirements),
            "pip install of the test requirements (needs network access to PyPI)",
        )
        .map_err(|e| {
            format!("{e}\n  if {} is broken (its Python gone, say), remove it to start afresh", venv().display())
        })?;
        std::fs::write(&stamp, &wanted).map_err(|e| format!("cannot write {}: {e}", stamp.display()))?;
    }
    Ok(())
}

/// `PATH` with the environment's `bin` first (maturin's Python entry point calls the
/// `maturin` executable by name).
fn path_with_venv() -> String {
    let bin = venv().join("bin");
    match std::env::var("PATH") {
        Ok(p) if !p.is_empty() => format!("{}:{p}", bin.display()),
        _ => bin.display().to_string(),
    }
}

/// Builds the module into the environment: `maturin develop` (the workspace's dev
/// profile, optimised and with debug assertions, sharing the `cargo test` build).
pub fn install() -> Result<(), String> {
    let root = workspace_root();
    run(
        Command::new(venv().join("bin").join("maturin"))
            .args(["develop", "--quiet", "--manifest-path"])
            .arg(root.join("crates/hilcps-py/Cargo.toml"))
            .env("VIRTUAL_ENV", venv())
            .env("PATH", path_with_venv())
            .current_dir(&root),
        "building the Python module (maturin develop)",
    )
}

/// The pytest suite, with `HILCPS_CLI` pointing at the dev build of the CLI (for the
/// parity tests against its outputs).
pub fn pytest(cli: &Path) -> Result<(), String> {
    let root = workspace_root();
    let status = Command::new(venv_python())
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root.join("crates/hilcps-py/tests"))
        .env("HILCPS_CLI", cli)
        .env("PATH", path_with_venv())
        .current_dir(&root)
        .status()
        .map_err(|e| format!("cannot run pytest: {e}"))?;
    match status.code() {
        Some(0) => Ok(()),
        // pytest's "no tests collected": a suite that ran nothing has not passed.
        Some(5) => Err("pytest collected no tests in crates/hilcps-py/tests".into()),
        _ => Err(format!("the Python tests failed ({status})")),
    }
}

/// Everything: the environment, the module, the CLI binary, the suite.
pub fn test() -> Result<(), String> {
    ensure_venv()?;
    install()?;
    crate::cargo(&["build", "--quiet", "-p", "hilcps", "--bin", "hilcps"])?;
    let exe = if cfg!(windows) { "hilcps.exe" } else { "hilcps" };
    pytest(&crate::target_dir().join("debug").join(exe))
}
