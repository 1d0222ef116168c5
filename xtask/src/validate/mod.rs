//! `cargo xtask validate [--samples N] [--seed S] [--quick] [--figures DIR]`: the
//! analytic prediction against model-consistent Monte-Carlo, on several scenarios, and
//! its calibration on held-out pilot trials.
//!
//! Two kinds of check:
//! - **strict** (exact claims): merges preserve moments, so the mixture's mean and
//!   covariance must agree with the samples' up to sampling error. Mean: the
//!   Mahalanobis distance of the sample mean, `N (xbar - mu)^T S^-1 (xbar - mu) ~
//!   chi^2(n)`. Covariance: every entry within its sampling bound, the standard error
//!   taken from the samples' fourth moments (the state is a mixture: no Wishart
//!   formula). Bonferroni-corrected over all strict tests of the run at a family-wise
//!   level of 1 %.
//! - **approximate** (the shape after reduction): the 1-D marginals' Kolmogorov–Smirnov
//!   distance, HDR coverage, the collision probability against the sample frequency,
//!   and the normalised ISE of the reduced mixture against the unreduced one. Each is
//!   reported as a figure and fails only beyond a documented bound (see the constants).
//!
//! A failing check makes the command exit non-zero.

mod calibration;
pub use calibration::calibrate;
mod cases;
mod safety;
pub mod stats;

use reach_predict::analysis::{HDR_LEVELS, hdr_log_thresholds};
use reach_predict::{InputLaw, MonteCarloParams, PredictedStep, simulate};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Family-wise level of the strict tests (Bonferroni-corrected).
pub const FAMILY_ALPHA: f64 = 0.01;
/// Largest acceptable KS distance of a 1-D marginal (shape after reduction).
pub const KS_BOUND: f64 = 0.05;
/// Largest acceptable HDR coverage error beyond 3 standard errors.
pub const HDR_SLACK: f64 = 0.03;
/// Largest acceptable collision-probability error beyond the Bonferroni Wilson interval.
pub const COLLISION_SLACK: f64 = 0.01;
/// Largest acceptable normalised ISE of a reduced mixture against the unreduced one.
pub const NISE_BOUND: f64 = 0.05;
/// Draws for the Hyndman HDR thresholds.
pub const HDR_DRAWS: usize = 100_000;

/// Command-line options.
struct Options {
    samples: usize,
    seed: u64,
    quick: bool,
    figures: Option<PathBuf>,
}

fn parse(args: &[String]) -> Result<Options, String> {
    let mut o = Options { samples: 0, seed: 20_261_214, quick: false, figures: None };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--quick" => o.quick = true,
            "--samples" => o.samples = value("--samples")?.parse().map_err(|e| format!("--samples: {e}"))?,
            "--seed" => o.seed = value("--seed")?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--figures" => o.figures = Some(PathBuf::from(value("--figures")?)),
            other => return Err(format!("validate: unknown argument {other}")),
        }
    }
    if o.samples == 0 {
        o.samples = if o.quick { 20_000 } else { 200_000 };
    }
    Ok(o)
}

/// One check's outcome.
#[derive(Debug, Clone)]
struct Check {
    scenario: String,
    t: f64,
    kind: &'static str,
    strict: bool,
    value: f64,
    bound: f64,
    pass: bool,
    note: String,
}

impl Check {
    fn json(&self) -> Value {
        json!({"scenario": self.scenario, "t": self.t, "kind": self.kind, "strict": self.strict,
               "value": self.value, "bound": self.bound, "pass": self.pass, "note": self.note})
    }
}

