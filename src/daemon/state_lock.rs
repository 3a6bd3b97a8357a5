//! One daemon per state directory: an exclusive `flock` on
//! `<state_dir>/robeld.lock`, taken before the automaton is opened and held
//! for the daemon's life (the kernel releases it when the process dies,
//! kill -9 included, so a stale lock file never blocks a restart). The file
//! holds the holder's pid, so a second daemon, or `robel automaton repair`,
//! refuses naming it.
//!
//! ```
//! use robel::daemon::state_lock::StateLock;
//! let dir = tempfile::tempdir().unwrap();
//! let held = StateLock::acquire(dir.path()).unwrap();
//! let refused = StateLock::acquire(dir.path()).unwrap_err().to_string();
//! assert!(refused.contains(&format!("pid {}", std::process::id())), "{refused}");
//! drop(held);
//! assert!(StateLock::acquire(dir.path()).is_ok());
//! ```

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The lock file's name inside the state directory.
pub const LOCK_FILE: &str = "robeld.lock";

/// The held lock; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct StateLock {
    _file: File,
    path: PathBuf,
}

impl StateLock {
    /// Takes the lock of `state_dir` (creating the lock file), or says who holds it.
    pub fn acquire(state_dir: &Path) -> Result<StateLock> {
        let path = state_dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o644)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&path)
            .map_err(|e| Error::file(&path, format!("cannot open the state directory's lock: {e}")))?;
        // SAFETY: a valid descriptor owned by `file`.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(Error::file(&path, format!("cannot lock: {e}")));
            }
            let mut text = String::new();
            let _ = file.read_to_string(&mut text);
            let holder = match text.trim().parse::<u32>() {
                Ok(pid) => format!("robeld pid {pid}"),
                Err(_) => "another process (its pid is not written yet)".to_string(),
            };
            return Err(Error::file(
                state_dir,
                format!(
                    "the state directory is in use by {holder} (lock {}); one daemon per state directory",
                    path.display()
                ),
            ));
        }
        let pid = format!("{}\n", std::process::id());
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| file.write_all(pid.as_bytes()))
            .and_then(|()| file.sync_data())
            .map_err(|e| Error::file(&path, format!("cannot write the pid: {e}")))?;
        Ok(StateLock { _file: file, path })
    }

    /// Takes the lock if the lock file exists (a daemon has used the
    /// directory); `None` when it does not, so tools do not create one in
    /// directories no daemon uses.
    pub fn acquire_if_used(state_dir: &Path) -> Result<Option<StateLock>> {
        if state_dir.join(LOCK_FILE).exists() {
            Self::acquire(state_dir).map(Some)
        } else {
            Ok(None)
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}
