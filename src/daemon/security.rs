//! Who may talk to the daemon: the
//! peer-credential policy (uid/gid from `SO_PEERCRED`), the socket file's
//! mode and group, and the socket directory's owner and mode. Where a request may write is [`super::exports`].
//!
//! A peer has a role: `control` (every command) when its uid is in
//! `access.allowed_uids` or one of its groups (primary or supplementary,
//! from `SO_PEERGROUPS`) in `access.allowed_gids`; else `read_only` when
//! listed in `access.read_only_uids` / `read_only_gids`; else it is refused.
//!
//! ```
//! use robel::daemon::security::{PeerPolicy, Role};
//! let policy = PeerPolicy::new(Some(vec![1000]), vec![]).with_read_only(vec![], vec![100]);
//! assert_eq!(policy.check(1000, &[1000]), Ok(Role::Control));
//! assert_eq!(policy.check(1001, &[1001, 100]), Ok(Role::ReadOnly));
//! assert!(policy.check(1001, &[1001]).is_err());
//! ```
//!
//! This module decides; the server applies the decision to each connection.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::Path;

use super::protocol::{CommandError, ErrorCode};

/// The socket file's mode: owner and group may connect, nobody else.
pub const SOCKET_MODE: u32 = 0o660;

/// The uid the daemon runs as (owner of `/proc/self`).
pub fn current_uid() -> u32 {
    std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(u32::MAX)
}

/// The gid the daemon runs as (group of `/proc/self`).
pub fn current_gid() -> u32 {
    std::fs::metadata("/proc/self").map(|m| m.gid()).unwrap_or(u32::MAX)
}

/// What a peer may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// status, version, modalities, explain, actors, automaton statistics, subscribe.
    ReadOnly,
    /// Everything: also navigate, cancel, force_modality, learning, automaton exports, reload, shutdown.
    Control,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::ReadOnly => "read-only",
            Role::Control => "control",
        }
    }
}

/// Which peers are accepted, and with which role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeerPolicy {
    /// The control role.
    pub uids: Vec<u32>,
    pub gids: Vec<u32>,
    /// The read-only role.
    pub read_only_uids: Vec<u32>,
    pub read_only_gids: Vec<u32>,
}

impl PeerPolicy {
    /// The control role for `uids` (absent: root and the daemon's own uid)
    /// and `gids`; no read-only peers.
    pub fn new(uids: Option<Vec<u32>>, gids: Vec<u32>) -> Self {
        let uids = uids.unwrap_or_else(|| {
            let mut v = vec![0, current_uid()];
            v.dedup();
            v
        });
        PeerPolicy { uids, gids, read_only_uids: Vec::new(), read_only_gids: Vec::new() }
    }

    /// Adds the read-only role for these uids and gids.
    pub fn with_read_only(mut self, uids: Vec<u32>, gids: Vec<u32>) -> Self {
        self.read_only_uids = uids;
        self.read_only_gids = gids;
        self
    }

    /// The role of a peer with this uid and these groups (primary and
    /// supplementary), or a refusal.
    pub fn check(&self, uid: u32, groups: &[u32]) -> Result<Role, CommandError> {
        if self.uids.contains(&uid) || groups.iter().any(|g| self.gids.contains(g)) {
            Ok(Role::Control)
        } else if self.read_only_uids.contains(&uid) || groups.iter().any(|g| self.read_only_gids.contains(g)) {
            Ok(Role::ReadOnly)
        } else {
            Err(CommandError::new(
                ErrorCode::PermissionDenied,
                format!(
                    "uid {uid} (groups {groups:?}) may not use this socket; see [access] in the daemon's configuration"
                ),
            ))
        }
    }
}

/// `SO_PEERGROUPS` (Linux 4.13): the peer's supplementary groups. Not in
/// the libc crate; 59 on the generic syscall table (x86, arm, riscv, ...).
const SO_PEERGROUPS: libc::c_int = 59;

/// The supplementary groups of the peer of a connected Unix socket, as
/// they were when it connected; empty if the kernel cannot say.
pub fn peer_groups(fd: std::os::fd::RawFd) -> Vec<u32> {
    let mut groups = vec![0 as libc::gid_t; 64];
    for _ in 0..2 {
        let mut len = (groups.len() * std::mem::size_of::<libc::gid_t>()) as libc::socklen_t;
        // SAFETY: the buffer holds `len` bytes; the kernel writes at most that and sets `len`.
        let r = unsafe { libc::getsockopt(fd, libc::SOL_SOCKET, SO_PEERGROUPS, groups.as_mut_ptr().cast(), &mut len) };
        let n = len as usize / std::mem::size_of::<libc::gid_t>();
        if r == 0 {
            groups.truncate(n);
            return groups;
        }
        if std::io::Error::last_os_error().raw_os_error() != Some(libc::ERANGE) || n <= groups.len() {
            return Vec::new();
        }
        groups = vec![0; n];
    }
    Vec::new()
}