/// Runs the suite.
pub fn run(args: &[String]) -> Result<(), String> {
    let o = parse(args)?;
    let start = Instant::now();
    let root = crate::workspace_root();
    let cases = cases::all(&root, o.quick)?;
    // Bonferroni: one chi-square and n(n+1)/2 covariance tests a reported step.
    let strict_tests: usize = cases.iter().map(|c| c.report_steps.len() * (1 + c.n() * (c.n() + 1) / 2)).sum();
    let alpha = FAMILY_ALPHA / strict_tests as f64;
    println!(
        "validate: {} scenarios, {} samples each, {strict_tests} strict tests at {alpha:.2e} each",
        cases.len(),
        o.samples
    );
    let mut checks = Vec::new();
    let mut summaries = Vec::new();
    for case in &cases {
        let t0 = Instant::now();
        let (found, summary) = validate_case(case, &o, alpha)?;
        println!("  {:<24} {} checks, {:.1} s", case.name, found.len(), t0.elapsed().as_secs_f64());
        checks.extend(found);
        summaries.push(summary);
    }
    let t_cal = Instant::now();
    let (calibration, cal_runs, replays) =
        calibration::run(&root, if o.quick { 20 } else { 60 }, if o.quick { 6 } else { 60 })?;
    println!("  calibration, look-ahead and safety replays, {:.1} s", t_cal.elapsed().as_secs_f64());
    let failed: Vec<&Check> = checks.iter().filter(|c| !c.pass).collect();
    let report = json!({
        "samples": o.samples, "seed": o.seed, "quick": o.quick, "family_alpha": FAMILY_ALPHA,
        "per_test_alpha": alpha, "strict_tests": strict_tests,
        "bounds": {"ks": KS_BOUND, "hdr_slack": HDR_SLACK, "collision_slack": COLLISION_SLACK, "nise": NISE_BOUND},
        "scenarios": summaries, "checks": checks.iter().map(Check::json).collect::<Vec<_>>(),
        "calibration": calibration, "failed": failed.len(), "seconds": start.elapsed().as_secs_f64(),
    });
    let out_dir = root.join("target/validate");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())? + "\n";
    std::fs::write(out_dir.join("report.json"), text).map_err(|e| e.to_string())?;
    let md = markdown(&report, &checks);
    std::fs::write(out_dir.join("validation.md"), &md).map_err(|e| e.to_string())?;
    reliability_figure(&out_dir.join("calibration_reliability.png"), &cal_runs)?;
    roc_figure(&out_dir.join("safety_roc.png"), &replays)?;
    if !o.quick {
        std::fs::write(root.join("docs/validation.md"), &md).map_err(|e| e.to_string())?;
        reliability_figure(&root.join("docs/calibration_reliability.png"), &cal_runs)?;
        roc_figure(&root.join("docs/safety_roc.png"), &replays)?;
    }
    if let Some(dir) = &o.figures {
        figures(dir)?;
    }
    println!(
        "validate: {} checks, {} failed, {:.1} s; report in target/validate/",
        checks.len(),
        failed.len(),
        start.elapsed().as_secs_f64()
    );
    for c in &failed {
        println!("  FAILED {} t={:.2} {}: {:.4} (bound {:.4}) {}", c.scenario, c.t, c.kind, c.value, c.bound, c.note);
    }
    if failed.is_empty() { Ok(()) } else { Err(format!("{} validation checks failed", failed.len())) }
}

/// Every check of one scenario.
fn validate_case(case: &cases::Case, o: &Options, alpha: f64) -> Result<(Vec<Check>, Value), String> {
    let err = |e: reach_predict::PredictError| format!("{}: {e}", case.name);
    let steps = case.predictor().map_err(err)?.predict().map_err(err)?;
    let law = InputLaw::Model(case.human.clone());
    let grid = case.params.grid;
    let mc = MonteCarloParams { grid, samples: o.samples, seed: o.seed, record: case.report_steps.clone(), clip: None };
    let samples = simulate(&case.sys, &case.initial, &law, &mc.check().map_err(err)?, &|_| {}).map_err(err)?;
    let mut checks = Vec::new();
    for &k in &case.report_steps {
        let x = samples.at_step(k).expect("recorded");
        checks.extend(step_checks(case, &steps[k], x, alpha));
    }
    if let Some(k) = case.nise_step {
        checks.push(nise_check(case, k, &steps[k])?);
    }
    let summary = json!({
        "name": case.name, "description": case.description, "steps": grid.steps,
        "input_process": case.human.process().kind(),
        "report_times": case.report_steps.iter().map(|&k| grid.time(k)).collect::<Vec<_>>(),
        "components": steps.last().map(|s| s.mixture.len()),
    });
    Ok((checks, summary))
}

