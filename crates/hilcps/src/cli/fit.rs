//! `hilcps fit`: EM fit of a Gaussian mixture to columns of a CSV file, and the input
//! process from the trials.

use anyhow::{Context, Result, bail};
use gmm_em::{CovarianceType, Dataset, GmmParams, Init, RegCovar};
use gmr::{Conditioner, FactorPrior, InputProcess, ProcessParams, RemainderKind, TrialRow, Trials};
use hilcps::files::{read_mixture, read_text, write_atomic};
use hilcps_dynamics::CsvTable;
use serde_json::{Value, json};
use std::path::PathBuf;

/// Fit a Gaussian mixture to columns of a CSV file by EM, and, when the
/// file has a `trial` column, the human's input process.
///
/// By default the data are standardised internally, reg_covar is relative to each
/// column's variance, and the best of 8 K k-means starts is kept (--init auto). With a
/// `trial` column the model also gets the input process that scores best on held-out
/// trials (the paper's independent model among the candidates).
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps fit --data pilot_train.csv --columns t,alpha,thrust --components 3 --output model.json

The output is the mixture JSON (weights, means, covariances; always full matrices,
whatever --covariance-type) plus \"covariance_type\", \"log_likelihood\" (mean per
sample), \"n_iter\", \"converged\", \"bic\", \"aic\",
  \"columns\", \"data_range\": {\"min\": [..], \"max\": [..]}, \"warnings\" and
  \"input_process\": {\"kind\": \"latent\" | \"independent\", .., \"selection\": {..}}.

With --components A..B or auto (1..8) every count in the range is fitted and the
smallest BIC wins; \"component_selection\": {\"chosen\": K, \"candidates\": [{\"components\",
\"bic\", \"aic\", \"log_likelihood\"}, ..]} records the table. Counts the data cannot
support (more components than distinct rows) end the range.

The input process: with a `trial` column, the column named t (else the first of
--columns) is time and the others are inputs; candidate processes (the paper's
independent draws, trial-level factors with white, AR(1) or increments remainders;
--process-factors, --process-priors and --process-remainders narrow them, and the
best is tried with two trial scale classes, --process-scales, and with the online
filter conditioned on fewer rows, --condition-rows, each kept only by a gain of more
than one standard error) are scored over 5 folds of trials by the held-out log score
of the inputs' integrals, of predictions from each trial's start and of predictions
issued mid-trial; every score is reported in \"selection\", and the best is refitted
on all trials. Without
a `trial` column the model is the paper's independent one, with a warning.")]
pub struct Args {
    /// CSV file with a header row.
    #[arg(long)]
    data: PathBuf,
    /// Comma-separated names of the columns to fit, in order.
    #[arg(long, value_delimiter = ',', required = true)]
    columns: Vec<String>,
    /// Number of mixture components: a number, a range `A..B` (inclusive) or `auto`
    /// (`1..8`), the range chosen by the smallest BIC (the table goes in the report).
    #[arg(long)]
    components: String,
    /// Covariance type: full, diag, spherical (one variance per component) or tied (one
    /// matrix shared by all components).
    #[arg(long, default_value = "full")]
    covariance_type: String,
    /// Initialisation: auto (k-means starts in the standardised and in the data's own
    /// coordinates, screened by short EM runs), kmeans++, kmeans, random, or
    /// params:FILE (a mixture file, a warm start).
    #[arg(long, default_value = "auto")]
    init: String,
    /// Number of initialisations (the best final log-likelihood is kept); default 8 per
    /// component.
    #[arg(long)]
    n_init: Option<usize>,
    /// Seed of the initialisations' random generator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Convergence tolerance on the change of the mean log-likelihood per sample.
    #[arg(long, default_value_t = gmm_em::DEFAULT_TOL)]
    tol: f64,
    /// Maximum EM iterations per initialisation.
    #[arg(long, default_value_t = gmm_em::DEFAULT_MAX_ITER)]
    max_iter: usize,
    /// Covariance regularisation, relative to each column's variance.
    #[arg(long, default_value_t = 1e-6)]
    reg_covar: f64,
    /// The input process: auto (chosen by held-out score from the trials; the
    /// independent model without a trial column) or independent (the paper's).
    #[arg(long, default_value = "auto")]
    input_model: String,
    /// The column naming each row's trial.
    #[arg(long, default_value = "trial")]
    trial_column: String,
    /// Candidate numbers of trial-level factors of the input process (default
    /// 0,1,2,4,6,8,12).
    #[arg(long, value_delimiter = ',')]
    process_factors: Option<Vec<usize>>,
    /// Candidate priors of the factors: gaussian, kde:H (a kernel density estimate over
    /// the training trials' factors, bandwidth H in [0, 1] relative to their spread) or
    /// clusters:K (K k-means clusters of them, each a Gaussian) (default
    /// gaussian,kde:0,kde:0.25,kde:0.5,clusters:2,clusters:4,clusters:8).
    #[arg(long, value_delimiter = ',')]
    process_priors: Option<Vec<String>>,
    /// Candidate remainders: white, ar1, increments (default all three).
    #[arg(long, value_delimiter = ',')]
    process_remainders: Option<Vec<String>>,
    /// Spreads D in (0, 1) of the trial scale's two classes (scales 1 - D and 1 + D,
    /// equally likely) tried on the best candidate, or none (default 0.4,0.7,0.9).
    #[arg(long, value_delimiter = ',')]
    process_scales: Option<Vec<String>>,
    /// Rows per trial N >= 1 the online filter keeps (the condition interval is the
    /// median trial's duration over N), tried on the best candidate with and without
    /// the scale classes, or none (default 64,16).
    #[arg(long, value_delimiter = ',')]
    condition_rows: Option<Vec<String>>,
    /// Output file (JSON).
    #[arg(long)]
    output: PathBuf,
}

