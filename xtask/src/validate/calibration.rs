//! Calibration on held-out pilot trials, for the paper's independent input process and
//! the fitted one, from both start states: how often the true position falls inside each
//! predicted HDR, the mean log score and the sharpness (`hilcps::calibration`). Nothing
//! here is tuned: both models come from the training trials alone.

use hilcps::calibration::{
    BatchPlan, Calibration, HELDOUT_ESTIMATES, HeldOutTrial, LEVELS, LookAheadPlan, Start, evaluate, evaluate_online,
    trials_of,
};
use hilcps_dynamics::Scenario;
use reach_predict::HumanModel;
use serde_json::{Value, json};
use std::path::Path;

/// Draws for each prediction's HDR levels (60 trials x 3 times x 2 models x 2 starts).
const DRAWS: usize = 20_000;
/// The report times, s.
pub const TIMES: [f64; 3] = [1.5, 3.0, 4.0];

/// One model and start's calibration.
pub struct Run {
    pub model: String,
    pub start: String,
    pub calibration: Calibration,
}

impl Run {
    /// The figure key's label.
    pub fn label(&self) -> String {
        format!("{}, {}", self.model, self.start)
    }
}

/// Runs the calibration over the first `trials` held-out trials.
/// Also replays the first `safety_trials` through the online predictors (`super::safety`).
pub fn run(
    root: &Path,
    trials: usize,
    safety_trials: usize,
) -> Result<(Value, Vec<Run>, Vec<super::safety::Replay>), String> {
    let mut held = heldout_trials(root)?;
    held.truncate(trials);
    let independent = HumanModel::new(&super::cases::load_model(root)?, 0, 2).map_err(|e| e.to_string())?;
    let latent = super::cases::load_latent(root)?;
    let base = Scenario::paper_default();
    let mut runs = Vec::new();
    let mut out = Vec::new();
    for start in [Start::Paper, Start::tight()] {
        for (name, human) in [("independent", &independent), ("latent", &latent)] {
            let plan = BatchPlan { times: &TIMES, draws: DRAWS, seed: 1, estimates: HELDOUT_ESTIMATES };
            let c = evaluate(human, &base, &held, &start, &plan).map_err(|e| format!("{e:#}"))?;
            let row = |ti: Option<usize>, t: Value| {
                json!({
                    "model": name, "start": start.label(), "t": t, "levels": LEVELS,
                    "coverage": LEVELS.iter().map(|&a| c.coverage(ti, a)).collect::<Vec<_>>(),
                    "log_score": c.mean(ti, |v| v.log_score),
                    "hdr90_area": c.mean(ti, |v| v.hdr90_area),
                })
            };
            for (ti, t) in c.times.iter().enumerate() {
                out.push(row(Some(ti), json!(t)));
            }
            out.push(row(None, json!("all")));
            runs.push(Run { model: name.into(), start: start.short().into(), calibration: c });
        }
    }
    let fresh = fresh_report(&base, if trials < 60 { 100 } else { FRESH_TRIALS }, &independent, &latent)?;
    let look_ahead = look_ahead(&base, &held, &independent, &latent)?;
    let (safety, replays) = super::safety::run(&base, &held[..safety_trials.min(held.len())], &independent, &latent)?;
    let report = json!({
        "look_ahead": look_ahead,
        "fresh": fresh,
        "safety": safety,
        "description": format!(
            "{} held-out trials (fixtures/pilot_heldout.csv) predicted from each trial's logged start (with the \
             start known to ~3 cm, from {HELDOUT_ESTIMATES} estimates a trial, each off by a draw of that error, \
             seeded per trial) with the \
             paper's independent input process (fixtures/model_m3.json) and with the process `hilcps fit` chose \
             from the training trials (fixtures/model_m3_latent.json): the fraction of true positions inside each \
             HDR (calibrated: the level), the mean log density at the true position and the mean 90 % HDR area, \
             {DRAWS} draws a prediction. Nothing is tuned to these trials.",
            held.len()
        ),
        "trials": held.len(), "rows": out,
    });
    Ok((report, runs, replays))
}

/// New trials of the fixtures' pilot for the fresh-trial calibration (`validate`).
const FRESH_TRIALS: usize = 600;
/// Their seed: neither fixture's.
const FRESH_SEED: u64 = 2207_03320;

