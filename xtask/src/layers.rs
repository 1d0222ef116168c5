//! The crate stack: each crate may depend (normally or at build time) only on crates
//! below it. Dev-dependencies are free, so tests may use higher-level helpers.

use serde_json::Value;
use std::process::Command;

/// The stack, lowest first.
pub const STACK: [&str; 6] = ["gmm-core", "gmm-em", "gmr", "hilcps-dynamics", "reach-predict", "hilcps"];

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
        println!("layers: ok ({})", STACK.join(" < "));
        Ok(())
    } else {
        Err(format!("layer violations:\n  {}", violations.join("\n  ")))
    }
}

/// Every normal or build dependency that points at or above its crate in [`STACK`].
pub fn violations(meta: &Value) -> Result<Vec<String>, String> {
    let packages = meta["packages"].as_array().ok_or("cargo metadata has no packages")?;
    let mut found = Vec::new();
    for name in STACK {
        if !packages.iter().any(|p| p["name"] == name) {
            found.push(format!("{name} is missing from the workspace"));
        }
    }
    for p in packages {
        let Some(level) = STACK.iter().position(|s| p["name"] == *s) else { continue };
        for dep in p["dependencies"].as_array().into_iter().flatten() {
            let kind = dep["kind"].as_str().unwrap_or("normal");
            if kind == "dev" {
                continue;
            }
            let dep_name = dep["name"].as_str().unwrap_or_default();
            if let Some(dep_level) = STACK.iter().position(|s| *s == dep_name)
                && dep_level >= level
            {
                found.push(format!("{} ({kind}) depends on {dep_name}, which is not below it", STACK[level]));
            }
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn meta(extra_dep_of_gmr: &str, kind: Option<&str>) -> Value {
        let pkgs: Vec<Value> = STACK
            .iter()
            .map(|n| {
                let deps = if *n == "gmr" { vec![json!({"name": extra_dep_of_gmr, "kind": kind})] } else { vec![] };
                json!({"name": n, "dependencies": deps})
            })
            .collect();
        json!({ "packages": pkgs })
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
}
