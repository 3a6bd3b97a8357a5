//! robeld as a process, driven through its socket: each test starts its
//! own daemon (fresh directory, socket, instance name) with no robot
//! attached (`robot.kind = "none"`), so what is exercised is the daemon:
//! protocol, errors, reload, signals, sd_notify, peer credentials, limits.

#[path = "common/daemon.rs"]
mod daemon;

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use daemon::{client_within, robeld_command, wait_listening, Process, TestConfig, ROBEL, ROBELD};
use robel::daemon::client::Client;
use serde_json::{json, Value};

/// One robeld under test, with no robot attached.
struct Robeld {
    dir: tempfile::TempDir,
    process: Process,
    socket: PathBuf,
    config: PathBuf,
}

/// The configuration of a robeld with no robot, its own modalities M1 and
/// M2 and `top` keys (`socket.max_clients = 2`, ...), in `dir`.
fn test_config(dir: &Path, top: &str) -> TestConfig {
    let name = dir.file_name().unwrap().to_string_lossy().replace('.', "_");
    TestConfig {
        kind: "none".into(),
        modalities_dir: dir.join("modalities"),
        top: top.into(),
        ..TestConfig::new(dir, &format!("t{name}"))
    }
}

impl Robeld {
    fn start(top: &str) -> Robeld {
        Self::start_with(top, &[])
    }

    /// A fresh directory with modalities M1, M2 and a configuration file.
    fn prepare(top: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::create_dir(dir.path().join("modalities")).unwrap();
        for (name, speed) in [("M1", "elastic_band"), ("M2", "nd")] {
            let text = format!("name = \"{name}\"\ndescription = \"test {name}\"\n[producers]\nmotion = \"effector\"\nspeed_ref = \"{speed}\"\n");
            std::fs::write(dir.path().join(format!("modalities/{name}.toml")), text).unwrap();
        }
        let config = test_config(dir.path(), top).write();
        (dir, config)
    }

    /// Started with `env` added to the environment (robeld_command removes
    /// the test's own systemd variables first).
    fn start_with(top: &str, env: &[(&str, &str)]) -> Robeld {
        let (dir, config) = Self::prepare(top);
        let mut command = robeld_command(&config);
        for (k, v) in env {
            command.env(k, v);
        }
        let socket = dir.path().join("robeld.sock");
        let mut process = Process::spawn(&mut command, dir.path().join("robeld.log"));
        wait_listening(&mut process, &socket);
        Robeld { dir, process, socket, config }
    }

    fn client(&self) -> Client {
        client_within(&self.socket, Duration::from_secs(20))
    }

    fn pid(&self) -> u32 {
        self.process.child.id()
    }

    /// Waits for robeld to exit by itself; its exit code.
    fn wait_exit(&mut self) -> i32 {
        self.process.wait_exit(Duration::from_secs(20)).code().expect("robeld ended by a signal")
    }

    /// Writes the configuration again with other `top` keys.
    fn rewrite_config(&self, top: &str) {
        std::fs::write(&self.config, test_config(self.dir.path(), top).text()).unwrap();
    }

    /// The configuration with another list of modalities.
    fn rewrite_modalities(&self, modalities: &[&str]) {
        let config = TestConfig {
            modalities: modalities.iter().map(|m| m.to_string()).collect(),
            ..test_config(self.dir.path(), "")
        };
        std::fs::write(&self.config, config.text()).unwrap();
    }
}

fn code(reply: &Value) -> &str {
    reply["error"]["code"].as_str().unwrap_or_else(|| panic!("not an error reply: {reply}"))
}

/// Reads event lines until one of kind `kind` arrives.
fn wait_event(client: &mut Client, kind: &str) -> Value {
    loop {
        let e = client.read_line().unwrap().expect("event stream closed");
        if e["event"] == kind {
            return e;
        }
    }
}

