//! Modality synthesis throughput and memory: `cargo bench --bench synth`
//! (the same benchmark as `robel bench synth`; see `robel::bench::synth`).
//! A report of rates and peak memory per phase rather than timed calls, so
//! its own main, not divan.

fn main() {
    // `cargo bench --bench synth -- WORD` runs only the catalogues whose label contains WORD
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let opts = robel::bench::synth::Options { filter, ..robel::bench::synth::Options::default() };
    if let Err(e) = robel::bench::synth::run(root, &opts, &mut |line| println!("{line}")) {
        eprintln!("synth bench: {e}");
        std::process::exit(1);
    }
}
