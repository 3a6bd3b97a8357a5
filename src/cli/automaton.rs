//! `robel automaton`: merge automata learned by several robots, export a
//! persistent automaton, generate a synthetic one.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::control::synthetic::{plain_key, synthetic_automaton, SyntheticSpec};
use crate::control::{AutomatonFile, PersistentAutomaton, SNAPSHOT_FILE};
use crate::map::CellColour;
use crate::rng::Rng;
use crate::{Error, Result};

#[derive(Debug, Args)]
pub struct AutomatonArgs {
    #[command(subcommand)]
    pub command: AutomatonCommand,
}

#[derive(Debug, Subcommand)]
pub enum AutomatonCommand {
    /// Merges two automaton files: counts add, mean costs combine weighted by count.
    Merge {
        a: PathBuf,
        b: PathBuf,
        /// The merged file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Exports a persistent automaton (snapshot + journal directory) as an automaton file.
    Export {
        dir: PathBuf,
        /// The modalities, when the directory has no snapshot yet (comma-separated).
        #[arg(long, value_delimiter = ',')]
        modalities: Vec<String>,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Asks the running robeld for its automaton: statistics, or the full export.
    Show {
        /// The whole automaton rather than its statistics.
        #[arg(long)]
        export: bool,
        /// Write the export to this file, relative to the daemon's state directory.
        #[arg(long)]
        file: Option<String>,
        #[command(flatten)]
        opts: super::client::ClientOpts,
    },
    /// Generates a synthetic automaton from a seed (for benchmarks).
    Generate(GenerateArgs),
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    #[arg(long, default_value_t = 1000)]
    pub states: usize,
    #[arg(long, default_value_t = 5)]
    pub modalities: usize,
    /// Distinct (s, a, s') entries.
    #[arg(long, default_value_t = 10_000)]
    pub edges: usize,
    #[arg(long, default_value_t = 0.1)]
    pub failure_rate: f64,
    #[arg(long, default_value_t = 1000.0)]
    pub failure_cost: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(args: AutomatonArgs) -> Result<i32> {
    match args.command {
        AutomatonCommand::Show { export, file, opts } => {
            let mut request = serde_json::json!({"cmd": "automaton", "export": export});
            if let Some(f) = file {
                request["file"] = serde_json::json!(f);
            }
            super::client::request_and_print(&opts, request)
        }
        AutomatonCommand::Merge { a, b, output } => {
            let (fa, fb) = (AutomatonFile::read(&a)?, AutomatonFile::read(&b)?);
            let mut sigma = fa.to_automaton(&a)?;
            sigma.merge(&fb.to_automaton(&b)?)?;
            if fa.failure_cost != fb.failure_cost {
                eprintln!(
                    "robel automaton merge: failure_cost {} ({}) differs from {} ({}); keeping the first",
                    fa.failure_cost,
                    a.display(),
                    fb.failure_cost,
                    b.display()
                );
            }
            let mut goals = fa.goals.clone();
            goals.extend(fb.goals.iter().filter(|g| !fa.goals.contains(g)).cloned());
            AutomatonFile::from_automaton(&sigma, &goals, fa.failure_cost).write(&output)?;
            println!(
                "{}: {} states, {} modalities, {} transitions",
                output.display(),
                sigma.states().len(),
                sigma.modalities().len(),
                sigma.transition_count()
            );
            Ok(0)
        }
        AutomatonCommand::Export { dir, modalities, output } => {
            let snapshot = dir.join(SNAPSHOT_FILE);
            let (modalities, failure_cost) = if snapshot.exists() {
                let f = AutomatonFile::read(&snapshot)?;
                (f.modalities, f.failure_cost)
            } else if modalities.is_empty() {
                return Err(Error::file(&dir, "no snapshot yet: give the modalities with --modalities"));
            } else {
                (modalities, crate::control::ControlConfig::default().failure_cost)
            };
            let store = PersistentAutomaton::open(&dir, &modalities, failure_cost, u64::MAX)?;
            let file = store.export(&[]);
            match output {
                Some(path) => file.write(&path)?,
                None => println!("{}", serde_json::to_string(&file).map_err(|e| Error::invalid(e.to_string()))?),
            }
            Ok(0)
        }
        AutomatonCommand::Generate(g) => {
            if !(g.failure_cost.is_finite() && g.failure_cost > 0.0) {
                return Err(Error::invalid("--failure-cost must be positive"));
            }
            let spec = SyntheticSpec {
                states: g.states,
                modalities: g.modalities,
                edges: g.edges,
                colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor, CellColour::OpenArea],
                failure_rate: g.failure_rate.clamp(0.0, 1.0),
            };
            let synthetic = synthetic_automaton(&spec, plain_key, &mut Rng::new(g.seed, 0))?;
            let goals: Vec<String> = synthetic.goals.iter().map(|&s| synthetic.sigma.state(s).key.clone()).collect();
            AutomatonFile::from_automaton(&synthetic.sigma, &goals, g.failure_cost).write(&g.output)?;
            println!(
                "{}: {} states, {} modalities, {} (s, a, s') entries, {} goals",
                g.output.display(),
                synthetic.sigma.states().len(),
                synthetic.sigma.modalities().len(),
                synthetic.sigma.edge_count(),
                goals.len()
            );
            Ok(0)
        }
    }
}
