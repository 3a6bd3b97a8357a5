//! The files robel ships, embedded in the binaries, and where a relative
//! data path (`config/worlds/open_hall.toml`, `sm_functions`,
//! `modalities/handwritten`, ...) is found, first match wins:
//!
//! 1. the working directory (a checkout of the repository);
//! 2. `$XDG_CONFIG_HOME/robel` (else `~/.config/robel`): a user's edited copy,
//!    as `robel init ~/.config/robel` writes it;
//! 3. `/etc/robel`: the machine's;
//! 4. `/usr/share/robel`: the installed package's data;
//! 5. the built-in copy, written once to `$XDG_CACHE_HOME/robel/builtin-<version>-<hash>`
//!    (else `~/.cache/robel/...`, else the temporary directory) on first use.
//!
//! A path given on a command line or in a configuration that exists as
//! given is used as given; [`locate`] only looks further for one that does
//! not. robeld also looks in its configuration file's directory (after the
//! working directory).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

include!(concat!(env!("OUT_DIR"), "/shipped_files.rs"));

/// The text of a shipped file by its path under the data root.
pub fn file(path: &str) -> Option<&'static str> {
    FILES.iter().find(|(p, _)| *p == path).map(|(_, text)| *text)
}

/// The directories searched before the built-in copy, in order.
pub fn search_roots() -> Vec<PathBuf> {
    let mut roots = vec![PathBuf::from(".")];
    if let Some(config) = env_dir("XDG_CONFIG_HOME").or_else(|| env_dir("HOME").map(|h| h.join(".config"))) {
        roots.push(config.join("robel"));
    }
    roots.push(PathBuf::from("/etc/robel"));
    roots.push(PathBuf::from("/usr/share/robel"));
    roots
}

/// Where `path` is: itself when it exists (or is absolute), else the first
/// search root holding it, else the built-in copy when robel ships it,
/// else `path` unchanged (so that the error names what was asked for).
pub fn locate(path: &Path) -> PathBuf {
    locate_after(path, &[])
}

/// As [`locate`], with `first` searched right after the working directory.
pub fn locate_after(path: &Path, first: &[&Path]) -> PathBuf {
    if path.is_absolute() || path.exists() {
        return path.to_path_buf();
    }
    let roots = first.iter().map(|r| r.to_path_buf()).chain(search_roots().into_iter().skip(1));
    for root in roots {
        let candidate = root.join(path);
        if candidate.exists() {
            return candidate;
        }
    }
    if ships(path) {
        match builtin_root() {
            Ok(root) => return root.join(path),
            Err(e) => tracing::warn!("the built-in copy of robel's files: {e}"),
        }
    }
    path.to_path_buf()
}

/// Whether `path` names a shipped file or a folder of them.
fn ships(path: &Path) -> bool {
    let p = path.to_string_lossy();
    let p = p.trim_end_matches('/');
    FILES.iter().any(|(f, _)| *f == p || f.strip_prefix(p).is_some_and(|rest| rest.starts_with('/')))
}

/// The built-in copy on disk, written on first use.
pub fn builtin_root() -> Result<PathBuf> {
    let base = env_dir("XDG_CACHE_HOME")
        .or_else(|| env_dir("HOME").map(|h| h.join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("robel");
    let hash = content_hash();
    let root = base.join(format!("builtin-{}-{hash:016x}", env!("CARGO_PKG_VERSION")));
    if root.is_dir() {
        return Ok(root);
    }
    // written beside it and renamed, so a reader never sees half a copy
    let partial = base.join(format!(".builtin-{}-{hash:016x}", std::process::id()));
    write_tree(&partial, false)?;
    match std::fs::rename(&partial, &root) {
        Ok(()) => Ok(root),
        // another process got there first
        Err(_) if root.is_dir() => {
            let _ = std::fs::remove_dir_all(&partial);
            Ok(root)
        }
        Err(e) => Err(Error::file(&root, format!("cannot install the built-in copy: {e}"))),
    }
}

/// Writes every shipped file under `dir` (`robel init`); refuses to
/// overwrite an existing file unless `force`. Returns the files written.
pub fn write_tree(dir: &Path, force: bool) -> Result<Vec<PathBuf>> {
    if !force {
        if let Some((p, _)) = FILES.iter().find(|(p, _)| dir.join(p).exists()) {
            return Err(Error::file(dir.join(p), "exists already (--force overwrites)"));
        }
    }
    let mut written = Vec::with_capacity(FILES.len());
    for (p, text) in FILES {
        let path = dir.join(p);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::file(parent, format!("cannot create: {e}")))?;
        }
        std::fs::write(&path, text).map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
        written.push(path);
    }
    Ok(written)
}

/// FNV-1a over every shipped path and text: a copy on disk is reused only
/// for exactly these files.
fn content_hash() -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for (p, text) in FILES {
        for b in p.bytes().chain([0]).chain(text.bytes()).chain([0]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn env_dir(name: &str) -> Option<PathBuf> {
    std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_shipped() {
        for f in [
            "config/robeld.toml",
            "config/worlds/open_hall.toml",
            "modalities/synthesis.shop",
            "modalities/handwritten/M1.toml",
            "sm_functions/segment_loc.toml",
        ] {
            assert!(file(f).is_some(), "{f} is not shipped");
        }
        assert!(ships(Path::new("sm_functions")) && ships(Path::new("modalities/handwritten/")));
        assert!(!ships(Path::new("sm_func")), "a prefix of a name is not a folder");
    }

    #[test]
    fn init_writes_every_file_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let written = write_tree(dir.path(), false).unwrap();
        assert_eq!(written.len(), FILES.len());
        assert_eq!(
            std::fs::read_to_string(dir.path().join("config/robeld.toml")).unwrap(),
            file("config/robeld.toml").unwrap()
        );
        let e = write_tree(dir.path(), false).unwrap_err().to_string();
        assert!(e.contains("exists already"), "{e}");
        assert!(write_tree(dir.path(), true).is_ok());
    }

    #[test]
    fn a_path_that_exists_is_used_as_given_and_a_missing_one_found_in_a_root() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(locate(dir.path()), dir.path());
        std::fs::create_dir_all(dir.path().join("worlds")).unwrap();
        std::fs::write(dir.path().join("worlds/x.toml"), "").unwrap();
        let rel = Path::new("worlds/x.toml");
        assert_eq!(locate_after(rel, &[dir.path()]), dir.path().join(rel));
        assert_eq!(locate(Path::new("no/such/file.toml")), Path::new("no/such/file.toml"));
    }
}
