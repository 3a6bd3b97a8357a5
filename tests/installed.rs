//! The binaries outside the repository: from an empty directory, with a
//! home of their own, `robel sim` finds the shipped world, manifests and
//! modalities (written once from the binary to the cache), and drives the
//! same trajectory as in the repository; `robel init` writes an editable
//! copy that robeld's `--check-config` accepts and that `robel sim` then
//! prefers; `robel man` and `robel completions` work.

use std::path::Path;
use std::process::{Command, Output};

const ROBEL: &str = env!("CARGO_BIN_EXE_robel");
const ROBELD: &str = env!("CARGO_BIN_EXE_robeld");

/// Runs a binary in `dir` with `dir/home` as its home and nothing else of the caller's.
fn run_in(dir: &Path, bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .current_dir(dir)
        .env("HOME", dir.join("home"))
        .env_remove("XDG_CONFIG_HOME")
        .env_remove("XDG_CACHE_HOME")
        .env_remove("RUST_LOG")
        .output()
        .unwrap()
}

fn trajectory(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    let line = text.lines().find(|l| l.contains("trajectory")).unwrap_or_else(|| panic!("no trajectory in {text}"));
    line.rsplit(' ').next().unwrap().to_string()
}

#[test]
fn robel_sim_runs_from_an_empty_directory_and_init_gives_an_editable_copy() {
    let dir = tempfile::tempdir().unwrap();
    let in_repo = Command::new(ROBEL).args(["sim"]).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    let outside = run_in(dir.path(), ROBEL, &["sim", "--plot", "nav.svg"]);
    assert_eq!(trajectory(&outside), trajectory(&in_repo), "the same world, manifests and modalities");
    assert!(dir.path().join("nav.svg").exists());
    let cache = dir.path().join("home/.cache/robel");
    assert_eq!(std::fs::read_dir(&cache).unwrap().count(), 1, "one built-in copy in {}", cache.display());

    // an editable copy, accepted by robeld and preferred over the built-in one
    let init = run_in(dir.path(), ROBEL, &["init", "home/.config/robel"]);
    assert!(init.status.success(), "{}", String::from_utf8_lossy(&init.stderr));
    let again = run_in(dir.path(), ROBEL, &["init", "home/.config/robel"]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("exists already"));
    let config = dir.path().join("home/.config/robel/config/robeld.toml");
    let check = run_in(dir.path(), ROBELD, &["--check-config", config.to_str().unwrap()]);
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
    let world = dir.path().join("home/.config/robel/config/worlds/open_hall.toml");
    std::fs::write(&world, "not a world").unwrap();
    let edited = run_in(dir.path(), ROBEL, &["sim"]);
    let err = String::from_utf8_lossy(&edited.stderr);
    assert!(!edited.status.success() && err.contains(".config/robel/config/worlds/open_hall.toml"), "{err}");
}

#[test]
fn manual_pages_and_completions_come_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let man = run_in(dir.path(), ROBEL, &["man", "man"]);
    assert!(man.status.success(), "{}", String::from_utf8_lossy(&man.stderr));
    for page in ["robel.1", "robeld.1", "robel-sim.1", "robel-fleet-status.1", "robel-experiment-fleet.1"] {
        let text = std::fs::read_to_string(dir.path().join("man").join(page)).unwrap_or_else(|_| panic!("{page}"));
        assert!(text.contains(".TH"), "{page} is a manual page");
    }
    let bash = run_in(dir.path(), ROBEL, &["completions", "bash"]);
    let script = String::from_utf8_lossy(&bash.stdout);
    assert!(bash.status.success() && script.contains("_robel()") && script.contains("experiment"), "{script}");
}