/// Sends raw bytes, then reads one reply line.
fn raw_exchange(stream: &mut UnixStream, bytes: &[u8]) -> Value {
    stream.write_all(bytes).unwrap();
    let mut line = String::new();
    BufReader::new(stream.try_clone().unwrap()).read_line(&mut line).unwrap();
    serde_json::from_str(line.trim_end()).unwrap_or_else(|e| panic!("reply {line:?}: {e}"))
}

#[test]
fn status_and_every_request_answer() {
    let mut d = Robeld::start("");
    let mut c = d.client();
    let s = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(s["ok"], true);
    assert_eq!(s["status"]["daemon"]["pid"], d.pid());
    assert_eq!(s["status"]["robot"]["modalities"], json!(["M1", "M2"]));
    assert_eq!(s["status"]["robot"]["attached"], false);

    let v = c.request(json!({"cmd": "version"})).unwrap();
    assert_eq!(v["protocol"], 1);
    let n = c.request(json!({"cmd": "navigate", "target": "hall"})).unwrap();
    assert_eq!(code(&n), "no_robot");
    let n = c.request(json!({"cmd": "navigate", "target": {"x_m": 1.0, "y_m": 2.0}})).unwrap();
    assert_eq!(code(&n), "no_robot");
    assert_eq!(c.request(json!({"cmd": "cancel"})).unwrap()["ok"], true);
    let m = c.request(json!({"cmd": "modalities"})).unwrap();
    assert_eq!(m["modalities"][1]["functions"], json!(["effector", "nd"]));
    assert_eq!(code(&c.request(json!({"cmd": "force_modality", "name": "M9"})).unwrap()), "unknown_modality");
    assert_eq!(c.request(json!({"cmd": "force_modality", "name": "M2"})).unwrap()["ok"], true);
    assert_eq!(c.request(json!({"cmd": "status"})).unwrap()["status"]["robot"]["forced_modality"], "M2");
    assert_eq!(c.request(json!({"cmd": "force_modality", "name": null})).unwrap()["ok"], true);
    assert_eq!(c.request(json!({"cmd": "learning", "on": false})).unwrap()["learning"], false);
    assert_eq!(code(&c.request(json!({"cmd": "automaton"})).unwrap()), "no_robot");
    assert_eq!(code(&c.request(json!({"cmd": "automaton", "file": "../../etc/x"})).unwrap()), "path_not_allowed");
    assert_eq!(code(&c.request(json!({"cmd": "automaton", "file": "/etc/x"})).unwrap()), "path_not_allowed");
    assert_eq!(code(&c.request(json!({"cmd": "explain"})).unwrap()), "no_robot");
    assert_eq!(c.request(json!({"cmd": "actors"})).unwrap()["actors"], json!([]));
    assert_eq!(c.request(json!({"cmd": "shutdown"})).unwrap()["stopping"], true);
    assert_eq!(d.wait_exit(), 0);
    assert!(!d.socket.exists(), "the socket file is removed at exit");
}

