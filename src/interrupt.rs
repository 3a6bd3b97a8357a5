//! Ctrl-C and SIGTERM as a flag, for the commands that run until stopped
//! (`robel record`, `robel replay`, `robel-laser-replay`) and must close
//! their files or ports cleanly instead of dying mid-write; and the same
//! flag set after `--seconds`, for the base processes (`robel sim serve`,
//! `robel ros2 bridge`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::error::{Error, Result};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs handlers for SIGINT and SIGTERM that set the returned flag.
pub fn stop_flag() -> &'static AtomicBool {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    &STOP
}

/// [`stop_flag`], also set `seconds` from now when given (a positive number,
/// else an error naming `--seconds`).
pub fn stop_flag_after(seconds: Option<f64>) -> Result<&'static AtomicBool> {
    let stop = stop_flag();
    if let Some(s) = seconds {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::invalid(format!("--seconds: expected a positive number, found {s}")));
        }
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(s));
            stop.store(true, Ordering::SeqCst);
        });
    }
    Ok(stop)
}
