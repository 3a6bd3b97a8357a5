//! robeld under load: `cargo bench --bench daemon`.
//!
//! One run, two daemons, each with `WATCHDOG_USEC` = 1 s and a notify
//! socket of its own that the bench listens on:
//!
//! 1. baseline: `robot.kind = "none"` (no robot attached): `status` from 64
//!    concurrent clients, then 10 s idle;
//! 2. the default configuration (`config/robeld.toml`: the simulated robot
//!    attached, learning controller, real clock), with only the socket,
//!    instance and state directory moved to a temporary directory: 10 s idle
//!    (no navigation), then a navigation started and kept running (a new
//!    one to the next cell whenever one ends) while 64 clients ask `status`.
//!
//! Measured: requests per second and latency p50 / p99 / max of `status`
//! (targets: >= 5,000 req/s, p99 < 5 ms), the share of the answers given
//! while a navigation ran; CPU as a share of one core (from
//! /proc/<pid>/task/*/schedstat) idle (target < 2 %) and under load; RSS
//! (VmRSS, VmHWM from /proc/<pid>/status; target < 64 MB); the largest gap
//! between watchdog pings in each phase against the expected half interval
//! (0.5 s) and the deadline (1 s: a gap over it is late). The load average
//! (/proc/loadavg) is printed before and after: the numbers are only
//! meaningful with it. Nothing is asserted about timings. A load test, not
//! a micro-benchmark: its own main, its percentiles `robel::stats`'s.
//!
//! Set `ROBEL_BENCH_SECONDS` to change the load duration (default 5).

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

const CLIENTS: usize = 64;
const WATCHDOG: Duration = Duration::from_secs(1);
const IDLE: Duration = Duration::from_secs(10);
/// How long the navigation runs alone before the status load.
const NAV_QUIET_S: f64 = 3.0;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// A robeld process with its own watchdog listener.
struct Daemon {
    child: Child,
    pid: u32,
    socket: PathBuf,
    pings: Arc<Mutex<Vec<Instant>>>,
    prefix: String,
}

impl Daemon {
    fn start(dir: &Path, config_text: &str, prefix: &str) -> Daemon {
        let config = dir.join("robeld.toml");
        std::fs::write(&config, config_text).unwrap();
        let notify_path = dir.join("notify");
        let notify = UnixDatagram::bind(&notify_path).unwrap();
        let pings: Arc<Mutex<Vec<Instant>>> = Arc::default();
        {
            let pings = pings.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = notify.recv(&mut buf) {
                    if buf[..n].split(|&b| b == b'\n').any(|l| l == b"WATCHDOG=1") {
                        pings.lock().unwrap().push(Instant::now());
                    }
                }
            });
        }
        let log = std::fs::File::create(dir.join("robeld.log")).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_robeld"))
            .arg("--config")
            .arg(&config)
            .current_dir(root())
            .env("NOTIFY_SOCKET", &notify_path)
            .env("WATCHDOG_USEC", WATCHDOG.as_micros().to_string())
            .env_remove("RUST_LOG")
            .stderr(Stdio::from(log))
            .spawn()
            .unwrap();
        let socket = dir.join("robeld.sock");
        let begun = Instant::now();
        while UnixStream::connect(&socket).is_err() {
            if let Some(s) = child.try_wait().unwrap() {
                panic!("robeld exited ({s}) before listening; log: {}", dir.join("robeld.log").display());
            }
            assert!(begun.elapsed() < Duration::from_secs(60), "robeld did not listen within 60 s");
            std::thread::sleep(Duration::from_millis(20));
        }
        Daemon { pid: child.id(), child, socket, pings, prefix: prefix.to_string() }
    }

    fn request(&self, request: Value) -> Value {
        let stream = UnixStream::connect(&self.socket).unwrap();
        request_on(&stream, &request)
    }

    /// Largest gap between watchdog pings in `[from, to]` (counting from
    /// the last ping before `from` and up to `to`), and the pings in it.
    fn watchdog(&self, from: Instant, to: Instant) -> Watchdog {
        let pings = self.pings.lock().unwrap().clone();
        let before = pings.iter().rev().find(|&&p| p <= from).copied();
        let inside: Vec<Instant> = pings.iter().copied().filter(|&p| p > from && p <= to).collect();
        let mut marks: Vec<Instant> = before.into_iter().chain(inside.iter().copied()).collect();
        marks.push(to);
        let gaps: Vec<f64> = marks.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
        Watchdog {
            span_s: (to - from).as_secs_f64(),
            pings: inside.len(),
            max_gap_s: gaps.iter().copied().fold(0.0, f64::max),
            late: gaps.iter().filter(|&&g| g > WATCHDOG.as_secs_f64()).count(),
        }
    }

    fn shutdown(mut self) -> String {
        let _ = self.request(json!({"cmd": "shutdown"}));
        let status = self.child.wait().unwrap();
        let _ = robel::bus::remove_unused_prefix(&self.prefix);
        status.to_string()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
            let _ = robel::bus::remove_unused_prefix(&self.prefix);
        }
    }
}

