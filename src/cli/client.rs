//! The `robel` subcommands that talk to a running robeld over its command
//! socket (`docs/protocol.md`): one request each, printed for people by
//! default or as the daemon's JSON reply with `--json`; `subscribe` streams
//! events; `demo` starts robeld if none answers, sends navigations, streams
//! the events and prints a summary.
//!
//! ```text
//! robel status
//! robel navigate corridor        # a cell
//! robel navigate 3.5,-1.0        # a point, metres
//! robel force-modality M2 ; robel force-modality --policy
//! robel learning off
//! robel automaton --export --file sigma.json
//! robel fleet status
//! robel subscribe
//! ```

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use clap::{Args, Subcommand, ValueEnum};
use serde_json::{json, Value};

use crate::daemon::client::Client;
use crate::daemon::config::default_socket_path;
use crate::daemon::executive::NavTarget;
use crate::daemon::protocol::Request;
use crate::error::{Error, Result};

/// Options every daemon subcommand takes.
#[derive(Debug, Clone, Args)]
pub struct ClientOpts {
    /// The daemon's command socket (default: the daemon's default path).
    #[arg(long, global = true)]
    pub socket: Option<PathBuf>,
    /// Print the daemon's JSON reply instead of text.
    #[arg(long, global = true)]
    pub json: bool,
}

