//! `hilcps predict` and `hilcps scenario`.

use anyhow::{Context, Result, bail};
use hilcps::files::{emit, read_model, read_scenario};
use serde_json::json;
use std::path::PathBuf;

/// Predict the state distribution (a Gaussian mixture per step) and the collision
/// probability.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps predict --model fixtures/model_m3.json --horizon 4 --output pred.json

Output:
  {\"dt\": 0.04, \"input_process\": \"latent\", \"steps\": [{\"k\": 0, \"t\": 0.0,
    \"mixture\": {\"weights\": [..], \"means\": [[..]], \"covariances\": [[[..]]]},
    \"collision_probability\": 0.0}, ...]}
The model is a joint mixture over [t, inputs...] (the column named t is time, else
dimension 0) with the input process hilcps fit wrote (\"input_process\"; without one,
the paper's independent draws). Each step's mixture is over the system's state, reduced to max_components when a
latent process carries more (its collision probability is the exact mixture's).
Without --scenario the default scenario (hilcps scenario) is used; the flags override
its fields.")]
pub struct PredictArgs {
    /// Human model (mixture JSON with optional \"columns\", or .postcard).
    #[arg(long)]
    model: PathBuf,
    /// Scenario file (JSON); the default scenario without it.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Horizon, s (overrides the scenario).
    #[arg(long)]
    horizon: Option<f64>,
    /// Component cap (overrides the scenario).
    #[arg(long)]
    max_components: Option<usize>,
    /// Output file; standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

/// Applies the command-line overrides to a scenario.
pub fn override_scenario(
    mut s: hilcps_dynamics::Scenario,
    horizon: Option<f64>,
    max_components: Option<usize>,
) -> Result<hilcps_dynamics::Scenario> {
    if let Some(h) = horizon {
        if !(h >= 0.0) || !h.is_finite() {
            bail!("--horizon must be a finite number of seconds >= 0, got {h}");
        }
        s.horizon = h;
    }
    if let Some(k) = max_components {
        if k == 0 {
            bail!("--max-components must be at least 1");
        }
        s.max_components = k;
    }
    s.validate().context("invalid scenario after overrides")?;
    Ok(s)
}

pub fn run_predict(a: PredictArgs) -> Result<()> {
    let scn = override_scenario(read_scenario(a.scenario.as_deref())?, a.horizon, a.max_components)?;
    let model = read_model(&a.model)?;
    let sys = scn.linear_system()?;
    let human = model.human(sys.input_dim()).with_context(|| format!("cannot predict with {}", a.model.display()))?;
    let mut predictor = reach_predict::scenario::predictor(&scn, &human)
        .with_context(|| format!("cannot predict with {}", a.model.display()))?;
    // A latent process carries every component exactly (they never multiply); the
    // file holds each step's mixture reduced to the cap (moment-preserving), the
    // collision probability is the exact mixture's.
    let cap = scn.max_components;
    let steps: Vec<serde_json::Value> = predictor
        .predict()?
        .into_iter()
        .map(|s| {
            let mixture = if s.mixture.len() > cap { super::reduce_as(s.mixture, scn.reduction, cap)? } else { s.mixture };
            Ok(json!({"k": s.k, "t": s.t, "mixture": mixture.to_json_value(), "collision_probability": s.collision_probability}))
        })
        .collect::<Result<_>>()?;
    let out = json!({"dt": scn.dt, "input_process": model.process.kind(), "steps": steps});
    let text = serde_json::to_string(&out)? + "\n";
    emit(a.output.as_deref(), &text)
}

/// Print the default scenario (the paper's near-collision set-up) as JSON.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps scenario > scenario.json   # edit, then: hilcps predict --scenario scenario.json ...

Required fields: dt, system ({\"multirotor\": {..}} or {\"A\": [[..]], \"B\": [[..]]}),
initial (a mixture), horizon, max_components. Optional: start_time, position_dims,
danger_zone, input_bounds, start_state, obstacle, lanes, touch_pad.")]
pub struct ScenarioArgs {
    /// Output file; standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

pub fn run_scenario(a: ScenarioArgs) -> Result<()> {
    let text = hilcps_dynamics::Scenario::paper_default().to_json_string() + "\n";
    emit(a.output.as_deref(), &text)
}
