use clap::Parser;

fn main() {
    let cli = robel::cli::Cli::parse();
    // Diagnostics on stderr only when asked for (RUST_LOG=robel=debug, ...).
    if std::env::var_os("RUST_LOG").is_some() {
        let _ = tracing_subscriber::fmt()
            .with_writer(std::io::stderr)
            .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
            .try_init();
    }
    match robel::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("robel: {e}");
            std::process::exit(2);
        }
    }
}