/// The checks at one reported step.
fn step_checks(case: &cases::Case, step: &PredictedStep, x: &[f64], alpha: f64) -> Vec<Check> {
    let n = case.n();
    let nf = (x.len() / n) as f64;
    let t = step.t;
    let (mean, cov) = (step.mixture.mean(), step.mixture.covariance());
    let m = stats::moments(x, n);
    let mut out = Vec::new();
    // Mean: Mahalanobis distance under the analytic covariance (directions of zero
    // variance must match exactly and are left out of the chi-square).
    let live: Vec<usize> = (0..n).filter(|&d| cov[d * n + d] > 1e-300).collect();
    let cov_ref = &cov;
    let sub: Vec<f64> = live.iter().flat_map(|&i| live.iter().map(move |&j| cov_ref[i * n + j])).collect();
    let mut l = vec![0.0; sub.len()];
    let r = live.len();
    if r > 0 && gmm_core::linalg::cholesky(&sub, r, &mut l) {
        let mut z: Vec<f64> = live.iter().map(|&d| m.mean[d] - mean[d]).collect();
        gmm_core::linalg::solve_lower_in_place(&l, r, &mut z);
        let stat = nf * z.iter().map(|v| v * v).sum::<f64>();
        let p = stats::chi2_sf(stat, r);
        out.push(Check {
            scenario: case.name.clone(),
            t,
            kind: "mean (chi-square p)",
            strict: true,
            value: p,
            bound: alpha,
            pass: p >= alpha,
            note: format!("chi2 = {stat:.2}, {r} dof"),
        });
    } else {
        out.push(Check {
            scenario: case.name.clone(),
            t,
            kind: "mean (chi-square p)",
            strict: true,
            value: 0.0,
            bound: alpha,
            pass: false,
            note: "analytic covariance not definite".into(),
        });
    }
    // Covariance entries.
    let z_crit = stats::z_two_sided(alpha);
    let mut worst: f64 = 0.0;
    let mut bad = 0;
    for i in 0..n {
        for j in 0..=i {
            let se = m.cov_se[i * n + j];
            let diff = (m.cov[i * n + j] - cov[i * n + j]).abs();
            let z = if se > 0.0 {
                diff / se
            } else if diff <= 1e-12 * cov[i * n + j].abs().max(1e-300) {
                0.0
            } else {
                f64::INFINITY
            };
            worst = worst.max(z);
            bad += usize::from(z > z_crit);
        }
    }
    out.push(Check {
        scenario: case.name.clone(),
        t,
        kind: "covariance (max |z|)",
        strict: true,
        value: worst,
        bound: z_crit,
        pass: bad == 0,
        note: format!("{bad} of {} entries outside", n * (n + 1) / 2),
    });
    // 1-D marginals: KS distance.
    for d in 0..n {
        let mut col: Vec<f64> = x.chunks_exact(n).map(|s| s[d]).collect();
        let comps = step.mixture.components();
        let means: Vec<f64> = comps.iter().map(|g| g.mean()[d]).collect();
        let sds: Vec<f64> = comps.iter().map(|g| g.cov_entry(d, d).max(0.0).sqrt()).collect();
        let dist = stats::ks_distance(&mut col, step.mixture.weights(), &means, &sds);
        let p = stats::ks_sf(dist * nf.sqrt());
        out.push(Check {
            scenario: case.name.clone(),
            t,
            kind: "KS distance",
            strict: false,
            value: dist,
            bound: KS_BOUND,
            pass: dist <= KS_BOUND,
            note: format!("{} (p = {p:.3})", case.state_names[d]),
        });
    }
    // HDR coverage of the position marginal.
    if let Ok(pos) = step.mixture.marginal(&case.position_dims)
        && let Ok(thresholds) = hdr_log_thresholds(&pos, &HDR_LEVELS, HDR_DRAWS, 1)
    {
        let pts = reach_predict::analysis::positions(x, n, [case.position_dims[0], case.position_dims[1]]);
        let flat: Vec<f64> = pts.iter().flat_map(|p| p.iter().copied()).collect();
        if let Ok(logs) = pos.log_pdf_many(&flat) {
            for (level, th) in HDR_LEVELS.iter().zip(&thresholds) {
                let cover = logs.iter().filter(|&&v| v >= *th).count() as f64 / nf;
                let se = (level * (1.0 - level) / nf).sqrt();
                let err = (cover - level).abs();
                let bound = 3.0 * se + HDR_SLACK;
                out.push(Check {
                    scenario: case.name.clone(),
                    t,
                    kind: "HDR coverage error",
                    strict: false,
                    value: err,
                    bound,
                    pass: err <= bound,
                    note: format!("level {level}: {cover:.4}"),
                });
            }
        }
    }
    // Collision probability against the sample frequency.
    if let (Some(zone), Some(p)) = (&case.params.danger_zone, step.collision_probability) {
        let hits = x.chunks_exact(n).filter(|s| zone.contains(s)).count();
        let (lo, hi) = stats::wilson(hits, x.len() / n, alpha);
        let freq = hits as f64 / nf;
        let outside = (lo - p).max(p - hi).max(0.0);
        out.push(Check {
            scenario: case.name.clone(),
            t,
            kind: "collision outside interval",
            strict: false,
            value: outside,
            bound: COLLISION_SLACK,
            pass: outside <= COLLISION_SLACK,
            note: format!("analytic {p:.5}, samples {freq:.5} [{lo:.5}, {hi:.5}]"),
        });
    }
    out
}

