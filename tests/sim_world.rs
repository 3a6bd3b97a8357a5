//! World files: the shipped worlds load and their cells cover the free
//! space; bad files give errors that name the file, the key and what was expected.

use std::path::{Path, PathBuf};

use robel::map::CellColour;
use robel::rng::Rng;
use robel::sim::World;

fn worlds_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/worlds")
}

fn shipped(name: &str) -> World {
    World::load(&worlds_dir().join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

const GOOD: &str = r#"
name = "two_rooms"
[robot]
radius_m = 0.25
[laser]
range_sigma_m = 0.02
[[walls]]
polyline = [[0, 0], [10, 0], [10, 5], [0, 5], [0, 0]]
[[walls]]
label = "partition"
polyline = [[5, 0], [5, 2], ]
[[walls]]
polyline = [[5, 3], [5, 5]]
[[walls]]
box = { centre = [2, 2.5], size = [0.5, 0.5], angle_deg = 45 }
[[obstacles]]
label = "pole"
circle = { centre = [7, 1], radius_m = 0.05 }
[[obstacles]]
row = { from = [6, 4], to = [9, 4], count = 4, size = [0.4, 0.4] }
[[people]]
path = [[6, 2.5], [9, 2.5]]
[[cells]]
name = "west"
colour = "confined_area"
polygon = [[0, 0], [5, 0], [5, 5], [0, 5]]
[[cells]]
name = "east"
colour = "open_area"
polygon = [[5, 0], [10, 0], [10, 5], [5, 5]]
[[edges]]
between = ["west", "east"]
ease = 0.5
"#;

#[test]
fn a_good_file_gives_its_map_obstacles_and_settings() {
    let w = World::parse(Path::new("two_rooms.toml"), GOOD).unwrap();
    assert_eq!(w.name, "two_rooms");
    assert_eq!(w.robot.radius_m, 0.25);
    assert_eq!(w.robot.max_v_mps, robel::device::RobotSpec::default().max_v_mps);
    assert_eq!(w.laser.range_sigma_m, 0.02);
    // 4 outer + 1 + 1 partition + 4 box sides
    assert_eq!(w.map.walls.len(), 10);
    assert_eq!(w.unmapped_obstacle_count(), 5);
    assert_eq!(w.people.len(), 1);
    assert_eq!(w.map.topology.cells.len(), 2);
    let e = &w.map.topology.edges[0];
    assert_eq!((e.a, e.b, e.ease), (0, 1, 0.5));
    assert!((e.length_m - 5.0).abs() < 1e-9, "centroid distance {}", e.length_m);
    assert_eq!(w.map.bounds_m, [0.0, 0.0, 10.0, 5.0]);
    assert_eq!(w.map.cell_at(7.0, 2.0).unwrap().colour, CellColour::OpenArea);
    // the unmapped pole is not a map wall but it is an obstacle
    assert!(w.map.clearance_m(7.0, 1.1) > 0.9);
    assert!(w.clearance_m([7.0, 1.1]) < 0.06);
}

fn error_of(text: &str) -> String {
    World::parse(Path::new("bad_world.toml"), text).unwrap_err().to_string()
}

fn assert_names(err: &str, parts: &[&str]) {
    assert!(err.starts_with("bad_world.toml: "), "file not named: {err}");
    for p in parts {
        assert!(err.contains(p), "error lacks {p:?}: {err}");
    }
}

#[test]
fn an_unknown_key_is_named_with_its_line() {
    let err = error_of(&GOOD.replace("ease = 0.5", "ease = 0.5\nlenght_m = 3"));
    assert_names(&err, &["line 34", "lenght_m", "expected one of", "length_m"]);
    let err = error_of(&GOOD.replace("range_sigma_m = 0.02", "range_sigma = 0.02"));
    assert_names(&err, &["line 6", "range_sigma", "range_sigma_m"]);
}

#[test]
fn a_bad_colour_names_the_key_and_the_colours() {
    let err = error_of(&GOOD.replace("\"confined_area\"", "\"office\""));
    assert_names(&err, &["line 25", "cells[0].colour", "office", "expected one of", "narrow_door"]);
}

#[test]
fn a_polygon_with_fewer_than_three_points_is_refused() {
    let err = error_of(&GOOD.replace("[[5, 0], [10, 0], [10, 5], [5, 5]]", "[[5, 0], [10, 0], [5, 0]]"));
    assert_names(&err, &["line 30", "cells[1].polygon", "at least 3 points", "found 2"]);
    let err = error_of(
        &GOOD.replace("box = { centre = [2, 2.5], size = [0.5, 0.5], angle_deg = 45 }", "polygon = [[1, 1], [2, 2]]"),
    );
    assert_names(&err, &["walls[3].polygon", "at least 3 points"]);
}

#[test]
fn a_missing_key_is_named() {
    let err = error_of(&GOOD.replace("colour = \"open_area\"\n", ""));
    assert_names(&err, &["colour", "missing"]);
    let err = error_of(&GOOD.replace("name = \"two_rooms\"\n", ""));
    assert_names(&err, &["name", "missing"]);
    let err = error_of(&GOOD.replace("circle = { centre = [7, 1], radius_m = 0.05 }", ""));
    assert_names(&err, &["obstacles[0]", "expected exactly one of polyline, polygon, box, circle, row", "none"]);
}

#[test]
fn other_mistakes_are_named() {
    let err = error_of(&GOOD.replace("between = [\"west\", \"east\"]", "between = [\"west\", \"north\"]"));
    assert_names(&err, &["edges[0].between", "north", "expected the name of a cell"]);
    let err = error_of(&GOOD.replace("ease = 0.5", "ease = 1.5"));
    assert_names(&err, &["edges[0].ease", "(0, 1]"]);
    let err = error_of(&GOOD.replace("radius_m = 0.25", "radius_m = -1"));
    assert_names(&err, &["robot.radius_m", "positive"]);
    let err = error_of(&GOOD.replace("radius_m = 0.05", "radius_m = nan"));
    assert_names(&err, &["obstacles[0].circle.radius_m", "positive"]);
    let err = error_of(&GOOD.replace("[[6, 2.5], [9, 2.5]]", "[[6, 2.5], [inf, 2.5]]"));
    assert_names(&err, &["people[0].path", "finite"]);
    let far = GOOD.replace("[[5, 0], [10, 0], [10, 5], [5, 5]]", "[[6, 0], [10, 0], [10, 5], [6, 5]]");
    assert_names(&error_of(&far), &["edges[0].between", "touch", "1.00 m apart"]);
}

#[test]
fn a_world_with_a_base_reuses_its_map_and_may_not_redefine_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.toml"), GOOD).unwrap();
    let derived =
        "name = \"more\"\nbase = \"base.toml\"\n[[obstacles]]\nbox = { centre = [3, 1], size = [0.3, 0.3] }\n";
    let w = World::parse(&dir.path().join("more.toml"), derived).unwrap();
    let b = World::load(&dir.path().join("base.toml")).unwrap();
    assert_eq!(w.name, "more");
    assert_eq!(w.map.walls, b.map.walls);
    assert_eq!(w.map.topology, b.map.topology);
    assert_eq!(w.robot, b.robot);
    assert_eq!(w.unmapped_obstacle_count(), b.unmapped_obstacle_count() + 1);
    let err = World::parse(
        &dir.path().join("more.toml"),
        &format!("{derived}[[cells]]\nname = \"x\"\ncolour = \"corridor\"\npolygon = [[0, 0], [1, 0], [1, 1]]\n"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("cells") && err.contains("takes its map from the base"), "{err}");
    let err =
        World::parse(&dir.path().join("more.toml"), "name = \"m\"\nbase = \"missing.toml\"\n").unwrap_err().to_string();
    assert!(err.contains("more.toml") && err.contains("`base`") && err.contains("missing.toml"), "{err}");
    std::fs::write(dir.path().join("loop.toml"), "name = \"l\"\nbase = \"loop.toml\"\n").unwrap();
    let err = World::load(&dir.path().join("loop.toml")).unwrap_err().to_string();
    assert!(err.contains("nested bases"), "{err}");
}

#[test]
fn shipped_worlds_load_with_the_paper_colours() {
    let hall = shipped("open_hall");
    let cluttered = shipped("open_hall_cluttered");
    let building = shipped("building");
    assert_eq!(hall.unmapped_obstacle_count(), 0);
    assert!(cluttered.unmapped_obstacle_count() > 100, "{}", cluttered.unmapped_obstacle_count());
    assert_eq!(cluttered.map.walls, hall.map.walls);
    assert_eq!(cluttered.map.topology, hall.map.topology);
    let b = hall.map.bounds_m;
    assert_eq!((b[2] - b[0], b[3] - b[1]), (40.0, 30.0));
    // mapped pillars and furniture besides the 4 outer walls
    assert!(hall.map.walls.len() > 30);
    let colours: std::collections::BTreeSet<CellColour> =
        building.map.topology.cells.iter().map(|c| c.colour).collect();
    assert_eq!(colours.len(), CellColour::ALL.len(), "{colours:?}");
    // every edge's cells exist and the graph is connected
    for w in [&hall, &building] {
        let n = w.map.topology.cells.len();
        let mut seen = vec![false; n];
        let mut stack = vec![0];
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut seen[i], true) {
                continue;
            }
            for e in &w.map.topology.edges {
                if e.a == i {
                    stack.push(e.b);
                }
                if e.b == i {
                    stack.push(e.a);
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "{}: topology not connected", w.name);
    }
}

#[test]
fn every_free_point_of_the_shipped_worlds_is_in_exactly_one_cell() {
    for name in ["open_hall", "open_hall_cluttered", "building", "warehouse"] {
        let w = shipped(name);
        let b = w.map.bounds_m;
        let step = 0.13;
        let (mut free, mut x) = (0, b[0] + 0.5 * step);
        while x < b[2] {
            let mut y = b[1] + 0.5 * step;
            while y < b[3] {
                let p = [x, y];
                if !w.scene().inside_solid(p) && w.clearance_m(p) >= 0.02 {
                    free += 1;
                    let n = w.map.topology.cells.iter().filter(|c| c.contains(x, y)).count();
                    assert_eq!(n, 1, "{name}: free point ({x:.2}, {y:.2}) in {n} cells");
                }
                y += step;
            }
            x += step;
        }
        assert!(free > 10_000, "{name}: {free}");
    }
}

#[test]
fn random_free_points_are_free_and_deterministic() {
    let w = shipped("open_hall_cluttered");
    let (mut a, mut b) = (Rng::new(3, 0), Rng::new(3, 0));
    for _ in 0..200 {
        let p = w.random_free_point(&mut a, 0.5);
        assert_eq!(p, w.random_free_point(&mut b, 0.5));
        assert!(w.is_free(p, 0.5), "{p:?}");
        assert!(w.map.cell_at(p[0], p[1]).is_some());
    }
    // an impossible clearance still gives a point inside a cell, outside solids
    let p = w.random_free_point(&mut a, 100.0);
    assert!(w.map.cell_at(p[0], p[1]).is_some() && !w.scene().inside_solid(p));
}

#[test]
fn shipped_obstacles_stand_clear_of_the_furniture_and_people_walk_in_free_space() {
    for name in ["open_hall", "open_hall_cluttered", "building", "warehouse"] {
        let w = shipped(name);
        let mapped = robel::sim::Scene::new(w.mapped.iter());
        for o in &w.obstacles {
            for p in o.shape.outline() {
                assert!(!mapped.inside_solid(p), "{name}: {} at {p:?} inside mapped furniture", o.label);
            }
            let c = o.shape.bounds();
            let centre = [0.5 * (c[0] + c[2]), 0.5 * (c[1] + c[3])];
            assert!(w.map.cell_at(centre[0], centre[1]).is_some(), "{name}: {} outside the cells", o.label);
        }
        for person in &w.people {
            for seg in person.path.windows(2) {
                let len = (seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1]);
                let n = (len / 0.1).ceil() as usize;
                for k in 0..=n {
                    let t = k as f64 / n as f64;
                    let p = [seg[0][0] + t * (seg[1][0] - seg[0][0]), seg[0][1] + t * (seg[1][1] - seg[0][1])];
                    assert!(w.is_free(p, person.radius_m), "{name}: person walks through {p:?}");
                }
            }
        }
    }
}

/// Grid points (0.1 m) where the robot fits with a margin, and the share of them in the largest connected region.
fn largest_region_share(w: &World, clearance_m: f64) -> (usize, f64) {
    let b = w.map.bounds_m;
    let step = 0.1;
    let (nx, ny) = (((b[2] - b[0]) / step) as usize, ((b[3] - b[1]) / step) as usize);
    let at = |i: usize, j: usize| [b[0] + (i as f64 + 0.5) * step, b[1] + (j as f64 + 0.5) * step];
    let free: Vec<bool> = (0..nx * ny).map(|k| w.is_free(at(k % nx, k / nx), clearance_m)).collect();
    let total = free.iter().filter(|&&f| f).count();
    let mut label = vec![usize::MAX; nx * ny];
    let mut best = 0;
    for seed in 0..nx * ny {
        if !free[seed] || label[seed] != usize::MAX {
            continue;
        }
        let (mut size, mut stack) = (0, vec![seed]);
        label[seed] = seed;
        while let Some(k) = stack.pop() {
            size += 1;
            let (i, j) = (k % nx, k / nx);
            let neighbours = [
                (i > 0).then(|| k - 1),
                (i + 1 < nx).then(|| k + 1),
                (j > 0).then(|| k - nx),
                (j + 1 < ny).then(|| k + nx),
            ];
            for n in neighbours.into_iter().flatten() {
                if free[n] && label[n] == usize::MAX {
                    label[n] = seed;
                    stack.push(n);
                }
            }
        }
        best = best.max(size);
    }
    (total, best as f64 / total as f64)
}

#[test]
fn the_robot_can_reach_every_part_of_each_shipped_world() {
    for name in ["open_hall", "open_hall_cluttered", "building", "warehouse"] {
        let w = shipped(name);
        let (total, share) = largest_region_share(&w, w.robot.radius_m + 0.05);
        assert!(total > 5_000 && share > 0.995, "{name}: {share} of {total} free points connected");
    }
}

#[test]
fn straight_paths_across_the_cluttered_hall_are_often_blocked() {
    let blocked_share = |w: &World| {
        let mut rng = Rng::new(21, 0);
        let r = w.robot.radius_m;
        let unmapped = robel::sim::Scene::new(w.obstacles.iter().map(|o| &o.shape));
        let mut blocked = 0;
        let n = 300;
        for _ in 0..n {
            let (a, b) = (w.random_free_point(&mut rng, 0.6), w.random_free_point(&mut rng, 0.6));
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let k = (len / 0.05).ceil().max(1.0) as usize;
            let hits = (0..=k).any(|s| {
                let t = s as f64 / k as f64;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                unmapped.inside_solid(p) || unmapped.clearance_m(p) < r
            });
            blocked += usize::from(hits);
        }
        blocked as f64 / n as f64
    };
    let cluttered = shipped("open_hall_cluttered");
    let share = blocked_share(&cluttered);
    println!("{share} of straight paths across the cluttered hall blocked");
    assert!(share > 0.5, "only {share} of straight paths blocked");
    assert_eq!(blocked_share(&shipped("open_hall")), 0.0);
}