#[test]
fn malformed_input_gets_errors_and_the_daemon_keeps_serving() {
    let d = Robeld::start("socket.max_line_bytes = 65536");
    let d_socket = d.socket.clone();
    let mut bystander = d.client();
    let mut s = UnixStream::connect(&d.socket).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();

    let mut rng = robel::rng::Rng::new(7, 0);
    let mut junk: Vec<u8> = (0..4096).map(|_| (rng.next_u32() & 0xff) as u8).filter(|&b| b != b'\n').collect();
    junk.push(b'\n');
    assert_eq!(code(&raw_exchange(&mut s, &junk)), "bad_request");
    assert_eq!(code(&raw_exchange(&mut s, b"{\"cmd\": \"status\",\n")), "bad_request");
    assert_eq!(code(&raw_exchange(&mut s, b"[1, 2, 3]\n")), "bad_request");
    let r = raw_exchange(&mut s, b"{\"cmd\": \"teleport\", \"id\": 42}\n");
    assert_eq!((code(&r), &r["id"]), ("unknown_command", &json!(42)));
    assert_eq!(code(&raw_exchange(&mut s, b"{\"cmd\": \"learning\", \"on\": \"yes\"}\n")), "bad_request");
    assert_eq!(code(&raw_exchange(&mut s, b"{\"cmd\": \"status\", \"protocol\": 99}\n")), "unsupported_protocol");
    let ok = raw_exchange(&mut s, b"\n\n{\"cmd\": \"status\"}\n");
    assert_eq!(ok["ok"], true, "the connection stays usable after errors");

    // A 10 MB line: an error reply, then the connection is closed.
    let mut big = UnixStream::connect(&d_socket).unwrap();
    big.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let writer = {
        let mut w = big.try_clone().unwrap();
        std::thread::spawn(move || {
            let chunk = vec![b'x'; 1 << 20];
            for _ in 0..10 {
                if w.write_all(&chunk).is_err() {
                    return;
                }
            }
        })
    };
    let mut reply = String::new();
    BufReader::new(big.try_clone().unwrap()).read_line(&mut reply).unwrap();
    let reply: Value = serde_json::from_str(reply.trim_end()).unwrap();
    assert_eq!(code(&reply), "line_too_long");
    writer.join().unwrap();
    let mut rest = Vec::new();
    let _ = big.read_to_end(&mut rest);
    assert!(rest.is_empty(), "nothing follows the error: the connection is closed");

    assert_eq!(bystander.request(json!({"cmd": "status"})).unwrap()["ok"], true);
    assert_eq!(d.client().request(json!({"cmd": "status"})).unwrap()["ok"], true);
}

/// Sends raw bytes, then reads one reply line as text.
fn raw_line(stream: &mut UnixStream, bytes: &[u8]) -> String {
    stream.write_all(bytes).unwrap();
    let mut line = String::new();
    BufReader::new(stream.try_clone().unwrap()).read_line(&mut line).unwrap();
    line
}

#[test]
fn duplicated_keys_and_unknown_target_keys_are_refused_and_big_ids_echoed_as_sent() {
    let d = Robeld::start("");
    let mut s = UnixStream::connect(&d.socket).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let r = raw_exchange(&mut s, b"{\"cmd\":\"shutdown\",\"cmd\":\"version\",\"id\":1}\n");
    assert_eq!((code(&r), r["id"].as_u64()), ("bad_request", Some(1)), "{r}");
    assert!(r["error"]["message"].as_str().unwrap().contains("'cmd'"), "{r}");
    let r = raw_exchange(&mut s, b"{\"cmd\":\"navigate\",\"target\":{\"x_m\":1,\"y_m\":2,\"z_m\":3}}\n");
    assert_eq!(code(&r), "bad_request", "{r}");
    assert!(r["error"]["message"].as_str().unwrap().contains("'z_m'"), "{r}");
    for id in ["123456789012345678901234567890", "-98765432109876543210", "1e2", "18446744073709551615"] {
        let line = raw_line(&mut s, format!("{{\"cmd\":\"version\",\"id\":{id}}}\n").as_bytes());
        assert!(line.contains(&format!("\"id\":{id},")) || line.contains(&format!("\"id\":{id}}}")), "{id}: {line}");
        let line = raw_line(&mut s, format!("{{\"cmd\":\"fly\",\"id\":{id}}}\n").as_bytes());
        assert!(line.contains(&format!("\"id\":{id}")), "errors too: {id}: {line}");
    }
    let r = raw_exchange(&mut s, b"{\"cmd\":\"status\"}\n");
    assert_eq!(r["ok"], true, "the daemon keeps serving: {r}");
}