fn request_on(stream: &UnixStream, request: &Value) -> Value {
    let mut w = stream.try_clone().unwrap();
    w.write_all(format!("{request}\n").as_bytes()).unwrap();
    let mut line = String::new();
    BufReader::new(stream).read_line(&mut line).unwrap();
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("bad answer {line:?}: {e}"))
}

struct Watchdog {
    span_s: f64,
    pings: usize,
    max_gap_s: f64,
    late: usize,
}

struct Load {
    requests: usize,
    per_s: f64,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    navigating: f64,
    cpu: f64,
}

struct Idle {
    cpu: f64,
    rss_mb: f64,
    peak_mb: f64,
}

/// `status` from `CLIENTS` clients for `seconds`.
fn load(d: &Daemon, seconds: f64) -> Load {
    let cpu0 = cpu_ns(d.pid);
    let begun = Instant::now();
    let until = begun + Duration::from_secs_f64(seconds);
    let threads: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let socket = d.socket.clone();
            std::thread::spawn(move || status_loop(&socket, until))
        })
        .collect();
    let mut latencies = Vec::new();
    let mut navigating = 0usize;
    for t in threads {
        let (l, n) = t.join().unwrap();
        latencies.extend(l);
        navigating += n;
    }
    let elapsed = begun.elapsed().as_secs_f64();
    let cpu = (cpu_ns(d.pid) - cpu0) as f64 / (elapsed * 1e9);
    latencies.sort_unstable();
    let pct = |q: f64| robel::stats::quantile_of_sorted(&latencies, q).expect("status answered") as f64 / 1e6;
    Load {
        requests: latencies.len(),
        per_s: latencies.len() as f64 / elapsed,
        p50_ms: pct(0.50),
        p99_ms: pct(0.99),
        max_ms: *latencies.last().unwrap() as f64 / 1e6,
        navigating: navigating as f64 / latencies.len() as f64,
        cpu,
    }
}

/// Asks `status` until `until`; each round trip in ns, and how many
/// answers said a navigation was running.
fn status_loop(socket: &Path, until: Instant) -> (Vec<u64>, usize) {
    let stream = UnixStream::connect(socket).unwrap();
    let mut writer = stream.try_clone().unwrap();
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    let mut out = Vec::new();
    let mut navigating = 0;
    while Instant::now() < until {
        let t = Instant::now();
        writer.write_all(b"{\"cmd\":\"status\"}\n").unwrap();
        line.clear();
        reader.read_line(&mut line).unwrap();
        out.push(t.elapsed().as_nanos() as u64);
        assert!(line.starts_with("{\"ok\":true"), "{line}");
        if line.contains("\"state\":\"navigating\"") {
            navigating += 1;
        }
    }
    (out, navigating)
}

fn idle(d: &Daemon) -> Idle {
    let cpu0 = cpu_ns(d.pid);
    let t0 = Instant::now();
    std::thread::sleep(IDLE);
    let cpu = (cpu_ns(d.pid) - cpu0) as f64 / t0.elapsed().as_nanos() as f64;
    let (rss, hwm) = memory_kb(d.pid);
    Idle { cpu, rss_mb: rss as f64 / 1024.0, peak_mb: hwm as f64 / 1024.0 }
}

