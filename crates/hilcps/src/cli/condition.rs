//! `hilcps condition`: Gaussian mixture regression from a model file.

use anyhow::{Context, Result, bail};
use gmr::Conditioner;
use hilcps::files::{emit, read_mixture, read_points_csv};
use serde_json::json;
use std::path::PathBuf;

/// Condition a joint mixture on some of its dimensions (Gaussian mixture regression).
///
/// Prints, for each conditioning value, the conditional mixture over the other
/// dimensions and its moment-matched mean and covariance.
#[derive(clap::Args)]
#[command(after_help = "\
Examples:
  hilcps condition --model model.json --given 0 --at 0.0,0.04,0.08
  hilcps condition --model model.json --given 0,1 --at-file points.csv --output cond.json

Output: a JSON array, one object per value:
  [{\"at\": [0.04], \"weights\": [..], \"means\": [[..]], \"covariances\": [[[..]]],
    \"mean\": [..], \"covariance\": [[..]]}, ...]
Far outside the training data the weights stay finite, and each component's mean
extrapolates linearly; --clamp holds the value inside the model's \"data_range\".")]
pub struct Args {
    /// Joint model (mixture JSON, or .postcard).
    #[arg(long)]
    model: PathBuf,
    /// Dimensions to condition on (comma-separated indices).
    #[arg(long, value_delimiter = ',', required = true)]
    given: Vec<usize>,
    /// Conditioning values, one per point (only with a single --given dimension).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "at_file")]
    at: Vec<f64>,
    /// CSV of conditioning points, one row a point (one column per --given dimension;
    /// an optional header row).
    #[arg(long)]
    at_file: Option<PathBuf>,
    /// Clamp values to the model file's "data_range" before conditioning.
    #[arg(long)]
    clamp: bool,
    /// Output file; standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let model = read_mixture(&a.model)?;
    let mut gmr =
        Conditioner::new(&model, &a.given).with_context(|| format!("cannot condition {}", a.model.display()))?;
    if a.clamp {
        let (min, max) = read_data_range(&a.model)?;
        gmr = gmr.with_clamp(&min, &max).with_context(|| format!("bad data_range in {}", a.model.display()))?;
    }
    let p = a.given.len();
    let points: Vec<f64> = match (&a.at_file, a.at.is_empty()) {
        (Some(path), _) => read_points_csv(path, p)?,
        (None, false) if p == 1 => a.at.clone(),
        (None, false) => bail!("--at takes one value per point: with {p} --given dimensions use --at-file"),
        (None, true) => bail!("give the conditioning values with --at or --at-file"),
    };
    if let Some(i) = points.iter().position(|v| !v.is_finite()) {
        bail!("conditioning value {} is not finite", points[i]);
    }
    let q = gmr.output().len();
    let mut out = Vec::with_capacity(points.len() / p);
    for x in points.chunks_exact(p) {
        let c = gmr.condition_flat(x)?;
        let (mean, cov) = gmr.moments(&c);
        let covs: Vec<Vec<Vec<f64>>> =
            gmr.covariances().map(|s| s.chunks_exact(q).map(<[f64]>::to_vec).collect()).collect();
        out.push(json!({
            "at": x,
            "weights": c.weights,
            "means": c.means.chunks_exact(q).collect::<Vec<_>>(),
            "covariances": covs,
            "mean": mean,
            "covariance": cov.chunks_exact(q).collect::<Vec<_>>(),
        }));
    }
    let text = serde_json::to_string_pretty(&out)? + "\n";
    emit(a.output.as_deref(), &text)
}

/// The `"data_range": {"min": [..], "max": [..]}` of a fitted model file.
fn read_data_range(path: &std::path::Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let range = &v["data_range"];
    let list = |key: &str| -> Result<Vec<f64>> {
        range[key]
            .as_array()
            .with_context(|| {
                format!("{}: --clamp needs \"data_range\".\"{key}\" (written by hilcps fit)", path.display())
            })?
            .iter()
            .map(|x| x.as_f64().with_context(|| format!("{}: data_range.{key} holds a non-number", path.display())))
            .collect()
    };
    Ok((list("min")?, list("max")?))
}
