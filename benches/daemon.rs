//! robeld under load: `cargo bench --bench daemon`.
//!
//! Starts robeld (no robot attached) with a watchdog of 1 s on a notify
//! socket of its own, then measures:
//! - `status` from 64 concurrent clients for 5 s: requests per second,
//!   latency p50 / p99 / max (targets: >= 5,000 req/s, p99 < 5 ms);
//! - idle CPU over 10 s (share of one core, from /proc/<pid>/task/*/schedstat;
//!   target < 2 %) and RSS (VmRSS, VmHWM from /proc/<pid>/status; target < 64 MB);
//! - the gaps between watchdog pings over the whole run (late: a gap over
//!   the 1 s deadline).
//!
//! Set `ROBEL_BENCH_SECONDS` to change the load duration.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const CLIENTS: usize = 64;
const WATCHDOG: Duration = Duration::from_secs(1);

fn main() {
    let load_s: f64 = std::env::var("ROBEL_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5.0);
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
    let socket = d.join("robeld.sock");
    let config = d.join("robeld.toml");
    std::fs::write(
        &config,
        format!(
            "[robot]\nkind = \"none\"\nmodalities_dir = \"{0}/modalities\"\ninstance = \"bench\"\nstate_dir = \"{0}/state\"\n\
             [socket]\npath = \"{0}/robeld.sock\"\n[log]\nlevel = \"warn\"\n",
            d.display()
        ),
    )
    .unwrap();
    let notify_path = d.join("notify");
    let notify = UnixDatagram::bind(&notify_path).unwrap();
    let pings: Arc<Mutex<Vec<Instant>>> = Arc::default();
    {
        let pings = pings.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = notify.recv(&mut buf) {
                if &buf[..n] == b"WATCHDOG=1" {
                    pings.lock().unwrap().push(Instant::now());
                }
            }
        });
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_robeld"))
        .arg("--config")
        .arg(&config)
        .env("NOTIFY_SOCKET", &notify_path)
        .env("WATCHDOG_USEC", WATCHDOG.as_micros().to_string())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id();
    while UnixStream::connect(&socket).is_err() {
        std::thread::sleep(Duration::from_millis(20));
    }

    // 64 concurrent clients asking `status`.
    let begun = Instant::now();
    let until = begun + Duration::from_secs_f64(load_s);
    let threads: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let socket = socket.clone();
            std::thread::spawn(move || status_loop(&socket, until))
        })
        .collect();
    let mut latencies: Vec<u64> = threads.into_iter().flat_map(|t| t.join().unwrap()).collect();
    let elapsed = begun.elapsed().as_secs_f64();
    latencies.sort_unstable();
    let pct = |p: f64| latencies[((latencies.len() as f64 * p) as usize).min(latencies.len() - 1)] as f64 / 1e3;
    let (rss_load, _) = memory_kb(pid);
    println!("status, {CLIENTS} concurrent clients, {elapsed:.1} s:");
    println!("  {} requests, {:.0} req/s", latencies.len(), latencies.len() as f64 / elapsed);
    println!(
        "  latency p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        pct(0.50) / 1e3,
        pct(0.99) / 1e3,
        *latencies.last().unwrap() as f64 / 1e6
    );
    println!("  RSS under load {:.1} MB", rss_load as f64 / 1024.0);

    // Idle.
    std::thread::sleep(Duration::from_secs(1));
    let cpu0 = cpu_ns(pid);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs(10));
    let cpu = (cpu_ns(pid) - cpu0) as f64 / t0.elapsed().as_nanos() as f64;
    let (rss, hwm) = memory_kb(pid);
    println!(
        "idle, 10 s: CPU {:.3} % of a core; RSS {:.1} MB (peak {:.1} MB)",
        cpu * 100.0,
        rss as f64 / 1024.0,
        hwm as f64 / 1024.0
    );

    // Watchdog.
    let pings = pings.lock().unwrap().clone();
    let gaps: Vec<f64> = pings.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
    let max_gap = gaps.iter().cloned().fold(0.0, f64::max);
    let late = gaps.iter().filter(|&&g| g > WATCHDOG.as_secs_f64()).count();
    println!(
        "watchdog {:.1} s: {} pings, every {:.3} s expected, max gap {:.3} s, late {late}",
        WATCHDOG.as_secs_f64(),
        pings.len(),
        WATCHDOG.as_secs_f64() / 2.0,
        max_gap
    );

    let mut s = UnixStream::connect(&socket).unwrap();
    s.write_all(b"{\"cmd\":\"shutdown\"}\n").unwrap();
    let status = child.wait().unwrap();
    println!("robeld exited: {status}");
}

/// Asks `status` until `until`; returns each round trip in ns.
fn status_loop(socket: &Path, until: Instant) -> Vec<u64> {
    let stream = UnixStream::connect(socket).unwrap();
    let mut writer = stream.try_clone().unwrap();
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    let mut out = Vec::new();
    while Instant::now() < until {
        let t = Instant::now();
        writer.write_all(b"{\"cmd\":\"status\"}\n").unwrap();
        line.clear();
        reader.read_line(&mut line).unwrap();
        out.push(t.elapsed().as_nanos() as u64);
        assert!(line.starts_with("{\"ok\":true"), "{line}");
    }
    out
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