/// Both models' known-start calibration on `n` new pilot trials: pooled coverage with
/// its standard error over trials, and the mean log score. Sixty held-out trials pin a
/// pooled coverage only to about 4 points; this says whether a miss there is the
/// model's or the sample's.
fn fresh_report(base: &Scenario, n: usize, independent: &HumanModel, latent: &HumanModel) -> Result<Value, String> {
    let held = fresh_trials(n, FRESH_SEED)?;
    let mut rows = Vec::new();
    for (name, human) in [("independent", independent), ("latent", latent)] {
        let plan = BatchPlan { times: &TIMES, draws: DRAWS, seed: 1, estimates: 1 };
        let c = evaluate(human, base, &held, &Start::tight(), &plan).map_err(|e| format!("{e:#}"))?;
        rows.push(json!({
            "model": name, "levels": LEVELS,
            "coverage": LEVELS.iter().map(|&a| c.coverage(None, a)).collect::<Vec<_>>(),
            "standard_error": LEVELS.iter().map(|&a| c.coverage_standard_error(a)).collect::<Vec<_>>(),
            "per_time": (0..c.times.len()).map(|ti| LEVELS.iter().map(|&a| c.coverage(Some(ti), a)).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "log_score": c.mean(None, |v| v.log_score),
        }));
    }
    Ok(json!({
        "description": format!(
            "{n} new trials of the same synthetic pilot (seed {FRESH_SEED}, neither fixture's), predicted from a start \
             estimated to about 3 cm as above, all report times pooled; the standard error is over trials (each \
             trial's report times are one correlated unit). The models are the fixtures' own, fitted on \
             fixtures/pilot_train.csv."
        ),
        "trials": n, "seed": FRESH_SEED, "times": TIMES, "rows": rows,
    }))
}

/// `cargo xtask calibrate [MODEL] [--fresh N] [--seed S]`: the calibration of one model
/// file (default `fixtures/model_m3_latent.json`) from a start known to about 3 cm, and
/// its look-ahead calibration: for trying a model without the whole suite. It runs on
/// the held-out fixture, or with `--fresh N` on `N` new trials of the same synthetic
/// pilot (seed `S`, default [`FRESH_SEED`], neither fixture's): a fixture of 60 trials pins
/// a coverage only to about 4 points, so this says whether a miss is the model's or the
/// sample's. Each pooled coverage comes with its standard error over trials.
pub fn calibrate(args: &[String]) -> Result<(), String> {
    let root = crate::workspace_root();
    let options = CalibrateArgs::parse(args)?;
    let path = options.model.unwrap_or_else(|| root.join("fixtures/model_m3_latent.json"));
    let model = hilcps::files::read_model(&path).map_err(|e| format!("{e:#}"))?;
    let human = model.human(2).map_err(|e| format!("{}: {e:#}", path.display()))?;
    let base = Scenario::paper_default();
    let (held, source) = match options.fresh {
        Some(n) => (fresh_trials(n, options.seed)?, format!("{n} fresh pilot trials (seed {})", options.seed)),
        None => {
            let held = heldout_trials(&root)?;
            let source = format!("{} held-out trials", held.len());
            (held, source)
        }
    };
    let cells = |f: &dyn Fn(f64) -> f64| LEVELS.iter().map(|&a| format!("{:.3}", f(a))).collect::<Vec<_>>().join(" / ");
    // One estimate a fresh trial (many trials average the draws), several a fixture trial.
    let estimates = if options.fresh.is_some() { 1 } else { HELDOUT_ESTIMATES };
    let plan = BatchPlan { times: &TIMES, draws: DRAWS, seed: 1, estimates };
    let c = evaluate(&human, &base, &held, &Start::tight(), &plan).map_err(|e| format!("{e:#}"))?;
    println!("{}: {source}, known start; coverage at {:?}", path.display(), LEVELS);
    for (ti, t) in c.times.iter().enumerate() {
        println!(
            "  t = {t} s: {}  log score {:.3}",
            cells(&|a| c.coverage(Some(ti), a)),
            c.mean(Some(ti), |v| v.log_score)
        );
    }
    println!("  pooled:   {}  log score {:.3}", cells(&|a| c.coverage(None, a)), c.mean(None, |v| v.log_score));
    println!("  its standard error: {}", cells(&|a| c.coverage_standard_error(a)));
    if options.fresh.is_some() {
        return Ok(());
    }
    let plan = LookAheadPlan { issue_times: &ISSUE_TIMES, aheads: &AHEADS, draws: DRAWS, seed: 2 };
    let o = evaluate_online(&human, &base, &held, &Start::tight(), &plan).map_err(|e| format!("{e:#}"))?;
    for (a, ahead) in o.aheads.iter().enumerate() {
        println!("  look-ahead {ahead} s: {}", cells(&|l| o.coverage(None, Some(a), l)));
    }
    println!(
        "  look-ahead pooled: {}  log score {:.3}",
        cells(&|l| o.coverage(None, None, l)),
        o.mean(None, None, |v| v.log_score)
    );
    Ok(())
}

/// `cargo xtask calibrate`'s arguments.
struct CalibrateArgs {
    model: Option<std::path::PathBuf>,
    fresh: Option<usize>,
    seed: u64,
}

impl CalibrateArgs {
    fn parse(args: &[String]) -> Result<Self, String> {
        let usage = "usage: cargo xtask calibrate [MODEL] [--fresh N] [--seed S]";
        let mut out = CalibrateArgs { model: None, fresh: None, seed: FRESH_SEED };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value; {usage}")).cloned();
            match a.as_str() {
                "--fresh" => {
                    let v = value("--fresh")?;
                    let n = v.parse::<usize>().map_err(|_| format!("--fresh {v}: not a trial count; {usage}"))?;
                    if n < 2 {
                        return Err(format!("--fresh {n}: at least 2 trials; {usage}"));
                    }
                    out.fresh = Some(n);
                }
                "--seed" => {
                    let v = value("--seed")?;
                    out.seed = v.parse().map_err(|_| format!("--seed {v}: not a whole number; {usage}"))?;
                }
                _ if a.starts_with("--") => return Err(format!("unknown option {a}; {usage}")),
                _ if out.model.is_none() => out.model = Some(a.into()),
                _ => return Err(format!("one model file only; {usage}")),
            }
        }
        Ok(out)
    }
}

