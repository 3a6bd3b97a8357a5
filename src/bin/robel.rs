use clap::Parser;

fn main() {
    let cli = robel::cli::Cli::parse();
    match robel::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("robel: {e}");
            std::process::exit(2);
        }
    }
}
