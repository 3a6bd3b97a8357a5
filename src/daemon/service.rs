//! robeld's life: start (config, executive, socket, `READY=1`), serve,
//! reload on SIGHUP or `reload` (validate, apply, or reject and keep the old
//! configuration), and stop on SIGTERM or `shutdown` (`STOPPING=1`, robot
//! stopped, learned data flushed, socket removed, exit 0).
//!
//! [`Daemon`] is the state every connection shares; [`run`] is robeld's main.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tracing::{error, info, warn};

use super::config::{Config, LogFormat};
use super::events::EventBus;
use super::executive::{attach, Event};
use super::host::ExecutiveHost;
use super::notify::{watchdog_interval, Notifier};
use super::protocol::{CommandError, ErrorCode, PROTOCOL_VERSION};
use super::security::PeerPolicy;
use super::signals::{DaemonSignal, Signals};
use super::state_lock::StateLock;
use super::{logging, server};

/// What robeld was started with.
#[derive(Debug, Clone)]
pub struct Options {
    pub config: PathBuf,
    /// Overrides `log.format`.
    pub log_format: Option<LogFormat>,
    /// Overrides `socket.path`.
    pub socket: Option<PathBuf>,
}

/// The settings in force, replaced as a whole by a successful reload.
#[derive(Debug)]
pub struct Settings {
    pub config: Config,
    pub policy: PeerPolicy,
    pub state_dir: PathBuf,
}

impl Settings {
    fn new(config: Config) -> Settings {
        let a = &config.access;
        let policy = PeerPolicy::new(a.allowed_uids.clone(), a.allowed_gids.clone())
            .with_read_only(a.read_only_uids.clone(), a.read_only_gids.clone());
        let state_dir = config.robot.resolved_state_dir();
        Settings { config, policy, state_dir }
    }
}

#[derive(Debug, Default)]
struct ReloadRecord {
    generation: u64,
    last: Option<Value>,
    pending_restart: Vec<&'static str>,
}

/// The state the daemon's tasks share.
#[derive(Debug)]
pub struct Daemon {
    pub host: ExecutiveHost,
    pub events: EventBus,
    pub notifier: Notifier,
    pub started: Instant,
    pub config_path: PathBuf,
    pub socket_path: PathBuf,
    pub watchdog: Option<Duration>,
    /// Connected clients.
    pub clients: AtomicUsize,
    /// Notified when a client asks the daemon to stop.
    pub shutdown: tokio::sync::Notify,
    boot: Config,
    settings: RwLock<Arc<Settings>>,
    reload: Mutex<ReloadRecord>,
    reload_lock: tokio::sync::Mutex<()>,
}

impl Daemon {
    /// The settings in force.
    pub fn settings(&self) -> Arc<Settings> {
        self.settings.read().map(|s| s.clone()).unwrap_or_else(|p| p.into_inner().clone())
    }

    /// The `status` reply: the daemon's own state and the executive's latest snapshot.
    pub fn status(&self) -> Value {
        let settings = self.settings();
        let reload = self.reload.lock().map(|r| (r.generation, r.last.clone(), r.pending_restart.clone()));
        let (generation, last, pending) = reload.unwrap_or_default();
        json!({
            "daemon": {
                "version": env!("CARGO_PKG_VERSION"),
                "protocol": PROTOCOL_VERSION,
                "pid": std::process::id(),
                "uptime_s": self.started.elapsed().as_secs_f64(),
                "config": self.config_path,
                "config_generation": generation,
                "last_reload": last,
                "pending_restart": pending,
                "socket": self.socket_path,
                "state_dir": settings.state_dir,
                "instance": settings.config.robot.instance,
                "clients": self.clients.load(Ordering::Relaxed),
                "subscribers": self.events.subscribers(),
                "max_clients": settings.config.socket.max_clients,
                "watchdog_s": self.watchdog.map(|d| d.as_secs_f64()),
            },
            "robot": *self.host.snapshot(),
        })
    }

