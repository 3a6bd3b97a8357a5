//! Navigations of the simulated robot through the `robel` binary on the
//! virtual clock: a navigation reaches its goal, the same seed gives the
//! same trajectory, bad input is named, and the learning experiment writes
//! its records and figures.

mod common;
use common::robel;

use std::path::Path;

use serde_json::Value;

fn sim_json(args: &[&str]) -> Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    let (_, out, err) = robel(&all);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out} {err}"))
}

#[test]
fn m1_reaches_a_goal_in_the_open_hall_and_reports_what_it_did() {
    let r = sim_json(&["--world", "open_hall", "--modality", "M1", "--seed", "1"]);
    assert_eq!(r["reached"], true, "{r}");
    assert!(r["failure"].is_null());
    assert_eq!(r["modality"], "M1");
    let (t, d) = (r["sim_time_s"].as_f64().unwrap(), r["distance_m"].as_f64().unwrap());
    assert!(t > 5.0 && d > 5.0 && d / t > 0.3, "{r}");
    assert!(r["final_error_m"].as_f64().unwrap() < 0.8, "scored on ground truth: {r}");
    assert!(r["wall_time_s"].as_f64().unwrap() >= 0.0);
    assert_eq!(r["trajectory_hash"].as_str().unwrap().len(), 16);
}

#[test]
fn the_same_seed_gives_the_same_trajectory_and_another_seed_another() {
    let a = sim_json(&["--world", "open_hall_cluttered", "--modality", "M2", "--seed", "4"]);
    let b = sim_json(&["--world", "open_hall_cluttered", "--modality", "M2", "--seed", "4"]);
    let c = sim_json(&["--world", "open_hall_cluttered", "--modality", "M2", "--seed", "5"]);
    assert_eq!(a["trajectory_hash"], b["trajectory_hash"]);
    assert_eq!(a["sim_time_s"], b["sim_time_s"]);
    assert_ne!(a["trajectory_hash"], c["trajectory_hash"]);
}

#[test]
fn a_plot_shows_the_world_and_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("nav.svg");
    let (code, _, err) = robel(&["sim", "--seed", "2", "--plot", svg.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") || text.starts_with("<?xml"), "{}", &text[..80.min(text.len())]);
    assert!(text.contains("start") && text.contains("goal"));
}

#[test]
fn bad_modality_and_world_files_are_named_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("bad.toml");
    std::fs::write(&m, "name = \"bad\"\n[producers]\nmotion = \"effector\"\n[parameters.nd]\nmax_speed_mps = 1\n")
        .unwrap();
    let (code, _, err) = robel(&["sim", "--modalities-dir", dir.path().to_str().unwrap(), "--modality", "bad"]);
    assert_ne!(code, 0);
    assert!(err.contains("bad.toml") && err.contains("parameters.nd"), "{err}");

    std::fs::write(&m, "name = \"bad\"\nproducer = 3\n").unwrap();
    let (_, _, err) = robel(&["sim", "--modalities-dir", dir.path().to_str().unwrap(), "--modality", "bad"]);
    assert!(err.contains("bad.toml") && err.contains("line 2") && err.contains("producer"), "{err}");

    let w = dir.path().join("w.toml");
    let hall =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/worlds/open_hall.toml")).unwrap();
    std::fs::write(&w, hall.replacen("colour = \"open_area\"", "colour = \"hallway\"", 1)).unwrap();
    let (code, _, err) = robel(&["sim", "--world", w.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("w.toml") && err.contains("hallway"), "{err}");

    let (code, _, err) = robel(&["sim", "--goal", "3;4"]);
    assert_ne!(code, 0);
    assert!(err.contains("X,Y"), "{err}");
}

#[test]
fn a_short_learning_experiment_writes_its_records_automaton_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let (code, stdout, err) =
        robel(&["experiment", "paper", "--counts", "3,2,2", "--seed", "3", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("| 3 |"), "{stdout}");
    // stderr is a pipe here: one progress line per navigation, no carriage-return redraws
    assert!(!err.contains('\r'), "{err:?}");
    assert_eq!(err.lines().filter(|l| l.starts_with("navigations [")).count(), 7, "{err}");
    let lines: Vec<Value> = std::fs::read_to_string(out.join("navigations.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 7);
    let phases: Vec<u64> = lines.iter().map(|l| l["phase"].as_u64().unwrap()).collect();
    assert_eq!(phases, vec![1, 1, 1, 2, 2, 3, 3]);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["n"].as_u64().unwrap(), i as u64 + 1);
        for key in ["reached", "failures", "states", "transitions", "choices", "policy_choices"] {
            assert!(!l[key].is_null(), "{key} missing in {l}");
        }
    }
    let states: Vec<u64> = lines.iter().map(|l| l["states"].as_u64().unwrap()).collect();
    assert!(states.windows(2).all(|w| w[0] <= w[1]) && states[0] > 0, "Σ only grows: {states:?}");
    assert!(Path::new(&out.join("automaton/journal.jsonl")).exists() || out.join("automaton/automaton.json").exists());
    for f in ["fig5_graph_size.svg", "fig6_m1_share.svg", "failures_per_phase.svg"] {
        assert!(out.join(f).exists(), "{f}");
    }
}
