//! systemd readiness and liveness (`sd_notify(3)`) without libsystemd: one
//! datagram per notification to `$NOTIFY_SOCKET` (a path, or `@name` for the
//! abstract namespace), and the watchdog interval from `$WATCHDOG_USEC`.
//!
//! ```no_run
//! use robel::daemon::notify::Notifier;
//! let n = Notifier::from_env();
//! n.send("READY=1\nSTATUS=serving");
//! ```
//!
//! With no `$NOTIFY_SOCKET` every send is a no-op: the daemon runs the same
//! outside systemd.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

use tracing::warn;

/// Where notifications go.
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, SocketAddr)>,
}

impl Notifier {
    /// The notifier `$NOTIFY_SOCKET` names, or a silent one.
    pub fn from_env() -> Notifier {
        let Some(name) = std::env::var_os("NOTIFY_SOCKET").filter(|v| !v.is_empty()) else {
            return Notifier { target: None };
        };
        match Self::open(&name.to_string_lossy()) {
            Ok(t) => Notifier { target: Some(t) },
            Err(e) => {
                warn!("NOTIFY_SOCKET={}: {e}; systemd will not hear from robeld", name.to_string_lossy());
                Notifier { target: None }
            }
        }
    }

    fn open(name: &str) -> std::io::Result<(UnixDatagram, SocketAddr)> {
        let addr = if let Some(abs) = name.strip_prefix('@') {
            use std::os::linux::net::SocketAddrExt;
            SocketAddr::from_abstract_name(abs.as_bytes())?
        } else {
            SocketAddr::from_pathname(name)?
        };
        let sock = UnixDatagram::unbound()?;
        Ok((sock, addr))
    }

    /// Whether a notify socket is configured.
    pub fn is_active(&self) -> bool {
        self.target.is_some()
    }

    /// Sends newline-separated `KEY=value` assignments; a failure is logged, never fatal.
    pub fn send(&self, state: &str) {
        if let Some((sock, addr)) = &self.target {
            if let Err(e) = sock.send_to_addr(state.as_bytes(), addr) {
                warn!("sd_notify {:?}: {e}", state.lines().next().unwrap_or_default());
            }
        }
    }
}

/// The watchdog interval systemd asks for: `$WATCHDOG_USEC`, when
/// `$WATCHDOG_PID` is unset or names this process. Pings go at half of it.
pub fn watchdog_interval() -> Option<Duration> {
    let usec = std::env::var("WATCHDOG_USEC").ok()?;
    if let Ok(pid) = std::env::var("WATCHDOG_PID") {
        if pid.trim().parse::<u32>().ok() != Some(std::process::id()) {
            return None;
        }
    }
    parse_usec(&usec)
}

fn parse_usec(text: &str) -> Option<Duration> {
    text.trim().parse::<u64>().ok().filter(|&u| u > 0).map(Duration::from_micros)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usec_parses_positive_integers_only() {
        assert_eq!(parse_usec("3000000"), Some(Duration::from_secs(3)));
        assert_eq!(parse_usec("0"), None);
        assert_eq!(parse_usec("abc"), None);
    }

    #[test]
    fn datagrams_reach_a_path_and_an_abstract_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let rx = UnixDatagram::bind(&path).unwrap();
        let (sock, addr) = Notifier::open(path.to_str().unwrap()).unwrap();
        let n = Notifier { target: Some((sock, addr)) };
        n.send("READY=1");
        let mut buf = [0u8; 64];
        let len = rx.recv(&mut buf).unwrap();
        assert_eq!(&buf[..len], b"READY=1");

        use std::os::linux::net::SocketAddrExt;
        let name = format!("robel-notify-test-{}", std::process::id());
        let rx = UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap()).unwrap();
        let (sock, addr) = Notifier::open(&format!("@{name}")).unwrap();
        Notifier { target: Some((sock, addr)) }.send("WATCHDOG=1");
        let len = rx.recv(&mut buf).unwrap();
        assert_eq!(&buf[..len], b"WATCHDOG=1");
    }
}