/// The candidate component counts of `--components`: `K`, `A..B` (inclusive) or `auto`.
fn parse_components(s: &str) -> Result<Vec<usize>> {
    let bad = || anyhow::anyhow!("--components must be a number >= 1, a range A..B such as 1..8, or auto, not {s:?}");
    let (lo, hi) = match s.trim() {
        "auto" => (1, AUTO_MAX_COMPONENTS),
        t => match t.split_once("..") {
            Some((a, b)) => (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?),
            None => {
                let k: usize = t.parse().map_err(|_| bad())?;
                (k, k)
            }
        },
    };
    if lo == 0 || hi < lo {
        return Err(bad());
    }
    Ok((lo..=hi).collect())
}

/// The process fit's candidates: the defaults, narrowed by `--process-*`.
fn process_params(a: &Args) -> Result<ProcessParams> {
    let mut p = ProcessParams::default();
    if let Some(f) = &a.process_factors {
        p.factors = f.clone();
    }
    if let Some(priors) = &a.process_priors {
        p.priors = priors
            .iter()
            .map(|s| {
                let t = s.trim();
                let kernel = t.strip_prefix("kde:").and_then(|h| h.parse().ok()).map(FactorPrior::Kernel);
                let clusters = t.strip_prefix("clusters:").and_then(|k| k.parse().ok()).map(FactorPrior::Clusters);
                match t {
                    "gaussian" => Some(FactorPrior::Gaussian),
                    _ => kernel.or(clusters),
                }
                .ok_or_else(|| anyhow::anyhow!("--process-priors: {t:?} is not gaussian, kde:H or clusters:K"))
            })
            .collect::<Result<_>>()?;
    }
    if let Some(kinds) = &a.process_remainders {
        p.remainders = kinds
            .iter()
            .map(|s| match s.trim() {
                "white" => Ok(RemainderKind::White),
                "ar1" => Ok(RemainderKind::Ar1),
                "increments" => Ok(RemainderKind::Increments),
                t => bail!("--process-remainders: {t:?} is not white, ar1 or increments"),
            })
            .collect::<Result<_>>()?;
    }
    if let Some(spreads) = &a.process_scales {
        p.scale_spreads = match &spreads[..] {
            [one] if one.trim() == "none" => Vec::new(),
            _ => spreads
                .iter()
                .map(|s| {
                    let t = s.trim();
                    t.parse()
                        .ok()
                        .filter(|d: &f64| *d > 0.0 && *d < 1.0)
                        .ok_or_else(|| anyhow::anyhow!("--process-scales: {t:?} is not a number in (0, 1) (or none)"))
                })
                .collect::<Result<_>>()?,
        };
    }
    if let Some(rows) = &a.condition_rows {
        p.condition_rows = match &rows[..] {
            [one] if one.trim() == "none" => Vec::new(),
            _ => {
                rows.iter()
                    .map(|s| {
                        let t = s.trim();
                        t.parse().ok().filter(|n: &usize| *n >= 1).ok_or_else(|| {
                            anyhow::anyhow!("--condition-rows: {t:?} is not a whole number >= 1 (or none)")
                        })
                    })
                    .collect::<Result<_>>()?
            }
        };
    }
    Ok(p)
}

