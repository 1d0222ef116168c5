//! `hilcps simulate`: Monte-Carlo runs of the scenario.

use crate::cli::predict::override_scenario;
use anyhow::{Context, Result, bail};
use hilcps::files::{read_model, read_scenario, write_atomic};
use reach_predict::{InputLaw, MonteCarloParams, simulate};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Monte-Carlo simulation: inputs drawn from the human model (model-consistent) or
/// uniform in their bounds (the paper's conservative baseline).
#[derive(clap::Args)]
#[command(after_help = "\
Examples:
  hilcps simulate --model fixtures/model_m3.json --samples 100000 --times 1.5,3,4 --output mc.csv
  hilcps simulate --uniform-inputs --samples 5000 --output uniform.csv

Output CSV: sample,k,t,<state names>, one row a sample and reported time (default:
the final step). Sample s uses its own random stream: the same seed gives the same
file whatever the number of threads.")]
pub struct Args {
    /// Human model (needed unless --uniform-inputs).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Scenario file (JSON); the default scenario without it.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Number of samples.
    #[arg(long)]
    samples: usize,
    /// Draw inputs uniformly within the scenario's input bounds.
    #[arg(long)]
    uniform_inputs: bool,
    /// Clip model-drawn inputs to the scenario's input bounds.
    #[arg(long)]
    clip: bool,
    /// Seed of the sample streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Report times, s (comma-separated; each mapped to step round(t / dt)).
    #[arg(long, value_delimiter = ',')]
    times: Vec<f64>,
    /// Horizon, s (overrides the scenario).
    #[arg(long)]
    horizon: Option<f64>,
    /// Output CSV file.
    #[arg(long)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let scn = override_scenario(read_scenario(a.scenario.as_deref())?, a.horizon, None)?;
    let sys = scn.linear_system()?;
    let grid = scn.time_grid();
    let bounds = || scn.input_bounds.clone().context("the scenario has no input_bounds");
    let law = if a.uniform_inputs {
        InputLaw::Uniform(bounds()?)
    } else {
        let path = a.model.as_ref().context("--model is needed unless --uniform-inputs is given")?;
        let model = read_model(path)?;
        InputLaw::Model(model.human(sys.input_dim()).with_context(|| format!("cannot use {}", path.display()))?)
    };
    let mut record: Vec<usize> = Vec::new();
    for t in &a.times {
        if !(t - scn.start_time >= 0.0) || !t.is_finite() {
            bail!("report time {t} is before the start time {}", scn.start_time);
        }
        let k = scn.step_of(t - scn.start_time);
        if k > grid.steps {
            bail!("report time {t} is beyond the horizon ({} s)", scn.horizon);
        }
        if !record.contains(&k) {
            record.push(k);
        }
    }
    if record.is_empty() {
        record.push(grid.steps);
    }
    let clip = if a.clip { Some(bounds()?) } else { None };
    let mc = MonteCarloParams { grid, samples: a.samples, seed: a.seed, record, clip }.check()?;
    let bar = crate::cli::progress::bar(a.samples as u64, "simulating");
    let samples = simulate(&sys, &scn.initial, &law, &mc, &|n| bar.inc(n as u64))?;
    bar.finish_and_clear();
    let mut out = String::from("sample,k,t");
    for name in scn.state_names() {
        write!(out, ",{name}")?;
    }
    out.push('\n');
    let n = samples.n;
    for s in 0..samples.len() {
        for (r, &k) in samples.record.iter().enumerate() {
            write!(out, "{s},{k},{}", samples.times[r])?;
            for v in &samples.states[r][s * n..(s + 1) * n] {
                write!(out, ",{v}")?;
            }
            out.push('\n');
        }
    }
    write_atomic(&a.output, out.as_bytes())
}
