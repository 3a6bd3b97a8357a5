//! The command-socket protocol (`docs/protocol.md`): JSON lines over a Unix
//! stream socket. A request is one object whose `cmd` names it, with an
//! optional `id` echoed back and an optional `protocol` version; a reply is
//! one line, `{"ok": true, ...}` or `{"ok": false, "error": {"code", "message"}}`.
//!
//! ```
//! use robel::daemon::protocol::{parse_request, Request};
//! let (id, req) = parse_request(br#"{"cmd": "status", "id": 7}"#).unwrap();
//! assert_eq!(req, Request::Status);
//! assert_eq!(id.unwrap().json(), "7");
//! ```
//!
//! This module only parses and formats; it does no I/O and knows nothing of
//! the executive beyond the types of the arguments.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::executive::{AutomatonView, NavTarget};
use super::members::{members, RequestId};
use super::security::Role;
use crate::error::json_kind;

/// The protocol version this daemon speaks. A request may carry
/// `"protocol": N`; any other N is refused with `unsupported_protocol`.
pub const PROTOCOL_VERSION: u64 = 1;

/// Every command name, in the order `docs/protocol.md` lists them.
pub const COMMANDS: &[&str] = &[
    "version",
    "status",
    "navigate",
    "cancel",
    "modalities",
    "force_modality",
    "learning",
    "automaton",
    "explain",
    "actors",
    "fleet",
    "subscribe",
    "reload",
    "shutdown",
];

/// A request, as parsed by the daemon and written by [`super::client::Client::send`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum Request {
    /// The daemon's and the protocol's versions.
    Version,
    /// Daemon state and the executive's status (pose, modality, task, learning, time).
    Status,
    /// Start navigating to a cell (`"target": "corridor"`) or a point (`"target": {"x_m": 1, "y_m": 2}`).
    Navigate { target: NavTarget },
    /// Cancel the current task.
    Cancel,
    /// The configured modalities.
    Modalities,
    /// Force one modality (`"name": "M2"`), or give the choice back to the policy (`"name": null`).
    ForceModality {
        #[serde(default)]
        name: Option<String>,
    },
    /// Turn learning on or off.
    Learning { on: bool },
    /// The control automaton: statistics, or its full export (`"export": true`),
    /// optionally written to `file`, a relative path under the state directory.
    Automaton {
        #[serde(default)]
        export: bool,
        #[serde(default)]
        file: Option<String>,
    },
    /// Why the current modality was chosen.
    Explain,
    /// Per-actor statistics.
    Actors,
    /// The fleet: peers, their sequence numbers and lag, what was refused.
    Fleet,
    /// Turn this connection into a stream of event lines (replies to further requests interleave).
    Subscribe,
    /// Reload and validate the configuration file, as SIGHUP does.
    Reload,
    /// Stop the robot, flush learned data and exit.
    Shutdown,
}

impl Request {
    /// The role a peer needs for this request: reading (status, events, the
    /// automaton's statistics) or control (anything that acts, or writes or
    /// hands out the learned automaton).
    pub fn role(&self) -> Role {
        match self {
            Request::Version
            | Request::Status
            | Request::Modalities
            | Request::Explain
            | Request::Actors
            | Request::Fleet
            | Request::Subscribe
            | Request::Automaton { export: false, file: None } => Role::ReadOnly,
            _ => Role::Control,
        }
    }

    /// The command's name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            Request::Version => "version",
            Request::Status => "status",
            Request::Navigate { .. } => "navigate",
            Request::Cancel => "cancel",
            Request::Modalities => "modalities",
            Request::ForceModality { .. } => "force_modality",
            Request::Learning { .. } => "learning",
            Request::Automaton { .. } => "automaton",
            Request::Explain => "explain",
            Request::Actors => "actors",
            Request::Fleet => "fleet",
            Request::Subscribe => "subscribe",
            Request::Reload => "reload",
            Request::Shutdown => "shutdown",
        }
    }

    /// The automaton view the request asks for.
    pub fn automaton_view(export: bool) -> AutomatonView {
        if export {
            AutomatonView::Export
        } else {
            AutomatonView::Stats
        }
    }
}

