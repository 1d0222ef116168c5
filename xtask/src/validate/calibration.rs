//! Calibration on held-out pilot trials, for the paper's independent input process and
//! the fitted one, from both start states: how often the true position falls inside each
//! predicted HDR, the mean log score and the sharpness (`hilcps::calibration`). Nothing
//! here is tuned: both models come from the training trials alone.

use hilcps::calibration::{Calibration, LEVELS, Start, evaluate, trials_of};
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
pub fn run(root: &Path, trials: usize) -> Result<(Value, Vec<Run>), String> {
    let path = root.join("fixtures/pilot_heldout.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let rows = hilcps_dynamics::parse_log(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut held = trials_of(&rows);
    held.truncate(trials);
    let independent = HumanModel::new(&super::cases::load_model(root)?, 0, 2).map_err(|e| e.to_string())?;
    let latent = super::cases::load_latent(root)?;
    let base = Scenario::paper_default();
    let mut runs = Vec::new();
    let mut out = Vec::new();
    for start in [Start::Paper, Start::tight()] {
        for (name, human) in [("independent", &independent), ("latent", &latent)] {
            let c = evaluate(human, &base, &held, &start, &TIMES, DRAWS, 1).map_err(|e| format!("{e:#}"))?;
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
    let report = json!({
        "description": format!(
            "{} held-out trials (fixtures/pilot_heldout.csv) predicted from each trial's logged start with the \
             paper's independent input process (fixtures/model_m3.json) and with the process `hilcps fit` chose \
             from the training trials (fixtures/model_m3_latent.json): the fraction of true positions inside each \
             HDR (calibrated: the level), the mean log density at the true position and the mean 90 % HDR area, \
             {DRAWS} draws a prediction. Nothing is tuned to these trials.",
            held.len()
        ),
        "trials": held.len(), "rows": out,
    });
    Ok((report, runs))
}

/// The observed coverage at `points` nominal levels, pooled over the report times.
pub fn reliability(c: &Calibration, points: usize) -> Vec<(f64, f64)> {
    (1..points).map(|i| i as f64 / points as f64).map(|a| (a, c.coverage(None, a))).collect()
}
