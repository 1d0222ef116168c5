//! `hilcps reduce --method`: every method end to end, the default unchanged, bad
//! options refused with messages.

use std::path::{Path, PathBuf};
use std::process::Command;

fn hilcps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hilcps"))
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(rel)
}

fn reduce(extra: &[&str]) -> std::process::Output {
    hilcps()
        .args(["reduce", "--input"])
        .arg(fixture("runnalls/mix12_6d.json"))
        .args(["--max-components", "4"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn every_method_reduces_and_runnalls_is_the_default() {
    let default = reduce(&[]);
    assert!(default.status.success());
    assert_eq!(default.stdout, reduce(&["--method", "runnalls"]).stdout);
    let original =
        gmm_core::Mixture::from_json_str(&std::fs::read_to_string(fixture("runnalls/mix12_6d.json")).unwrap()).unwrap();
    for m in gmm_core::Method::ALL {
        let o = reduce(&["--method", m.name()]);
        assert!(o.status.success(), "{m}: {}", String::from_utf8_lossy(&o.stderr));
        let r = gmm_core::Mixture::from_json_str(&String::from_utf8(o.stdout).unwrap()).unwrap();
        assert!(r.len() <= 4, "{m}: {}", r.len());
        if m.merges_partition() {
            for (a, b) in r.covariance().iter().zip(original.covariance()) {
                assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{m}");
            }
        }
    }
}

#[test]
fn bad_methods_and_thresholds_are_refused() {
    let cases: [(&[&str], &str); 5] = [
        (&["--method", "kmeans"], "unknown reduction method \"kmeans\" (known: runnalls, west"),
        (&["--merge-threshold", "4"], "--prune-threshold and --merge-threshold are the gmphd method's"),
        (&["--method", "gmphd", "--merge-threshold=-1"], "--merge-threshold must be a finite number >= 0, not -1"),
        (&["--method", "gmphd", "--prune-threshold", "2"], "--prune-threshold 2: every weight is at most it"),
        (&["--method", "gmrc", "--threshold", "1"], "the gmrc method takes no merge-cost threshold"),
    ];
    for (args, needle) in cases {
        let o = reduce(args);
        assert!(!o.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