/// Normalised ISE of the reduced mixture against the exact (unreduced) one at step `k`.
fn nise_check(case: &cases::Case, k: usize, reduced: &PredictedStep) -> Result<Check, String> {
    let err = |e: reach_predict::PredictError| format!("{}: {e}", case.name);
    let mut exact_case = case.clone();
    exact_case.params.max_components = usize::MAX / 4;
    exact_case.params.grid.steps = k;
    let exact = exact_case.predictor().map_err(err)?.predict().map_err(err)?;
    let full = &exact[k].mixture;
    let nise = gmm_core::normalised_ise(&reduced.mixture, full).map_err(|e| e.to_string())?;
    Ok(Check {
        scenario: case.name.clone(),
        t: reduced.t,
        kind: "NISE reduced vs exact",
        strict: false,
        value: nise,
        bound: NISE_BOUND,
        pass: nise <= NISE_BOUND,
        note: format!("{} vs {} components", reduced.mixture.len(), full.len()),
    })
}

/// A row's coverage values as table cells, two decimals each.
fn coverage_cells(coverage: &Value) -> Vec<String> {
    coverage.as_array().into_iter().flatten().map(|v| format!("{:.2}", v.as_f64().unwrap_or(f64::NAN))).collect()
}

/// The report as markdown.
fn markdown(report: &Value, checks: &[Check]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Validation\n");
    let _ = writeln!(
        s,
        "Written by `cargo xtask validate` ({} samples a scenario, seed {}, {:.0} s). The analytic\n\
         mixture against model-consistent Monte-Carlo (inputs drawn from the scenario's input\n\
         process: independently from P(u | t_k) each step, or the latent process's trajectory).\n\
         **Strict** checks are exact claims (merges preserve moments): {} tests,\n\
         Bonferroni-corrected to a family-wise level of {} (each at {:.2e}). **Approximate** checks\n\
         measure the shape after reduction and fail only beyond the bounds: KS distance <= {KS_BOUND},\n\
         HDR coverage within 3 SE + {HDR_SLACK}, collision probability within the Bonferroni Wilson\n\
         interval + {COLLISION_SLACK}, NISE <= {NISE_BOUND}.\n",
        report["samples"],
        report["seed"],
        report["seconds"].as_f64().unwrap_or(0.0),
        report["strict_tests"],
        FAMILY_ALPHA,
        report["per_test_alpha"].as_f64().unwrap_or(0.0)
    );
    let _ = writeln!(s, "Failed: **{}** of {} checks.\n", report["failed"], checks.len());
    let _ = writeln!(s, "## Scenarios\n\n| scenario | what | steps | reported times (s) |\n|---|---|---|---|");
    for sc in report["scenarios"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            sc["name"].as_str().unwrap_or(""),
            sc["description"].as_str().unwrap_or(""),
            sc["steps"],
            sc["report_times"]
        );
    }
    let _ = writeln!(
        s,
        "\n## Checks\n\n| scenario | t (s) | check | kind | value | bound | pass | detail |\n|---|---|---|---|---|---|---|---|"
    );
    for c in checks {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {} | {} | {:.4e} | {:.4e} | {} | {} |",
            c.scenario,
            c.t,
            c.kind,
            if c.strict { "strict" } else { "approx." },
            c.value,
            c.bound,
            if c.pass { "yes" } else { "**NO**" },
            c.note
        );
    }
    let _ = writeln!(s, "\n## Calibration on held-out trials\n");
    let cal = &report["calibration"];
    let _ = writeln!(s, "{}\n", cal["description"].as_str().unwrap_or(""));
    let _ = writeln!(
        s,
        "| start | process | t (s) | 50 % | 90 % | 95 % | 99 % | log score | HDR-90 area (m^2) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for row in cal["rows"].as_array().into_iter().flatten() {
        let cov = coverage_cells(&row["coverage"]);
        let t = match &row["t"] {
            Value::String(all) => all.clone(),
            v => format!("{:.2}", v.as_f64().unwrap_or(f64::NAN)),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {t} | {} | {:.3} | {:.2} |",
            row["start"].as_str().unwrap_or(""),
            row["model"].as_str().unwrap_or(""),
            cov.join(" | "),
            row["log_score"].as_f64().unwrap_or(f64::NAN),
            row["hdr90_area"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let _ = writeln!(
        s,
        "\n![Observed against nominal HDR coverage of the held-out trials, all report times together](calibration_reliability.png)"
    );
    let fr = &cal["fresh"];
    let _ = writeln!(s, "\n### The same pilot, new trials\n");
    let _ = writeln!(s, "{}\n", fr["description"].as_str().unwrap_or(""));
    let _ = writeln!(s, "| process | 50 % | 90 % | 95 % | 99 % | log score |\n|---|---|---|---|---|---|");
    for row in fr["rows"].as_array().into_iter().flatten() {
        let cov = row["coverage"]
            .as_array()
            .into_iter()
            .flatten()
            .zip(row["standard_error"].as_array().into_iter().flatten());
        let cells: Vec<String> = cov
            .map(|(c, e)| format!("{:.3} +/- {:.3}", c.as_f64().unwrap_or(f64::NAN), e.as_f64().unwrap_or(f64::NAN)))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} |",
            row["model"].as_str().unwrap_or(""),
            cells.join(" | "),
            row["log_score"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let sf = &cal["safety"];
    let _ = writeln!(s, "\n## Alarms: the online predictor as a safety layer\n");
    let _ = writeln!(s, "{}\n", sf["description"].as_str().unwrap_or(""));
    let _ = writeln!(
        s,
        "| predictor | threshold | caught | median lead (s) | min lead (s) | quiet alarmed | step TPR | step FPR |\n|---|---|---|---|---|---|---|---|"
    );
    for row in sf["rows"].as_array().into_iter().flatten() {
        let th = match &row["threshold"] {
            Value::String(x) => x.clone(),
            v => format!("{}", v.as_f64().unwrap_or(f64::NAN)),
        };
        let lead = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
        let _ = writeln!(
            s,
            "| {} | {th} | {}/{} | {} | {} | {}/{} | {:.3} | {:.3} |",
            row["predictor"].as_str().unwrap_or(""),
            row["caught"],
            row["entering"],
            lead(&row["median_lead_s"]),
            lead(&row["min_lead_s"]),
            row["quiet_alarmed"],
            row["quiet"],
            row["step_tpr"].as_f64().unwrap_or(f64::NAN),
            row["step_fpr"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let _ = writeln!(
        s,
        "\n![Per-step true-positive against false-positive rate of the alarms over the threshold sweep](safety_roc.png)"
    );
    let la = &cal["look_ahead"];
    let _ = writeln!(s, "\n## Look-ahead calibration of the online predictor\n");
    let _ = writeln!(s, "{}\n", la["description"].as_str().unwrap_or(""));
    let _ = writeln!(
        s,
        "| process | issued at (s) | ahead (s) | 50 % | 90 % | 95 % | 99 % | log score | HDR-90 area (m^2) |\n|---|---|---|---|---|---|---|---|---|"
    );
    let fmt = |v: &Value| match v {
        Value::String(all) => all.clone(),
        v => format!("{:.2}", v.as_f64().unwrap_or(f64::NAN)),
    };
    for row in la["rows"].as_array().into_iter().flatten() {
        let cov = coverage_cells(&row["coverage"]);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.3} | {:.3} |",
            row["model"].as_str().unwrap_or(""),
            fmt(&row["issued"]),
            fmt(&row["ahead"]),
            cov.join(" | "),
            row["log_score"].as_f64().unwrap_or(f64::NAN),
            row["hdr90_area"].as_f64().unwrap_or(f64::NAN)
        );
    }
    s
}

/// The reliability diagram: observed against nominal coverage, pooled over the report
/// times, one curve per process and start.
/// The ROC figure: each predictor's detection rate against its false-alarm rate over
/// the threshold sweep (the hull is one point).
fn roc_figure(path: &std::path::Path, replays: &[safety::Replay]) -> Result<(), String> {
    let base = hilcps_dynamics::Scenario::paper_default();
    let points: Vec<Vec<(f64, f64)>> = replays.iter().map(|r| safety::roc(r, base.dt, base.horizon)).collect();
    let curves: Vec<hilcps::plot::Curve<'_>> =
        replays.iter().zip(&points).map(|(r, points)| hilcps::plot::Curve { label: r.name, points }).collect();
    let chart = hilcps::plot::UnitChart {
        title: "Alarms on held-out trials, step by step",
        x: "false-positive rate (steps whose trial does not enter within the horizon)",
        y: "true-positive rate (steps whose trial enters within the horizon)",
        diagonal: true,
    };
    hilcps::plot::unit_curves(path, chart, &curves).map_err(|e| format!("{e:#}"))
}

fn reliability_figure(path: &std::path::Path, runs: &[calibration::Run]) -> Result<(), String> {
    let points: Vec<Vec<(f64, f64)>> = runs.iter().map(|r| calibration::reliability(&r.calibration, 20)).collect();
    let labels: Vec<String> = runs.iter().map(calibration::Run::label).collect();
    let curves: Vec<hilcps::plot::Curve<'_>> =
        labels.iter().zip(&points).map(|(label, points)| hilcps::plot::Curve { label, points }).collect();
    let chart = hilcps::plot::UnitChart {
        title: "Held-out calibration: true positions inside each predicted HDR",
        x: "nominal HDR mass",
        y: "fraction of held-out true positions inside",
        diagonal: true,
    };
    hilcps::plot::unit_curves(path, chart, &curves).map_err(|e| format!("{e:#}"))
}

/// Writes the paper's figures (Figs. 3-5) into `dir`: the demo's run of the paper's
/// scenario (`hilcps::demo`), which also leaves its model and report there.
fn figures(dir: &std::path::Path) -> Result<(), String> {
    let cfg = hilcps::demo::DemoConfig { out: dir.to_path_buf(), ..hilcps::demo::DemoConfig::default() };
    let summary = hilcps::demo::run(&cfg, &|_| {}).map_err(|e| format!("figures: {e:#}"))?;
    for f in summary.files.iter().filter(|f| f.extension().is_some_and(|e| e == "png")) {
        println!("  wrote {}", f.display());
    }
    Ok(())
}
