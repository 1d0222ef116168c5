//! `hilcps demo`: the paper's experiment end to end on the embedded fixtures.
//!
//! 1. Fit the human model to the synthetic training logs as `hilcps fit` does: EM
//!    (M = 3) over `[t, alpha, thrust]`, then the input process chosen from the trials
//!    by held-out score.
//! 2. Gaussian mixture regression `P(u | t)` over the 4.48 s of the logs.
//! 3. Predict 4 s ahead from the first held-out trial's logged start state, with the
//!    eq. 19-20 uncertainty around it (as the paper does with its validation trial), and
//!    the collision probability at every step.
//! 4. Monte-Carlo: model-consistent (inputs drawn from the model; checks the mixture) and
//!    uniform inputs within their bounds (the paper's conventional reachable set).
//! 5. The conservativeness comparison: 99 % HDR area against the convex hull of the
//!    uniform-input samples at 1.5, 3 and 4 s, on the grid Fig. 5's contours are drawn
//!    from.
//! 6. The held-out comparison: how often the true positions of the 60 held-out trials
//!    fall inside the predicted HDRs from a known start, with the paper's independent
//!    process and with the fitted one ([`crate::calibration`]).
//! 7. The paper's figures and a markdown report.

use crate::calibration::{self, Start};
use crate::figures::DemoFigures;
use anyhow::{Context, Result};
use hilcps_dynamics::{LogRow, Scenario, parse_log};
use reach_predict::analysis::{HDR_LEVELS, HdrRegions, convex_hull, fraction_inside, polygon_area, positions};
use reach_predict::{InputLaw, MonteCarloParams, PredictedStep, scenario, simulate};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The training logs, embedded so the demo needs no files.
pub const TRAIN_CSV: &str = include_str!("../../../fixtures/pilot_train.csv");
/// The held-out logs.
pub const HELDOUT_CSV: &str = include_str!("../../../fixtures/pilot_heldout.csv");
/// Report times, s after the obstacle appears (the paper's).
pub const REPORT_TIMES: [f64; 3] = [1.5, 3.0, 4.0];

/// The demo's settings (the defaults are what `hilcps demo` runs).
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// Output directory.
    pub out: PathBuf,
    /// Model-consistent Monte-Carlo samples.
    pub model_samples: usize,
    /// Uniform-input Monte-Carlo samples (the paper's 5000).
    pub uniform_samples: usize,
    /// Draws for the Hyndman HDR thresholds.
    pub hdr_draws: usize,
    /// Cells a side of the grid the HDR areas are counted on and Fig. 5 is contoured
    /// from (over Fig. 5's window).
    pub grid: usize,
    /// Draws per held-out prediction for the calibration comparison.
    pub calibration_draws: usize,
    /// Seed of every random draw.
    pub seed: u64,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            out: PathBuf::from("hilcps-out"),
            model_samples: 20_000,
            uniform_samples: 5000,
            hdr_draws: 100_000,
            grid: 400,
            calibration_draws: 4000,
            seed: 0,
        }
    }
}

/// One report time's comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Time, s.
    pub t: f64,
    /// Analytic collision probability.
    pub collision_probability: f64,
    /// Fraction of model-consistent samples in the danger zone.
    pub collision_fraction_model: f64,
    /// Fraction of uniform-input samples in the danger zone.
    pub collision_fraction_uniform: f64,
    /// Predicted mass in the obstacle.
    pub obstacle_probability: f64,
    /// Fraction of uniform-input samples in the obstacle.
    pub obstacle_fraction_uniform: f64,
    /// Area of the 99 % HDR, m^2.
    pub hdr99_area: f64,
    /// Area of the convex hull of the uniform-input samples, m^2.
    pub hull_area: f64,
}

/// One model's calibration on the held-out trials.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOut {
    /// The model.
    pub model: String,
    /// The calibration (every trial and report time).
    pub calibration: calibration::Calibration,
}

