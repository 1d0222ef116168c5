//! Argument parsing and dispatch.

mod condition;
mod demo;
mod fit;
mod plot;
mod predict;
mod prob;
mod progress;
mod reduce;
mod simulate;
mod watch;

use clap::{Parser, Subcommand};

/// Gaussian-mixture state prediction for human-in-the-loop systems.
#[derive(Parser)]
#[command(name = "hilcps", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Demo(demo::Args),
    // Boxed: its many options make it the largest by far.
    Fit(Box<fit::Args>),
    Reduce(reduce::Args),
    Condition(condition::Args),
    Prob(prob::Args),
    Plot(plot::Args),
    Predict(predict::PredictArgs),
    Simulate(simulate::Args),
    Scenario(predict::ScenarioArgs),
    Watch(watch::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Demo(a) => demo::run(a),
        Command::Fit(a) => fit::run(*a),
        Command::Reduce(a) => reduce::run(a),
        Command::Condition(a) => condition::run(a),
        Command::Prob(a) => prob::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Predict(a) => predict::run_predict(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Scenario(a) => predict::run_scenario(a),
        Command::Watch(a) => watch::run(a),
    }
}

/// `mixture` reduced to `cap` by the scenario's method (Runnalls' through
/// [`gmm_core::Mixture::reduce`], the others rescaled to a probability mixture).
pub(crate) fn reduce_as(
    mixture: gmm_core::Mixture,
    method: gmm_core::Method,
    cap: usize,
) -> anyhow::Result<gmm_core::Mixture> {
    if method == gmm_core::Method::Runnalls {
        return Ok(mixture.reduce(cap)?);
    }
    let r = gmm_core::reduce_by(method, mixture.weights(), mixture.components(), &gmm_core::ReduceOptions::new(cap))?;
    Ok(gmm_core::Mixture::normalised(r.weights, r.components)?)
}
