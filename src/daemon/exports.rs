//! The exports folder: where `{"cmd": "automaton", "file": ...}` writes, and
//! nowhere else. A request names a path relative to `<state_dir>/exports`;
//! the daemon's own files (`<state_dir>/automaton/`, the lock) are outside
//! it and cannot be reached.
//!
//! Every step is taken relative to a directory descriptor, so nothing can be
//! swapped between a check and a write: the folder and each directory of
//! the path are opened with `O_NOFOLLOW | O_DIRECTORY` one component at a
//! time (a symbolic link anywhere is refused, a missing directory is created
//! with `mkdirat` in the directory just opened), the export is written to a
//! temporary file created `O_EXCL | O_NOFOLLOW` beside its name, synced, and
//! renamed over it (`renameat` replaces the name, never what a link points
//! to). Every directory walked is also compared (device, inode) with the
//! automaton's directory and refused if it is that one.
//!
//! This module writes files; it knows nothing of the automaton's format.

use std::ffi::CString;
use std::io::Write;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::protocol::{CommandError, ErrorCode};

/// The exports folder's name inside the state directory.
pub const EXPORTS_DIR: &str = "exports";

/// Mode of the directories created on the way.
const DIR_MODE: libc::mode_t = 0o750;
/// Mode of an export file.
const FILE_MODE: libc::mode_t = 0o640;

/// The exports folder of a state directory.
pub fn exports_dir(state_dir: &Path) -> PathBuf {
    state_dir.join(EXPORTS_DIR)
}

/// Writes `bytes` to `requested` (relative to `<state_dir>/exports`), by a
/// temporary file and a rename, never through a symbolic link and never
/// into `protected` (the automaton's directory). Returns the path written.
pub fn write_export(
    state_dir: &Path,
    protected: &Path,
    requested: &str,
    bytes: &[u8],
) -> Result<PathBuf, CommandError> {
    let refuse = |why: String| refusal(requested, &why);
    let names = plain_components(requested).map_err(refuse)?;
    let (file_name, parents) = names.split_last().ok_or_else(|| refuse("empty path".into()))?;
    let forbidden = std::fs::metadata(protected).ok().map(|m| {
        use std::os::unix::fs::MetadataExt;
        (m.dev(), m.ino())
    });
    let state = open_dir(None, state_dir.as_os_str().as_bytes(), false)
        .map_err(|e| refuse(format!("state directory {}: {e}", state_dir.display())))?;
    let mut dir = walk_into(&state, EXPORTS_DIR.as_bytes()).map_err(|e| refuse(format!("exports folder: {e}")))?;
    let mut shown = exports_dir(state_dir);
    check_not(&dir, forbidden).map_err(|e| refuse(format!("{}: {e}", shown.display())))?;
    for name in parents {
        shown.push(std::ffi::OsStr::from_bytes(name));
        dir = walk_into(&dir, name).map_err(|e| refuse(format!("{}: {e}", shown.display())))?;
        check_not(&dir, forbidden).map_err(|e| refuse(format!("{}: {e}", shown.display())))?;
    }
    shown.push(std::ffi::OsStr::from_bytes(file_name));
    match lstat_at(&dir, file_name) {
        Ok(Some(kind)) if kind == libc::S_IFLNK => return Err(refuse("is a symbolic link".into())),
        Ok(Some(kind)) if kind != libc::S_IFREG => return Err(refuse("exists and is not a regular file".into())),
        Ok(_) => {}
        Err(e) => return Err(refuse(format!("{}: {e}", shown.display()))),
    }
    let failed =
        |e: std::io::Error| CommandError::new(ErrorCode::ExecutiveFailed, format!("writing {}: {e}", shown.display()));
    replace_file(&dir, file_name, bytes).map_err(failed)?;
    Ok(shown)
}

/// Checks the form of a requested path (relative, plain names only)
/// before anything is asked of the executive.
pub fn check_requested(requested: &str) -> Result<(), CommandError> {
    plain_components(requested).map(drop).map_err(|why| refusal(requested, &why))
}

fn refusal(requested: &str, why: &str) -> CommandError {
    CommandError::new(
        ErrorCode::PathNotAllowed,
        format!("file \"{requested}\": {why}; it must be a relative path inside the exports folder ({EXPORTS_DIR}/ in the state directory)"),
    )
}

