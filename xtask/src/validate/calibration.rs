//! Calibration on held-out pilot trials: how often the true position falls inside each
//! predicted HDR. The model draws inputs independently each step while a real (or our
//! synthetic) pilot's inputs are correlated in time, so mis-calibration is expected:
//! this measures it; nothing here is tuned to make it look better.

use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::Scenario;
use reach_predict::analysis::{HDR_LEVELS, hdr_log_thresholds};
use serde_json::{Value, json};
use std::path::Path;

/// Draws for each HDR threshold here (fewer than the main suite: 60 trials x 3 times x 2).
const DRAWS: usize = 20_000;
/// Standard deviations of a start "known to a few centimetres":
/// `[px, py, theta, vx, vy, omega]`.
const TIGHT_SD: [f64; 6] = [0.03, 0.03, 0.005, 0.03, 0.03, 0.005];

/// Runs the calibration over the first `trials` held-out trials.
pub fn run(root: &Path, trials: usize) -> Result<Value, String> {
    let path = root.join("fixtures/pilot_heldout.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let rows = hilcps_dynamics::parse_log(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let model = super::cases::load_model(root)?;
    let base = Scenario::paper_default();
    let times = [1.5, 3.0, 4.0];
    let steps: Vec<usize> = times.iter().map(|&t| base.step_of(t)).collect();
    let mut ids: Vec<usize> = rows.iter().map(|r| r.trial).collect();
    ids.dedup();
    ids.truncate(trials);
    let mut out = Vec::new();
    for (label, tight) in [("eq. 19-20 around the logged start", false), ("start known to ~3 cm", true)] {
        // hits[time][level]
        let mut hits = vec![[0usize; 4]; times.len()];
        for &id in &ids {
            let trial: Vec<_> = rows.iter().filter(|r| r.trial == id).collect();
            let x0 = trial[0].state;
            let mut scn = base.clone();
            scn.initial = if tight { tight_start(&x0)? } else { hilcps_dynamics::paper_initial_mixture(&x0) };
            scn.start_state = Some(x0.to_vec());
            let pred = reach_predict::scenario::predictor(&scn, &model, None)
                .map_err(|e| e.to_string())?
                .predict()
                .map_err(|e| e.to_string())?;
            for (ti, &k) in steps.iter().enumerate() {
                let pos = pred[k].mixture.marginal(&[0, 1]).map_err(|e| e.to_string())?;
                let th = hdr_log_thresholds(&pos, &HDR_LEVELS, DRAWS, 1).map_err(|e| e.to_string())?;
                let truth = [trial[k].state[0], trial[k].state[1]];
                let lp = pos.log_pdf(&truth).map_err(|e| e.to_string())?;
                for (li, t) in th.iter().enumerate() {
                    hits[ti][li] += usize::from(lp >= *t);
                }
            }
        }
        for (ti, t) in times.iter().enumerate() {
            let coverage: Vec<f64> = hits[ti].iter().map(|&h| h as f64 / ids.len() as f64).collect();
            out.push(json!({"start": label, "t": t, "levels": HDR_LEVELS, "coverage": coverage}));
        }
    }
    Ok(json!({
        "description": format!(
            "Fraction of {} held-out trials (fixtures/pilot_heldout.csv) whose true position lies inside each \
             predicted HDR, predicting from each trial's logged start state. Well calibrated would match the \
             level; the model draws inputs independently each step while the pilot's are correlated in time, \
             so the prediction is expected to be mis-calibrated, and this is reported, not tuned.",
            ids.len()
        ),
        "trials": ids.len(), "rows": out,
    }))
}

fn tight_start(x0: &[f64; 6]) -> Result<Mixture, String> {
    let mut cov = vec![0.0; 36];
    for (i, sd) in TIGHT_SD.iter().enumerate() {
        cov[i * 6 + i] = sd * sd;
    }
    Ok(Mixture::single(Gaussian::new(x0.to_vec(), cov).map_err(|e| e.to_string())?))
}
