//! `hilcps reduce`: reduction of a mixture file (Runnalls' by default, or another method).

use anyhow::{Result, bail};
use gmm_core::{GmPhdOptions, Method, Mixture, ReduceOptions, gm_phd_reduce};
use hilcps::files::{read_mixture, write_mixture};
use std::path::PathBuf;

/// Reduce a Gaussian mixture to at most K components (Runnalls' greedy KL-bound merge,
/// or the method named by --method).
///
/// Every method but cowa and gmphd merges components moment-preservingly, so the
/// weight, mean and covariance are preserved exactly.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps reduce --input mixture.json --max-components 16 --output reduced.json
  hilcps reduce --input mixture.json --max-components 16 --method gmphd --merge-threshold 4

Methods (docs/reducers.md compares them):
  runnalls     greedy on Runnalls' KL-divergence bound (the default)
  west         the lightest component merged with its nearest (West 1993)
  salmond      greedy on the weighted mean distance in the total covariance (Salmond 1990)
  williams     greedy on the ISE of the pair and its merge (Williams and Maybeck 2003)
  min-ise      greedy on the exact ISE increase against the input
  cowa         min-ise's merges with ISE-optimal weights after each (Chen, Chang and Smith 2010)
  gmrc         runnalls, then k-means under the KL divergence (Schieferdecker and Huber 2009)
  brute-force  the best partition by ISE (at most 12 components)
  gmphd        Vo and Ma's GM-PHD pruning and merging, then the cap; the file's weights are
               rescaled to sum to 1 after pruning

Mixture JSON (scikit-learn names; weights_/means_/covariances_ also accepted):
  {\"weights\": [0.5, 0.5], \"means\": [[0, 0], [1, 1]],
   \"covariances\": [[[1, 0], [0, 1]], [[2, 0.5], [0.5, 1]]]}
A file ending in .postcard is read and written as postcard bytes.")]
pub struct Args {
    /// Mixture file (JSON, or .postcard).
    #[arg(long)]
    input: PathBuf,
    /// Keep at most this many components.
    #[arg(long)]
    max_components: usize,
    /// The reduction method (see below).
    #[arg(long, default_value = "runnalls", value_parser = parse_method)]
    method: Method,
    /// Stop early once the cheapest merge costs more than this, in the method's cost
    /// (Runnalls: KL upper bound, nats); greedy methods only.
    #[arg(long, allow_negative_numbers = true)]
    threshold: Option<f64>,
    /// gmphd: prune components of weight at most this (default 1e-5).
    #[arg(long, allow_negative_numbers = true)]
    prune_threshold: Option<f64>,
    /// gmphd: merge within this squared Mahalanobis distance (default 4).
    #[arg(long, allow_negative_numbers = true)]
    merge_threshold: Option<f64>,
    /// Output file (JSON, or .postcard); standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse::<Method>().map_err(|e| e.to_string().trim_start_matches("invalid argument: ").to_string())
}

pub fn run(a: Args) -> Result<()> {
    if a.max_components == 0 {
        bail!("--max-components must be at least 1");
    }
    if a.method != Method::GmPhd && (a.prune_threshold.is_some() || a.merge_threshold.is_some()) {
        bail!("--prune-threshold and --merge-threshold are the gmphd method's (--method gmphd)");
    }
    if a.method == Method::GmPhd && a.threshold.is_some() {
        bail!("--threshold: the gmphd method takes --prune-threshold and --merge-threshold instead");
    }
    let mix = read_mixture(&a.input)?;
    let reduced = if a.method == Method::GmPhd { gm_phd(&a, &mix)? } else { by_method(&a, &mix)? };
    match a.output {
        Some(p) => write_mixture(&p, &reduced),
        None => {
            println!("{}", reduced.to_json_string());
            Ok(())
        }
    }
}

fn by_method(a: &Args, mix: &Mixture) -> Result<Mixture> {
    let mut options = ReduceOptions::new(a.max_components);
    if let Some(t) = a.threshold {
        options = options.with_threshold(t);
    }
    Ok(mix.reduce_by(a.method, &options)?)
}

fn gm_phd(a: &Args, mix: &Mixture) -> Result<Mixture> {
    let mut options = GmPhdOptions::new(a.max_components);
    if let Some(t) = a.prune_threshold {
        options.truncation = t;
    }
    if let Some(u) = a.merge_threshold {
        options.merge_threshold = u;
    }
    let r = gm_phd_reduce(mix.weights(), mix.components(), &options).map_err(|e| {
        anyhow::anyhow!(
            "{}",
            e.to_string().replace("truncation", "--prune-threshold").replace("merge_threshold", "--merge-threshold")
        )
    })?;
    if r.weights.is_empty() {
        bail!("--prune-threshold {}: every weight is at most it, nothing is left", options.truncation);
    }
    Ok(Mixture::normalised(r.weights, r.components)?)
}