/// What the demo measured.
#[derive(Debug, Clone)]
pub struct DemoSummary {
    /// Mean log-likelihood of the fitted model per sample.
    pub log_likelihood: f64,
    /// The chosen input process.
    pub process: String,
    /// The held-out comparison: the independent and the fitted process, from a known
    /// start.
    pub heldout: Vec<HeldOut>,
    /// The comparison at each report time.
    pub comparisons: Vec<Comparison>,
    /// `(stage, seconds)`.
    pub timings: Vec<(String, f64)>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// A stopwatch recording named stages.
struct Stages(Vec<(String, f64)>, Instant);

impl Stages {
    fn lap(&mut self, name: &str) {
        let now = Instant::now();
        self.0.push((name.to_string(), (now - self.1).as_secs_f64()));
        self.1 = now;
    }
}

/// Runs the demo; `progress(stage)` is called as each stage starts.
pub fn run(cfg: &DemoConfig, progress: &dyn Fn(&str)) -> Result<DemoSummary> {
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("cannot create {}", cfg.out.display()))?;
    let mut stages = Stages(Vec::new(), Instant::now());
    let mut files = Vec::new();

    progress("fitting the human model");
    let train = parse_log(TRAIN_CSV).context("embedded training fixture")?;
    let model = crate::model::fit_log(&train, 3)?;
    let selection = &model.process.report;
    let process = selection.candidates[selection.chosen].name.clone();
    let model_path = cfg.out.join("model.json");
    let json =
        crate::model::model_json(&model.mixture, &["t", "alpha", "thrust"], &model.process.process, Some(selection));
    crate::files::write_atomic(&model_path, (serde_json::to_string_pretty(&json)? + "\n").as_bytes())?;
    files.push(model_path);
    stages.lap("fit (EM, M = 3; input process)");

    progress("regression");
    let gmr = gmr::Conditioner::new(&model.mixture, &[0]).context("conditioning the model on time")?;
    let times: Vec<f64> = (0..hilcps_dynamics::LOG_STEPS).map(|k| k as f64 * 0.04).collect();
    let bands = gmr::bands(&gmr, &times)?;
    stages.lap("GMR bands");

    progress("predicting");
    let heldout = parse_log(HELDOUT_CSV).context("embedded held-out fixture")?;
    let truth: Vec<LogRow> = heldout.iter().copied().filter(|r| r.trial == heldout[0].trial).collect();
    let mut scn = Scenario::paper_default();
    scn.start_state = Some(truth[0].state.to_vec());
    scn.initial = hilcps_dynamics::paper_initial_mixture(&truth[0].state);
    let human = model.human()?;
    let steps = scenario::predictor(&scn, &human)?.predict()?;
    stages.lap("prediction (4 s, 100 steps)");

    progress("Monte-Carlo");
    let sys = scn.linear_system()?;
    let grid = scn.time_grid();
    let record: Vec<usize> = REPORT_TIMES.iter().map(|&t| scn.step_of(t)).collect();
    let mc =
        |samples: usize| MonteCarloParams { grid, samples, seed: cfg.seed, record: record.clone(), clip: None }.check();
    let model_mc = simulate(&sys, &scn.initial, &InputLaw::Model(human.clone()), &mc(cfg.model_samples)?, &|_| {})?;
    let bounds = scn.input_bounds.clone().context("the scenario has input bounds")?;
    let uniform_mc = simulate(&sys, &scn.initial, &InputLaw::Uniform(bounds), &mc(cfg.uniform_samples)?, &|_| {})?;
    stages.lap("Monte-Carlo (model and uniform)");

