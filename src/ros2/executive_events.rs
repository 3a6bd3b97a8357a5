//! What robel's executive is doing, for the ROS 2 side: the bridge
//! subscribes to robeld's event stream (`subscribe` on the command socket,
//! docs/protocol.md) and keeps the modality switches and control-state
//! changes, which [`Citizen`](super::citizen::Citizen) publishes as
//! `std_msgs/String`. robeld may start after the bridge or restart: the
//! follower reconnects every second until the bridge stops.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::Duration;

use serde_json::Value;

/// An event of robeld's that the ROS 2 side is told of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ExecutiveEvent {
    /// The modality now running (`modality_switched`'s `to`).
    Modality(String),
    /// The control state's key (`control_state_changed`'s `state`).
    ControlState(String),
}

/// The event of one line of robeld's stream; `None` for replies and for
/// events the ROS 2 side is not told of.
pub fn parse_event(line: &str) -> Option<ExecutiveEvent> {
    let v: Value = serde_json::from_str(line.trim_end()).ok()?;
    match v.get("event")?.as_str()? {
        "modality_switched" => Some(ExecutiveEvent::Modality(v.get("to")?.as_str()?.to_string())),
        "control_state_changed" => {
            let state = v.get("state")?;
            // the key as robeld sends it; any other form as its JSON
            Some(ExecutiveEvent::ControlState(state.as_str().map_or_else(|| state.to_string(), str::to_string)))
        }
        _ => None,
    }
}

/// Follows robeld's events on `socket` until `stop` is set, sending the
/// ones [`parse_event`] keeps to `events`; reconnects after robeld went
/// away. Returns when `stop` is set or the receiver is gone.
pub fn follow(socket: &Path, stop: &AtomicBool, events: &Sender<ExecutiveEvent>) {
    let mut warned = false;
    while !stop.load(Ordering::Relaxed) {
        match follow_once(socket, stop, events) {
            Ok(FollowEnd::Stopped) => return,
            Ok(FollowEnd::Closed) => tracing::info!("robeld at {} closed its event stream", socket.display()),
            Err(e) if !warned => {
                tracing::info!("robeld's events at {}: {e}; retrying every second", socket.display());
                warned = true;
            }
            Err(_) => {}
        }
        std::thread::sleep(Duration::from_secs(1));
    }
}

enum FollowEnd {
    Stopped,
    Closed,
}

fn follow_once(socket: &Path, stop: &AtomicBool, events: &Sender<ExecutiveEvent>) -> std::io::Result<FollowEnd> {
    let stream = UnixStream::connect(socket)?;
    // wakes the read now and then to look at `stop`
    stream.set_read_timeout(Some(Duration::from_millis(200)))?;
    (&stream).write_all(b"{\"cmd\": \"subscribe\", \"id\": 1}\n")?;
    let mut reader = BufReader::new(&stream);
    let mut line = String::new();
    while !stop.load(Ordering::Relaxed) {
        match reader.read_line(&mut line) {
            Ok(0) => return Ok(FollowEnd::Closed),
            Ok(_) => {
                if let Some(e) = parse_event(&line) {
                    if events.send(e).is_err() {
                        return Ok(FollowEnd::Stopped);
                    }
                }
                line.clear();
            }
            // a timeout keeps the partial line in `line`
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(FollowEnd::Stopped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switches_and_states_are_kept_and_the_rest_is_not() {
        let switched = r#"{"event": "modality_switched", "seq": 13, "uptime_s": 31.0, "from": "M1", "to": "M2", "reason": "policy"}"#;
        assert_eq!(parse_event(switched), Some(ExecutiveEvent::Modality("M2".into())));
        let state =
            r#"{"event": "control_state_changed", "seq": 14, "uptime_s": 31.0, "state": "clutter=high,modality=M2"}"#;
        assert_eq!(parse_event(state), Some(ExecutiveEvent::ControlState("clutter=high,modality=M2".into())));
        let structured = r#"{"event": "control_state_changed", "state": {"clutter": "high"}}"#;
        assert_eq!(parse_event(structured), Some(ExecutiveEvent::ControlState(r#"{"clutter":"high"}"#.into())));
        for other in [
            r#"{"ok": true, "id": 1, "subscribed": true}"#,
            r#"{"event": "task_started", "seq": 12, "task": 3}"#,
            r#"{"event": "modality_switched", "to": 7}"#,
            "not json",
        ] {
            assert_eq!(parse_event(other), None, "{other}");
        }
    }

    #[test]
    fn events_are_followed_across_a_restart_of_robeld() {
        use std::os::unix::net::UnixListener;
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robeld.sock");
        let stop = AtomicBool::new(false);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::scope(|scope| {
            scope.spawn(|| follow(&socket, &stop, &tx));
            // robeld comes up after the bridge, sends one switch and goes away; then again
            for to in ["M1", "M2"] {
                std::thread::sleep(Duration::from_millis(300));
                let listener = UnixListener::bind(&socket).unwrap();
                let (mut conn, _) = listener.accept().unwrap();
                let mut request = String::new();
                BufReader::new(&conn).read_line(&mut request).unwrap();
                assert!(request.contains("subscribe"), "{request}");
                writeln!(conn, r#"{{"ok": true, "id": 1, "subscribed": true}}"#).unwrap();
                writeln!(conn, r#"{{"event": "modality_switched", "from": null, "to": "{to}", "reason": "policy"}}"#)
                    .unwrap();
                let got = rx.recv_timeout(Duration::from_secs(5)).unwrap();
                assert_eq!(got, ExecutiveEvent::Modality(to.into()));
                drop(conn);
                drop(listener);
                std::fs::remove_file(&socket).unwrap();
            }
            stop.store(true, Ordering::SeqCst);
        });
    }
}
