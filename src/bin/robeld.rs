//! robeld: the robel daemon. `robeld [--config FILE] [--log-format text|json] [--socket PATH]`;
//! `robeld --check-config FILE` checks a configuration and exits.

use std::path::PathBuf;

use clap::Parser;
use robel::daemon::config::{Config, LogFormat, DEFAULT_CONFIG};
use robel::daemon::executive::check_robot_files;
use robel::daemon::service::{run, Options};

#[derive(Debug, Parser)]
#[command(
    name = "robeld",
    version,
    about = "The robel daemon: runs the robot's executive behind a local command socket"
)]
struct Args {
    /// The configuration file.
    #[arg(long, short, default_value = DEFAULT_CONFIG)]
    config: PathBuf,
    /// Log format, overriding `log.format`: text or json.
    #[arg(long)]
    log_format: Option<LogFormat>,
    /// The command socket's path, overriding `socket.path`.
    #[arg(long)]
    socket: Option<PathBuf>,
    /// Check this configuration file (and the world, manifests and
    /// modalities it names), print what is wrong, and exit: 0 if it is good.
    #[arg(long, value_name = "FILE")]
    check_config: Option<PathBuf>,
}

fn main() {
    let args = Args::parse();
    if let Some(path) = args.check_config {
        let checked = Config::load(&path).and_then(|c| check_robot_files(&c));
        match checked {
            Ok(()) => println!("{}: ok", path.display()),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
        return;
    }
    std::process::exit(run(Options { config: args.config, log_format: args.log_format, socket: args.socket }));
}
