//! What an installed robel needs beside its binaries: `robel init DIR`
//! writes an editable copy of the shipped files (worlds, manifests,
//! modalities, the synthesis domain, robeld.toml), `robel completions
//! SHELL` prints a shell's completions, `robel man DIR` writes the manual
//! pages of robel, its subcommands and robeld.

use std::path::{Path, PathBuf};

use clap::{Args, CommandFactory};

use crate::error::{Error, Result};

#[derive(Debug, Args)]
pub struct InitArgs {
    /// Where to write the files (`~/.config/robel` makes them the user's defaults).
    pub dir: PathBuf,
    /// Overwrite files that exist already.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// bash, zsh, fish, elvish or powershell.
    pub shell: clap_complete::Shell,
    /// Completions for robeld instead of robel.
    #[arg(long)]
    pub robeld: bool,
}

#[derive(Debug, Args)]
pub struct ManArgs {
    /// The folder the pages go to (robel.1, robel-<subcommand>.1, ..., robeld.1).
    pub dir: PathBuf,
}

pub fn init(args: InitArgs) -> Result<i32> {
    let written = crate::shipped::write_tree(&args.dir, args.force)?;
    println!("{}: {} files (config/robeld.toml, worlds, sm_functions, modalities)", args.dir.display(), written.len());
    Ok(0)
}

pub fn completions(args: CompletionsArgs) -> Result<i32> {
    let (mut command, name) = if args.robeld {
        (crate::daemon::args::RobeldArgs::command(), "robeld")
    } else {
        (super::Cli::command(), "robel")
    };
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut command, name, &mut script);
    // a closed pipe (`| head`) is not an error of ours
    match std::io::Write::write_all(&mut std::io::stdout(), &script) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(Error::invalid(format!("stdout: {e}"))),
        _ => Ok(0),
    }
}

pub fn man(args: ManArgs) -> Result<i32> {
    std::fs::create_dir_all(&args.dir).map_err(|e| Error::file(&args.dir, format!("cannot create: {e}")))?;
    let mut written = 0;
    for command in [super::Cli::command(), crate::daemon::args::RobeldArgs::command()] {
        written += write_pages(&args.dir, command)?;
    }
    println!("{}: {written} manual pages", args.dir.display());
    Ok(0)
}

/// The page of `command` and, recursively, of each subcommand (`robel-sim.1`, `robel-sim-serve.1`).
fn write_pages(dir: &Path, command: clap::Command) -> Result<usize> {
    let command = command.disable_help_subcommand(true);
    let name = command.get_display_name().unwrap_or(command.get_name()).to_string();
    let path = dir.join(format!("{name}.1"));
    let mut page = Vec::new();
    clap_mangen::Man::new(command.clone()).render(&mut page).map_err(|e| Error::file(&path, e.to_string()))?;
    std::fs::write(&path, page).map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
    let mut written = 1;
    for sub in command.get_subcommands() {
        let sub = sub
            .clone()
            .display_name(format!("{name}-{}", sub.get_name()))
            .bin_name(format!("{name} {}", sub.get_name()));
        written += write_pages(dir, sub)?;
    }
    Ok(written)
}