/// `n` new trials of the fixtures' pilot ([`hilcps_dynamics::pilot_log`], another
/// seed), through the log format so that they are read exactly as the fixture is.
fn fresh_trials(n: usize, seed: u64) -> Result<Vec<HeldOutTrial>, String> {
    let (text, _) = hilcps_dynamics::pilot_log(n, 0, seed);
    let rows = hilcps_dynamics::parse_log(&text).map_err(|e| e.to_string())?;
    Ok(trials_of(&rows))
}

/// The held-out fixture's trials (`fixtures/pilot_heldout.csv`).
fn heldout_trials(root: &Path) -> Result<Vec<HeldOutTrial>, String> {
    let path = root.join("fixtures/pilot_heldout.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let rows = hilcps_dynamics::parse_log(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(trials_of(&rows))
}

/// The observed coverage at `points` nominal levels, pooled over the report times.
pub fn reliability(c: &Calibration, points: usize) -> Vec<(f64, f64)> {
    (1..points).map(|i| i as f64 / points as f64).map(|a| (a, c.coverage(None, a))).collect()
}

/// When the look-ahead predictions are issued (s into the trial) and how far ahead.
pub const ISSUE_TIMES: [f64; 3] = [0.5, 1.0, 1.5];
pub const AHEADS: [f64; 2] = [0.5, 1.0];

/// The online predictor along each held-out trial (`hilcps watch`'s loop: at each step
/// the logged state known to about 3 cm and the input applied over the previous step),
/// judged at the issue times on its look-ahead predictions.
fn look_ahead(
    base: &Scenario,
    held: &[hilcps::calibration::HeldOutTrial],
    independent: &HumanModel,
    latent: &HumanModel,
) -> Result<Value, String> {
    let plan = LookAheadPlan { issue_times: &ISSUE_TIMES, aheads: &AHEADS, draws: DRAWS, seed: 2 };
    let mut rows = Vec::new();
    for (name, human) in [("independent", independent), ("latent", latent)] {
        let c = evaluate_online(human, base, held, &Start::tight(), &plan).map_err(|e| format!("{e:#}"))?;
        let row = |issue: Option<usize>, ahead: Option<usize>| {
            json!({
                "model": name,
                "issued": issue.map_or(json!("all"), |i| json!(c.issue_times[i])),
                "ahead": ahead.map_or(json!("all"), |a| json!(c.aheads[a])),
                "coverage": LEVELS.iter().map(|&a| c.coverage(issue, ahead, a)).collect::<Vec<_>>(),
                "log_score": c.mean(issue, ahead, |v| v.log_score),
                "hdr90_area": c.mean(issue, ahead, |v| v.hdr90_area),
            })
        };
        for a in 0..c.aheads.len() {
            for i in 0..c.issue_times.len() {
                rows.push(row(Some(i), Some(a)));
            }
            rows.push(row(None, Some(a)));
        }
        rows.push(row(None, None));
    }
    Ok(json!({
        "description": format!(
            "The online predictor (`hilcps watch`'s loop) run along each of {} held-out trials: at every step the \
             logged state known to about 3 cm and the input applied over the previous step (with the latent process \
             it conditions the operator's latent state; the independent model cannot use it). Predictions issued at \
             {:?} s for {:?} s ahead (rounded to the 0.04 s grid) are judged on the trial's true position then: the \
             fraction inside each HDR, the mean log score and the HDR-90 area, {DRAWS} draws each.",
            held.len(), ISSUE_TIMES, AHEADS
        ),
        "levels": LEVELS,
        "rows": rows,
    }))
}
