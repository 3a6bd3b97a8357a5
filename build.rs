//! Embeds the files robel ships (`config/`, `sm_functions/`, `modalities/`: TOML, SHOP and JSON files)
//! in the binaries, so that an installed `robel` or `robeld` works from any
//! directory (see src/shipped.rs, which says where they are looked up).

use std::path::{Path, PathBuf};

const SHIPPED_DIRS: [&str; 3] = ["config", "sm_functions", "modalities"];

fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            walk(&path, files);
        } else if matches!(path.extension().and_then(|e| e.to_str()), Some("toml" | "shop" | "json")) {
            files.push(path);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in SHIPPED_DIRS {
        println!("cargo:rerun-if-changed={dir}");
        walk(&root.join(dir), &mut files);
    }
    files.sort();
    let mut out = String::from(
        "/// Every shipped file: its path under the data root, and its text.\npub static FILES: &[(&str, &str)] = &[\n",
    );
    for f in &files {
        let rel = f.strip_prefix(&root).expect("walked under the root");
        out.push_str(&format!("    ({:?}, include_str!({:?})),\n", rel.to_string_lossy(), f.to_string_lossy()));
    }
    out.push_str("];\n");
    let dest = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("shipped_files.rs");
    std::fs::write(&dest, out).expect("OUT_DIR is writable");
}
