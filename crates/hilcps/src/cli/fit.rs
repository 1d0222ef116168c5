//! `hilcps fit`: EM fit of a Gaussian mixture to columns of a CSV file.

use anyhow::{Context, Result, bail};
use gmm_em::{Dataset, GmmParams, Init, RegCovar};
use hilcps::files::{read_csv_columns, read_mixture, write_atomic};
use serde_json::{Value, json};
use std::path::PathBuf;

/// Fit a full-covariance Gaussian mixture to columns of a CSV file by EM.
///
/// By default the data are standardised internally, reg_covar is relative to each
/// column's variance, and the best of 8 k-means++ initialisations is kept.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps fit --data pilot_train.csv --columns t,alpha,thrust --components 3 --output model.json

The output is the mixture JSON (weights, means, covariances) plus
  \"log_likelihood\" (mean per sample), \"n_iter\", \"converged\", \"bic\", \"aic\",
  \"columns\", \"data_range\": {\"min\": [..], \"max\": [..]} and \"warnings\".")]
pub struct Args {
    /// CSV file with a header row.
    #[arg(long)]
    data: PathBuf,
    /// Comma-separated names of the columns to fit, in order.
    #[arg(long, value_delimiter = ',', required = true)]
    columns: Vec<String>,
    /// Number of mixture components.
    #[arg(long)]
    components: usize,
    /// Initialisation: kmeans++, kmeans, random, or params:FILE (a mixture file, a warm start).
    #[arg(long, default_value = "kmeans++")]
    init: String,
    /// Number of initialisations (the best final log-likelihood is kept).
    #[arg(long, default_value_t = gmm_em::DEFAULT_N_INIT)]
    n_init: usize,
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
    /// Output file (JSON).
    #[arg(long)]
    output: PathBuf,
}

fn parse_init(s: &str) -> Result<Init> {
    Ok(match s {
        "kmeans++" | "k-means++" => Init::KMeansPlusPlus,
        "kmeans" | "k-means" => Init::KMeans,
        "random" | "random_from_data" => Init::RandomFromData,
        _ => match s.strip_prefix("params:") {
            Some(file) => Init::Params(read_mixture(file.as_ref())?),
            None => bail!("--init must be kmeans++, kmeans, random or params:FILE, not {s:?}"),
        },
    })
}

pub fn run(a: Args) -> Result<()> {
    let names: Vec<&str> = a.columns.iter().map(String::as_str).collect();
    let csv = read_csv_columns(&a.data, &names)?;
    let data = Dataset::from_columns(&csv.columns).with_context(|| format!("in {}", a.data.display()))?;
    let params = GmmParams::new(a.components)
        .init(parse_init(&a.init)?)
        .n_init(a.n_init)
        .seed(a.seed)
        .tol(a.tol)
        .max_iter(a.max_iter)
        .reg_covar(RegCovar::Relative(a.reg_covar));
    let fit = params.fit(&data).context("EM fit failed")?;
    let r = fit.report();
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    let mut out = fit.mixture().to_json_value();
    let obj = out.as_object_mut().context("mixture JSON is an object")?;
    obj.insert("log_likelihood".into(), json!(r.log_likelihood));
    obj.insert("n_iter".into(), json!(r.n_iter));
    obj.insert("converged".into(), json!(r.converged));
    obj.insert("bic".into(), json!(r.bic));
    obj.insert("aic".into(), json!(r.aic));
    obj.insert("columns".into(), json!(csv.names));
    obj.insert("data_range".into(), json!({"min": data.min(), "max": data.max()}));
    obj.insert("n_samples".into(), json!(data.n_samples()));
    obj.insert("warnings".into(), Value::from(r.warnings.clone()));
    let mut text = serde_json::to_string_pretty(&out)?;
    text.push('\n');
    write_atomic(&a.output, text.as_bytes())
}
