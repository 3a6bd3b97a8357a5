//! Who may talk to the daemon: the
//! peer-credential policy (uid/gid from `SO_PEERCRED`), the socket file's
//! mode and group, and the socket directory's owner and mode. Where a request may write is [`super::exports`].
//!
//! ```
//! use robel::daemon::security::PeerPolicy;
//! let policy = PeerPolicy::new(Some(vec![1000]), vec![]);
//! assert!(policy.check(1000, 1000).is_ok());
//! assert!(policy.check(1001, 1001).is_err());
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

/// Which peers are accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeerPolicy {
    pub uids: Vec<u32>,
    pub gids: Vec<u32>,
}

impl PeerPolicy {
    /// `uids` absent: root and the daemon's own uid.
    pub fn new(uids: Option<Vec<u32>>, gids: Vec<u32>) -> Self {
        let uids = uids.unwrap_or_else(|| {
            let mut v = vec![0, current_uid()];
            v.dedup();
            v
        });
        PeerPolicy { uids, gids }
    }

    /// Accepts a peer whose uid or (primary) gid is allowed.
    pub fn check(&self, uid: u32, gid: u32) -> Result<(), CommandError> {
        if self.uids.contains(&uid) || self.gids.contains(&gid) {
            Ok(())
        } else {
            Err(CommandError::new(
                ErrorCode::PermissionDenied,
                format!("uid {uid} (gid {gid}) may not use this socket; see [access] in the daemon's configuration"),
            ))
        }
    }
}

/// A group name (looked up in /etc/group) or number, as a gid.
pub fn resolve_group(group: &str) -> Result<u32, String> {
    if let Ok(n) = group.parse::<u32>() {
        return Ok(n);
    }
    let text = std::fs::read_to_string("/etc/group").map_err(|e| format!("cannot read /etc/group: {e}"))?;
    text.lines()
        .filter_map(|l| {
            let mut f = l.split(':');
            let name = f.next()?;
            let gid = f.nth(1)?.parse::<u32>().ok()?;
            (name == group).then_some(gid)
        })
        .next()
        .ok_or_else(|| format!("no group named \"{group}\" in /etc/group"))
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
        assert!(p.check(0, 0).is_ok());
        assert!(p.check(current_uid(), 12345).is_ok());
        let e = PeerPolicy::new(Some(vec![]), vec![]).check(0, 0).unwrap_err();
        assert_eq!(e.code, ErrorCode::PermissionDenied);
    }

    #[test]
    fn gids_admit_group_members() {
        let p = PeerPolicy::new(Some(vec![]), vec![65534]);
        assert!(p.check(4242, 65534).is_ok());
        assert!(p.check(4242, 4242).is_err());
    }

    #[test]
    fn groups_resolve_by_number_and_name() {
        assert_eq!(resolve_group("123"), Ok(123));
        assert_eq!(resolve_group("root"), Ok(0));
        assert!(resolve_group("no-such-group-robel").unwrap_err().contains("no-such-group-robel"));
    }
}
