//! The `robel` command line: one subcommand per file.

use clap::{Parser, Subcommand};

pub mod automaton;
pub mod mdp;

#[derive(Debug, Parser)]
#[command(name = "robel", version, about = "Robel: synthesize robot modalities and learn which to use when")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Solve the control automaton's MDP from a file.
    Mdp(mdp::MdpArgs),
    /// Merge, export or generate control automata.
    Automaton(automaton::AutomatonArgs),
}

/// Runs the CLI; returns the process exit code.
pub fn run(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Mdp(a) => mdp::run(a),
        Command::Automaton(a) => automaton::run(a),
    }
}
