//! Control variables on simulated scans of a 40 m × 30 m hall with walls and
//! pillars: the cluttering stays mostly low or medium in the hall, and is high
//! next to narrow obstacles the map does not know; the angular variation
//! separates a wall (smooth profile) from an area of pillars (jumps).

use robel::control::{angular_variation, cluttering, ControlConfig, ControlState, ControlVariables, Level};
use robel::data::{LaserScan, Pose, PoseEstimate, LASER_BEAMS};
use robel::map::{Cell, CellColour, Map, Segment, Topology};
use robel::rng::Rng;

fn square(x: f64, y: f64, half: f64) -> Vec<Segment> {
    let (a, b, c, d) = ([x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half]);
    vec![Segment::new(a, b), Segment::new(b, c), Segment::new(c, d), Segment::new(d, a)]
}

/// The hall: four walls and a 4 × 3 grid of 0.5 m pillars.
fn hall() -> Map {
    let mut walls = vec![
        Segment::new([0.0, 0.0], [40.0, 0.0]),
        Segment::new([40.0, 0.0], [40.0, 30.0]),
        Segment::new([40.0, 30.0], [0.0, 30.0]),
        Segment::new([0.0, 30.0], [0.0, 0.0]),
    ];
    for i in 0..4 {
        for j in 0..3 {
            walls.extend(square(8.0 + 8.0 * i as f64, 7.5 + 7.5 * j as f64, 0.25));
        }
    }
    let hall = Cell {
        name: "hall".into(),
        colour: CellColour::OpenArea,
        polygon: vec![[0.0, 0.0], [40.0, 0.0], [40.0, 30.0], [0.0, 30.0]],
    };
    Map { walls, topology: Topology { cells: vec![hall], edges: vec![] }, bounds_m: [0.0, 0.0, 40.0, 30.0] }
}

/// Ray-casts `segments` from `pose` with the default laser (8 m range).
fn scan(segments: &[Segment], pose: &Pose) -> LaserScan {
    let mut s = LaserScan::default();
    for i in 0..LASER_BEAMS {
        let a = pose.theta_rad + s.angle_rad(i);
        let (dx, dy) = (a.cos(), a.sin());
        let mut best = f64::INFINITY;
        for w in segments {
            let (ex, ey) = (w.b[0] - w.a[0], w.b[1] - w.a[1]);
            let den = dx * ey - dy * ex;
            if den.abs() < 1e-12 {
                continue;
            }
            let (qx, qy) = (w.a[0] - pose.x_m, w.a[1] - pose.y_m);
            let t = (qx * ey - qy * ex) / den;
            let u = (qx * dy - qy * dx) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        if best <= s.range_max_m as f64 {
            s.ranges_m[i] = best as f32;
            s.valid_beams += 1;
        }
    }
    s
}

fn clearance(segments: &[Segment], x: f64, y: f64) -> f64 {
    segments.iter().map(|s| s.distance_to(x, y)).fold(f64::INFINITY, f64::min)
}

#[test]
fn hall_is_mostly_low_or_medium_and_narrow_unmapped_obstacles_are_high() {
    let config = ControlConfig::default();
    let map = hall();
    let mut rng = Rng::new(11, 0);
    let mut counts = [0usize; 3];
    let mut samples = 0;
    while samples < 400 {
        let (x, y, theta) =
            (rng.range(0.5, 39.5), rng.range(0.5, 29.5), rng.range(-std::f64::consts::PI, std::f64::consts::PI));
        if clearance(&map.walls, x, y) < 0.8 {
            continue; // the robot keeps its distance from what it knows
        }
        let (c, _) = cluttering(&scan(&map.walls, &Pose::new(x, y, theta)), &config);
        counts[config.clutter.level(c) as usize] += 1;
        samples += 1;
    }
    println!("hall clutter levels low/medium/high: {counts:?}");
    assert!(counts[2] * 10 <= samples, "at most 10 % high in the open hall: {counts:?}");
    assert!(counts[0] > counts[1], "mostly low: {counts:?}");

    // narrow unmapped obstacles (0.3 m boxes) around the robot, the nearest about 0.8 m ahead
    let mut high = 0;
    for k in 0..50 {
        let (x, y) = (12.0 + 0.3 * (k % 10) as f64, 11.0 + 0.5 * (k / 10) as f64);
        let pose = Pose::new(x, y, 0.0);
        let mut world = map.walls.clone();
        world.extend(square(x + 0.8 + rng.range(0.0, 0.4), y + rng.range(-0.4, 0.4), 0.15));
        world.extend(square(x + 1.2 + rng.range(0.0, 0.4), y + 0.9 + rng.range(-0.3, 0.3), 0.15));
        world.extend(square(x + 1.2 + rng.range(0.0, 0.4), y - 0.9 + rng.range(-0.3, 0.3), 0.15));
        let (c, _) = cluttering(&scan(&world, &pose), &config);
        if config.clutter.level(c) == Level::High {
            high += 1;
        }
    }
    assert!(high >= 45, "next to narrow obstacles the clutter is high ({high} of 50)");
}

#[test]
fn angular_variation_separates_a_wall_from_pillars() {
    let config = ControlConfig::default();
    let map = hall();
    // along the south wall, 1 m away, heading east, far from the pillars
    let wall = scan(&map.walls[..4], &Pose::new(20.0, 1.0, 0.0));
    // among the pillars, heading north-east
    let pillars = scan(&map.walls, &Pose::new(12.0, 11.25, 0.6));
    let (a_wall, a_pillars) = (angular_variation(&wall, &config), angular_variation(&pillars, &config));
    assert_eq!(config.angular.level(a_wall), Level::Low, "wall: {a_wall} jumps");
    assert!(config.angular.level(a_pillars) >= Level::Medium, "pillars: {a_pillars} jumps");
    // the wall is near, so the clutter is not low; the pillars' open area is
    let (c_wall, _) = cluttering(&scan(&map.walls[..4], &Pose::new(20.0, 0.6, 0.4)), &config);
    assert!(config.clutter.level(c_wall) >= Level::Medium, "wall clutter {c_wall}");
}

#[test]
fn observation_gives_the_state_and_bad_data_is_named() {
    let config = ControlConfig::default();
    let map = hall();
    let mut pose = PoseEstimate {
        pose: Pose::new(4.0, 4.0, 0.3),
        covariance: [0.09, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
        confidence: 0.9,
        ..Default::default()
    };
    let mut laser = scan(&map.walls, &pose.pose);
    laser.ranges_m[10] = f32::NAN;
    let v = ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).unwrap();
    assert_eq!(v.invalid_beams, 1);
    assert!((v.inaccuracy_m - 0.3).abs() < 1e-12);
    let s = ControlState::from_variables(&v, &config);
    assert_eq!((s.inaccuracy, s.confidence, s.colour), (Level::Medium, Level::High, Some(CellColour::OpenArea)));
    assert!(s.key().ends_with(",colour=open_area,modality=M1"), "{}", s.key());
    pose.pose.x_m = 50.0;
    let outside = ControlVariables::observe(&laser, &pose, &map, None, &config).unwrap();
    assert_eq!(ControlState::from_variables(&outside, &config).colour, None);
    pose.confidence = f64::NAN;
    let e = ControlVariables::observe(&laser, &pose, &map, None, &config).unwrap_err().to_string();
    assert!(e.contains("confidence"), "{e}");
    pose.confidence = 0.5;
    pose.covariance[4] = f64::INFINITY;
    let e = ControlVariables::observe(&laser, &pose, &map, None, &config).unwrap_err().to_string();
    assert!(e.contains("covariance[4]"), "{e}");
}
