//! The `robel` command line: one subcommand per file.

use clap::{Parser, Subcommand};

pub mod htn;
pub mod synth;

#[derive(Debug, Parser)]
#[command(name = "robel", version, about = "Robel: synthesize robot modalities and learn which to use when")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the HTN planner on SHOP domain and problem files.
    Htn(htn::HtnArgs),
    /// Synthesize every consistent modality of a task from the sm-function manifests.
    Synth(synth::SynthArgs),
}

/// Runs the CLI; returns the process exit code.
pub fn run(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Htn(a) => htn::run(a),
        Command::Synth(a) => synth::run(a),
    }
}