#[test]
fn sighup_applies_a_good_config_and_keeps_the_old_one_on_a_bad_one() {
    let d = Robeld::start("");
    let mut events = d.client();
    assert_eq!(events.request(json!({"cmd": "subscribe"})).unwrap()["subscribed"], true);
    let mut c = d.client();

    d.rewrite_modalities(&["M2"]);
    d.process.signal(libc::SIGHUP);
    assert_eq!(wait_event(&mut events, "config_reloaded")["generation"], 1);
    let s = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(s["status"]["robot"]["modalities"], json!(["M2"]));
    assert_eq!(s["status"]["daemon"]["last_reload"]["ok"], true);

    d.rewrite_config("socket.max_lines = 3");
    d.process.signal(libc::SIGHUP);
    let reason = wait_event(&mut events, "config_rejected")["reason"].as_str().unwrap().to_string();
    assert!(reason.contains("max_lines") && reason.contains("robeld.toml"), "{reason}");
    let s = c.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(s["status"]["daemon"]["last_reload"]["ok"], false);
    assert_eq!(s["status"]["daemon"]["last_reload"]["error"], reason.as_str());
    assert_eq!(s["status"]["daemon"]["config_generation"], 1);
    assert_eq!(s["status"]["robot"]["modalities"], json!(["M2"]), "the old configuration is kept");

    d.rewrite_modalities(&["M1", "M7"]);
    let r = c.request(json!({"cmd": "reload"})).unwrap();
    assert_eq!(code(&r), "config_rejected");
    assert!(r["error"]["message"].as_str().unwrap().contains("M7.toml"), "{r}");
    assert_eq!(c.request(json!({"cmd": "modalities"})).unwrap()["modalities"].as_array().unwrap().len(), 1);
}

fn recv_text(sock: &UnixDatagram) -> String {
    let mut buf = [0u8; 4096];
    let n = sock.recv(&mut buf).expect("a notification before the timeout");
    // one assignment per line; a final newline is allowed
    String::from_utf8_lossy(&buf[..n]).trim_end_matches('\n').to_string()
}

#[test]
fn sd_notify_ready_watchdog_stopping_and_sigterm_exits_zero() {
    let dir = tempfile::tempdir().unwrap();
    let notify_path = dir.path().join("notify");
    let notify = UnixDatagram::bind(&notify_path).unwrap();
    notify.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut d =
        Robeld::start_with("", &[("NOTIFY_SOCKET", notify_path.to_str().unwrap()), ("WATCHDOG_USEC", "200000")]);
    let first = recv_text(&notify);
    assert!(first.lines().any(|l| l == "READY=1"), "{first:?}");
    assert!(first.lines().any(|l| l.starts_with("STATUS=serving")), "{first:?}");
    let mut pings = 0;
    let begun = Instant::now();
    while pings < 3 {
        assert!(begun.elapsed() < Duration::from_secs(20), "3 watchdog pings within 20 s; {pings} seen");
        let m = recv_text(&notify);
        if m == "WATCHDOG=1" {
            pings += 1;
        }
    }
    let s = d.client().request(json!({"cmd": "status"})).unwrap();
    assert_eq!(s["status"]["daemon"]["watchdog_s"], 0.2);
    d.process.signal(libc::SIGTERM);
    let begun = Instant::now();
    loop {
        assert!(begun.elapsed() < Duration::from_secs(20), "no STOPPING=1 within 20 s");
        let m = recv_text(&notify);
        if m.lines().any(|l| l == "STOPPING=1") {
            break;
        }
        assert!(m == "WATCHDOG=1" || m.starts_with("STATUS="), "unexpected {m:?}");
    }
    assert_eq!(d.wait_exit(), 0);
}

#[test]
fn sd_notify_reaches_an_abstract_socket_and_reload_is_announced() {
    use std::os::linux::net::SocketAddrExt;
    let name = format!("robel-test-notify-{}", std::process::id());
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
    let notify = UnixDatagram::bind_addr(&addr).unwrap();
    notify.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut d = Robeld::start_with("", &[("NOTIFY_SOCKET", &format!("@{name}"))]);
    assert!(recv_text(&notify).contains("READY=1"));
    d.process.signal(libc::SIGHUP);
    let reloading = recv_text(&notify);
    // Type=notify-reload needs the clock's time with RELOADING=1
    let usec = reloading.lines().find_map(|l| l.strip_prefix("MONOTONIC_USEC=")).and_then(|v| v.parse::<u64>().ok());
    assert!(reloading.contains("RELOADING=1") && usec.is_some_and(|u| u > 0), "{reloading:?}");
    let after = recv_text(&notify);
    assert!(after.contains("READY=1") && after.contains("generation 1"), "{after:?}");
    d.process.signal(libc::SIGTERM);
    assert!(recv_text(&notify).contains("STOPPING=1"));
    assert_eq!(d.wait_exit(), 0);
}