/// Why a request failed. Serialized in snake_case (`"no_robot"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// The line is not a JSON object, or its fields do not fit the command.
    BadRequest,
    /// `cmd` is missing or names no command.
    UnknownCommand,
    /// The request carries a protocol version this daemon does not speak.
    UnsupportedProtocol,
    /// A line exceeded the maximum length; the connection is closed.
    LineTooLong,
    /// The peer's uid and gid are not allowed; the connection is closed.
    PermissionDenied,
    /// The daemon already serves its maximum number of clients; the connection is closed.
    TooManyClients,
    /// A started line did not end within `socket.read_timeout_s`, or the
    /// connection sent nothing for `socket.idle_timeout_s`; the connection is closed.
    Timeout,
    /// No robot is attached to the daemon.
    NoRobot,
    /// The navigation target is unknown or unreachable.
    InvalidTarget,
    /// No modality has that name.
    UnknownModality,
    /// The executive cannot do that now (e.g. a task is already running).
    Busy,
    /// A path names a place outside the configured directories.
    PathNotAllowed,
    /// The configuration file was rejected; the old one is kept.
    ConfigRejected,
    /// The daemon is shutting down.
    ShuttingDown,
    /// The executive failed while doing what was asked.
    ExecutiveFailed,
}

/// A refusal or failure, sent as `{"ok": false, "error": {"code", "message"}}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{code:?}: {message}")]
pub struct CommandError {
    pub code: ErrorCode,
    pub message: String,
}

impl CommandError {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        CommandError { code, message: message.into() }
    }
}

impl From<crate::Error> for CommandError {
    fn from(e: crate::Error) -> Self {
        CommandError::new(ErrorCode::ExecutiveFailed, e.to_string())
    }
}

/// Parses one line (without its newline) into the request's `id` and the
/// request. On failure the `id` is still returned when the line had one, so
/// the error reply can carry it.
pub fn parse_request(line: &[u8]) -> Result<(Option<RequestId>, Request), (Option<RequestId>, CommandError)> {
    let bad = |m: String| CommandError::new(ErrorCode::BadRequest, m);
    let text = std::str::from_utf8(line).map_err(|e| (None, bad(format!("the line is not UTF-8: {e}"))))?;
    let value: Value = serde_json::from_str(text).map_err(|e| (None, bad(format!("invalid JSON: {e}"))))?;
    let Value::Object(mut object) = value else {
        return Err((None, bad(format!("expected a JSON object, found {}", json_kind(&value)))));
    };
    let written = members(text).unwrap_or_default();
    let id = written.iter().find(|(k, _)| k == "id").map(|(_, v)| RequestId::new(v));
    object.remove("id");
    for (i, (key, _)) in written.iter().enumerate() {
        if written[..i].iter().any(|(k, _)| k == key) {
            let id = if key == "id" { None } else { id };
            return Err((id, bad(format!("key '{key}' appears more than once"))));
        }
    }
    if let Some(v) = object.remove("protocol") {
        if v.as_u64() != Some(PROTOCOL_VERSION) {
            let e = CommandError::new(
                ErrorCode::UnsupportedProtocol,
                format!("protocol {v} is not spoken here; this daemon speaks protocol {PROTOCOL_VERSION}"),
            );
            return Err((id, e));
        }
    }
    match object.get("cmd") {
        None => return Err((id, CommandError::new(ErrorCode::UnknownCommand, "missing key 'cmd'"))),
        Some(Value::String(c)) if !COMMANDS.contains(&c.as_str()) => {
            let e = CommandError::new(
                ErrorCode::UnknownCommand,
                format!("unknown command \"{c}\"; expected one of {}", COMMANDS.join(", ")),
            );
            return Err((id, e));
        }
        Some(Value::String(_)) => {}
        Some(other) => {
            let e = CommandError::new(
                ErrorCode::UnknownCommand,
                format!("key 'cmd': expected a string, found {}", json_kind(other)),
            );
            return Err((id, e));
        }
    }
    let cmd = object["cmd"].as_str().unwrap_or_default().to_string();
    if let Some(extra) = object.keys().find(|k| *k != "cmd" && !fields_of(&cmd).contains(&k.as_str())) {
        let allowed = fields_of(&cmd);
        let expected = if allowed.is_empty() { "no arguments".to_string() } else { allowed.join(", ") };
        return Err((id, bad(format!("command \"{cmd}\": unknown key '{extra}' (expected {expected})"))));
    }
    if let Some(Value::Object(target)) = object.get("target").filter(|_| cmd == "navigate") {
        if let Some(extra) = target.keys().find(|k| !["x_m", "y_m"].contains(&k.as_str())) {
            return Err((id, bad(format!("command \"navigate\": target: unknown key '{extra}' (expected x_m, y_m)"))));
        }
    }
    match serde_json::from_value::<Request>(Value::Object(object)) {
        Ok(req) => {
            if let Request::Navigate { target } = &req {
                if let Err(m) = target.check() {
                    return Err((id, CommandError::new(ErrorCode::InvalidTarget, m)));
                }
            }
            Ok((id, req))
        }
        Err(e) => Err((id, bad(format!("command \"{cmd}\": {e}")))),
    }
}

