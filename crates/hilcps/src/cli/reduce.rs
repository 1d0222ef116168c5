//! `hilcps reduce`: Runnalls reduction of a mixture file.

use anyhow::{Result, bail};
use hilcps::files::{read_mixture, write_mixture};
use std::path::PathBuf;

/// Reduce a Gaussian mixture to at most K components (Runnalls' greedy KL-bound merge).
///
/// Moments (weight, mean, covariance) are preserved exactly.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps reduce --input mixture.json --max-components 16 --output reduced.json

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
    /// Stop early once the cheapest merge costs more than this (KL upper bound, nats).
    #[arg(long, allow_negative_numbers = true)]
    threshold: Option<f64>,
    /// Output file (JSON, or .postcard); standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    if a.max_components == 0 {
        bail!("--max-components must be at least 1");
    }
    let mix = read_mixture(&a.input)?;
    let mut options = gmm_core::ReduceOptions::new(a.max_components);
    if let Some(t) = a.threshold {
        options = options.with_threshold(t);
    }
    let reduced = mix.reduce_with(&options)?.into_mixture();
    match a.output {
        Some(p) => write_mixture(&p, &reduced),
        None => {
            println!("{}", reduced.to_json_string());
            Ok(())
        }
    }
}
