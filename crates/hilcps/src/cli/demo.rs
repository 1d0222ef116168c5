//! `hilcps demo`: the paper's experiment in one command.

use anyhow::Result;
use hilcps::demo::{DemoConfig, check_out_dir, run as run_demo, table};
use std::path::PathBuf;

/// Run the paper's experiment on the embedded fixtures: fit the human model (M = 3),
/// GMR, predict 4 s, collision probability, model-consistent and uniform-input
/// Monte-Carlo, the figures and a report.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps demo                 # writes ./hilcps-out/
  hilcps demo --out results/

Writes model.json, fig3_gmr_bands.png, fig4_density.png, fig5_hdr_vs_hull.png and
report.md, and prints collision probabilities, the 99 % HDR area against the convex
hull of 5000 uniform-input samples at 1.5, 3 and 4 s, and each stage's time.
Sample counts: 20000 model-consistent and 5000 uniform-input Monte-Carlo samples,
100000 draws per HDR threshold, a 512 x 512 grid for HDR areas.")]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "hilcps-out")]
    out: PathBuf,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(a: Args) -> Result<()> {
    check_out_dir(&a.out)?;
    let cfg = DemoConfig { out: a.out, seed: a.seed, ..DemoConfig::default() };
    let spinner = crate::cli::progress::spinner();
    let summary = run_demo(&cfg, &|stage| spinner.set_message(stage.to_string()))?;
    spinner.finish_and_clear();
    println!("hilcps demo: human model M = 3 (mean log-likelihood {:.4} nats/sample)\n", summary.log_likelihood);
    print!("{}", table(&summary));
    println!("\nwrote {}:", cfg.out.display());
    for f in &summary.files {
        println!("  {}", f.display());
    }
    Ok(())
}
