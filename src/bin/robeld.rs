//! robeld: the robel daemon. `robeld [--config FILE] [--log-format text|json] [--socket PATH]`.

use std::path::PathBuf;

use clap::Parser;
use robel::daemon::config::{LogFormat, DEFAULT_CONFIG};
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
}

fn main() {
    let args = Args::parse();
    std::process::exit(run(Options { config: args.config, log_format: args.log_format, socket: args.socket }));
}