    progress("HDR and hulls");
    let n = scn.initial.dim();
    let samples: Vec<Vec<[f64; 2]>> =
        record.iter().map(|&k| positions(uniform_mc.at_step(k).expect("recorded"), n, scn.position_dims)).collect();
    let reported: Vec<&PredictedStep> = record.iter().map(|&k| &steps[k]).collect();
    let window = crate::figures::window(&scn, &reported, &samples)?;
    let regions = reported
        .iter()
        .map(|s| {
            HdrRegions::of_marginal(
                &s.mixture,
                scn.position_dims,
                &HDR_LEVELS,
                cfg.hdr_draws,
                cfg.seed,
                (window.x, window.y, cfg.grid, cfg.grid),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let comparisons = (0..record.len())
        .map(|i| {
            let k = record[i];
            compare(
                &scn,
                &steps[k],
                &regions[i],
                model_mc.at_step(k).expect("recorded"),
                uniform_mc.at_step(k).expect("recorded"),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    stages.lap("HDR areas and hulls");

    progress("figures");
    files.extend(crate::figures::demo_figures(&DemoFigures {
        out: &cfg.out,
        scn: &scn,
        bands: &bands,
        train: &train,
        steps: &steps,
        record: &record,
        truth: &truth,
        samples: &samples,
        regions: &regions,
        window,
    })?);
    stages.lap("figures");

    progress("held-out comparison");
    let trials = calibration::trials_of(&heldout);
    let base = Scenario::paper_default();
    let heldout =
        [("independent (the paper's)".to_string(), model.independent()?), (format!("fitted: {process}"), human)]
            .into_iter()
            .map(|(name, h)| {
                let plan = calibration::BatchPlan {
                    times: &REPORT_TIMES,
                    draws: cfg.calibration_draws,
                    seed: cfg.seed,
                    estimates: calibration::HELDOUT_ESTIMATES,
                };
                let c = calibration::evaluate(&h, &base, &trials, &Start::tight(), &plan)?;
                Ok(HeldOut { model: name, calibration: c })
            })
            .collect::<Result<Vec<_>>>()?;
    stages.lap("held-out comparison (60 trials)");

    let report = cfg.out.join("report.md");
    let summary =
        DemoSummary { log_likelihood: model.log_likelihood, process, heldout, comparisons, timings: stages.0, files };
    crate::files::write_atomic(&report, markdown(cfg, &summary).as_bytes())?;
    let mut summary = summary;
    summary.files.push(report);
    Ok(summary)
}

/// The comparison at one report time.
fn compare(
    scn: &Scenario,
    step: &PredictedStep,
    regions: &HdrRegions,
    model_x: &[f64],
    uniform_x: &[f64],
) -> Result<Comparison> {
    let n = scn.initial.dim();
    let hull = convex_hull(&positions(uniform_x, n, scn.position_dims));
    let zone = scn.danger_zone.as_ref();
    let frac = |x: &[f64], r: Option<&gmm_core::BoxRegion>| r.map_or(0.0, |r| fraction_inside(x, n, r));
    let obstacle_probability = match &scn.obstacle {
        Some(o) => step.mixture.box_probability(o)?.probability,
        None => 0.0,
    };
    let level99 = regions.levels.iter().position(|&l| l == 0.99).context("the 99 % level")?;
    Ok(Comparison {
        t: step.t,
        collision_probability: step.collision_probability.unwrap_or(0.0),
        collision_fraction_model: frac(model_x, zone),
        collision_fraction_uniform: frac(uniform_x, zone),
        obstacle_probability,
        obstacle_fraction_uniform: frac(uniform_x, scn.obstacle.as_ref()),
        hdr99_area: regions.area(level99),
        hull_area: polygon_area(&hull),
    })
}

/// The summary table printed by `hilcps demo`.
pub fn table(s: &DemoSummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{:>6} {:>12} {:>12} {:>12} {:>14} {:>14} {:>7}",
        "t (s)", "P(collision)", "MC model", "MC uniform", "HDR-99 (m^2)", "hull (m^2)", "ratio"
    );
    for c in &s.comparisons {
        let _ = writeln!(
            t,
            "{:>6.2} {:>12.3e} {:>12.3e} {:>12.3e} {:>14.1} {:>14.1} {:>7.3}",
            c.t,
            c.collision_probability,
            c.collision_fraction_model,
            c.collision_fraction_uniform,
            c.hdr99_area,
            c.hull_area,
            c.hdr99_area / c.hull_area
        );
    }
    let _ = writeln!(t);
    for (stage, secs) in &s.timings {
        let _ = writeln!(t, "{stage:<34} {secs:>8.3} s");
    }
    t
}

fn markdown(cfg: &DemoConfig, s: &DemoSummary) -> String {
    let mut m = String::from("# hilcps demo report\n\n");
    let _ = writeln!(
        m,
        "The paper's experiment on the project's synthetic pilot data (the paper's human-subject data is not \
         public; see `fixtures/README.md`). Human model: M = 3, fitted by EM to 121 training trials (mean \
         log-likelihood {:.4} nats/sample), input process chosen by held-out score across the trials: {}. \
         Prediction from the first held-out trial's start state with the eq. 19-20 uncertainty, cap 16 \
         components. Monte-Carlo: {} model-consistent samples, {} uniform-input samples (the paper's count). \
         HDR: Hyndman thresholds from {} draws, areas on the {}x{} grid Fig. 5 is contoured from.\n",
        s.log_likelihood, s.process, cfg.model_samples, cfg.uniform_samples, cfg.hdr_draws, cfg.grid, cfg.grid
    );
    let _ = writeln!(
        m,
        "| t (s) | P(collision), analytic | fraction, model MC | fraction, uniform MC | P(obstacle) | obstacle, uniform MC | HDR-99 area (m^2) | hull area (m^2) | HDR-99 / hull |"
    );
    let _ = writeln!(m, "|---|---|---|---|---|---|---|---|---|");
    for c in &s.comparisons {
        let _ = writeln!(
            m,
            "| {:.2} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.1} | {:.1} | {:.3} |",
            c.t,
            c.collision_probability,
            c.collision_fraction_model,
            c.collision_fraction_uniform,
            c.obstacle_probability,
            c.obstacle_fraction_uniform,
            c.hdr99_area,
            c.hull_area,
            c.hdr99_area / c.hull_area
        );
    }
    let _ = writeln!(
        m,
        "\n## Held-out trials\n\nThe 60 held-out trials predicted from their logged start known to ~3 cm (from {} \
         estimates a trial, each off by a draw of that error, as a sensor's would be): the \
         fraction whose true position lies inside each HDR, over 1.5, 3 and 4 s together (calibrated: the level \
         itself), the mean log density at the true position (higher is better) and the mean 90 % HDR area \
         (smaller is sharper), {} draws a prediction.\n",
        calibration::HELDOUT_ESTIMATES,
        cfg.calibration_draws
    );
    let _ = writeln!(
        m,
        "| process | 50 % | 90 % | 95 % | 99 % | log score | HDR-90 area (m^2) |\n|---|---|---|---|---|---|---|"
    );
    for h in &s.heldout {
        let c = &h.calibration;
        let cov: Vec<String> = calibration::LEVELS.iter().map(|&a| format!("{:.2}", c.coverage(None, a))).collect();
        let _ = writeln!(
            m,
            "| {} | {} | {:.3} | {:.2} |",
            h.model,
            cov.join(" | "),
            c.mean(None, |v| v.log_score),
            c.mean(None, |v| v.hdr90_area)
        );
    }
    let _ = writeln!(m, "\n## Timings\n\n| stage | s |\n|---|---|");
    for (stage, secs) in &s.timings {
        let _ = writeln!(m, "| {stage} | {secs:.3} |");
    }
    let _ = writeln!(m, "\n## Files\n");
    for f in &s.files {
        let name = f.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let _ = if name.ends_with(".png") { writeln!(m, "![{name}]({name})\n") } else { writeln!(m, "- `{name}`") };
    }
    m
}

/// Whether `path` is an existing directory that may be written into.
pub fn check_out_dir(path: &Path) -> Result<()> {
    if path.exists() && !path.is_dir() {
        anyhow::bail!("{} exists and is not a directory", path.display());
    }
    Ok(())
}