#[test]
fn a_peer_whose_uid_is_not_allowed_is_refused() {
    let d = Robeld::start("access.allowed_uids = [4242]");
    let mut s = UnixStream::connect(&d.socket).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut line = String::new();
    BufReader::new(s.try_clone().unwrap()).read_line(&mut line).unwrap();
    let reply: Value = serde_json::from_str(line.trim_end()).unwrap();
    assert_eq!(code(&reply), "permission_denied");
    let mut rest = Vec::new();
    let _ = s.read_to_end(&mut rest);
    assert!(rest.is_empty(), "the connection is closed");
}

fn setpriv_available() -> bool {
    robel::daemon::security::current_uid() == 0
        && Command::new("setpriv").arg("--version").stdout(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// `robel status` run as uid/gid 65534 (nobody) against the socket.
fn status_as_nobody(socket: &Path) -> (i32, String) {
    let out = Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", ROBEL, "status", "--json", "--socket"])
        .arg(socket)
        .output()
        .unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned())
}

#[test]
fn another_uid_is_refused_unless_its_group_is_allowed() {
    if !setpriv_available() {
        eprintln!("skipped: needs root and setpriv to run a client under another uid");
        return;
    }
    let d = Robeld::start("socket.group = \"65534\"");
    let (rc, out) = status_as_nobody(&d.socket);
    assert_eq!(rc, 1, "{out}");
    let reply: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(code(&reply), "permission_denied");

    d.rewrite_config("socket.group = \"65534\"\naccess.allowed_gids = [65534]");
    assert_eq!(d.client().request(json!({"cmd": "reload"})).unwrap()["ok"], true);
    let (rc, out) = status_as_nobody(&d.socket);
    assert_eq!(rc, 0, "{out}");
    let reply: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(reply["status"]["robot"]["modalities"], json!(["M1", "M2"]));
}

/// robeld run with its socket in `sockdir` (set up by `setup`), expected
/// to refuse to start: its exit code and stderr.
fn refused_socket_dir(setup: impl FnOnce(&Path)) -> (Option<i32>, String) {
    let (dir, config) = Robeld::prepare("");
    let sockdir = dir.path().join("sockdir");
    std::fs::create_dir(&sockdir).unwrap();
    setup(&sockdir);
    let mut child = Command::new(ROBELD)
        .arg("--config")
        .arg(&config)
        .arg("--socket")
        .arg(sockdir.join("robeld.sock"))
        .env_remove("NOTIFY_SOCKET")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let begun = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if begun.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("robeld did not refuse the socket directory (it listens in {})", sockdir.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_socket_directory_others_may_write_is_refused() {
    let (rc, err) =
        refused_socket_dir(|d| std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o777)).unwrap());
    assert_eq!(rc, Some(1), "{err}");
    assert!(err.contains("sockdir") && err.contains("mode 0777"), "{err}");
}

#[test]
fn a_socket_directory_owned_by_another_user_is_refused() {
    if robel::daemon::security::current_uid() != 0 {
        eprintln!("skipped: needs root to give a directory to another uid");
        return;
    }
    let (rc, err) = refused_socket_dir(|d| std::os::unix::fs::chown(d, Some(65534), Some(65534)).unwrap());
    assert_eq!(rc, Some(1), "{err}");
    assert!(err.contains("sockdir") && err.contains("owned by uid 65534"), "{err}");
}

/// `robel ARGS --json --socket S` run as uid/gid 65534 with these
/// supplementary groups: (exit code, the reply).
fn robel_as_nobody(socket: &Path, groups: &str, args: &[&str]) -> (i32, Value) {
    let groups = if groups.is_empty() { "--clear-groups".to_string() } else { format!("--groups={groups}") };
    let out = Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", &groups, ROBEL])
        .args(args)
        .args(["--json", "--socket"])
        .arg(socket)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let reply = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!("{args:?}: {e}: {text} {}", String::from_utf8_lossy(&out.stderr));
    });
    (out.status.code().unwrap_or(-1), reply)
}

