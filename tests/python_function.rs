//! The Python example (`examples/python/`): a Python sm function,
//! `go_to_goal`, run as a process actor in place of `nd` (modality MPY)
//! reaches the goal in the open hall, and its helper module's message
//! layouts are the Rust ones.
//!
//! Needs a Python with the `iceoryx2` package 0.10: `ROBEL_TEST_PYTHON_BIN`
//! names its bin folder (`.ci/run` makes a venv in `.venv` and sets it);
//! without it these tests say so and pass without running.

use std::path::{Path, PathBuf};
use std::process::Command;

use iceoryx2::prelude::ZeroCopySend;
use robel_sm::data::*;
use robel_sm::process::protocol::{StepCommand, StepReply};

const ROBEL: &str = env!("CARGO_BIN_EXE_robel");

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Python bin folder, or `None` (with a message) when the tests are skipped.
fn python_bin(test: &str) -> Option<PathBuf> {
    match std::env::var_os("ROBEL_TEST_PYTHON_BIN").filter(|v| !v.is_empty()) {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            assert!(
                dir.join("python3").exists(),
                "ROBEL_TEST_PYTHON_BIN={} has no python3 (expected a venv's bin folder)",
                dir.display()
            );
            Some(dir)
        }
        None => {
            eprintln!(
                "SKIPPED {test}: ROBEL_TEST_PYTHON_BIN is not set (the bin folder of a Python with \
                 `pip install 'iceoryx2==0.10.*'`; .ci/run sets it)"
            );
            None
        }
    }
}

/// PATH with `bin` first, so that the manifest's `python3` is that one.
fn path_with(bin: &Path) -> std::ffi::OsString {
    let mut dirs = vec![bin.to_path_buf()];
    if let Some(path) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&path));
    }
    std::env::join_paths(dirs).unwrap()
}

/// `robel sim ARGS --json --actors` from the repository root with `bin` first on PATH.
fn sim(bin: &Path, args: &[&str]) -> serde_json::Value {
    let out = Command::new(ROBEL)
        .arg("sim")
        .args(args)
        .args(["--json", "--actors"])
        .current_dir(repo())
        .env("PATH", path_with(bin))
        .output()
        .expect("robel runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "robel sim {args:?} failed: {}\nstdout: {stdout}\nstderr: {stderr}", out.status);
    serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("robel sim {args:?}: not JSON ({e}): {stdout}\nstderr: {stderr}"))
}

