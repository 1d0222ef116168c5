//! The crate stack: each crate may depend (normally or at build time) only on crates
//! below it. Dev-dependencies are free, so tests may use higher-level helpers. The top
//! level holds the two front ends side by side, the CLI `hilcps` and the Python module
//! `hilcps-py`: each may use every library crate, neither the other, and no crate of the
//! workspace (xtask included) may depend on the Python module.

use serde_json::Value;
use std::process::Command;

/// The stack, lowest level first; crates on one level may not depend on each other.
pub const STACK: [&[&str]; 6] =
    [&["gmm-core"], &["gmm-em"], &["gmr"], &["hilcps-dynamics"], &["reach-predict"], &["hilcps", "hilcps-py"]];

/// Crates nothing may depend on: the Python extension module (a `cdylib` that only
/// Python loads).
pub const LEAVES: [&str; 1] = ["hilcps-py"];

/// The level of a crate in [`STACK`], if it is in the stack.
fn level(name: &str) -> Option<usize> {
    STACK.iter().position(|crates| crates.contains(&name))
}

/// The stack as text: `a < b < c | d`.
fn stack_text() -> String {
    STACK.iter().map(|crates| crates.join(" | ")).collect::<Vec<_>>().join(" < ")
}

/// Checks the workspace's manifests via `cargo metadata`.
pub fn run() -> Result<(), String> {
    let out = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(crate::workspace_root())
        .output()
        .map_err(|e| format!("cannot run cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err(format!("cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let meta: Value = serde_json::from_slice(&out.stdout).map_err(|e| format!("bad cargo metadata: {e}"))?;
    let violations = violations(&meta)?;
    if violations.is_empty() {
        println!("layers: ok ({})", stack_text());
        Ok(())
    } else {
        Err(format!("layer violations:\n  {}", violations.join("\n  ")))
    }
}

/// Every normal or build dependency that points at or above its crate in [`STACK`].
pub fn violations(meta: &Value) -> Result<Vec<String>, String> {
    let packages = meta["packages"].as_array().ok_or("cargo metadata has no packages")?;
    let mut found = Vec::new();
    for name in STACK.iter().flat_map(|crates| crates.iter()) {
        if !packages.iter().any(|p| p["name"] == *name) {
            found.push(format!("{name} is missing from the workspace"));
        }
    }
    for p in packages {
        let name = p["name"].as_str().unwrap_or_default();
        for dep in p["dependencies"].as_array().into_iter().flatten() {
            let kind = dep["kind"].as_str().unwrap_or("normal");
            if kind == "dev" {
                continue;
            }
            let dep_name = dep["name"].as_str().unwrap_or_default();
            if LEAVES.contains(&dep_name) {
                found.push(format!("{name} ({kind}) depends on {dep_name}, which nothing may depend on"));
                continue;
            }
            if let (Some(own), Some(dep_level)) = (level(name), level(dep_name))
                && dep_level >= own
            {
                found.push(format!("{name} ({kind}) depends on {dep_name}, which is not below it"));
            }
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The stack's crates, `of` with one extra dependency.
    fn meta_with(of: &str, dep: &str, kind: Option<&str>) -> Value {
        let mut pkgs: Vec<Value> = STACK
            .iter()
            .flat_map(|crates| crates.iter())
            .map(|n| {
                let deps = if *n == of { vec![json!({"name": dep, "kind": kind})] } else { vec![] };
                json!({"name": n, "dependencies": deps})
            })
            .collect();
        if of == "xtask" {
            pkgs.push(json!({"name": "xtask", "dependencies": [{"name": dep, "kind": kind}]}));
        }
        json!({ "packages": pkgs })
    }

    fn meta(extra_dep_of_gmr: &str, kind: Option<&str>) -> Value {
        meta_with("gmr", extra_dep_of_gmr, kind)
    }

    #[test]
    fn downward_dependencies_pass() {
        assert!(violations(&meta("gmm-core", None)).unwrap().is_empty());
    }

    #[test]
    fn upward_and_self_level_dependencies_fail() {
        assert_eq!(violations(&meta("reach-predict", None)).unwrap().len(), 1);
        assert_eq!(violations(&meta("hilcps-dynamics", Some("build"))).unwrap().len(), 1);
        // A dev-dependency upward is allowed (tests may use higher crates).
        assert!(violations(&meta("reach-predict", Some("dev"))).unwrap().is_empty());
    }

    #[test]
    fn the_python_module_sits_beside_the_cli() {
        // It may use every library crate...
        for lib in ["gmm-core", "gmm-em", "gmr", "hilcps-dynamics", "reach-predict"] {
            assert!(violations(&meta_with("hilcps-py", lib, None)).unwrap().is_empty(), "{lib}");
        }
        // ...but not the CLI crate, nor the CLI it.
        assert_eq!(violations(&meta_with("hilcps-py", "hilcps", None)).unwrap().len(), 1);
        assert_eq!(violations(&meta_with("hilcps", "hilcps-py", None)).unwrap().len(), 1);
        // Nothing depends on it, not even a crate outside the stack such as xtask.
        let v = violations(&meta_with("xtask", "hilcps-py", None)).unwrap();
        assert_eq!(v, ["xtask (normal) depends on hilcps-py, which nothing may depend on"]);
        assert_eq!(violations(&meta_with("gmm-core", "hilcps-py", Some("build"))).unwrap().len(), 1);
        // A missing crate of the stack is reported.
        let mut m = meta("gmm-core", None);
        m["packages"].as_array_mut().unwrap().retain(|p| p["name"] != "hilcps-py");
        assert_eq!(violations(&m).unwrap(), ["hilcps-py is missing from the workspace"]);
    }
}
