//! `robel automaton`: merge automata learned by several robots, export a
//! persistent automaton, check and repair one that will not open, generate
//! a synthetic one.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};

use crate::control::synthetic::{plain_key, synthetic_automaton, Synthetic, SyntheticSpec};
use crate::control::synthetic_generic::{generic_automaton, GenericSpec};
use crate::control::{journal_repair, AutomatonFile, PersistentAutomaton, JOURNAL_FILE, SNAPSHOT_FILE};
use crate::daemon::config::AUTOMATON_DIR;
use crate::daemon::state_lock::StateLock;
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
    /// Says what is wrong with a persistent automaton, and where; exit 1 when
    /// the daemon would refuse to start on it. DIR: the automaton's directory
    /// or the daemon's state directory.
    Check { dir: PathBuf },
    /// Keeps every whole journal entry before the first bad line and moves
    /// the rest aside into a dated file beside the journal; says how many
    /// lines were dropped. Refused while a daemon holds the state directory.
    Repair { dir: PathBuf },
    /// Asks the running robeld for its automaton: statistics, or the full export.
    Show {
        /// The whole automaton rather than its statistics.
        #[arg(long)]
        export: bool,
        /// Write the export to this file, relative to the daemon's exports folder (`<state_dir>/exports`).
        #[arg(long)]
        file: Option<String>,
        #[command(flatten)]
        opts: super::client::ClientOpts,
    },
    /// Generates a synthetic automaton from a seed (for benchmarks): along a
    /// progress axis, or generic (successors drawn without any order).
    Generate(GenerateArgs),
}

/// The shape of a generated automaton.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Shape {
    /// States along a progress axis, successors mostly a little ahead, goals at the end
    /// (`control::synthetic`): a sweep from the goals backwards follows the transitions.
    Progress,
    /// Successors drawn uniformly from all states, goals drawn uniformly
    /// (`control::synthetic_generic`): no order favours a sweep.
    Generic,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    #[arg(long, value_enum, default_value_t = Shape::Progress)]
    pub shape: Shape,
    #[arg(long, default_value_t = 1000)]
    pub states: usize,
    #[arg(long, default_value_t = 5)]
    pub modalities: usize,
    /// Distinct (s, a, s') entries (generic: states · modalities · the mean outcomes per action).
    #[arg(long, default_value_t = 10_000)]
    pub edges: usize,
    /// Progress shape: the probability that an action has a failure outcome.
    #[arg(long, default_value_t = 0.1)]
    pub failure_rate: f64,
    /// Generic shape: the share of the outcomes that are failures.
    #[arg(long, default_value_t = 0.03)]
    pub failure_fraction: f64,
    /// Generic shape: the share of the states that are goals.
    #[arg(long, default_value_t = 0.01)]
    pub goal_fraction: f64,
    #[arg(long, default_value_t = 1000.0)]
    pub failure_cost: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(short, long)]
    pub output: PathBuf,
}

/// The automaton's directory and the state directory for a DIR argument:
/// a state directory holds `automaton/`; otherwise DIR is the automaton's
/// directory and its parent the state directory.
fn locate(dir: &Path) -> (PathBuf, PathBuf) {
    let inner = dir.join(AUTOMATON_DIR);
    if inner.is_dir() && !dir.join(JOURNAL_FILE).exists() && !dir.join(SNAPSHOT_FILE).exists() {
        return (inner, dir.to_path_buf());
    }
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    (dir.to_path_buf(), parent.to_path_buf())
}

pub fn run(args: AutomatonArgs) -> Result<i32> {
    match args.command {
        AutomatonCommand::Show { export, file, opts } => {
            super::client::request_and_print(&opts, &crate::daemon::protocol::Request::Automaton { export, file })
        }
        AutomatonCommand::Check { dir } => {
            let (automaton, _) = locate(&dir);
            let d = journal_repair::check(&automaton)?;
            print!("{}", d.report());
            Ok(if d.opens() { 0 } else { 1 })
        }
        AutomatonCommand::Repair { dir } => {
            let (automaton, state) = locate(&dir);
            let _lock = StateLock::acquire_if_used(&state)?;
            let r = journal_repair::repair(&automaton, std::time::SystemTime::now())?;
            match &r.moved_to {
                None => println!("{}: nothing to repair; {} entries", automaton.display(), r.kept),
                Some(aside) => println!(
                    "{}: kept {} entries; dropped {} line{} ({} bytes) into {}",
                    automaton.display(),
                    r.kept,
                    r.dropped_lines,
                    if r.dropped_lines == 1 { "" } else { "s" },
                    r.dropped_bytes,
                    aside.display()
                ),
            }
            Ok(0)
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
            let synthetic = generate(&g)?;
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

/// The automaton `robel automaton generate` writes.
fn generate(g: &GenerateArgs) -> Result<Synthetic> {
    let mut rng = Rng::new(g.seed, 0);
    match g.shape {
        Shape::Progress => {
            let spec = SyntheticSpec {
                states: g.states,
                modalities: g.modalities,
                edges: g.edges,
                colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor, CellColour::OpenArea],
                failure_rate: g.failure_rate.clamp(0.0, 1.0),
            };
            synthetic_automaton(&spec, plain_key, &mut rng)
        }
        Shape::Generic => {
            let actions = (g.states * g.modalities).max(1);
            let spec = GenericSpec {
                states: g.states,
                modalities: g.modalities,
                outcomes: (g.edges as f64 / actions as f64).max(1.0),
                goal_fraction: g.goal_fraction,
                failure_fraction: g.failure_fraction,
                ..GenericSpec::default()
            };
            generic_automaton(&spec, &mut rng)
        }
    }
}
