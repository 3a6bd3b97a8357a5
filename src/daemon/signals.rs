//! The signals robeld answers: SIGTERM and SIGINT stop it (robot stopped,
//! learned data flushed, exit 0); SIGHUP reloads the configuration.
//!
//! The executive must not install its own handlers (iceoryx2 does unless
//! `SignalHandlingMode::Disabled` is set), or these never arrive.

use tokio::signal::unix::{signal, Signal, SignalKind};

/// What a signal asks of the daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DaemonSignal {
    Terminate,
    Reload,
}

/// The daemon's signal streams.
#[derive(Debug)]
pub struct Signals {
    term: Signal,
    int: Signal,
    hup: Signal,
}

impl Signals {
    /// Installs the handlers (replacing the default actions).
    pub fn install() -> std::io::Result<Signals> {
        Ok(Signals {
            term: signal(SignalKind::terminate())?,
            int: signal(SignalKind::interrupt())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    /// The next signal received.
    pub async fn next(&mut self) -> DaemonSignal {
        tokio::select! {
            _ = self.term.recv() => DaemonSignal::Terminate,
            _ = self.int.recv() => DaemonSignal::Terminate,
            _ = self.hup.recv() => DaemonSignal::Reload,
        }
    }
}
