//! Argument parsing and dispatch.

mod fit;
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
    Fit(fit::Args),
    Reduce(reduce::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Fit(a) => fit::run(a),
        Command::Reduce(a) => reduce::run(a),
    }
}