/// The path's components, each a plain name (no `..`, `.`, root, or NUL).
fn plain_components(requested: &str) -> Result<Vec<Vec<u8>>, String> {
    if requested.is_empty() || requested.contains('\0') {
        return Err("empty or NUL in path".into());
    }
    let mut names = Vec::new();
    for c in Path::new(requested).components() {
        match c {
            Component::Normal(n) => names.push(n.as_bytes().to_vec()),
            other => return Err(format!("component {:?} is not allowed", other.as_os_str())),
        }
    }
    if requested.ends_with('/') {
        return Err("names a directory, not a file".into());
    }
    Ok(names)
}

fn c_name(name: &[u8]) -> std::io::Result<CString> {
    CString::new(name).map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))
}

fn cvt(r: libc::c_int) -> std::io::Result<libc::c_int> {
    if r < 0 {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

/// Opens a directory: `name` relative to `at` (or the working directory),
/// with `O_NOFOLLOW` when `nofollow`.
fn open_dir(at: Option<&OwnedFd>, name: &[u8], nofollow: bool) -> std::io::Result<OwnedFd> {
    let c = c_name(name)?;
    let mut flags = libc::O_RDONLY | libc::O_DIRECTORY | libc::O_CLOEXEC;
    if nofollow {
        flags |= libc::O_NOFOLLOW;
    }
    let at = at.map_or(libc::AT_FDCWD, |f| f.as_raw_fd());
    // SAFETY: `c` is a NUL-terminated string that outlives the call; the
    // returned descriptor is owned by the OwnedFd.
    let fd = cvt(unsafe { libc::openat(at, c.as_ptr(), flags) })?;
    // SAFETY: `fd` was just opened and nothing else owns it.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

/// Enters directory `name` of `dir`, creating it if missing; a symbolic
/// link or a non-directory there is an error saying so.
fn walk_into(dir: &OwnedFd, name: &[u8]) -> std::io::Result<OwnedFd> {
    let c = c_name(name)?;
    // SAFETY: valid descriptor and NUL-terminated name.
    if unsafe { libc::mkdirat(dir.as_raw_fd(), c.as_ptr(), DIR_MODE) } < 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EEXIST) {
            return Err(std::io::Error::new(e.kind(), format!("cannot create the directory: {e}")));
        }
    }
    open_dir(Some(dir), name, true).map_err(|e| match e.raw_os_error() {
        Some(libc::ELOOP | libc::ENOTDIR) => match lstat_at(dir, name) {
            Ok(Some(libc::S_IFLNK)) => std::io::Error::other("is a symbolic link"),
            _ => std::io::Error::other("is not a directory"),
        },
        _ => e,
    })
}

/// Refuses the directory if it is `forbidden` (device, inode).
fn check_not(dir: &OwnedFd, forbidden: Option<(u64, u64)>) -> std::io::Result<()> {
    // SAFETY: a zeroed stat is a valid out-buffer for fstat.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    // SAFETY: valid descriptor and buffer.
    cvt(unsafe { libc::fstat(dir.as_raw_fd(), &mut st) })?;
    if forbidden == Some((st.st_dev as u64, st.st_ino as u64)) {
        return Err(std::io::Error::other("is the automaton's own directory"));
    }
    Ok(())
}

/// The file type (`S_IFMT` bits) of `name` in `dir`, not following a link; `None` when absent.
fn lstat_at(dir: &OwnedFd, name: &[u8]) -> std::io::Result<Option<libc::mode_t>> {
    let c = c_name(name)?;
    // SAFETY: as in `check_not`.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    // SAFETY: valid descriptor, NUL-terminated name, valid buffer.
    if unsafe { libc::fstatat(dir.as_raw_fd(), c.as_ptr(), &mut st, libc::AT_SYMLINK_NOFOLLOW) } < 0 {
        let e = std::io::Error::last_os_error();
        return if e.raw_os_error() == Some(libc::ENOENT) { Ok(None) } else { Err(e) };
    }
    Ok(Some(st.st_mode & libc::S_IFMT))
}

/// Writes `bytes` to a new temporary file in `dir`, syncs it, renames it to
/// `name` and syncs the directory; the temporary file is removed on failure.
fn replace_file(dir: &OwnedFd, name: &[u8], bytes: &[u8]) -> std::io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut tmp = b".".to_vec();
    tmp.extend_from_slice(name);
    tmp.extend_from_slice(
        format!(".{}.{}.tmp", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)).as_bytes(),
    );
    let (c_tmp, c_final) = (c_name(&tmp)?, c_name(name)?);
    let flags = libc::O_WRONLY | libc::O_CREAT | libc::O_EXCL | libc::O_NOFOLLOW | libc::O_CLOEXEC;
    // SAFETY: valid descriptor and NUL-terminated name.
    let fd = cvt(unsafe { libc::openat(dir.as_raw_fd(), c_tmp.as_ptr(), flags, FILE_MODE as libc::c_uint) })?;
    // SAFETY: `fd` was just opened and nothing else owns it.
    let mut file = std::fs::File::from(unsafe { OwnedFd::from_raw_fd(fd) });
    let written = file.write_all(bytes).and_then(|()| file.sync_all()).and_then(|()| {
        // SAFETY: valid descriptors and NUL-terminated names.
        cvt(unsafe { libc::renameat(dir.as_raw_fd(), c_tmp.as_ptr(), dir.as_raw_fd(), c_final.as_ptr()) }).map(drop)
    });
    if let Err(e) = written {
        // SAFETY: valid descriptor and NUL-terminated name.
        unsafe { libc::unlinkat(dir.as_raw_fd(), c_tmp.as_ptr(), 0) };
        return Err(e);
    }
    // SAFETY: valid descriptor.
    cvt(unsafe { libc::fsync(dir.as_raw_fd()) }).map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let automaton = dir.path().join("automaton");
        std::fs::create_dir(&automaton).unwrap();
        std::fs::write(automaton.join("journal.jsonl"), "precious\n").unwrap();
        (dir, automaton)
    }

    #[test]
    fn exports_land_in_the_exports_folder() {
        let (dir, automaton) = setup();
        let p = write_export(dir.path(), &automaton, "sub/sigma.json", b"{}").unwrap();
        assert_eq!(p, dir.path().join("exports/sub/sigma.json"));
        assert_eq!(std::fs::read(&p).unwrap(), b"{}");
        let p = write_export(dir.path(), &automaton, "automaton/journal.jsonl", b"{}").unwrap();
        assert_eq!(p, dir.path().join("exports/automaton/journal.jsonl"));
        assert_eq!(std::fs::read_to_string(automaton.join("journal.jsonl")).unwrap(), "precious\n");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("exports/sub")).unwrap().flatten().collect();
        assert_eq!(leftovers.len(), 1, "no temporary file left");
    }

    #[test]
    fn bad_paths_and_links_are_refused_without_creating_anything_outside() {
        let (dir, automaton) = setup();
        for bad in ["", "/etc/passwd", "../x", "a/../../x", "./a", "a/"] {
            let e = write_export(dir.path(), &automaton, bad, b"x").unwrap_err();
            assert_eq!(e.code, ErrorCode::PathNotAllowed, "{bad:?}");
        }
        let outside = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("exports")).unwrap();
        std::os::unix::fs::symlink(outside.path(), dir.path().join("exports/linkdir")).unwrap();
        let e = write_export(dir.path(), &automaton, "linkdir/sub/deeper/x.json", b"x").unwrap_err();
        assert!(e.message.contains("symbolic link"), "{}", e.message);
        assert!(!outside.path().join("sub").exists(), "nothing created outside");
        std::os::unix::fs::symlink(automaton.join("journal.jsonl"), dir.path().join("exports/j.json")).unwrap();
        assert_eq!(write_export(dir.path(), &automaton, "j.json", b"x").unwrap_err().code, ErrorCode::PathNotAllowed);
        assert_eq!(std::fs::read_to_string(automaton.join("journal.jsonl")).unwrap(), "precious\n");
    }

    #[test]
    fn an_exports_folder_that_is_a_link_is_refused() {
        let (dir, automaton) = setup();
        std::os::unix::fs::symlink(&automaton, dir.path().join("exports")).unwrap();
        let e = write_export(dir.path(), &automaton, "journal.jsonl", b"x").unwrap_err();
        assert_eq!(e.code, ErrorCode::PathNotAllowed, "{}", e.message);
        assert_eq!(std::fs::read_to_string(automaton.join("journal.jsonl")).unwrap(), "precious\n");
    }
}
