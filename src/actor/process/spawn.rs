//! Spawning a process actor's program: the program resolved from the
//! manifest's `exec`, its own process group, death with its parent
//! (`PR_SET_PDEATHSIG`), the environment of [`ProcessEnv`], and its stdout
//! and stderr read into the log, their last lines kept for error messages.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use robel_sm::process::ProcessEnv;

use crate::error::{Error, Result};

/// Lines of stderr kept for error messages.
const STDERR_LINES: usize = 12;

/// Finds the program of `exec[0]`: a path with a `/` relative to the
/// manifest's folder; a bare name in the manifest's folder, then beside the
/// running executable (so `robel` is the robel that runs), then on `PATH`.
pub fn resolve_program(program: &str, manifest_dir: &Path) -> Option<PathBuf> {
    let candidate = manifest_dir.join(program);
    if program.contains('/') {
        return is_executable(&candidate).then_some(candidate);
    }
    let beside_exe = std::env::current_exe().ok().and_then(|e| e.parent().map(|d| d.join(program)));
    let on_path = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).map(|d| d.join(program)).collect::<Vec<_>>())
        .unwrap_or_default();
    std::iter::once(candidate).chain(beside_exe).chain(on_path).find(|p| is_executable(p))
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    path.metadata().is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// Reads what the program writes on `stream` line by line into the log
/// (it never reaches the executive's own stdout), keeping the last lines.
fn read_lines(
    pipe: impl std::io::Read + Send + 'static,
    stream: &'static str,
    function: &str,
    tail: Arc<Mutex<VecDeque<String>>>,
) -> Result<()> {
    let function = function.to_string();
    std::thread::Builder::new()
        .name(format!("{function}-{stream}"))
        .spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(|l| l.ok()) {
                tracing::info!(target: "robel::process", actor = %function, stream, "{line}");
                let mut t = tail.lock().unwrap_or_else(|p| p.into_inner());
                if t.len() == STDERR_LINES {
                    t.pop_front();
                }
                t.push_back(line);
            }
        })
        .map(|_| ())
        .map_err(|e| Error::invalid(format!("cannot start the {stream} reader: {e}")))
}

/// A running process actor's program.
pub struct Spawned {
    child: Child,
    stderr: Arc<Mutex<VecDeque<String>>>,
    exited: Option<ExitStatus>,
}

impl Spawned {
    /// Starts `exec` (already checked) in `dir` with `env`'s variables.
    pub fn start(manifest: &Path, exec: &[String], dir: &Path, env: &ProcessEnv) -> Result<Spawned> {
        let program = resolve_program(&exec[0], dir).ok_or_else(|| {
            Error::file(
                manifest,
                format!(
                    "key 'exec': program \"{}\" not found or not executable (looked in {}, beside {}, and on PATH)",
                    exec[0],
                    dir.display(),
                    std::env::current_exe().map(|e| e.display().to_string()).unwrap_or_default()
                ),
            )
        })?;
        let mut command = Command::new(&program);
        command
            .args(&exec[1..])
            .current_dir(dir)
            .envs(env.to_vars())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        command.process_group(0);
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            command.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = command
            .spawn()
            .map_err(|e| Error::file(manifest, format!("key 'exec': cannot start {}: {e}", program.display())))?;
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        if let Some(pipe) = child.stdout.take() {
            read_lines(pipe, "stdout", &env.function, stderr.clone())?;
        }
        if let Some(pipe) = child.stderr.take() {
            read_lines(pipe, "stderr", &env.function, stderr.clone())?;
        }
        Ok(Spawned { child, stderr, exited: None })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// How it exited, if it has.
    pub fn exit_status(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait().ok().flatten();
        }
        self.exited
    }

    /// The last lines it printed on stderr, joined, or "(nothing)".
    pub fn stderr_tail(&self) -> String {
        // The reader thread may be a moment behind an exit: give it that moment.
        std::thread::sleep(Duration::from_millis(20));
        let t = self.stderr.lock().unwrap_or_else(|p| p.into_inner());
        if t.is_empty() {
            "(nothing)".into()
        } else {
            t.iter().cloned().collect::<Vec<_>>().join(" | ")
        }
    }

    /// Why it is gone: its exit status and its last stderr lines.
    pub fn death_report(&mut self) -> String {
        let status = self.exit_status().map(describe_exit).unwrap_or_else(|| "is still running".into());
        format!("process {} {status}; stderr: {}", self.pid(), self.stderr_tail())
    }

    /// SIGTERM to its process group, then SIGKILL if it has not exited
    /// after `grace`. Reaps it.
    pub fn end(&mut self, grace: Duration) {
        if self.exit_status().is_some() {
            return;
        }
        self.signal_group(libc::SIGTERM);
        if self.wait_exit(grace) {
            return;
        }
        self.kill();
    }

    /// SIGKILL to its process group, and reaps it.
    pub fn kill(&mut self) {
        if self.exit_status().is_none() {
            self.signal_group(libc::SIGKILL);
            self.exited = self.child.wait().ok();
        }
    }

    fn signal_group(&self, signal: libc::c_int) {
        // SAFETY: plain syscall; the group id is the child's pid (process_group(0)).
        unsafe { libc::kill(-(self.child.id() as libc::pid_t), signal) };
    }

    fn wait_exit(&mut self, grace: Duration) -> bool {
        let until = Instant::now() + grace;
        while Instant::now() < until {
            if self.exit_status().is_some() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.exit_status().is_some()
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        self.kill();
    }
}

/// "exited with status 3" / "was killed by signal 9".
pub fn describe_exit(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => format!("was killed by signal {s}"),
        _ => format!("ended ({status})"),
    }
}
