//! The command socket: binding it (mode 0660, in a directory only the
//! daemon's uid or root may write, stale socket removed, a live one refused), accepting clients within `socket.max_clients`, checking
//! each peer's credentials, and serving JSON-line requests until the client
//! leaves, or until it times out: a started line must end within
//! `socket.read_timeout_s` (and a reply must be taken within as long), and a connection that sends nothing for
//! `socket.idle_timeout_s` is closed (subscribers are exempt); a reserve
//! beyond `socket.max_clients` is kept for root and the daemon's own uid.
//! A bad request gets an error reply and the connection stays
//! usable; a line over `socket.max_line_bytes` gets an error reply and the
//! connection is closed; neither disturbs other clients.

use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, FileTypeExt};
use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use serde_json::{json, Map};
use tokio::io::{AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::broadcast;
use tracing::{debug, info, warn};

use super::config::AUTOMATON_DIR;
use super::events::lagged_line;
use super::exports::{check_requested, write_export};
use super::lines::{LineError, LineReader};
use super::members::RequestId;
use super::protocol::{
    error_line, ok_line, ok_with, parse_request, CommandError, ErrorCode, Request, COMMANDS, PROTOCOL_VERSION,
};
use super::security::{check_socket_dir, current_uid, peer_groups, secure_socket_file, Role};
use super::service::Daemon;
use crate::error::{Error, Result};

/// Binds the socket at `path`: creates its directory (0750) if missing,
/// refuses a directory another user owns or may write, removes a stale socket, refuses a path where a daemon answers or where a
/// non-socket file stands, then sets mode 0660 and the group.
pub fn bind(path: &Path, group: &str) -> Result<UnixListener> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o750)
            .create(dir)
            .map_err(|e| Error::file(dir, format!("cannot create the socket's directory: {e}")))?;
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        check_socket_dir(dir)?;
    }
    if let Ok(meta) = path.symlink_metadata() {
        if !meta.file_type().is_socket() {
            return Err(Error::file(path, "exists and is not a socket; refusing to replace it"));
        }
        if std::os::unix::net::UnixStream::connect(path).is_ok() {
            return Err(Error::file(path, "another daemon is listening on this socket"));
        }
        std::fs::remove_file(path).map_err(|e| Error::file(path, format!("cannot remove the stale socket: {e}")))?;
    }
    let listener = UnixListener::bind(path).map_err(|e| Error::file(path, format!("cannot listen: {e}")))?;
    secure_socket_file(path, group)?;
    Ok(listener)
}

/// The listening socket systemd passed (socket activation, `robeld.socket`:
/// `$LISTEN_FDS` / `$LISTEN_PID`), with its path; `None` when none was.
/// More than one socket, or one that is not a listening Unix stream socket,
/// is an error naming what was passed.
pub fn inherited_listener() -> Result<Option<(UnixListener, std::path::PathBuf)>> {
    use std::os::fd::FromRawFd;
    let fds: Vec<i32> =
        sd_notify::listen_fds().map_err(|e| Error::invalid(format!("socket activation: {e}")))?.collect();
    let fd = match fds[..] {
        [] => return Ok(None),
        [fd] => fd,
        _ => {
            return Err(Error::invalid(format!(
            "socket activation: systemd passed {} sockets; robeld listens on one (ListenStream= once in robeld.socket)",
            fds.len()
        )))
        }
    };
    // SAFETY: systemd hands this descriptor to the process, and nothing else here owns it.
    let std_listener = unsafe { std::os::unix::net::UnixListener::from_raw_fd(fd) };
    let path =
        std_listener.local_addr().ok().and_then(|a| a.as_pathname().map(Path::to_path_buf)).ok_or_else(|| {
            Error::invalid(format!("socket activation: descriptor {fd} is not a Unix socket with a path"))
        })?;
    std_listener.set_nonblocking(true).map_err(|e| Error::file(&path, format!("socket activation: {e}")))?;
    let listener =
        UnixListener::from_std(std_listener).map_err(|e| Error::file(&path, format!("socket activation: {e}")))?;
    Ok(Some((listener, path)))
}

