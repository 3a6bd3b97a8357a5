//! robeld's command line (`robeld [--config FILE] [--log-format text|json]
//! [--socket PATH] [--check-config FILE] [--config-schema]`), in the library so that `robel
//! man` writes its manual page beside robel's.

use std::path::PathBuf;

use clap::Parser;

use super::config::{LogFormat, DEFAULT_CONFIG};

#[derive(Debug, Parser)]
#[command(
    name = "robeld",
    version,
    about = "The robel daemon: runs the robot's executive behind a local command socket"
)]
pub struct RobeldArgs {
    /// The configuration file (found as robel's shipped files are when it does not exist as given).
    #[arg(long, short, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Log format, overriding `log.format`: text or json.
    #[arg(long)]
    pub log_format: Option<LogFormat>,
    /// The command socket's path, overriding `socket.path`.
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Check this configuration file (and the world, manifests and
    /// modalities it names), print what is wrong, and exit: 0 if it is good.
    #[arg(long, value_name = "FILE")]
    pub check_config: Option<PathBuf>,
    /// Print the configuration's JSON Schema (the shipped
    /// config/robeld.schema.json) and exit.
    #[arg(long)]
    pub config_schema: bool,
}
