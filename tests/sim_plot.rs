//! The SVG plot of each shipped world with a run drawn over it is
//! well-formed and carries every layer. The pictures are left in the
//! target's temporary directory (`sim-plots/`) for looking at.

use std::path::Path;

use robel::data::Pose;
use robel::sim::plot::{svg, write_svg, PlotData};
use robel::sim::{Simulation, World};

/// Checks that every opened element is closed in order (a small well-formedness check).
fn assert_well_formed(text: &str) {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("unterminated tag") + i;
        let tag = &rest[i + 1..j];
        rest = &rest[j + 1..];
        if tag.starts_with('?') || tag.ends_with('/') {
            continue;
        }
        let name: String = tag.trim_start_matches('/').chars().take_while(|c| c.is_alphanumeric()).collect();
        if tag.starts_with('/') {
            assert_eq!(stack.pop().as_deref(), Some(name.as_str()), "mismatched </{name}>");
        } else {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed {stack:?}");
}

#[test]
fn each_world_plots_as_a_well_formed_svg_with_its_layers() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sim-plots");
    std::fs::create_dir_all(&out).unwrap();
    let starts =
        [("open_hall", [3.0, 3.0, 0.6]), ("open_hall_cluttered", [3.0, 3.0, 0.6]), ("building", [2.0, 11.0, 0.0])];
    for (name, s) in starts {
        let world =
            World::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/worlds/{name}.toml"))).unwrap();
        let sim = Simulation::new(world.clone(), Pose::new(s[0], s[1], s[2]), 1);
        let mut devices = sim.devices();
        let motors = devices.motors.as_mut().unwrap();
        let mut data = PlotData { start: Some([s[0], s[1]]), goal: Some([s[0] + 12.0, s[1]]), ..Default::default() };
        data.planned = vec![[s[0], s[1]], [s[0] + 6.0, s[1] + 1.0], [s[0] + 12.0, s[1]]];
        for k in 0..300u64 {
            let t = k * 100_000_000;
            motors.command(t, 0.8, if k < 150 { 0.05 } else { -0.1 });
            sim.step(t);
            let p = sim.ground_truth().pose;
            data.trajectory_true.push([p.x_m, p.y_m]);
            data.trajectory_est.push([p.x_m + 0.002 * k as f64, p.y_m - 0.001 * k as f64]);
            if k == 150 {
                data.events.push((p.x_m, p.y_m, "switch to M2 <ND>".into()));
            }
        }
        if sim.bumper().contacts > 0 {
            let b = sim.bumper();
            data.events.push((b.x_m, b.y_m, "contact".into()));
        }
        data.trajectory_est.push([f64::NAN, 0.0]);
        let path = out.join(format!("{name}.svg"));
        write_svg(&world, &data, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, svg(&world, &data));
        assert!(text.starts_with("<?xml") && text.trim_end().ends_with("</svg>"));
        assert_well_formed(&text);
        assert!(!text.contains("NaN") && !text.contains("inf"), "non-finite number in {name}");
        assert!(text.contains("switch to M2 &lt;ND&gt;"));
        for layer in ["cells", "mapped", "unmapped", "people", "run", "legend", "scale"] {
            assert!(text.contains(&format!("<g id=\"{layer}\"")), "{name}: no {layer}");
        }
        assert_eq!(text.matches("<title>").count(), world.map.topology.cells.len());
        assert_eq!(text.matches(r##"fill="#d00000""##).count(), world.unmapped_obstacle_count());
    }
    let err = write_svg(
        &World::load(Path::new("config/worlds/open_hall.toml")).unwrap(),
        &PlotData::default(),
        Path::new("/nonexistent/dir/x.svg"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("/nonexistent/dir/x.svg"), "{err}");
}
