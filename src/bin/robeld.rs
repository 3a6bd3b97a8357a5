//! robeld: the robel daemon. `robeld [--config FILE] [--log-format text|json] [--socket PATH]`;
//! `robeld --check-config FILE` checks a configuration and exits; `robeld --config-schema`
//! prints the configuration's JSON Schema.

use clap::Parser;
use robel::daemon::args::RobeldArgs;
use robel::daemon::config::Config;
use robel::daemon::executive::check_robot_files;
use robel::daemon::service::{run, Options};

fn main() {
    let mut args = RobeldArgs::parse();
    if args.config_schema {
        print!("{}", robel::daemon::config_schema::config_schema_text());
        return;
    }
    // the default file is found wherever robel's files are (src/shipped.rs)
    args.config = robel::shipped::locate(&args.config);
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
