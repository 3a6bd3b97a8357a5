//! The module map of src/lib.rs is true: every module of the library sits in
//! one layer, and no module's non-test code names a module of its own or a
//! higher layer (`crate::x` paths, `crate::{..}` groups included).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layers of the map: lines `//! N. [`a`], [`b`] — ...`.
fn layers(lib: &str) -> BTreeMap<String, usize> {
    let mut layer_of = BTreeMap::new();
    for line in lib.lines() {
        let Some(rest) = line.strip_prefix("//! ") else { continue };
        let Some((number, entry)) = rest.split_once(". ") else { continue };
        let Ok(layer) = number.parse::<usize>() else { continue };
        let names = entry.split(" — ").next().unwrap_or_default();
        for name in names.split(',').map(|n| n.trim().trim_start_matches("[`").trim_end_matches("`]")) {
            assert!(layer_of.insert(name.to_string(), layer).is_none(), "{name} is in two layers");
        }
    }
    layer_of
}

/// The top-level modules src/lib.rs declares.
fn declared(lib: &str) -> BTreeSet<String> {
    lib.lines().filter_map(|l| l.strip_prefix("pub mod ")).map(|m| m.trim_end_matches(';').to_string()).collect()
}

/// The library modules a source text names, outside comments and its trailing test module.
fn imports(text: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let code = text.split("\n#[cfg(test)]\nmod tests").next().unwrap_or_default();
    let code: String = code.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n");
    let mut found = BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(at) = rest.find("crate::") {
        rest = &rest[at + "crate::".len()..];
        let names: Vec<&str> = if let Some(group) = rest.strip_prefix('{') {
            group.split('}').next().unwrap_or_default().split(',').collect()
        } else {
            vec![rest]
        };
        for name in names {
            let name: String = name.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            // the crate root re-exports the error type
            let module = if name == "Error" || name == "Result" { "error".to_string() } else { name };
            if modules.contains(&module) {
                found.insert(module);
            }
        }
    }
    found
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn the_scanner_reads_paths_groups_and_skips_comments_and_tests() {
    let modules: BTreeSet<String> = ["bus", "error", "sim", "cli"].iter().map(|s| s.to_string()).collect();
    let text = "use crate::bus::Bus;\nuse crate::{Error, sim::World};\n// crate::cli in a comment\n\
                #[cfg(test)]\nmod tests {\n    use crate::cli;\n}\n";
    assert_eq!(imports(text, &modules), ["bus", "error", "sim"].iter().map(|s| s.to_string()).collect());
}

#[test]
fn every_module_imports_only_lower_layers() {
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).unwrap();
    let layer_of = layers(&lib);
    let modules = declared(&lib);
    let unplaced: Vec<&String> = modules.iter().filter(|m| !layer_of.contains_key(*m)).collect();
    assert!(unplaced.is_empty(), "modules missing from the map in src/lib.rs: {unplaced:?}");
    let stale: Vec<&String> = layer_of.keys().filter(|m| !modules.contains(*m)).collect();
    assert!(stale.is_empty(), "the map names modules src/lib.rs does not declare: {stale:?}");

    let mut files = Vec::new();
    sources(&root().join("src"), &mut files);
    files.sort();
    let mut upward = Vec::new();
    for file in files {
        let rel = file.strip_prefix(root().join("src")).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        let Some(&layer) = layer_of.get(&top) else { continue }; // lib.rs, the binaries
        for imported in imports(&std::fs::read_to_string(&file).unwrap(), &modules) {
            if imported != top && layer_of[&imported] >= layer {
                upward.push(format!(
                    "src/{}: {top} (layer {layer}) imports {imported} (layer {})",
                    rel.display(),
                    layer_of[&imported]
                ));
            }
        }
    }
    assert!(upward.is_empty(), "imports against the module map:\n{}", upward.join("\n"));
}