#[test]
fn a_read_only_peer_reads_and_a_supplementary_group_grants_control() {
    if !setpriv_available() {
        eprintln!("skipped: needs root and setpriv to run a client under another uid");
        return;
    }
    let d = Robeld::start("socket.group = \"4343\"\naccess.read_only_gids = [4343]\naccess.allowed_gids = [4344]");
    for read in [&["status"][..], &["version"], &["modalities"], &["actors"]] {
        let (rc, reply) = robel_as_nobody(&d.socket, "4343", read);
        assert_eq!((rc, &reply["ok"]), (0, &json!(true)), "{read:?}: {reply}");
    }
    for control in [&["learning", "off"][..], &["force-modality", "M2"], &["cancel"], &["reload"], &["shutdown"]] {
        let (rc, reply) = robel_as_nobody(&d.socket, "4343", control);
        assert_eq!((rc, code(&reply)), (1, "permission_denied"), "{control:?}: {reply}");
        assert!(reply["error"]["message"].as_str().unwrap().contains("control role"), "{reply}");
    }
    let (rc, reply) = robel_as_nobody(&d.socket, "4343", &["automaton", "show", "--export"]);
    assert_eq!((rc, code(&reply)), (1, "permission_denied"), "an export needs control: {reply}");
    // 4344 only as a supplementary group: the control role.
    let (rc, reply) = robel_as_nobody(&d.socket, "4343,4344", &["learning", "off"]);
    assert_eq!((rc, &reply["ok"]), (0, &json!(true)), "{reply}");
    let r = d.client().request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["status"]["robot"]["learning"], false, "the control peer's request took effect: {r}");
}

#[test]
fn the_socket_is_mode_0660() {
    let d = Robeld::start("");
    let mode = std::fs::metadata(&d.socket).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o660);
}