/// The largest count `--components auto` tries.
const AUTO_MAX_COMPONENTS: usize = 8;

/// The EM error, with a constant column named by its name in the CSV file.
fn em_error(e: gmm_em::EmError, names: &[&str]) -> anyhow::Error {
    match e {
        gmm_em::EmError::ConstantColumn { column, value } => anyhow::anyhow!(
            "EM fit failed: column {} is constant (every value is {value}): a full covariance of it would be \
             singular; drop it from --columns, or use --covariance-type diag or spherical (reg_covar then stands \
             in for its variance)",
            names[column]
        ),
        e => anyhow::Error::new(e).context("EM fit failed"),
    }
}

/// Fits every candidate count and keeps the smallest BIC; a count the data cannot
/// support (more components than distinct rows) ends the range, unless it is the first.
fn fit_components(
    params: &GmmParams,
    data: &Dataset,
    candidates: &[usize],
    names: &[&str],
) -> Result<(gmm_em::FittedGmm, Option<Value>)> {
    if let [k] = candidates {
        return Ok((params.clone().n_components(*k).fit(data).map_err(|e| em_error(e, names))?, None));
    }
    let distinct = data.distinct_rows(candidates[candidates.len() - 1]);
    let usable: Vec<usize> = candidates.iter().copied().take_while(|&k| k <= distinct).collect();
    if usable.is_empty() {
        bail!(
            "--components {}..{}: {} distinct rows are fewer than the smallest model's {} components",
            candidates[0],
            candidates[candidates.len() - 1],
            distinct,
            candidates[0]
        );
    }
    let selection = gmm_em::select_by_bic(params, data, usable).map_err(|e| em_error(e, names))?;
    let table: Vec<Value> = selection
        .fits
        .iter()
        .map(|f| {
            let r = f.report();
            json!({"components": f.mixture().len(), "bic": r.bic, "aic": r.aic, "log_likelihood": r.log_likelihood})
        })
        .collect();
    let best = selection.best_fit().clone();
    eprintln!("components: {} by BIC (of {})", best.mixture().len(), table.len());
    Ok((best, Some(json!({"chosen": selection.best_fit().mixture().len(), "candidates": table}))))
}

fn parse_init(s: &str) -> Result<Init> {
    Ok(match s {
        "auto" => Init::Auto,
        "kmeans++" | "k-means++" => Init::KMeansPlusPlus,
        "kmeans" | "k-means" => Init::KMeans,
        "random" | "random_from_data" => Init::RandomFromData,
        _ => match s.strip_prefix("params:") {
            Some(file) => Init::Params(read_mixture(file.as_ref())?),
            None => bail!("--init must be auto, kmeans++, kmeans, random or params:FILE, not {s:?}"),
        },
    })
}