/// Accepts clients until the task is aborted. Beyond `socket.max_clients`,
/// `socket.reserved_clients` more are accepted from root and the daemon's
/// own uid only, so that they can always get in.
pub async fn accept_loop(listener: UnixListener, daemon: Arc<Daemon>) {
    let own_uid = current_uid();
    loop {
        let stream = match listener.accept().await {
            Ok((s, _)) => s,
            Err(e) => {
                warn!("accept: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                continue;
            }
        };
        let socket = daemon.settings().config.socket.clone();
        let privileged = stream.peer_cred().is_ok_and(|c| c.uid() == 0 || c.uid() == own_uid);
        let bound = socket.max_clients + if privileged { socket.reserved_clients } else { 0 };
        if daemon.clients.fetch_add(1, Ordering::SeqCst) >= bound {
            daemon.clients.fetch_sub(1, Ordering::SeqCst);
            let e = CommandError::new(
                ErrorCode::TooManyClients,
                format!(
                    "the daemon serves at most {} clients ({} more for root and its own uid)",
                    socket.max_clients, socket.reserved_clients
                ),
            );
            tokio::spawn(refuse(stream, e));
            continue;
        }
        let d = daemon.clone();
        tokio::spawn(async move {
            serve(stream, &d).await;
            d.clients.fetch_sub(1, Ordering::SeqCst);
        });
    }
}

async fn refuse(mut stream: UnixStream, error: CommandError) {
    let _ = stream.write_all(error_line(&None, &error).as_bytes()).await;
    let _ = stream.shutdown().await;
}

/// What a request asks of the connection besides its reply.
enum After {
    Continue,
    Subscribe,
    Shutdown,
}

async fn serve(stream: UnixStream, daemon: &Daemon) {
    let settings = daemon.settings();
    let cred = match stream.peer_cred() {
        Ok(c) => c,
        Err(e) => {
            warn!("peer credentials: {e}");
            return;
        }
    };
    let mut groups = vec![cred.gid()];
    groups.extend(peer_groups(stream.as_raw_fd()).into_iter().filter(|&g| g != cred.gid()));
    let role = match settings.policy.check(cred.uid(), &groups) {
        Ok(role) => role,
        Err(e) => {
            info!("refused peer uid {} groups {groups:?} pid {:?}", cred.uid(), cred.pid());
            refuse(stream, e).await;
            return;
        }
    };
    let peer = Peer { uid: cred.uid(), role };
    debug!("client uid {} pid {:?} connected", cred.uid(), cred.pid());
    let limit = settings.config.socket.max_line_bytes;
    let (read_timeout, idle_timeout) = (settings.config.socket.read_timeout(), settings.config.socket.idle_timeout());
    drop(settings);
    let (rd, mut wr) = stream.into_split();
    let mut lines = LineReader::new(BufReader::new(rd), limit);
    let mut events: Option<broadcast::Receiver<Arc<str>>> = None;
    let mut last_request = Instant::now();
    loop {
        // Wake at the deadline in force, and at least every read timeout to
        // notice a line begun meanwhile.
        let now = Instant::now();
        let deadline = match (lines.line_began(), idle_timeout) {
            (Some(began), _) => began + read_timeout,
            (None, Some(idle)) if events.is_none() => last_request + idle,
            (None, _) => now + read_timeout,
        };
        let line = tokio::select! {
            l = lines.next_line() => l,
            _ = tokio::time::sleep_until(deadline.min(now + read_timeout).into()) => {
                let now = Instant::now();
                let expired = match lines.line_began() {
                    Some(began) if now >= began + read_timeout => Some(format!(
                        "a request line was begun {:.1} s ago and has not ended (socket.read_timeout_s = {}); closing",
                        (now - began).as_secs_f64(), read_timeout.as_secs_f64()
                    )),
                    None if events.is_none() && idle_timeout.is_some_and(|i| now >= last_request + i) => Some(format!(
                        "no request for {:.1} s (socket.idle_timeout_s); closing",
                        (now - last_request).as_secs_f64()
                    )),
                    _ => None,
                };
                if let Some(message) = expired {
                    debug!("client uid {}: {message}", cred.uid());
                    let e = CommandError::new(ErrorCode::Timeout, message);
                    let _ = wr.write_all(error_line(&None, &e).as_bytes()).await;
                    let _ = wr.shutdown().await;
                    return;
                }
                continue;
            }
            ev = next_event(&mut events) => {
                let text = match ev {
                    Ok(line) => line.to_string(),
                    Err(broadcast::error::RecvError::Lagged(n)) => lagged_line(n),
                    Err(broadcast::error::RecvError::Closed) => { events = None; continue; }
                };
                if !send(&mut wr, text.as_bytes(), read_timeout).await { return; }
                continue;
            }
        };
        let line = match line {
            Ok(Some(l)) => l,
            Ok(None) => return,
            Err(LineError::TooLong { limit }) => {
                let e = CommandError::new(
                    ErrorCode::LineTooLong,
                    format!("a request line may not exceed {limit} bytes; closing"),
                );
                let _ = wr.write_all(error_line(&None, &e).as_bytes()).await;
                let _ = wr.shutdown().await;
                return;
            }
            Err(LineError::Io(e)) => {
                debug!("client read: {e}");
                return;
            }
        };
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        last_request = Instant::now();
        let (reply, after) = handle(daemon, &line, &peer).await;
        if !send(&mut wr, reply.as_bytes(), read_timeout).await {
            return;
        }
        match after {
            After::Continue => {}
            After::Subscribe => {
                if events.is_none() {
                    events = Some(daemon.events.subscribe());
                }
            }
            After::Shutdown => daemon.shutdown.notify_one(),
        }
    }
}

/// Writes a line; false when the client is gone or has not taken it within
/// `limit` (a client that stops reading must not hold its slot for ever).
async fn send(wr: &mut tokio::net::unix::OwnedWriteHalf, bytes: &[u8], limit: std::time::Duration) -> bool {
    match tokio::time::timeout(limit, wr.write_all(bytes)).await {
        Ok(Ok(())) => true,
        Ok(Err(_)) => false,
        Err(_) => {
            debug!("a client has not read its replies for {limit:?}; closing");
            false
        }
    }
}

async fn next_event(
    events: &mut Option<broadcast::Receiver<Arc<str>>>,
) -> Result<Arc<str>, broadcast::error::RecvError> {
    match events {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}

/// Who is on the other end of a connection.
struct Peer {
    uid: u32,
    role: Role,
}

/// Answers one request line.
async fn handle(daemon: &Daemon, line: &[u8], peer: &Peer) -> (String, After) {
    let (id, request) = match parse_request(line) {
        Ok(r) => r,
        Err((id, e)) => return (error_line(&id, &e), After::Continue),
    };
    if request.role() > peer.role {
        let e = CommandError::new(
            ErrorCode::PermissionDenied,
            format!(
                "command \"{}\"{} needs the {} role; uid {} has the {} role (see [access] in the daemon's configuration)",
                request.name(),
                if matches!(request, Request::Automaton { .. }) { " with export or file" } else { "" },
                request.role().name(),
                peer.uid,
                peer.role.name()
            ),
        );
        return (error_line(&id, &e), After::Continue);
    }
    let reply = |r: Result<String, CommandError>| match r {
        Ok(s) => s,
        Err(e) => error_line(&id, &e),
    };
    let host = &daemon.host;
    let out = match request {
        Request::Version => Ok(ok_line(
            &id,
            Map::from_iter([
                ("daemon".to_string(), json!(env!("CARGO_PKG_VERSION"))),
                ("protocol".to_string(), json!(PROTOCOL_VERSION)),
                ("commands".to_string(), json!(COMMANDS)),
            ]),
        )),
        Request::Status => Ok(ok_with(&id, "status", daemon.status())),
        Request::Navigate { target } => {
            host.call(move |e| e.navigate(target)).await.and_then(|r| r).map(|t| ok_with(&id, "task", json!(t)))
        }
        Request::Cancel => host.call(|e| e.cancel()).await.and_then(|r| r).map(|()| ok_line(&id, Map::new())),
        Request::Modalities => host.call(|e| e.modalities()).await.map(|v| ok_with(&id, "modalities", v)),
        Request::ForceModality { name } => {
            let shown = json!(name);
            host.call(move |e| e.force_modality(name)).await.and_then(|r| r).map(|()| ok_with(&id, "forced", shown))
        }
        Request::Learning { on } => {
            host.call(move |e| e.set_learning(on)).await.and_then(|r| r).map(|()| ok_with(&id, "learning", json!(on)))
        }
        Request::Automaton { export, file } => automaton(daemon, &id, export, file).await,
        Request::Explain => host.call(|e| e.explain()).await.and_then(|r| r).map(|v| ok_with(&id, "explain", v)),
        Request::Actors => host.call(|e| e.actors()).await.map(|v| ok_with(&id, "actors", v)),
        Request::Fleet => host.call(|e| e.fleet()).await.map(|v| ok_with(&id, "fleet", v)),
        Request::Subscribe => return (ok_with(&id, "subscribed", json!(true)), After::Subscribe),
        Request::Reload => daemon.reload().await.map(|g| ok_with(&id, "generation", json!(g))),
        Request::Shutdown => return (ok_with(&id, "stopping", json!(true)), After::Shutdown),
    };
    (reply(out), After::Continue)
}

/// `automaton`: the statistics or the export as a reply, or the export
/// written to a file in the exports folder (`super::exports`).
async fn automaton(
    daemon: &Daemon,
    id: &Option<RequestId>,
    export: bool,
    file: Option<String>,
) -> Result<String, CommandError> {
    if let Some(f) = &file {
        check_requested(f)?;
    }
    let view = Request::automaton_view(export || file.is_some());
    let value = daemon.host.call(move |e| e.automaton(view)).await??;
    let Some(requested) = file else {
        return Ok(ok_with(id, "automaton", value));
    };
    let state_dir = daemon.settings().state_dir.clone();
    let text = serde_json::to_string_pretty(&value).unwrap_or_default();
    let bytes = text.len();
    let protected = state_dir.join(AUTOMATON_DIR);
    let shown = requested.clone();
    let path = tokio::task::spawn_blocking(move || write_export(&state_dir, &protected, &requested, text.as_bytes()))
        .await
        .map_err(|e| CommandError::new(ErrorCode::ExecutiveFailed, format!("writing the export \"{shown}\": {e}")))??;
    Ok(ok_line(id, Map::from_iter([("file".to_string(), json!(path)), ("bytes".to_string(), json!(bytes))])))
}