impl ClientOpts {
    fn path(&self) -> PathBuf {
        self.socket.clone().unwrap_or_else(default_socket_path)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}

/// The subcommands that talk to robeld.
#[derive(Debug, Subcommand)]
pub enum DaemonCommand {
    /// The daemon's and the robot's state.
    Status(ClientOpts),
    /// The daemon's version and protocol.
    Version(ClientOpts),
    /// Navigate to a cell (by name) or a point (`x,y` in metres).
    Navigate {
        /// A cell name, or `x,y`.
        target: String,
        #[command(flatten)]
        opts: ClientOpts,
    },
    /// Cancel the current task.
    Cancel(ClientOpts),
    /// The configured modalities.
    Modalities(ClientOpts),
    /// Force a modality, or give the choice back to the policy.
    ForceModality {
        /// The modality to force.
        #[arg(required_unless_present = "policy")]
        name: Option<String>,
        /// Let the policy choose again.
        #[arg(long, conflicts_with = "name")]
        policy: bool,
        #[command(flatten)]
        opts: ClientOpts,
    },
    /// Turn learning on or off.
    Learning {
        #[arg(value_enum)]
        switch: Switch,
        #[command(flatten)]
        opts: ClientOpts,
    },
    /// Why the current modality was chosen.
    Explain(ClientOpts),
    /// Per-actor statistics.
    Actors(ClientOpts),
    /// The fleet this robot shares Σ with (`[fleet]`, docs/fleet.md).
    Fleet {
        #[command(subcommand)]
        command: FleetCommand,
    },
    /// Stream events until interrupted (or `--count` events).
    Subscribe {
        /// Stop after this many events.
        #[arg(long)]
        count: Option<u64>,
        #[command(flatten)]
        opts: ClientOpts,
    },
    /// Reload the daemon's configuration (as SIGHUP does).
    Reload(ClientOpts),
    /// Stop the daemon (robot stopped, learned data flushed).
    Shutdown(ClientOpts),
    /// Start robeld if none answers, navigate to each target, stream the events, print a summary.
    Demo(DemoArgs),
}

/// `robel fleet ...`.
#[derive(Debug, Subcommand)]
pub enum FleetCommand {
    /// Peers seen, each one's last sequence number and lag, entries merged
    /// and refused, whether this robot is connected.
    Status(ClientOpts),
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Targets (cell names or `x,y`); default: the cells the robot's status lists.
    #[arg(long = "to", value_delimiter = ' ')]
    pub targets: Vec<String>,
    /// The configuration robeld is started with when none answers.
    #[arg(long, default_value = crate::daemon::config::DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// How long to wait for each navigation to end, in seconds.
    #[arg(long, default_value_t = 300.0)]
    pub timeout_s: f64,
    #[command(flatten)]
    pub opts: ClientOpts,
}

/// A navigation target from the command line: `x,y` is a point, anything else a cell.
pub fn target_of(text: &str) -> NavTarget {
    if let Some((x, y)) = text.split_once(',') {
        if let (Ok(x_m), Ok(y_m)) = (x.trim().parse::<f64>(), y.trim().parse::<f64>()) {
            return NavTarget::Point { x_m, y_m };
        }
    }
    NavTarget::Cell(text.to_string())
}

/// Runs a daemon subcommand; returns the exit code (1 when the daemon refused).
pub fn run(command: DaemonCommand) -> Result<i32> {
    let (opts, request) = match command {
        DaemonCommand::Demo(args) => return demo(args),
        DaemonCommand::Subscribe { count, opts } => return subscribe(&opts, count),
        DaemonCommand::Status(o) => return status(&o),
        DaemonCommand::Version(o) => (o, Request::Version),
        DaemonCommand::Navigate { target, opts } => (opts, Request::Navigate { target: target_of(&target) }),
        DaemonCommand::Cancel(o) => (o, Request::Cancel),
        DaemonCommand::Modalities(o) => (o, Request::Modalities),
        DaemonCommand::ForceModality { name, policy, opts } => {
            (opts, Request::ForceModality { name: if policy { None } else { name } })
        }
        DaemonCommand::Learning { switch, opts } => (opts, Request::Learning { on: switch == Switch::On }),
        DaemonCommand::Explain(o) => (o, Request::Explain),
        DaemonCommand::Actors(o) => (o, Request::Actors),
        DaemonCommand::Fleet { command: FleetCommand::Status(o) } => (o, Request::Fleet),
        DaemonCommand::Reload(o) => (o, Request::Reload),
        DaemonCommand::Shutdown(o) => (o, Request::Shutdown),
    };
    request_and_print(&opts, &request)
}

/// Sends one request to robeld and prints the reply; exit code 1 when refused.
pub fn request_and_print(opts: &ClientOpts, request: &Request) -> Result<i32> {
    let mut client = Client::connect(&opts.path())?;
    let reply = client.send(request)?;
    if opts.json {
        println!("{reply}");
    } else {
        print_human(&reply);
    }
    Ok(if reply["ok"] == json!(true) { 0 } else { 1 })
}

/// The exit code of `robel status` while the daemon's learned data is not
/// being saved (`status.robot.learning_error` set).
pub const EXIT_NOT_SAVING: i32 = 3;

/// `robel status`: the reply, and exit code [`EXIT_NOT_SAVING`] (with the
/// reason on stderr) while learned data is not being saved.
fn status(opts: &ClientOpts) -> Result<i32> {
    let mut client = Client::connect(&opts.path())?;
    let reply = client.send(&Request::Status)?;
    if opts.json {
        println!("{reply}");
    } else {
        print_human(&reply);
    }
    if reply["ok"] != json!(true) {
        return Ok(1);
    }
    match &reply["status"]["robot"]["learning_error"] {
        Value::Null => Ok(0),
        why => {
            eprintln!("robel: learned data is not being saved: {}", scalar(why));
            Ok(EXIT_NOT_SAVING)
        }
    }
}

fn subscribe(opts: &ClientOpts, count: Option<u64>) -> Result<i32> {
    let mut client = Client::connect(&opts.path())?;
    let reply = client.send(&Request::Subscribe)?;
    if reply["ok"] != json!(true) {
        print_human(&reply);
        return Ok(1);
    }
    let mut seen = 0;
    while count.is_none_or(|c| seen < c) {
        let Some(event) = client.read_line()? else { break };
        seen += 1;
        if opts.json {
            println!("{event}");
        } else {
            println!("{}", event_text(&event));
        }
    }
    Ok(0)
}

/// One line for an event, for people.
pub fn event_text(e: &Value) -> String {
    let kind = e["event"].as_str().unwrap_or("?");
    let mut rest: Vec<String> = e
        .as_object()
        .into_iter()
        .flatten()
        .filter(|(k, _)| !matches!(k.as_str(), "event" | "seq" | "uptime_s"))
        .map(|(k, v)| format!("{k}={}", scalar(v)))
        .collect();
    rest.sort();
    format!("[{:>9.3}s] {kind} {}", e["uptime_s"].as_f64().unwrap_or(0.0), rest.join(" "))
}

fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn print_human(reply: &Value) {
    if reply["ok"] != json!(true) {
        let e = &reply["error"];
        eprintln!("robel: {}: {}", scalar(&e["code"]), scalar(&e["message"]));
        return;
    }
    let mut body: Vec<(&String, &Value)> =
        reply.as_object().into_iter().flatten().filter(|(k, _)| !matches!(k.as_str(), "ok" | "id")).collect();
    if body.is_empty() {
        println!("ok");
        return;
    }
    body.sort_by_key(|(k, _)| k.as_str());
    let mut out = String::new();
    for (k, v) in body {
        render(&mut out, k, v, 0);
    }
    print!("{out}");
}

/// An indented `key: value` rendering of any JSON value.
fn render(out: &mut String, key: &str, v: &Value, depth: usize) {
    let pad = "  ".repeat(depth);
    match v {
        Value::Object(m) if !m.is_empty() => {
            out.push_str(&format!("{pad}{key}:\n"));
            for (k, v) in m {
                render(out, k, v, depth + 1);
            }
        }
        Value::Array(a) if a.iter().any(|x| x.is_object() || x.is_array()) => {
            out.push_str(&format!("{pad}{key}:\n"));
            for (i, x) in a.iter().enumerate() {
                let label =
                    x.get("name").and_then(Value::as_str).map(str::to_string).unwrap_or_else(|| format!("[{i}]"));
                render(out, &label, x, depth + 1);
            }
        }
        Value::Array(a) => {
            let items: Vec<String> = a.iter().map(scalar).collect();
            out.push_str(&format!(
                "{pad}{key}: {}\n",
                if items.is_empty() { "(none)".into() } else { items.join(", ") }
            ));
        }
        Value::Null => out.push_str(&format!("{pad}{key}: -\n")),
        other => out.push_str(&format!("{pad}{key}: {}\n", scalar(other))),
    }
}

/// How one demo navigation went.
struct Leg {
    target: String,
    outcome: String,
    seconds: f64,
    switches: u64,
    failures: u64,
}

fn demo(args: DemoArgs) -> Result<i32> {
    let path = args.opts.path();
    let mut started: Option<Child> = None;
    let mut commands = match Client::connect(&path) {
        Ok(c) => c,
        Err(_) => {
            let child = start_robeld(&crate::shipped::locate(&args.config), &path)?;
            started = Some(child);
            wait_for_socket(&path, started.as_mut(), Duration::from_secs(30))?
        }
    };
    let result = demo_session(&args, &path, &mut commands);
    if let Some(mut child) = started {
        let _ = commands.send(&Request::Shutdown);
        let status = child.wait()?;
        println!("robeld stopped ({status})");
    }
    result
}

fn demo_session(args: &DemoArgs, path: &Path, commands: &mut Client) -> Result<i32> {
    let mut events = Client::connect(path)?;
    if events.send(&Request::Subscribe)?["ok"] != json!(true) {
        return Err(Error::invalid("robeld refused to stream events"));
    }
    let status = commands.send(&Request::Status)?;
    let robot = &status["status"]["robot"];
    println!(
        "robeld {} on {}; robot attached: {}; modalities: {}",
        scalar(&status["status"]["daemon"]["version"]),
        path.display(),
        robot["attached"].as_bool().unwrap_or(false),
        robot["modalities"].as_array().map(|a| a.iter().map(scalar).collect::<Vec<_>>().join(", ")).unwrap_or_default()
    );
    let targets: Vec<String> = if args.targets.is_empty() {
        robot["cells"].as_array().map(|a| a.iter().map(scalar).collect()).unwrap_or_default()
    } else {
        args.targets.clone()
    };
    if targets.is_empty() {
        return Err(Error::invalid("the robot lists no cells to visit; name targets with --to"));
    }
    let mut legs = Vec::new();
    for target in &targets {
        let begun = Instant::now();
        let reply = commands.send(&Request::Navigate { target: target_of(target) })?;
        if reply["ok"] != json!(true) {
            let e = &reply["error"];
            println!("navigate {target}: refused: {}: {}", scalar(&e["code"]), scalar(&e["message"]));
            legs.push(Leg {
                target: target.clone(),
                outcome: format!("refused ({})", scalar(&e["code"])),
                seconds: 0.0,
                switches: 0,
                failures: 0,
            });
            continue;
        }
        let task = reply["task"].clone();
        println!("navigate {target}: task {task}");
        let mut leg =
            Leg { target: target.clone(), outcome: "timed out".into(), seconds: 0.0, switches: 0, failures: 0 };
        let deadline = begun + Duration::from_secs_f64(args.timeout_s.max(0.1));
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let _ = commands.send(&Request::Cancel);
                break;
            }
            events.set_timeout(Some(left))?;
            let event = match events.read_line() {
                Ok(Some(e)) => e,
                Ok(None) => return Err(Error::invalid("robeld closed the event stream")),
                Err(Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
                {
                    continue
                }
                Err(e) => return Err(e),
            };
            println!("  {}", event_text(&event));
            match event["event"].as_str() {
                Some("modality_switched") => leg.switches += 1,
                Some("failure") => leg.failures += 1,
                Some("task_ended") if event["task"] == task => {
                    leg.outcome = scalar(&event["outcome"]);
                    break;
                }
                Some("shutting_down") => return Err(Error::invalid("robeld is shutting down")),
                _ => {}
            }
        }
        leg.seconds = begun.elapsed().as_secs_f64();
        legs.push(leg);
    }
    println!("\n{:<24} {:<20} {:>9} {:>9} {:>9}", "target", "outcome", "time_s", "switches", "failures");
    for l in &legs {
        println!("{:<24} {:<20} {:>9.1} {:>9} {:>9}", l.target, l.outcome, l.seconds, l.switches, l.failures);
    }
    let arrived = legs.iter().filter(|l| l.outcome == "arrived").count();
    println!("{arrived}/{} navigations arrived", legs.len());
    if args.opts.json {
        let summary: Vec<Value> = legs
            .iter()
            .map(|l| json!({"target": l.target, "outcome": l.outcome, "time_s": l.seconds, "switches": l.switches, "failures": l.failures}))
            .collect();
        println!("{}", json!({"legs": summary, "arrived": arrived}));
    }
    Ok(if arrived == legs.len() { 0 } else { 1 })
}