/// A group name or number, as a gid. Names are looked up with
/// `getgrnam_r`, so every NSS source (files, LDAP, systemd's dynamic users,
/// ...) answers as it does for `chgrp`.
pub fn resolve_group(group: &str) -> Result<u32, String> {
    if let Ok(n) = group.parse::<u32>() {
        return Ok(n);
    }
    let name = std::ffi::CString::new(group).map_err(|_| format!("group name \"{group}\" holds a NUL byte"))?;
    let mut buf = vec![0 as libc::c_char; 1024];
    loop {
        // SAFETY: an all-zero `group` is a valid value to be overwritten.
        let mut entry: libc::group = unsafe { std::mem::zeroed() };
        let mut found: *mut libc::group = std::ptr::null_mut();
        // SAFETY: every pointer is valid for the call; `buf` holds `buf.len()` bytes the
        // call may fill, and `entry`'s strings point into it only while we read the gid.
        let r = unsafe { libc::getgrnam_r(name.as_ptr(), &mut entry, buf.as_mut_ptr(), buf.len(), &mut found) };
        match r {
            0 if found.is_null() => return Err(format!("no group named \"{group}\"")),
            0 => return Ok(entry.gr_gid),
            libc::ERANGE if buf.len() < 1 << 20 => buf = vec![0; buf.len() * 4],
            e => {
                let err = std::io::Error::from_raw_os_error(e);
                return Err(format!("cannot look up group \"{group}\": {err}"));
            }
        }
    }
}

/// Refuses a socket directory another user could use to replace the
/// socket (as ssh-agent and tmux do): it must be owned by the daemon's uid
/// or root, and not writable by group or others unless sticky (as /tmp).
pub fn check_socket_dir(dir: &Path) -> crate::Result<()> {
    let meta = std::fs::metadata(dir).map_err(|e| crate::Error::file(dir, format!("socket directory: {e}")))?;
    let me = current_uid();
    if meta.uid() != me && meta.uid() != 0 {
        return Err(crate::Error::file(
            dir,
            format!(
                "the socket's directory is owned by uid {}, not by the daemon's uid {me} or root; \
                 its owner could replace the socket; refusing to use it",
                meta.uid()
            ),
        ));
    }
    let mode = meta.mode();
    if mode & 0o022 != 0 && mode & 0o1000 == 0 {
        return Err(crate::Error::file(
            dir,
            format!(
                "the socket's directory has mode {:04o}: writable by group or others, who could replace the \
                 socket; refusing to use it (chmod go-w, or set the sticky bit)",
                mode & 0o7777
            ),
        ));
    }
    Ok(())
}

/// Gives the socket file its mode (0660) and, if configured, its group.
pub fn secure_socket_file(path: &Path, group: &str) -> crate::Result<()> {
    if !group.is_empty() {
        let gid = resolve_group(group).map_err(|e| crate::Error::file(path, format!("socket group: {e}")))?;
        std::os::unix::fs::chown(path, None, Some(gid))
            .map_err(|e| crate::Error::file(path, format!("cannot give the socket group {gid}: {e}")))?;
    }
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(SOCKET_MODE))
        .map_err(|e| crate::Error::file(path, format!("cannot set mode {SOCKET_MODE:o}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_policy_allows_root_and_self() {
        let p = PeerPolicy::new(None, vec![]);
        assert_eq!(p.check(0, &[0]), Ok(Role::Control));
        assert_eq!(p.check(current_uid(), &[12345]), Ok(Role::Control));
        let e = PeerPolicy::new(Some(vec![]), vec![]).check(0, &[0]).unwrap_err();
        assert_eq!(e.code, ErrorCode::PermissionDenied);
    }

    #[test]
    fn gids_admit_group_members() {
        let p = PeerPolicy::new(Some(vec![]), vec![65534]);
        assert!(p.check(4242, &[65534]).is_ok());
        assert!(p.check(4242, &[4242, 65534]).is_ok(), "a supplementary group counts");
        assert!(p.check(4242, &[4242]).is_err());
        let p = p.with_read_only(vec![4242], vec![]);
        assert_eq!(p.check(4242, &[4242]), Ok(Role::ReadOnly));
        assert_eq!(p.check(4242, &[65534]), Ok(Role::Control), "the stronger role wins");
    }

    #[test]
    fn groups_resolve_by_number_and_name() {
        assert_eq!(resolve_group("123"), Ok(123));
        assert_eq!(resolve_group("root"), Ok(0));
        assert!(resolve_group("no-such-group-robel").unwrap_err().contains("no-such-group-robel"));
    }
}