/// The argument keys each command takes (besides `cmd`, `id`, `protocol`).
fn fields_of(cmd: &str) -> &'static [&'static str] {
    match cmd {
        "navigate" => &["target"],
        "force_modality" => &["name"],
        "learning" => &["on"],
        "automaton" => &["export", "file"],
        _ => &[],
    }
}

/// A success reply: `{"ok": true, "id": ..., <fields>}` as one line with its newline.
pub fn ok_line(id: &Option<RequestId>, fields: Map<String, Value>) -> String {
    let mut m = Map::new();
    m.insert("ok".into(), Value::Bool(true));
    m.extend(fields);
    line_of(id, Value::Object(m))
}

/// A success reply carrying one named value (`{"ok": true, "status": {...}}`).
pub fn ok_with(id: &Option<RequestId>, key: &str, value: Value) -> String {
    ok_line(id, Map::from_iter([(key.to_string(), value)]))
}

/// An error reply: `{"ok": false, "id": ..., "error": {"code", "message"}}` as one line.
pub fn error_line(id: &Option<RequestId>, error: &CommandError) -> String {
    let mut m = Map::new();
    m.insert("ok".into(), Value::Bool(false));
    m.insert("error".into(), serde_json::to_value(error).unwrap_or(Value::Null));
    line_of(id, Value::Object(m))
}