fn shm_left(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn the_python_go_to_goal_function_reaches_the_goal_in_the_open_hall() {
    let Some(bin) = python_bin("the_python_go_to_goal_function_reaches_the_goal_in_the_open_hall") else {
        return;
    };
    // `robel_t*` prefixes are swept by .ci/run if a killed run leaves any.
    let instance = format!("tpy{}", std::process::id());
    let seed = "3";
    let started = std::time::Instant::now();
    let run = sim(
        &bin,
        &[
            "--sm-dir",
            "examples/python/sm_functions",
            "--modalities-dir",
            "examples/python/modalities",
            "--modality",
            "MPY",
            "--seed",
            seed,
            "--instance",
            &instance,
        ],
    );
    let wall = started.elapsed();
    assert_eq!(run["modality"], "MPY", "{run}");
    assert_eq!(run["reached"], true, "the Python function reaches seed {seed}'s goal: {run}");
    assert!(run["failure"].is_null() && run["failures"].as_array().is_some_and(|f| f.is_empty()), "{run}");
    assert!(run["final_error_m"].as_f64().unwrap() < 0.4, "{run}");

    // The Python process really stepped: its actor ticked at 10 Hz for the
    // whole run, without errors or restarts.
    let actors = run["actors"].as_array().expect("--actors gives per-actor statistics");
    let actor =
        actors.iter().find(|a| a["name"] == "go_to_goal").unwrap_or_else(|| panic!("no go_to_goal actor: {run}"));
    let ticks = actor["ticks"].as_u64().unwrap();
    let sim_time_s = run["sim_time_s"].as_f64().unwrap();
    assert!(ticks as f64 >= 0.9 * 10.0 * sim_time_s, "go_to_goal ticked {ticks} times in {sim_time_s} s: {actor}");
    assert_eq!(actor["errors"], 0, "{actor}");
    assert_eq!(actor["restarts"], 0, "{actor}");
    assert!(actors.iter().all(|a| a["name"] != "nd"), "MPY has no nd: {run}");

    // And it drove the robot: M2 (nd in place of go_to_goal) takes another
    // path from the same start to the same goal.
    let m2 = sim(&bin, &["--modality", "M2", "--seed", seed, "--instance", &instance]);
    assert_eq!(m2["start"], run["start"]);
    assert_eq!(m2["goal"], run["goal"]);
    assert_ne!(m2["trajectory_hash"], run["trajectory_hash"], "MPY and M2 drove the same trajectory");

    let left = shm_left(&format!("robel_{instance}_"));
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    eprintln!(
        "MPY seed {seed}: reached in {sim_time_s} s of sim time, {ticks} Python steps, wall {:.2} s (M2: {} s)",
        wall.as_secs_f64(),
        m2["sim_time_s"]
    );
}

/// Size, alignment and iceoryx2 type name of `T`.
fn layout<T: ZeroCopySend>() -> (String, usize, usize) {
    // SAFETY: type_name only returns the name the derive macro was given.
    let name = unsafe { <T as ZeroCopySend>::type_name() }.to_string();
    (name, std::mem::size_of::<T>(), std::mem::align_of::<T>())
}

#[test]
fn the_python_helper_has_the_rust_message_layouts() {
    let Some(bin) = python_bin("the_python_helper_has_the_rust_message_layouts") else {
        return;
    };
    let script = "import ctypes, json, robel_sm\n\
                  types = list(robel_sm.DATUM_TYPES.items()) + [('step_command', robel_sm.StepCommand), ('step_reply', robel_sm.StepReply), ('pose_', robel_sm.Pose)]\n\
                  print(json.dumps({d: [t.type_name(), ctypes.sizeof(t), ctypes.alignment(t)] for d, t in types}))\n";
    let out = Command::new(bin.join("python3"))
        .args(["-c", script])
        .current_dir(repo().join("examples/python"))
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "python: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    let python: std::collections::BTreeMap<String, (String, usize, usize)> =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    macro_rules! layouts {
        ([$($t:ty = $name:literal),*]) => {
            vec![$(($name, layout::<$t>()),)*]
        };
    }
    let mut every: Vec<(&str, (String, usize, usize))> = robel_sm::for_each_datum!(layouts!());
    every.extend([
        ("step_command", layout::<StepCommand>()),
        ("step_reply", layout::<StepReply>()),
        ("pose_", layout::<Pose>()),
    ]);
    let rust: std::collections::BTreeMap<String, (String, usize, usize)> =
        every.into_iter().map(|(d, l)| (d.to_string(), l)).collect();
    assert_eq!(
        rust.keys().filter(|d| !d.ends_with('_') && !d.starts_with("step_")).count(),
        DATUM_NAMES.len(),
        "every datum of the SDK is compared"
    );
    assert_eq!(python, rust, "Python (left) and Rust (right): datum -> (type name, size, alignment)");
}

/// `robel sim --sm-dir` loads a whole folder, so the example's catalogue
/// holds copies of the built-ins MPY uses: they must stay the shipped ones.
#[test]
fn the_example_catalogue_copies_the_shipped_manifests() {
    for name in ["sick", "odometry", "segment_loc", "effector"] {
        let shipped = std::fs::read_to_string(repo().join(format!("sm_functions/{name}.toml"))).unwrap();
        let copy = std::fs::read_to_string(repo().join(format!("examples/python/sm_functions/{name}.toml"))).unwrap();
        assert_eq!(copy, shipped, "examples/python/sm_functions/{name}.toml differs from sm_functions/{name}.toml");
    }
}
