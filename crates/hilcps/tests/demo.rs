//! The demo end to end, with small sample counts.

use hilcps::demo::{DemoConfig, run, table};

#[test]
fn demo_writes_the_figures_and_a_sane_report() {
    let out = std::env::temp_dir().join(format!("hilcps-demo-{}", std::process::id()));
    let cfg = DemoConfig {
        out: out.clone(),
        model_samples: 3000,
        uniform_samples: 5000,
        hdr_draws: 10_000,
        grid: 128,
        calibration_draws: 1000,
        seed: 1,
    };
    let s = run(&cfg, &|_| {}).unwrap();
    assert!(s.log_likelihood > 2.2, "the default fit reaches the good optimum");
    assert_eq!(s.comparisons.len(), 3);
    for c in &s.comparisons {
        assert!((0.0..=1.0).contains(&c.collision_probability));
        // The paper's claim, with its 5000 uniform-input samples: the 99 % HDR is
        // smaller than their convex hull.
        assert!(c.hdr99_area > 0.0 && c.hdr99_area < c.hull_area, "{c:?}");
        // Model-consistent Monte-Carlo agrees with the analytic collision probability.
        assert!((c.collision_probability - c.collision_fraction_model).abs() < 0.02, "{c:?}");
    }
    for f in &s.files {
        assert!(std::fs::metadata(f).unwrap().len() > 100, "{}", f.display());
    }
    for name in ["model.json", "fig3_gmr_bands.png", "fig4_density.png", "fig5_hdr_vs_hull.png", "report.md"] {
        assert!(out.join(name).exists(), "{name}");
    }
    assert!(table(&s).contains("HDR-99"));
    let _ = std::fs::remove_dir_all(&out);
}
