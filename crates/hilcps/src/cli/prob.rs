//! `hilcps prob`: the mass of a mixture inside an axis-aligned box.

use anyhow::{Context, Result};
use gmm_core::BoxRegion;
use hilcps::files::read_mixture;
use serde_json::json;
use std::path::PathBuf;

/// Probability that a mixture lies in a box over chosen dimensions.
///
/// Exact in 1-D and 2-D (accurate in relative terms deep in the tails); 3-D and above
/// use randomised quasi-Monte-Carlo and print an "error_estimate" too.
#[derive(clap::Args)]
#[command(after_help = "\
Examples:
  hilcps prob --input mix.json --dims 0,1 --lower=-1,-inf --upper=1,2.5
  hilcps prob --input pred.postcard --dims 0 --lower=-7 --upper=-6

Prints {\"probability\": p}, plus \"error_estimate\" (three standard errors) when
approximate. Bounds accept inf and -inf; use --lower=-1 (with '=') for negative values.")]
pub struct Args {
    /// Mixture file (JSON, or .postcard).
    #[arg(long)]
    input: PathBuf,
    /// Dimensions of the box (comma-separated indices).
    #[arg(long, value_delimiter = ',', required = true)]
    dims: Vec<usize>,
    /// Lower bounds, one per dimension.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    lower: Vec<f64>,
    /// Upper bounds, one per dimension.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    upper: Vec<f64>,
}

pub fn run(a: Args) -> Result<()> {
    let mix = read_mixture(&a.input)?;
    let region = BoxRegion::new(a.dims, a.lower, a.upper).context("invalid box")?;
    let p =
        mix.box_probability(&region).with_context(|| format!("cannot evaluate the box on {}", a.input.display()))?;
    let out = match p.error_estimate {
        Some(e) => json!({"probability": p.probability, "error_estimate": e}),
        None => json!({"probability": p.probability}),
    };
    println!("{out}");
    Ok(())
}