    /// Reloads the configuration file: parse and check it, hand the robot
    /// part to the executive, and only if both accept, put it in force.
    /// Otherwise the old configuration stays and the reason is logged,
    /// published and shown in `status`.
    pub async fn reload(&self) -> Result<u64, CommandError> {
        let _serial = self.reload_lock.lock().await;
        self.notifier.reloading("reloading configuration");
        let path = self.config_path.clone();
        let loaded = match tokio::task::spawn_blocking(move || Config::load(&path)).await {
            Ok(r) => r.map_err(|e| e.to_string()),
            Err(e) => Err(format!("loading the configuration: {e}")),
        };
        let outcome = match loaded {
            Err(e) => Err(e),
            Ok(mut config) => {
                config.socket.path = self.boot.socket.path.clone();
                let robot = config.robot.clone();
                match self.host.call(move |e| e.reconfigure(&robot)).await {
                    Ok(Ok(())) => Ok(config),
                    Ok(Err(e)) | Err(e) => Err(e.message),
                }
            }
        };
        let at = self.started.elapsed().as_secs_f64();
        let result = match outcome {
            Ok(config) => {
                let pending = config.restart_only_changes(&self.boot);
                if !pending.is_empty() {
                    warn!("reloaded; these keys take effect at restart: {}", pending.join(", "));
                }
                *self.settings.write().unwrap_or_else(|p| p.into_inner()) = Arc::new(Settings::new(config));
                let mut r = self.reload.lock().unwrap_or_else(|p| p.into_inner());
                r.generation += 1;
                r.last = Some(json!({"ok": true, "at_uptime_s": at}));
                r.pending_restart = pending;
                info!("configuration {} reloaded (generation {})", self.config_path.display(), r.generation);
                self.events.publish(&Event::ConfigReloaded { generation: r.generation });
                self.notifier.ready(&format!("serving; configuration generation {}", r.generation));
                Ok(r.generation)
            }
            Err(reason) => {
                warn!("configuration rejected, keeping the previous one: {reason}");
                self.reload.lock().unwrap_or_else(|p| p.into_inner()).last =
                    Some(json!({"ok": false, "at_uptime_s": at, "error": reason}));
                self.events.publish(&Event::ConfigRejected { reason: reason.clone() });
                self.notifier.ready(&format!("serving; configuration rejected: {reason}"));
                Err(CommandError::new(ErrorCode::ConfigRejected, reason))
            }
        };
        result
    }
}

/// robeld's main: returns the process exit code.
pub fn run(options: Options) -> i32 {
    let mut config = match Config::load(&options.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("robeld: {e}");
            return 2;
        }
    };
    if let Some(s) = &options.socket {
        config.socket.path = s.clone();
    }
    logging::init(options.log_format.unwrap_or(config.log.format), &config.log.level);
    let runtime =
        tokio::runtime::Builder::new_multi_thread().worker_threads(2).thread_name("robeld").enable_all().build();
    let runtime = match runtime {
        Ok(r) => r,
        Err(e) => {
            error!("cannot start the async runtime: {e}");
            return 1;
        }
    };
    let code = runtime.block_on(serve(options, config));
    runtime.shutdown_timeout(Duration::from_secs(1));
    code
}

