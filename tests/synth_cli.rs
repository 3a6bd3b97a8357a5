//! `robel synth` on the shipped catalogues, and its errors.

mod common;
use common::robel;

use std::collections::BTreeSet;
use std::path::Path;

use robel::actor::Catalogue;
use robel::modality::Modality;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn function_sets(v: &serde_json::Value) -> BTreeSet<BTreeSet<String>> {
    v["modalities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["functions"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect())
        .collect()
}

fn set(fs: &[&str]) -> BTreeSet<String> {
    fs.iter().map(|s| s.to_string()).collect()
}

#[test]
fn the_indoor_catalogue_gives_m1_and_m2_in_the_documented_json() {
    let (code, out, err) = robel(&["synth", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["task"], "navigate");
    assert_eq!(v["count"].as_u64().unwrap() as usize, v["modalities"].as_array().unwrap().len());
    let sets = function_sets(&v);
    assert!(sets.contains(&set(&["effector", "elastic_band", "m2d", "segment_loc", "sick", "odometry"])));
    assert!(sets.contains(&set(&["effector", "nd", "segment_loc", "sick", "odometry"])));
    let m1 =
        v["modalities"].as_array().unwrap().iter().find(|m| m["producers"]["speed_ref"] == "elastic_band").unwrap();
    assert_eq!(m1["producers"]["waypoints"], "m2d");
    assert_eq!(m1["producers"]["motion"], "effector");
    assert_eq!(m1["rates_hz"]["m2d"], 2.0, "on request, capped at its 2 Hz");
}

#[test]
fn written_modalities_load_and_validate_like_handwritten_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = robel(&["synth", "--write", dir.path().to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let cat = Catalogue::load_dir(&root().join("sm_functions")).unwrap();
    let mut n = 0;
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let m = Modality::load(&e.unwrap().path()).unwrap();
        cat.check_modality(&m, &["goal".to_string()]).unwrap();
        assert_eq!(m.task, "navigate");
        assert!(m.parameters.is_empty());
        n += 1;
    }
    assert_eq!(n, 2);
}

#[test]
fn the_outdoor_catalogue_has_the_papers_simple_and_complex_modalities() {
    let (code, out, err) = robel(&["synth", "--sm-dir", "sm_functions/outdoor", "--json"]);
    assert_eq!(code, 0, "{err}");
    let sets = function_sets(&serde_json::from_str(&out).unwrap());
    assert!(sets.contains(&set(&["odometry", "sick", "nd", "effector"])), "Fig. 3");
    let fig4 = set(&[
        "cameras",
        "stereo_correlation",
        "stereo_odometry",
        "odometry",
        "data_fusion",
        "metric_3d",
        "qualitative_3d",
        "qualitative_2d",
        "nav",
        "p3d",
        "effector",
    ]);
    assert!(!sets.contains(&fig4), "over the 2-core budget of navigate.toml");
    let (_, out, _) = robel(&[
        "synth",
        "--sm-dir",
        "sm_functions/outdoor",
        "--task",
        "modalities/tasks/navigate_outdoor.toml",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(function_sets(&v).contains(&fig4), "Fig. 4");
    let (_, count, _) = robel(&[
        "synth",
        "--sm-dir",
        "sm_functions/outdoor",
        "--task",
        "modalities/tasks/navigate_outdoor.toml",
        "--count",
    ]);
    assert_eq!(count.trim().parse::<u64>().unwrap(), v["count"].as_u64().unwrap());
}

#[test]
fn dot_files_show_the_decomposition_and_the_data_flow() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = robel(&["synth", "--dot", dir.path().to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let names: BTreeSet<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names.len(), 4, "{names:?}");
    let htn = std::fs::read_to_string(dir.path().join("navigate_s2.htn.dot")).unwrap();
    assert!(
        htn.starts_with("digraph")
            && htn.contains("(find_producer motion)")
            && htn.contains("(!connect_as_prod nd speed_ref)"),
        "{htn}"
    );
    let flow = std::fs::read_to_string(dir.path().join("navigate_s2.dataflow.dot")).unwrap();
    assert!(flow.contains("\"f:nd\" -> \"speed_ref\"") && flow.contains("\"laser_scan\" -> \"f:nd\""), "{flow}");
}

#[test]
fn rate_requirements_reject_modalities_and_explain_why() {
    let dir = tempfile::tempdir().unwrap();
    let task = dir.path().join("fast.toml");
    std::fs::write(&task, "name = \"navigate\"\navailable = [\"goal\"]\ntargets = [\"motion\"]\ncpu_budget = 4.0\n[min_rate_hz]\nwaypoints = 1.5\npose = 2.0\n").unwrap();
    let t = task.to_str().unwrap();
    let (code, out, err) = robel(&["synth", "--sm-dir", "sm_functions/outdoor", "--task", t, "--explain"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("waypoints at 1 Hz < 1.5 Hz required") && out.contains("nav (on request"), "{out}");
    assert!(out.contains("pose at 1 Hz < 2 Hz required") && out.contains("gps"), "{out}");
    let (_, count, _) = robel(&["synth", "--sm-dir", "sm_functions/outdoor", "--task", t, "--count"]);
    let (_, all, _) = robel(&["synth", "--sm-dir", "sm_functions/outdoor", "--task", t, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&all).unwrap();
    assert_eq!(count.trim().parse::<u64>().unwrap(), v["count"].as_u64().unwrap());
    for m in v["modalities"].as_array().unwrap() {
        assert_ne!(m["producers"]["waypoints"], "nav");
        assert_ne!(m["producers"]["pose"], "gps");
    }
}

#[test]
fn select_proposes_modalities_covering_the_most_functions() {
    let (code, out, err) = robel(&[
        "synth",
        "--sm-dir",
        "sm_functions/outdoor",
        "--task",
        "modalities/tasks/navigate_outdoor.toml",
        "--select",
        "4",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let chosen: Vec<&str> = v["selected"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(chosen.len(), 4);
    let covered: BTreeSet<&str> = v["modalities"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| chosen.contains(&m["name"].as_str().unwrap()))
        .flat_map(|m| m["functions"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()))
        .collect();
    // the biggest single modality covers fewer
    let biggest =
        v["modalities"].as_array().unwrap().iter().map(|m| m["functions"].as_array().unwrap().len()).max().unwrap();
    assert!(covered.len() > biggest, "{covered:?}");
}

#[test]
fn a_datum_nothing_produces_is_named() {
    let dir = tempfile::tempdir().unwrap();
    for f in ["effector", "nd", "sick", "segment_loc"] {
        std::fs::copy(root().join(format!("sm_functions/{f}.toml")), dir.path().join(format!("{f}.toml"))).unwrap();
    }
    let (code, _, err) = robel(&["synth", "--sm-dir", dir.path().to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("\"odo_pose\"") && err.contains("segment_loc"), "{err}");
    let other = tempfile::tempdir().unwrap();
    let task = other.path().join("t.toml");
    std::fs::write(&task, "name = \"fly\"\ntargets = [\"lift\"]\n").unwrap();
    for f in ["effector", "nd", "segment_loc"] {
        std::fs::remove_file(dir.path().join(format!("{f}.toml"))).unwrap();
    }
    let (code, _, err) = robel(&["synth", "--sm-dir", dir.path().to_str().unwrap(), "--task", task.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("target \"lift\""), "{err}");
}

#[test]
fn a_broken_domain_file_is_named_with_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("bad.shop");
    std::fs::write(&d, "(defdomain synthesis (\n  (:method (synthesize) () ((find_producer motion)))))").unwrap();
    let (code, _, err) = robel(&["synth", "--domain", d.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.shop") && err.contains("line 2") && err.contains("undefined task find_producer"),
        "{err}"
    );
}