#[test]
fn clients_beyond_the_bound_are_refused_and_others_keep_working() {
    let d = Robeld::start("socket.max_clients = 2\nsocket.reserved_clients = 0");
    let mut a = d.client();
    // The start-up probe's connection may still be counted: wait until `a` is the only client.
    let begun = Instant::now();
    while a.request(json!({"cmd": "status"})).unwrap()["status"]["daemon"]["clients"] != 1 {
        assert!(begun.elapsed() < Duration::from_secs(20), "the probe connection is never released");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut b = d.client();
    assert_eq!(b.request(json!({"cmd": "status"})).unwrap()["ok"], true);
    let mut third = d.client();
    assert_eq!(code(&third.read_line().unwrap().unwrap()), "too_many_clients");
    assert!(third.read_line().unwrap().is_none(), "closed after the refusal");
    assert_eq!(a.request(json!({"cmd": "status"})).unwrap()["ok"], true);
    drop(b);
    let begun = Instant::now();
    loop {
        let mut c = d.client();
        if c.request(json!({"cmd": "status"})).map(|r| r["ok"] == true).unwrap_or(false) {
            break;
        }
        assert!(begun.elapsed() < Duration::from_secs(20), "a freed slot is never reused");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Reads from `s` until a newline or end of stream; the text read.
fn read_reply(s: &mut UnixStream) -> String {
    let mut out = Vec::new();
    let mut byte = [0u8; 1];
    while let Ok(1) = s.read(&mut byte) {
        out.push(byte[0]);
        if byte[0] == b'\n' {
            break;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[test]
fn a_slow_line_and_a_silent_connection_time_out_but_a_subscriber_stays() {
    let d = Robeld::start("socket.read_timeout_s = 1.0\nsocket.idle_timeout_s = 2.0");
    let mut sub = d.client();
    assert_eq!(sub.request(json!({"cmd": "subscribe"})).unwrap()["ok"], true);

    // One byte every 100 ms, never a newline.
    let mut slow = UnixStream::connect(&d.socket).unwrap();
    slow.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let begun = Instant::now();
    let mut reply = Vec::new();
    let mut byte = [0u8; 256];
    loop {
        assert!(begun.elapsed() < Duration::from_secs(20), "the slow client is still connected after 20 s");
        let _ = slow.write_all(if reply.is_empty() { b"{" } else { b" " });
        match slow.read(&mut byte) {
            Ok(0) => break,
            Ok(n) => reply.extend_from_slice(&byte[..n]),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
    let reply: Value = serde_json::from_str(String::from_utf8_lossy(&reply).trim()).unwrap();
    assert_eq!(code(&reply), "timeout", "{reply}");
    assert!(reply["error"]["message"].as_str().unwrap().contains("read_timeout_s"), "{reply}");

    // Silent: told why, then closed.
    let mut idle = UnixStream::connect(&d.socket).unwrap();
    idle.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let reply: Value = serde_json::from_str(read_reply(&mut idle).trim()).unwrap();
    assert_eq!(code(&reply), "timeout", "{reply}");
    assert!(reply["error"]["message"].as_str().unwrap().contains("idle_timeout_s"), "{reply}");
    assert_eq!(read_reply(&mut idle), "", "closed");

    // The subscriber has been silent longer than the idle timeout and is still served.
    let r = sub.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
}

#[test]
fn a_client_that_never_reads_its_replies_is_closed() {
    let d = Robeld::start("socket.read_timeout_s = 1.0");
    let mut s = UnixStream::connect(&d.socket).unwrap();
    s.set_write_timeout(Some(Duration::from_millis(500))).unwrap();
    // Requests until the socket's buffers are full and the daemon's writes block.
    let line = b"{\"cmd\":\"version\"}\n".repeat(64);
    let begun = Instant::now();
    while s.write_all(&line).is_ok() {
        assert!(begun.elapsed() < Duration::from_secs(20), "the daemon's replies never filled the socket");
    }
    // The daemon gives up on the blocked writes after its timeout and drops
    // the connection: only the one asking is left.
    let mut c = d.client();
    let begun = Instant::now();
    while c.request(json!({"cmd": "status"})).unwrap()["status"]["daemon"]["clients"].as_u64() != Some(1) {
        assert!(begun.elapsed() < Duration::from_secs(20), "the blocked client was never dropped");
        std::thread::sleep(Duration::from_millis(50));
    }
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut rest = Vec::new();
    // Closed with replies unread: an end of stream, or a reset.
    let read = s.read_to_end(&mut rest);
    let closed = read.is_ok() || read.as_ref().is_err_and(|e| e.kind() == std::io::ErrorKind::ConnectionReset);
    assert!(closed, "the daemon closed the connection (read {} bytes): {read:?}", rest.len());
    let r = d.client().request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
}

#[test]
fn root_gets_in_from_the_reserve_when_the_clients_are_all_taken() {
    let d = Robeld::start("socket.max_clients = 2\nsocket.reserved_clients = 1\nsocket.group = \"65534\"");
    let mut a = d.client();
    let begun = Instant::now();
    while a.request(json!({"cmd": "status"})).unwrap()["status"]["daemon"]["clients"] != 1 {
        assert!(begun.elapsed() < Duration::from_secs(20), "the probe connection is never released");
        std::thread::sleep(Duration::from_millis(20));
    }
    let _b = UnixStream::connect(&d.socket).unwrap();
    let mut reserve = d.client();
    let r = reserve.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(r["ok"], true, "root is served from the reserve: {r}");
    assert_eq!(r["status"]["daemon"]["clients"], 3, "{r}");
    let mut beyond = d.client();
    assert_eq!(code(&beyond.read_line().unwrap().unwrap()), "too_many_clients");
    if setpriv_available() {
        drop(beyond);
        drop(reserve);
        // Back to max_clients connected: another uid is refused although the reserve is free.
        let begun = Instant::now();
        while a.request(json!({"cmd": "status"})).unwrap()["status"]["daemon"]["clients"] != 2 {
            assert!(begun.elapsed() < Duration::from_secs(20));
            std::thread::sleep(Duration::from_millis(20));
        }
        let (rc, out) = status_as_nobody(&d.socket);
        assert_eq!(rc, 1, "{out}");
        let reply: Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(code(&reply), "too_many_clients", "{reply}");
    }
}

#[test]
fn sixty_four_concurrent_clients_all_get_answers() {
    let d = Robeld::start("");
    let threads: Vec<_> = (0..64)
        .map(|_| {
            let mut c = d.client();
            std::thread::spawn(move || {
                (0..25).filter(|_| c.request(json!({"cmd": "status"})).unwrap()["ok"] == true).count()
            })
        })
        .collect();
    let answered: usize = threads.into_iter().map(|t| t.join().unwrap()).sum();
    assert_eq!(answered, 64 * 25);
}

#[test]
fn learning_events_reach_subscribers_and_the_cli_prints_them() {
    let d = Robeld::start("");
    let mut sub = Command::new(ROBEL)
        .args(["subscribe", "--count", "1", "--json", "--socket"])
        .arg(&d.socket)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    // The event is sent once the daemon counts the subscription.
    let begun = Instant::now();
    while d.client().request(json!({"cmd": "status"})).unwrap()["status"]["daemon"]["subscribers"].as_u64() < Some(1) {
        assert!(begun.elapsed() < Duration::from_secs(20));
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = Command::new(ROBEL).args(["learning", "off", "--socket"]).arg(&d.socket).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut line = String::new();
    BufReader::new(sub.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let event: Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!((event["event"].as_str(), event["on"].as_bool()), (Some("learning_changed"), Some(false)));
    assert!(sub.wait().unwrap().success());
}

/// robeld started as systemd starts a socket-activated service: the
/// listening socket as descriptor 3, `LISTEN_FDS=1`, `LISTEN_PID` its pid.
#[test]
fn socket_activation_serves_on_the_passed_socket_and_leaves_it_in_place() {
    use std::os::fd::AsRawFd;
    use std::os::unix::process::CommandExt;
    let (dir, config) = Robeld::prepare("");
    let passed = dir.path().join("activated.sock");
    let listener = std::os::unix::net::UnixListener::bind(&passed).unwrap();
    let fd = listener.as_raw_fd();
    let mut cmd = Command::new("sh");
    // exec keeps the shell's pid, so $$ is robeld's
    cmd.args(["-c", "LISTEN_PID=$$ LISTEN_FDS=1 exec \"$0\" --config \"$1\"", ROBELD])
        .arg(&config)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .stderr(Stdio::null());
    // SAFETY: dup2 is async-signal-safe; it runs in the child between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            // dup2 onto itself keeps close-on-exec: clear it then
            let ok = if fd == 3 { libc::fcntl(3, libc::F_SETFD, 0) >= 0 } else { libc::dup2(fd, 3) >= 0 };
            if ok {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
    let mut child = cmd.spawn().unwrap();
    drop(listener);
    let mut c = None;
    let begun = Instant::now();
    while c.is_none() {
        assert!(child.try_wait().unwrap().is_none(), "robeld exited");
        assert!(begun.elapsed() < Duration::from_secs(20), "robeld did not serve on the passed socket");
        c = UnixStream::connect(&passed).ok();
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut client = Client::connect(&passed).unwrap();
    let status = client.request(json!({"cmd": "status"})).unwrap();
    assert_eq!(status["status"]["daemon"]["socket"], passed.to_str().unwrap(), "{status}");
    assert!(!dir.path().join("robeld.sock").exists(), "no socket of its own");
    client.request(json!({"cmd": "shutdown"})).unwrap();
    assert!(child.wait().unwrap().success());
    assert!(passed.exists(), "the passed socket is systemd's: it stays");
}