async fn serve(options: Options, config: Config) -> i32 {
    let notifier = Notifier::from_env();
    let started = Instant::now();
    let events = EventBus::new(started);
    let settings = Settings::new(config.clone());
    if let Err(e) = std::fs::create_dir_all(&settings.state_dir) {
        error!("state directory {}: {e}", settings.state_dir.display());
        notifier.status(&format!("state directory {}: {e}", settings.state_dir.display()));
        return 1;
    }
    // Held until serve returns: the daemon's life.
    let _lock = match StateLock::acquire(&settings.state_dir) {
        Ok(l) => l,
        Err(e) => {
            error!("{e}");
            notifier.status(&format!("cannot start: {e}"));
            return 1;
        }
    };
    let executive = match attach(&config) {
        Ok(e) => e,
        Err(e) => {
            error!("{e}");
            notifier.status(&format!("cannot start: {e}"));
            return 1;
        }
    };
    let host = match ExecutiveHost::spawn(executive, events.clone()) {
        Ok(h) => h,
        Err(e) => {
            error!("cannot start the executive's thread: {e}");
            return 1;
        }
    };
    // systemd's socket when activated by robeld.socket, else our own
    let bound = match server::inherited_listener() {
        Ok(Some((listener, path))) => {
            info!("listening on {}, passed by systemd (socket activation)", path.display());
            Ok((listener, path, true))
        }
        Ok(None) => {
            let path = config.socket.resolved_path();
            server::bind(&path, &config.socket.group).map(|l| (l, path, false))
        }
        Err(e) => Err(e),
    };
    let (listener, socket_path, activated) = match bound {
        Ok(l) => l,
        Err(e) => {
            error!("{e}");
            notifier.status(&format!("cannot listen: {e}"));
            let _ = host.shutdown().await;
            return 1;
        }
    };
    let mut signals = match Signals::install() {
        Ok(s) => s,
        Err(e) => {
            error!("cannot install signal handlers: {e}");
            return 1;
        }
    };
    let watchdog = if config.watchdog.enabled { watchdog_interval() } else { None };
    let daemon = Arc::new(Daemon {
        host,
        events,
        notifier,
        started,
        config_path: options.config.clone(),
        socket_path: socket_path.clone(),
        watchdog,
        clients: AtomicUsize::new(0),
        shutdown: tokio::sync::Notify::new(),
        boot: config,
        settings: RwLock::new(Arc::new(settings)),
        reload: Mutex::new(ReloadRecord::default()),
        reload_lock: tokio::sync::Mutex::new(()),
    });
    let accept = tokio::spawn(server::accept_loop(listener, daemon.clone()));
    daemon.notifier.ready(&format!("serving on {}", socket_path.display()));
    // After READY=1: the watchdog's first ping is immediate and must not come first.
    if let Some(interval) = watchdog {
        tokio::spawn(keep_watchdog(daemon.clone(), interval));
    }
    info!("robeld {} ready on {} (protocol {PROTOCOL_VERSION})", env!("CARGO_PKG_VERSION"), socket_path.display());

    let mut code = 0;
    loop {
        tokio::select! {
            s = signals.next() => match s {
                DaemonSignal::Terminate => { info!("stopping on signal"); break; }
                DaemonSignal::Reload => {
                    let d = daemon.clone();
                    tokio::spawn(async move { let _ = d.reload().await; });
                }
            },
            _ = daemon.shutdown.notified() => { info!("stopping on request"); break; }
            why = daemon.host.stopped() => { error!("{why}; stopping"); code = 1; break; }
        }
    }
    daemon.notifier.stopping("stopping: robot stopped, flushing learned data");
    daemon.events.publish(&Event::ShuttingDown);
    accept.abort();
    if let Err(e) = daemon.host.shutdown().await {
        error!("stopping the executive: {}", e.message);
        code = 1;
    }
    // an activated socket is systemd's: it stays for the next start
    if !activated {
        if let Err(e) = std::fs::remove_file(&socket_path) {
            warn!("removing {}: {e}", socket_path.display());
        }
    }
    info!("robeld stopped");
    code
}

/// Pings the systemd watchdog at half its interval, but only while the
/// executive's thread answers within a quarter of it: a stuck executive
/// stops the pings and systemd restarts the daemon.
async fn keep_watchdog(daemon: Arc<Daemon>, interval: Duration) {
    let period = interval / 2;
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        match tokio::time::timeout(interval / 4, daemon.host.call(|_| ())).await {
            Ok(Ok(())) => daemon.notifier.watchdog(),
            Ok(Err(e)) => warn!("watchdog ping withheld: {}", e.message),
            Err(_) => warn!("watchdog ping withheld: the executive has not answered for {:?}", interval / 4),
        }
    }
}
