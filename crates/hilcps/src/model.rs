//! The human model from pilot logs: the EM fit of `[t, inputs]` and the input process
//! from the trials, and the model file's JSON form.

use anyhow::{Context, Result};
use gmm_core::Mixture;
use gmr::{Conditioner, FittedProcess, InputProcess, ProcessParams, ProcessReport, TrialRow, Trials};
use hilcps_dynamics::LogRow;
use reach_predict::HumanModel;
use serde_json::{Value, json};

/// A human model fitted to logs.
#[derive(Debug, Clone)]
pub struct FittedModel {
    /// The joint mixture over `[t, inputs..]`.
    pub mixture: Mixture,
    /// Its mean log-likelihood per sample.
    pub log_likelihood: f64,
    /// The input process and the candidates' held-out scores.
    pub process: FittedProcess,
}

impl FittedModel {
    /// The human model (time is dimension 0).
    pub fn human(&self) -> Result<HumanModel> {
        let inputs = self.mixture.dim() - 1;
        Ok(HumanModel::new(&self.mixture, 0, inputs)?.with_process(self.process.process.clone())?)
    }

    /// The same regression with the paper's independent process.
    pub fn independent(&self) -> Result<HumanModel> {
        Ok(HumanModel::new(&self.mixture, 0, self.mixture.dim() - 1)?)
    }
}

/// The trials of a pilot log.
pub fn log_trials(rows: &[LogRow]) -> Result<Trials> {
    let labels: Vec<String> = rows.iter().map(|r| r.trial.to_string()).collect();
    Ok(Trials::new(
        2,
        rows.iter().zip(&labels).enumerate().map(|(i, (r, l))| TrialRow { trial: l, line: i + 2, t: r.t, u: &r.input }),
    )?)
}

/// The default fit of a pilot log (`hilcps fit` with `components` components on
/// `t,alpha,thrust`): EM, then the input process from the trials.
pub fn fit_log(rows: &[LogRow], components: usize) -> Result<FittedModel> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| [r.t, r.input[0], r.input[1]]).collect();
    let data = gmm_em::Dataset::from_rows(&flat, 3)?;
    let fit = gmm_em::GmmParams::new(components).fit(&data)?;
    let log_likelihood = fit.report().log_likelihood;
    let mixture = fit.into_mixture();
    let gmr = Conditioner::new(&mixture, &[0]).context("conditioning the model on time")?;
    let process = ProcessParams::default().check()?.fit(&gmr, &log_trials(rows)?)?;
    Ok(FittedModel { mixture, log_likelihood, process })
}

/// The `"input_process"` value of a model file: the process, with the candidates'
/// scores under `"selection"` when it was chosen from trials.
pub fn process_json(process: &InputProcess, selection: Option<&ProcessReport>) -> Value {
    let mut p = process.to_json_value();
    if let Some(report) = selection {
        p["selection"] = report.to_json_value();
    }
    p
}

/// A model file's JSON: the mixture, its column names and input process.
pub fn model_json(
    mixture: &Mixture,
    columns: &[&str],
    process: &InputProcess,
    selection: Option<&ProcessReport>,
) -> Value {
    let mut out = mixture.to_json_value();
    out["columns"] = json!(columns);
    out["input_process"] = process_json(process, selection);
    out
}
