//! The safety evaluation: held-out trials replayed through three online predictors (the
//! paper's independent model, the calibrated one, and the uniform-input hull), their
//! alarms over a threshold sweep (`hilcps::safety`) and an ROC figure.

use hilcps::calibration::{HeldOutTrial, Start};
use hilcps::safety::{THRESHOLDS, TrialRisk, alarms, check_mix, replay_hull, replay_model};
use hilcps_dynamics::Scenario;
use reach_predict::HumanModel;
use serde_json::{Value, json};

/// Uniform-input samples of each hull.
const HULL_SAMPLES: usize = 500;

/// One predictor's replay.
pub struct Replay {
    pub name: &'static str,
    pub risks: Vec<TrialRisk>,
}

/// Replays `held` through the three predictors.
pub fn run(
    base: &Scenario,
    held: &[HeldOutTrial],
    independent: &HumanModel,
    latent: &HumanModel,
) -> Result<(Value, Vec<Replay>), String> {
    let start = Start::tight();
    let replays = vec![
        Replay {
            name: "independent",
            risks: replay_model(independent, base, held, &start, 3).map_err(|e| format!("{e:#}"))?,
        },
        Replay { name: "latent", risks: replay_model(latent, base, held, &start, 3).map_err(|e| format!("{e:#}"))? },
        Replay {
            name: "uniform-input hull",
            risks: replay_hull(base, held, &start, HULL_SAMPLES, 3).map_err(|e| format!("{e:#}"))?,
        },
    ];
    check_mix(&replays[0].risks).map_err(|e| format!("{e:#}"))?;
    let (dt, horizon) = (base.dt, base.horizon);
    let mut rows = Vec::new();
    for r in &replays {
        let sweep: &[f64] = if r.name.contains("hull") { &[0.5] } else { &THRESHOLDS };
        for &th in sweep {
            let s = alarms(&r.risks, th, dt, horizon);
            rows.push(json!({
                "predictor": r.name, "threshold": if r.name.contains("hull") { json!("hull meets zone") } else { json!(th) },
                "entering": s.entering, "caught": s.caught,
                "median_lead_s": s.median_lead(), "min_lead_s": s.lead_times.iter().copied().reduce(f64::min),
                "quiet": s.quiet, "quiet_alarmed": s.quiet_alarmed,
                "step_tpr": s.true_positive_rate(), "step_fpr": s.false_positive_rate(),
            }));
        }
    }
    let entering = replays[0].risks.iter().filter(|r| r.entry.is_some()).count();
    let report = json!({
        "description": format!(
            "{} held-out trials ({entering} of them enter the danger zone) replayed step by step through each \
             predictor (`hilcps watch`'s loop: the logged state known to about 3 cm, with an error drawn from that, \
             and the input applied over the previous step), until the trial enters the zone or ends. A model \
             predictor's risk is its maximum collision probability over the 4 s horizon; an alarm is a risk above \
             the threshold. The uniform-input hull ({HULL_SAMPLES} samples from the estimate, inputs uniform in the \
             scenario's bounds) alarms when its convex hull at some step of the horizon meets the zone. Caught: the alarm on at the last step before the entry; lead: the entry time minus the start of that \
             uninterrupted alarm; quiet alarmed: trials that never enter with an alarm at some step (at the start \
             every pilot is on a collision course, so most are). Per step, a step is positive when its trial \
             enters within the horizon from it; TPR and FPR are the alarmed shares of positive and negative steps \
             (the ROC figure's axes).",
            held.len()
        ),
        "rows": rows,
    });
    Ok((report, replays))
}

/// The per-step ROC points (false-positive rate, true-positive rate) of a replay over
/// the sweep.
pub fn roc(r: &Replay, dt: f64, horizon: f64) -> Vec<(f64, f64)> {
    let sweep: &[f64] = if r.name.contains("hull") { &[0.5] } else { &THRESHOLDS };
    sweep
        .iter()
        .map(|&th| alarms(&r.risks, th, dt, horizon))
        .map(|s| (s.false_positive_rate(), s.true_positive_rate()))
        .collect()
}
