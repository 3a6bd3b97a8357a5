//! The `robel` command line: one subcommand per file.

use clap::{Parser, Subcommand};

pub mod automaton;
pub mod bench;
pub mod client;
pub mod evaluate;
pub mod experiment;
pub mod htn;
pub mod install;
pub mod mdp;
pub mod record;
pub mod replay;
pub mod ros2;
pub mod sim;
pub mod sim_serve;
pub mod sm;
pub mod synth;

#[derive(Debug, Parser)]
#[command(name = "robel", version, about = "Robel: synthesize robot modalities and learn which to use when")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Synthesize every consistent modality of a task from the sm-function manifests.
    Synth(synth::SynthArgs),
    /// Run the HTN planner on SHOP domain and problem files.
    Htn(htn::HtnArgs),
    /// Run one navigation of the simulated robot with one modality.
    Sim(sim::SimArgs),
    /// Sm functions as processes: `robel sm run NAME` (started by the executive).
    Sm(sm::SmArgs),
    /// Success rate and mean time of modalities in worlds over many seeds.
    Evaluate(evaluate::EvaluateArgs),
    /// The paper's learning experiment, and portability of a learned automaton.
    Experiment(experiment::ExperimentArgs),
    /// Solve the control automaton's MDP from a file.
    Mdp(mdp::MdpArgs),
    /// Merge, export or generate control automata.
    Automaton(automaton::AutomatonArgs),
    /// Record the bus traffic of a running instance to an MCAP file.
    Record(record::RecordArgs),
    /// Publish an MCAP recording through the bus at its recorded pace.
    Replay(replay::ReplayArgs),
    /// Benchmarks of the runtime (build with --release).
    Bench(bench::BenchArgs),
    /// A bridge between a ROS 2 robot's topics and robel's device services.
    Ros2(ros2::Ros2Args),
    /// Write an editable copy of robel's shipped files (worlds, manifests, modalities, robeld.toml) to DIR.
    Init(install::InitArgs),
    /// Print shell completions for robel (or robeld).
    Completions(install::CompletionsArgs),
    /// Write the manual pages of robel, its subcommands and robeld.
    Man(install::ManArgs),
    #[command(flatten)]
    Daemon(client::DaemonCommand),
}

/// Runs the CLI; returns the process exit code.
pub fn run(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Synth(args) => synth::run(args),
        Command::Htn(args) => htn::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Sm(args) => sm::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        Command::Experiment(args) => experiment::run(args),
        Command::Mdp(args) => mdp::run(args),
        Command::Automaton(args) => automaton::run(args),
        Command::Record(args) => record::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Ros2(args) => ros2::run(args),
        Command::Init(args) => install::init(args),
        Command::Completions(args) => install::completions(args),
        Command::Man(args) => install::man(args),
        Command::Daemon(c) => client::run(c),
    }
}
