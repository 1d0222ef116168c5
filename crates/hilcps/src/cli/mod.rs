//! Argument parsing and dispatch.

mod condition;
mod prob;
mod reduce;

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
    Reduce(reduce::Args),
    Condition(condition::Args),
    Prob(prob::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Reduce(a) => reduce::run(a),
        Command::Condition(a) => condition::run(a),
        Command::Prob(a) => prob::run(a),
    }
}
