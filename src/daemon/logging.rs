//! Where robeld's logs go: tracing to stderr, as text lines (without
//! timestamps or colours when `$JOURNAL_STREAM` says journald is reading,
//! since journald stamps each line itself) or as one JSON object per line;
//! or to the journal itself (`tracing-journald`), with each event's level
//! as its priority. Without a journal to write to, `journald` falls back
//! to text on stderr, and says so.

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

use super::config::LogFormat;

/// Installs the global subscriber; `level` is a tracing filter (`info`,
/// `robel=debug,warn`), overridden by `$RUST_LOG` when set.
pub fn init(format: LogFormat, level: &str) {
    let filter = || {
        EnvFilter::try_from_default_env()
            .or_else(|_| EnvFilter::try_new(level))
            .unwrap_or_else(|_| EnvFilter::new("info"))
    };
    let builder = || tracing_subscriber::fmt().with_env_filter(filter()).with_writer(std::io::stderr);
    let journald = std::env::var_os("JOURNAL_STREAM").is_some();
    let result = match format {
        LogFormat::Journald => match tracing_journald::layer() {
            Ok(journal) => {
                use tracing_subscriber::layer::SubscriberExt;
                let filtered =
                    tracing_subscriber::registry().with(filter()).with(journal.with_syslog_identifier("robeld".into()));
                tracing::subscriber::set_global_default(filtered).map_err(|e| e.to_string())
            }
            Err(e) => {
                let r = builder().with_ansi(false).try_init().map_err(|e| e.to_string());
                tracing::warn!("log.format = \"journald\": no journal ({e}); logging to stderr");
                r
            }
        },
        LogFormat::Json => builder().json().with_current_span(false).try_init().map_err(|e| e.to_string()),
        LogFormat::Text if journald => {
            builder().without_time().with_ansi(false).with_target(false).try_init().map_err(|e| e.to_string())
        }
        LogFormat::Text => builder().with_ansi(std::io::stderr().is_terminal()).try_init().map_err(|e| e.to_string()),
    };
    if let Err(e) = result {
        eprintln!("robeld: logging: {e}");
    }
}