/// The reply object as one line, with the id's text (as the client sent it) first.
fn line_of(id: &Option<RequestId>, v: Value) -> String {
    let body = v.to_string();
    let mut s = match (id, body.strip_prefix('{')) {
        (Some(id), Some(rest)) => format!("{{\"id\":{},{rest}", id.json()),
        _ => body,
    };
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn code_of(line: &str) -> ErrorCode {
        parse_request(line.as_bytes()).unwrap_err().1.code
    }

    #[test]
    fn parses_every_command_shape() {
        let cases = [
            (r#"{"cmd":"status"}"#, Request::Status),
            (
                r#"{"cmd":"navigate","target":"corridor"}"#,
                Request::Navigate { target: NavTarget::Cell("corridor".into()) },
            ),
            (
                r#"{"cmd":"navigate","target":{"x_m":1.5,"y_m":-2}}"#,
                Request::Navigate { target: NavTarget::Point { x_m: 1.5, y_m: -2.0 } },
            ),
            (r#"{"cmd":"force_modality","name":"M2"}"#, Request::ForceModality { name: Some("M2".into()) }),
            (r#"{"cmd":"force_modality","name":null}"#, Request::ForceModality { name: None }),
            (r#"{"cmd":"learning","on":false}"#, Request::Learning { on: false }),
            (r#"{"cmd":"automaton"}"#, Request::Automaton { export: false, file: None }),
            (
                r#"{"cmd":"automaton","export":true,"file":"a.json"}"#,
                Request::Automaton { export: true, file: Some("a.json".into()) },
            ),
            (r#"{"cmd":"subscribe","protocol":1}"#, Request::Subscribe),
        ];
        for (line, want) in cases {
            assert_eq!(parse_request(line.as_bytes()).unwrap().1, want, "{line}");
        }
    }

    #[test]
    fn id_is_returned_even_on_error() {
        let (id, e) = parse_request(br#"{"cmd":"fly","id":"a"}"#).unwrap_err();
        assert_eq!(id.unwrap().value(), json!("a"));
        assert_eq!(e.code, ErrorCode::UnknownCommand);
        assert!(e.message.contains("\"fly\""), "{}", e.message);
    }

    #[test]
    fn malformed_lines_get_codes_that_say_why() {
        assert_eq!(code_of("{not json"), ErrorCode::BadRequest);
        assert_eq!(code_of("[1,2]"), ErrorCode::BadRequest);
        assert_eq!(code_of(r#"{"id":1}"#), ErrorCode::UnknownCommand);
        assert_eq!(code_of(r#"{"cmd":3}"#), ErrorCode::UnknownCommand);
        assert_eq!(code_of(r#"{"cmd":"learning"}"#), ErrorCode::BadRequest);
        assert_eq!(code_of(r#"{"cmd":"status","extra":1}"#), ErrorCode::BadRequest);
        assert_eq!(code_of(r#"{"cmd":"status","protocol":2}"#), ErrorCode::UnsupportedProtocol);
        assert_eq!(code_of(r#"{"cmd":"navigate","target":""}"#), ErrorCode::InvalidTarget);
        assert_eq!(parse_request(&[0xff, 0xfe, b'{']).unwrap_err().1.code, ErrorCode::BadRequest);
    }

    #[test]
    fn duplicated_keys_and_unknown_target_keys_are_refused() {
        let (_, e) = parse_request(br#"{"cmd":"status","cmd":"shutdown"}"#).unwrap_err();
        assert_eq!((e.code, e.message.contains("'cmd'")), (ErrorCode::BadRequest, true), "{}", e.message);
        let (_, e) = parse_request(br#"{"cmd":"navigate","target":{"x_m":1,"y_m":2,"z_m":3}}"#).unwrap_err();
        assert_eq!((e.code, e.message.contains("'z_m'")), (ErrorCode::BadRequest, true), "{}", e.message);
    }

    #[test]
    fn ids_beyond_64_bits_are_echoed_as_sent() {
        let big = "123456789012345678901234567890";
        let (id, _) = parse_request(format!(r#"{{"cmd":"status","id":{big}}}"#).as_bytes()).unwrap();
        let line = ok_line(&id, Map::new());
        assert_eq!(line, format!("{{\"id\":{big},\"ok\":true}}\n"));
    }

    #[test]
    fn replies_are_single_lines_with_the_id() {
        let ok = ok_with(&Some(RequestId::new("3")), "task", json!(9));
        assert_eq!(serde_json::from_str::<Value>(&ok).unwrap(), json!({"ok": true, "id": 3, "task": 9}));
        assert!(ok.ends_with("}\n"));
        let err = error_line(&None, &CommandError::new(ErrorCode::NoRobot, "no robot attached"));
        let v: Value = serde_json::from_str(err.trim_end()).unwrap();
        assert_eq!(v, json!({"ok": false, "error": {"code": "no_robot", "message": "no robot attached"}}));
        assert_eq!(err.matches('\n').count(), 1);
    }
}