/// Starts the robeld beside this executable (or on `$PATH`).
fn start_robeld(config: &Path, socket: &Path) -> Result<Child> {
    let beside =
        std::env::current_exe().ok().and_then(|p| p.parent().map(|d| d.join("robeld"))).filter(|p| p.is_file());
    let program = beside.unwrap_or_else(|| PathBuf::from("robeld"));
    println!("starting {} --config {}", program.display(), config.display());
    Command::new(&program)
        .arg("--config")
        .arg(config)
        .arg("--socket")
        .arg(socket)
        .spawn()
        .map_err(|e| Error::file(&program, format!("cannot start robeld: {e}")))
}

fn wait_for_socket(path: &Path, child: Option<&mut Child>, limit: Duration) -> Result<Client> {
    let begun = Instant::now();
    let mut child = child;
    loop {
        if let Ok(c) = Client::connect(path) {
            return Ok(c);
        }
        if let Some(ch) = child.as_mut() {
            if let Some(status) = ch.try_wait()? {
                return Err(Error::invalid(format!("robeld exited before listening ({status}); see its log above")));
            }
        }
        if begun.elapsed() > limit {
            return Err(Error::file(path, "robeld did not start listening in time"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_are_points_or_cells() {
        assert_eq!(serde_json::to_value(target_of("1.5,-2")).unwrap(), json!({"x_m": 1.5, "y_m": -2.0}));
        assert_eq!(serde_json::to_value(target_of("corridor")).unwrap(), json!("corridor"));
        assert_eq!(target_of("a,b"), NavTarget::Cell("a,b".into()));
    }

    #[test]
    fn human_rendering_nests() {
        let mut out = String::new();
        render(&mut out, "status", &json!({"daemon": {"pid": 3}, "list": [], "m": [{"name": "M1", "x": 1}]}), 0);
        assert_eq!(out, "status:\n  daemon:\n    pid: 3\n  list: (none)\n  m:\n    M1:\n      name: M1\n      x: 1\n");
    }
}
