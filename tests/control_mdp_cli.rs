//! `robel mdp solve` on a small hand-solved automaton file.

use std::process::Command;

use robel::control::{Automaton, AutomatonFile, Successor};

const S0: &str = "clutter=low,angular=low,inacc=low,conf=high,colour=open_area,modality=none";
const S1: &str = "clutter=high,angular=low,inacc=low,conf=high,colour=open_area,modality=M1";
const G: &str = "clutter=low,angular=low,inacc=low,conf=high,colour=corridor,modality=M2";

/// S0, M1: → S1 (p 1, cost 2);  S0, M2: → G (p ½, cost 10), → failure (p ½, cost 1)
/// S1, M1: → G (p ¼, cost 4), → S1 (p ¾, cost 4);  S1, M2: → G (p 1, cost 6)
fn write(path: &std::path::Path, goals: &[String]) {
    let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
    for (from, m, to, count, cost) in [
        (S0, "M1", Successor::State(S1), 1, 2.0),
        (S0, "M2", Successor::State(G), 1, 10.0),
        (S0, "M2", Successor::Failure, 1, 1.0),
        (S1, "M1", Successor::State(G), 1, 4.0),
        (S1, "M1", Successor::State(S1), 3, 4.0),
        (S1, "M2", Successor::State(G), 2, 6.0),
    ] {
        sigma.add(from, m, to, count, cost).unwrap();
    }
    AutomatonFile::from_automaton(&sigma, goals, 50.0).write(path).unwrap();
}

fn solve(args: &[&str]) -> serde_json::Value {
    let out =
        Command::new(env!("CARGO_BIN_EXE_robel")).args(["mdp", "solve"]).args(args).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn solve_prints_values_policy_and_iterations() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sigma.json");
    write(&file, &[G.to_string()]);
    let f = file.to_str().unwrap();
    // γ = 1, F = 50:
    //   V(S1): M1: V = ¼·4 + ¾(4 + V) ⇒ V = 16;  M2: 6  ⇒ V(S1) = 6, π(S1) = M2
    //   V(S0): M1: 2 + 6 = 8;  M2: ½·10 + ½(1 + 50) = 30.5  ⇒ V(S0) = 8, π(S0) = M1
    let out = solve(&[f]);
    assert_eq!(out["values"][S0], 8.0);
    assert_eq!(out["values"][S1], 6.0);
    assert_eq!(out["values"][G], 0.0);
    assert_eq!(out["policy"][S0], "M1");
    assert_eq!(out["policy"][S1], "M2");
    assert!(out["policy"].get(G).is_none());
    assert!(out["iterations"].as_u64().unwrap() >= 1);
    // γ = ½:  V(S1): M2 = 6, M1: V = 1 + ¾(4 + ½V) ⇒ ⅝V = 4 ⇒ 6.4  ⇒ 6;  V(S0): M1 = 2 + 3 = 5
    let out = solve(&[f, "--discount", "0.5"]);
    assert_eq!(out["values"][S0], 5.0);
    // goals on the command line: keys with commas, comma-separated; S1 as goal:
    //   V(S0): M1 = 2;  π(S0) = M1
    let both = format!("{S1},{G}");
    let out = solve(&[f, "--goals", &both]);
    assert_eq!(out["values"][S0], 2.0);
    assert_eq!(out["values"][S1], 0.0);
    // the Jacobi baseline gives the same values
    let out = solve(&[f, "--method", "jacobi"]);
    assert_eq!(out["values"][S0], 8.0);
    let bad =
        Command::new(env!("CARGO_BIN_EXE_robel")).args(["mdp", "solve", f, "--goals", "nowhere"]).output().unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("\"nowhere\" is not a state"));
}

#[test]
fn a_generated_generic_automaton_solves_the_same_by_every_method() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("generic.json");
    let f = file.to_str().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_robel"))
        .args(["automaton", "generate", "--shape", "generic", "--states", "3000", "--edges", "30000", "--seed", "4"])
        .args(["--goal-fraction", "0.02", "--failure-fraction", "0.05", "-o", f])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("3000 states, 5 modalities"), "{out:?}");
    let ordered = solve(&[f, "--discount", "0.95"]);
    for method in ["policy", "jacobi"] {
        let other = solve(&[f, "--discount", "0.95", "--method", method]);
        let (a, b) = (ordered["values"].as_object().unwrap(), other["values"].as_object().unwrap());
        assert_eq!(a.len(), 3000);
        for (key, v) in a {
            let (x, y) = (v.as_f64().unwrap(), b[key].as_f64().unwrap());
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{method}: {key}: {x} vs {y}");
        }
        assert_eq!(other["converged"], true);
    }
    // a bad file names itself and the entry
    let text = std::fs::read_to_string(&file).unwrap().replacen("\"modality\":\"M2\"", "\"modality\":\"M9\"", 1);
    std::fs::write(&file, text).unwrap();
    let bad = Command::new(env!("CARGO_BIN_EXE_robel")).args(["mdp", "solve", f]).output().unwrap();
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && stderr.contains("generic.json") && stderr.contains("M9"), "{stderr}");
}
