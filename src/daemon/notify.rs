//! systemd readiness, reloads, stop and liveness (`sd_notify(3)`), sent with
//! the `sd-notify` crate to `$NOTIFY_SOCKET` (a path; `@name`, the abstract
//! namespace the crate does not reach, by a datagram of our own); the
//! watchdog interval from `$WATCHDOG_USEC`.
//!
//! ```no_run
//! use robel::daemon::notify::Notifier;
//! let n = Notifier::from_env();
//! n.ready("serving");
//! ```
//!
//! A reload is announced with `RELOADING=1` and `MONOTONIC_USEC` (the
//! clock's time, which `Type=notify-reload` requires to match the reload
//! with the `READY=1` that ends it). With no `$NOTIFY_SOCKET` every
//! notification is a no-op: the daemon runs the same outside systemd.

use std::time::Duration;

use sd_notify::NotifyState;
use tracing::warn;

/// Where notifications go (the service manager, when there is one).
#[derive(Debug, Default)]
pub struct Notifier {
    active: bool,
}

impl Notifier {
    /// The notifier of `$NOTIFY_SOCKET`, or a silent one.
    pub fn from_env() -> Notifier {
        Notifier { active: std::env::var_os("NOTIFY_SOCKET").is_some_and(|v| !v.is_empty()) }
    }

    /// Whether a notify socket is configured.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Ready (again, after a reload), with a status line.
    pub fn ready(&self, status: &str) {
        self.send(&[NotifyState::Ready, NotifyState::Status(status)]);
    }

    /// Reloading: `READY=1` follows when the configuration is read.
    pub fn reloading(&self, status: &str) {
        match NotifyState::monotonic_usec_now() {
            Ok(now) => self.send(&[NotifyState::Reloading, now, NotifyState::Status(status)]),
            Err(e) => {
                warn!("sd_notify: no monotonic clock for RELOADING=1: {e}");
                self.send(&[NotifyState::Reloading, NotifyState::Status(status)]);
            }
        }
    }

    /// Stopping, with a status line.
    pub fn stopping(&self, status: &str) {
        self.send(&[NotifyState::Stopping, NotifyState::Status(status)]);
    }

    /// A status line alone (why the daemon cannot start, ...).
    pub fn status(&self, status: &str) {
        self.send(&[NotifyState::Status(status)]);
    }

    /// A watchdog ping.
    pub fn watchdog(&self) {
        self.send(&[NotifyState::Watchdog]);
    }

    /// Sends the assignments; a failure is logged, never fatal.
    fn send(&self, states: &[NotifyState<'_>]) {
        if !self.active {
            return;
        }
        let sent = match std::env::var("NOTIFY_SOCKET").ok().as_deref().and_then(|n| n.strip_prefix('@')) {
            Some(name) => send_abstract(name, states),
            None => sd_notify::notify(states),
        };
        if let Err(e) = sent {
            warn!("sd_notify {}: {e}", states.first().map(|s| s.to_string()).unwrap_or_default());
        }
    }
}

/// `sd-notify` sends to a path only; systemd may also name an abstract
/// socket (`@name`, as in some containers): the same message goes there.
fn send_abstract(name: &str, states: &[NotifyState<'_>]) -> std::io::Result<()> {
    use std::os::linux::net::SocketAddrExt;
    let message: String = states.iter().map(|s| format!("{s}\n")).collect();
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())?;
    std::os::unix::net::UnixDatagram::unbound()?.send_to_addr(message.as_bytes(), &addr).map(|_| ())
}

/// The watchdog interval systemd asks for: `$WATCHDOG_USEC` (positive),
/// when `$WATCHDOG_PID` is unset or names this process. Pings go at half of it.
pub fn watchdog_interval() -> Option<Duration> {
    sd_notify::watchdog_enabled().filter(|d| !d.is_zero())
}
