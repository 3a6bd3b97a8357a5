//! The `robel` command line: one subcommand per file.

use clap::{Parser, Subcommand};

pub mod client;

#[derive(Debug, Parser)]
#[command(name = "robel", version, about = "Robel: synthesize robot modalities and learn which to use when")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    #[command(flatten)]
    Daemon(client::DaemonCommand),
}

/// Runs the CLI; returns the process exit code.
pub fn run(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Daemon(c) => client::run(c),
    }
}