pub fn run(a: Args) -> Result<()> {
    let auto = match a.input_model.as_str() {
        "auto" => true,
        "independent" => false,
        other => bail!("--input-model must be auto or independent, not {other:?}"),
    };
    let text = read_text(&a.data)?;
    let in_file = |e: hilcps_dynamics::DynamicsError| anyhow::anyhow!("{}: {e}", a.data.display());
    let table = CsvTable::parse(&text).map_err(in_file)?;
    let names: Vec<&str> = a.columns.iter().map(String::as_str).collect();
    let indices = names.iter().map(|n| table.column(n)).collect::<Result<Vec<_>, _>>().map_err(in_file)?;
    let columns = indices.iter().map(|&c| table.numbers(c)).collect::<Result<Vec<_>, _>>().map_err(in_file)?;
    let data = Dataset::from_columns(&columns).with_context(|| format!("in {}", a.data.display()))?;
    let candidates = parse_components(&a.components)?;
    let covariance_type = CovarianceType::from_name(&a.covariance_type).with_context(|| {
        format!("--covariance-type must be full, diag, spherical or tied, not {:?}", a.covariance_type)
    })?;
    let mut params = GmmParams::new(candidates[0])
        .covariance_type(covariance_type)
        .init(parse_init(&a.init)?)
        .seed(a.seed)
        .tol(a.tol)
        .max_iter(a.max_iter)
        .reg_covar(RegCovar::Relative(a.reg_covar));
    if let Some(n) = a.n_init {
        params = params.n_init(n);
    }
    let (fit, component_selection) = fit_components(&params, &data, &candidates, &names)?;
    let r = fit.report();
    let mut warnings = r.warnings.clone();
    let trial_col = table.column(&a.trial_column).ok();
    let process = match (auto, trial_col) {
        (false, _) => (InputProcess::Independent, None),
        (true, None) => {
            warnings.push(format!(
                "no `{}` column: the input process is the paper's independent model (each step's input drawn on \
                 its own); a log with a trial column gets a process fitted from the trials",
                a.trial_column
            ));
            (InputProcess::Independent, None)
        }
        (true, Some(tc)) => {
            let (process, report) = fit_process(&a, &table, tc, &names, &columns, fit.mixture())?;
            (process, Some(report))
        }
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let mut out = fit.mixture().to_json_value();
    let obj = out.as_object_mut().context("mixture JSON is an object")?;
    obj.insert("covariance_type".into(), json!(fit.covariance_type().name()));
    obj.insert("log_likelihood".into(), json!(r.log_likelihood));
    obj.insert("n_iter".into(), json!(r.n_iter));
    obj.insert("converged".into(), json!(r.converged));
    obj.insert("bic".into(), json!(r.bic));
    obj.insert("aic".into(), json!(r.aic));
    obj.insert("columns".into(), json!(names));
    obj.insert("data_range".into(), json!({"min": data.min(), "max": data.max()}));
    obj.insert("n_samples".into(), json!(data.n_samples()));
    obj.insert("warnings".into(), Value::from(warnings));
    obj.insert("input_process".into(), hilcps::model::process_json(&process.0, process.1.as_ref()));
    if let Some(sel) = component_selection {
        obj.insert("component_selection".into(), sel);
    }
    let mut text = serde_json::to_string_pretty(&out)?;
    text.push('\n');
    write_atomic(&a.output, text.as_bytes())
}

/// The process from the trials: the time column is the one named `t` (else the first
/// fitted column), the inputs the other fitted columns in order.
fn fit_process(
    a: &Args,
    table: &CsvTable<'_>,
    trial_col: usize,
    names: &[&str],
    columns: &[Vec<f64>],
    joint: &gmm_core::Mixture,
) -> Result<(InputProcess, gmr::ProcessReport)> {
    let time = names.iter().position(|n| *n == "t").unwrap_or(0);
    let inputs: Vec<usize> = (0..names.len()).filter(|&c| c != time).collect();
    if inputs.is_empty() {
        bail!("the input process needs at least one input column besides time ({})", names[time]);
    }
    let gmr = Conditioner::new(joint, &[time]).context("conditioning the fitted model on time")?;
    let labels = table.text(trial_col);
    let lines: Vec<usize> = table.lines().collect();
    let u: Vec<f64> = (0..table.len()).flat_map(|r| inputs.iter().map(move |&c| columns[c][r])).collect();
    let m = inputs.len();
    let rows = (0..table.len()).map(|r| TrialRow {
        trial: labels[r],
        line: lines[r],
        t: columns[time][r],
        u: &u[r * m..(r + 1) * m],
    });
    let in_file = |e: gmr::GmrError| anyhow::anyhow!("{}: {e}", a.data.display());
    let trials = Trials::new(m, rows).map_err(in_file)?;
    let fitted = process_params(a)?.check()?.fit(&gmr, &trials).map_err(in_file)?;
    let rep = &fitted.report;
    let (best, independent) = (&rep.candidates[rep.chosen], &rep.candidates[0]);
    eprintln!(
        "input process: {} (held-out log score of the inputs' integrals {:.4} nats each from the start and {:.4} \
         mid-trial, the independent model's {:.4} and {:.4}; {} trials, {} folds)",
        best.name,
        best.cv_integral_score,
        best.cv_lookahead_score,
        independent.cv_integral_score,
        independent.cv_lookahead_score,
        rep.trials,
        rep.folds
    );
    Ok((fitted.process, fitted.report))
}
