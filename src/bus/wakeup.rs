//! Event wake-ups into tokio: the iceoryx2 listeners' file descriptors
//! registered with `AsyncFd`, so a synchronous actor sleeps until one of its
//! inputs is published (or a timeout passes).

use std::future::poll_fn;
use std::os::fd::{AsRawFd, RawFd};
use std::task::Poll;
use std::time::Duration;

use tokio::io::unix::AsyncFd;
use tokio::io::Interest;

use crate::error::{Error, Result};

struct BorrowedFd(RawFd);

impl AsRawFd for BorrowedFd {
    fn as_raw_fd(&self) -> RawFd {
        self.0
    }
}

/// Waits until any of a set of listener descriptors becomes readable.
/// Must be created and used inside a tokio runtime with I/O enabled.
pub struct Wakeup {
    fds: Vec<AsyncFd<BorrowedFd>>,
}

impl Wakeup {
    /// Registers the descriptors (they must outlive the `Wakeup`).
    pub fn new(fds: &[RawFd]) -> Result<Wakeup> {
        let fds = fds
            .iter()
            .map(|&fd| {
                // SAFETY: the caller guarantees the descriptor stays open for
                // as long as this registration (it belongs to a listener port
                // that outlives the `Wakeup`).
                unsafe { AsyncFd::register_with_interest(BorrowedFd(fd), Interest::READABLE) }
                    .map_err(|e| Error::Bus(format!("cannot register listener fd {fd} with tokio: {e}")))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Wakeup { fds })
    }

    /// Returns when a descriptor is readable (true) or after `timeout` (false).
    /// The caller drains the listeners (`InputPort::drain_wakeups`) afterwards.
    pub async fn wait(&self, timeout: Duration) -> bool {
        let ready = poll_fn(|cx| {
            for fd in &self.fds {
                if let Poll::Ready(Ok(mut guard)) = fd.poll_read_ready(cx) {
                    guard.clear_ready();
                    return Poll::Ready(());
                }
            }
            Poll::Pending
        });
        tokio::time::timeout(timeout, ready).await.is_ok()
    }
}
