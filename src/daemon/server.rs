//! The command socket: binding it (mode 0660, in a directory only the
//! daemon's uid or root may write, stale socket removed, a live one refused), accepting clients within `socket.max_clients`, checking
//! each peer's credentials, and serving JSON-line requests until the client
//! leaves. A bad request gets an error reply and the connection stays
//! usable; a line over `socket.max_line_bytes` gets an error reply and the
//! connection is closed; neither disturbs other clients.

use std::os::unix::fs::{DirBuilderExt, FileTypeExt};
use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::Arc;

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
use super::security::{check_socket_dir, secure_socket_file};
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

/// Accepts clients until the task is aborted.
pub async fn accept_loop(listener: UnixListener, daemon: Arc<Daemon>) {
    loop {
        let stream = match listener.accept().await {
            Ok((s, _)) => s,
            Err(e) => {
                warn!("accept: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                continue;
            }
        };
        let max = daemon.settings().config.socket.max_clients;
        if daemon.clients.fetch_add(1, Ordering::SeqCst) >= max {
            daemon.clients.fetch_sub(1, Ordering::SeqCst);
            let e = CommandError::new(ErrorCode::TooManyClients, format!("the daemon serves at most {max} clients"));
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
    if let Err(e) = settings.policy.check(cred.uid(), cred.gid()) {
        info!("refused peer uid {} gid {} pid {:?}", cred.uid(), cred.gid(), cred.pid());
        refuse(stream, e).await;
        return;
    }
    debug!("client uid {} pid {:?} connected", cred.uid(), cred.pid());
    let limit = settings.config.socket.max_line_bytes;
    drop(settings);
    let (rd, mut wr) = stream.into_split();
    let mut lines = LineReader::new(BufReader::new(rd), limit);
    let mut events: Option<broadcast::Receiver<Arc<str>>> = None;
    loop {
        let line = tokio::select! {
            l = lines.next_line() => l,
            ev = next_event(&mut events) => {
                let text = match ev {
                    Ok(line) => line.to_string(),
                    Err(broadcast::error::RecvError::Lagged(n)) => lagged_line(n),
                    Err(broadcast::error::RecvError::Closed) => { events = None; continue; }
                };
                if wr.write_all(text.as_bytes()).await.is_err() { return; }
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
        let (reply, after) = handle(daemon, &line).await;
        if wr.write_all(reply.as_bytes()).await.is_err() {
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

async fn next_event(
    events: &mut Option<broadcast::Receiver<Arc<str>>>,
) -> Result<Arc<str>, broadcast::error::RecvError> {
    match events {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}

/// Answers one request line.
async fn handle(daemon: &Daemon, line: &[u8]) -> (String, After) {
    let (id, request) = match parse_request(line) {
        Ok(r) => r,
        Err((id, e)) => return (error_line(&id, &e), After::Continue),
    };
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