fn is_navigating(status: &Value) -> bool {
    status["status"]["robot"]["task"]["state"] == "navigating"
}

/// Keeps a navigation running until `stop`: whenever the robot is idle,
/// sends it to the next cell of the world. Returns the tasks started and
/// how the ended ones ended.
fn keep_navigating(d: &Daemon, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<(u32, Vec<String>)> {
    let socket = d.socket.clone();
    std::thread::spawn(move || {
        let stream = UnixStream::connect(&socket).unwrap();
        let status = request_on(&stream, &json!({"cmd": "status"}));
        let cells: Vec<String> = status["status"]["robot"]["cells"]
            .as_array()
            .expect("the simulated robot lists its cells")
            .iter()
            .filter_map(|c| c.as_str().map(str::to_string))
            .collect();
        let events = UnixStream::connect(&socket).unwrap();
        assert_eq!(request_on(&events, &json!({"cmd": "subscribe"}))["ok"], true);
        events.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        let mut events = BufReader::new(events);
        let mut outcomes = Vec::new();
        let (mut started, mut next) = (0u32, 0usize);
        let mut line = String::new();
        while !stop.load(Ordering::SeqCst) {
            // A timed-out read keeps what it read; the line is complete when it ends in '\n'.
            let _ = events.read_line(&mut line);
            if line.ends_with('\n') {
                if let Ok(e) = serde_json::from_str::<Value>(&line) {
                    if e["event"] == "task_ended" {
                        outcomes.push(e["outcome"].as_str().unwrap_or("?").to_string());
                    }
                }
                line.clear();
            }
            if is_navigating(&request_on(&stream, &json!({"cmd": "status"}))) {
                continue;
            }
            let r = request_on(&stream, &json!({"cmd": "navigate", "target": cells[next % cells.len()]}));
            next += 1;
            if r["ok"] == true {
                started += 1;
            }
        }
        let _ = request_on(&stream, &json!({"cmd": "cancel"}));
        (started, outcomes)
    })
}

fn main() {
    let load_s: f64 = std::env::var("ROBEL_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let load_before = loadavg();
    let tag = std::process::id();

    // 1. Baseline: no robot.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("modalities")).unwrap();
    for (name, speed) in [("M1", "elastic_band"), ("M2", "nd")] {
        std::fs::write(
            d.join(format!("modalities/{name}.toml")),
            format!("name = \"{name}\"\n[producers]\nmotion = \"effector\"\nspeed_ref = \"{speed}\"\n"),
        )
        .unwrap();
    }
    let instance = format!("benchnone{tag}");
    let base = Daemon::start(
        d,
        &format!(
            "[robot]\nkind = \"none\"\nmodalities_dir = \"{0}/modalities\"\ninstance = \"{instance}\"\n\
             state_dir = \"{0}/state\"\n[socket]\npath = \"{0}/robeld.sock\"\n[log]\nlevel = \"warn\"\n",
            d.display()
        ),
        &format!("robel_{instance}_"),
    );
    let t0 = Instant::now();
    let base_load = load(&base, load_s);
    std::thread::sleep(Duration::from_secs(1));
    let base_idle = idle(&base);
    let base_dog = base.watchdog(t0, Instant::now());
    let base_exit = base.shutdown();

    // 2. The default configuration: the simulated robot attached.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let instance = format!("benchsim{tag}");
    let sim = Daemon::start(
        d,
        &format!(
            "# config/robeld.toml's defaults; only where the daemon's files go is changed.\n\
             [robot]\ninstance = \"{instance}\"\nstate_dir = \"{0}/state\"\n[socket]\npath = \"{0}/robeld.sock\"\n",
            d.display()
        ),
        &format!("robel_{instance}_"),
    );
    let attached = sim.request(json!({"cmd": "status"}));
    assert_eq!(attached["status"]["robot"]["kind"], "simulation", "{attached}");
    std::thread::sleep(Duration::from_secs(2));
    let t_idle = Instant::now();
    let sim_idle = idle(&sim);
    let sim_idle_dog = sim.watchdog(t_idle, Instant::now());

    let stop = Arc::new(AtomicBool::new(false));
    let keeper = keep_navigating(&sim, stop.clone());
    let begun = Instant::now();
    while !is_navigating(&sim.request(json!({"cmd": "status"}))) {
        assert!(begun.elapsed() < Duration::from_secs(30), "no navigation started");
        std::thread::sleep(Duration::from_millis(20));
    }
    let t_nav = Instant::now();
    // The navigation alone for a while, then under the status load; the robot's
    // progress and its actors' missed periods in each window.
    std::thread::sleep(Duration::from_millis(500));
    let (s0, a0) = (sim.request(json!({"cmd": "status"})), sim.request(json!({"cmd": "actors"})));
    let quiet = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(NAV_QUIET_S));
    let (s1, a1) = (sim.request(json!({"cmd": "status"})), sim.request(json!({"cmd": "actors"})));
    let quiet_s = quiet.elapsed().as_secs_f64();
    let sim_load = load(&sim, load_s);
    let (s2, a2) = (sim.request(json!({"cmd": "status"})), sim.request(json!({"cmd": "actors"})));
    let windows = [
        Window::between("navigation alone", quiet_s, (&s0, &a0), (&s1, &a1)),
        Window::between("navigation under the status load", load_s, (&s1, &a1), (&s2, &a2)),
    ];
    std::thread::sleep(Duration::from_secs(1));
    let nav_dog = sim.watchdog(t_nav, Instant::now());
    stop.store(true, Ordering::SeqCst);
    let (tasks, outcomes) = keeper.join().unwrap();
    let (rss_nav, hwm_nav) = memory_kb(sim.pid);
    let sim_exit = sim.shutdown();
    let load_after = loadavg();

    let half = WATCHDOG.as_secs_f64() / 2.0;
    println!("robeld benchmark: {CLIENTS} concurrent `status` clients for {load_s:.0} s; idle {} s; watchdog {:.1} s (pings expected every {half:.2} s)", IDLE.as_secs(), WATCHDOG.as_secs_f64());
    println!("load average (1, 5, 15 min): before {load_before}, after {load_after}; {} cores", cores());
    println!();
    println!("| {:<44} | {:>16} | {:>20} | {:>12} |", "", "no robot", "simulated robot", "target");
    println!("|{:-<46}|{:->18}|{:->22}|{:->14}|", "", "", "", "");
    let row = |name: &str, a: String, b: String, target: &str| {
        println!("| {name:<44} | {a:>16} | {b:>20} | {target:>12} |");
    };
    row(
        "status req/s (navigation running for sim)",
        format!("{:.0}", base_load.per_s),
        format!("{:.0}", sim_load.per_s),
        ">= 5000",
    );
    row("status requests answered", base_load.requests.to_string(), sim_load.requests.to_string(), "");
    row("answers given while navigating", "-".into(), format!("{:.1} %", sim_load.navigating * 100.0), "100 %");
    row("status latency p50 (ms)", format!("{:.3}", base_load.p50_ms), format!("{:.3}", sim_load.p50_ms), "");
    row("status latency p99 (ms)", format!("{:.3}", base_load.p99_ms), format!("{:.3}", sim_load.p99_ms), "< 5");
    row("status latency max (ms)", format!("{:.3}", base_load.max_ms), format!("{:.3}", sim_load.max_ms), "");
    row(
        "CPU under load (% of a core)",
        format!("{:.1}", base_load.cpu * 100.0),
        format!("{:.1}", sim_load.cpu * 100.0),
        "",
    );
    row(
        "idle CPU, 10 s (% of a core)",
        format!("{:.3}", base_idle.cpu * 100.0),
        format!("{:.3}", sim_idle.cpu * 100.0),
        "< 2",
    );
    row("idle RSS (MB)", format!("{:.1}", base_idle.rss_mb), format!("{:.1}", sim_idle.rss_mb), "< 64");
    row(
        "peak RSS (MB) (sim: after navigating)",
        format!("{:.1}", base_idle.peak_mb),
        format!("{:.1} (RSS {:.1})", hwm_nav as f64 / 1024.0, rss_nav as f64 / 1024.0),
        "",
    );
    row(
        "watchdog: phase (s)",
        format!("{:.1} (load+idle)", base_dog.span_s),
        format!("{:.1} (navigating)", nav_dog.span_s),
        "",
    );
    row("watchdog pings", base_dog.pings.to_string(), nav_dog.pings.to_string(), "");
    row(
        "watchdog max gap (s)",
        format!("{:.3}", base_dog.max_gap_s),
        format!("{:.3}", nav_dog.max_gap_s),
        &format!("~{half:.2}"),
    );
    row("watchdog late (gap > 1 s)", base_dog.late.to_string(), nav_dog.late.to_string(), "0");
    row("watchdog max gap idle (s)", "-".into(), format!("{:.3}", sim_idle_dog.max_gap_s), &format!("~{half:.2}"));
    println!();
    println!("the robot (actor statistics are refreshed every 0.5 s, so windows are approximate):");
    for w in &windows {
        println!(
            "  {:<34} {:>4.1} s: moved {:.2} m, {:>5} actor ticks (rates ask for {:.0}), {:>5} missed periods \
             (overruns), {} errors",
            w.name, w.seconds, w.moved_m, w.ticks, w.expected, w.overruns, w.errors
        );
    }
    let worst = |a: &Value, k: &str| {
        a["actors"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|a| Some((a[k].as_f64()?, a["name"].as_str()?.to_string())))
            .fold((0.0, String::new()), |m, x| if x.0 > m.0 { x } else { m })
    };
    for (when, a) in [("before the load", &a1), ("after the load", &a2)] {
        let (step, step_by) = worst(a, "step_p99_us");
        let (jitter, jitter_by) = worst(a, "start_jitter_p99_us");
        println!(
            "  since the navigation started, {when}: worst step p99 {step:.0} us ({step_by}), worst start jitter p99 \
             {:.1} ms ({jitter_by})",
            jitter / 1e3
        );
    }
    println!("navigations during the load: {tasks} started; ended: {outcomes:?}");
    println!("robeld exited: no robot {base_exit}; simulated robot {sim_exit}");
}

/// What the robot did between two (`status`, `actors`) answers.
struct Window {
    name: &'static str,
    seconds: f64,
    moved_m: f64,
    ticks: u64,
    /// The ticks the running cyclic actors' rates ask for in the window.
    expected: f64,
    overruns: u64,
    errors: u64,
}

impl Window {
    fn between(name: &'static str, seconds: f64, from: (&Value, &Value), to: (&Value, &Value)) -> Window {
        let sum = |a: &Value, k: &str| {
            a["actors"].as_array().map(|l| l.iter().filter_map(|x| x[k].as_u64()).sum::<u64>()).unwrap_or(0)
        };
        let delta = |k: &str| sum(to.1, k).saturating_sub(sum(from.1, k));
        Window {
            name,
            seconds,
            moved_m: displacement(from.0, to.0),
            ticks: delta("ticks"),
            expected: to.1["actors"]
                .as_array()
                .map(|l| {
                    l.iter().filter(|a| a["running"] == true).filter_map(|a| a["frequency_hz"].as_f64()).sum::<f64>()
                })
                .unwrap_or(0.0)
                * seconds,
            overruns: delta("overruns"),
            errors: delta("errors"),
        }
    }
}

/// Straight-line distance between the robot's poses in two `status` answers, m.
fn displacement(a: &Value, b: &Value) -> f64 {
    let xy = |s: &Value| {
        let p = &s["status"]["robot"]["pose"];
        [p["x_m"].as_f64().unwrap_or(f64::NAN), p["y_m"].as_f64().unwrap_or(f64::NAN)]
    };
    let (a, b) = (xy(a), xy(b));
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// CPU time of all the process's threads, ns.
fn cpu_ns(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// (VmRSS, VmHWM) in kB.
fn memory_kb(pid: u32) -> (u64, u64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}
