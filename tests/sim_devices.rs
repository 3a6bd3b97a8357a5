//! The simulated robot: laser geometry, range limit and noise; kinematics
//! and acceleration limits; contacts that stop the robot and raise the
//! bumper; encoder drift; determinism for a seed.

use std::path::Path;

use robel::data::{Pose, LASER_BEAMS};
use robel::sim::{Simulation, World, NO_RETURN_MARGIN_M, SUBSTEP_NS};

const SECOND: u64 = 1_000_000_000;

/// A 20 m x 10 m room; `extra` adds tables (laser, encoders, obstacles, people).
fn room(extra: &str) -> World {
    let text = format!(
        "name = \"room\"\n{extra}\n[[walls]]\npolyline = [[0, 0], [20, 0], [20, 10], [0, 10], [0, 0]]\n\
         [[cells]]\nname = \"room\"\ncolour = \"open_area\"\npolygon = [[0, 0], [20, 0], [20, 10], [0, 10]]\n"
    );
    World::parse(Path::new("room.toml"), &text).unwrap_or_else(|e| panic!("{e}"))
}

const NOISELESS: &str =
    "[laser]\nrange_sigma_m = 0.0\n[encoders]\nslip_sigma_m_per_sqrt_m = 0.0\nturn_slip_sigma_m_per_sqrt_rad = 0.0\n";

#[test]
fn facing_a_wall_the_centre_beam_reads_its_distance() {
    let sim = Simulation::new(room(NOISELESS), Pose::new(15.0, 5.0, 0.0), 1);
    let scan = sim.devices().laser.unwrap().read_scan(0).unwrap();
    assert_eq!(scan.ranges_m.len(), LASER_BEAMS);
    let r = |i: usize| scan.ranges_m[i] as f64;
    assert!((scan.angle_rad(180)).abs() < 1e-6);
    assert!((r(180) - 5.0).abs() < 1e-4, "centre {}", r(180));
    assert!((r(0) - 5.0).abs() < 1e-4, "right {}", r(0));
    assert!((r(360) - 5.0).abs() < 1e-4, "left {}", r(360));
    assert!((r(270) - 5.0 * 2f64.sqrt()).abs() < 1e-4, "45 degrees {}", r(270));
    assert_eq!(scan.valid_beams as usize, LASER_BEAMS);
    // turned a quarter to the left it faces the wall at y = 10
    let sim = Simulation::new(room(NOISELESS), Pose::new(15.0, 6.0, std::f64::consts::FRAC_PI_2), 1);
    let scan = sim.devices().laser.unwrap().read_scan(0).unwrap();
    assert!((scan.ranges_m[180] as f64 - 4.0).abs() < 1e-4);
}

#[test]
fn beams_beyond_the_maximum_range_have_no_return() {
    let world = room(&format!("[robot]\nlaser_range_max_m = 4.0\n{NOISELESS}"));
    let sim = Simulation::new(world, Pose::new(3.0, 5.0, 0.0), 1);
    let scan = sim.devices().laser.unwrap().read_scan(0).unwrap();
    assert_eq!(scan.range_max_m, 4.0);
    // the wall ahead is 17 m away, the side walls 5 m: only the beams towards the back corners hit
    assert!(!scan.has_return(180) && !scan.has_return(0) && !scan.has_return(360));
    assert_eq!(scan.ranges_m[180], (4.0 + NO_RETURN_MARGIN_M) as f32);
    for i in 0..LASER_BEAMS {
        let r = scan.ranges_m[i];
        assert!(r.is_finite() && (r <= 4.0 || r > 4.0 + 0.5), "beam {i}: {r}");
    }
    assert_eq!(scan.valid_beams as usize, scan.returns().count());
    assert_eq!(scan.valid_beams, 0);
}

#[test]
fn range_noise_has_the_configured_spread() {
    let world = room("[laser]\nrange_sigma_m = 0.05\nscan_rate_hz = 100\n");
    let sim = Simulation::new(world, Pose::new(15.0, 5.0, 0.0), 9);
    let mut laser = sim.devices().laser.unwrap();
    let mut xs = Vec::new();
    for k in 0..400u64 {
        let scan = laser.read_scan(k * 10_000_000).expect("a scan every 10 ms at 100 Hz");
        xs.extend((170..=190).map(|i| scan.ranges_m[i] as f64 * scan.angle_rad(i).cos()));
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!((mean - 5.0).abs() < 0.005, "mean {mean}");
    assert!((sd - 0.05).abs() < 0.005, "sd {sd}");
}

#[test]
fn the_laser_scans_at_its_rate_and_sees_people() {
    let world = room(&format!("{NOISELESS}[[people]]\npath = [[10, 5]]\nradius_m = 0.3\n"));
    let sim = Simulation::new(world, Pose::new(5.0, 5.0, 0.0), 1);
    let mut laser = sim.devices().laser.unwrap();
    let scan = laser.read_scan(0).unwrap();
    assert!((scan.ranges_m[180] as f64 - 4.7).abs() < 1e-4, "{}", scan.ranges_m[180]);
    // 37.5 Hz: the next scan is due at 26.67 ms
    assert!(laser.read_scan(10_000_000).is_none());
    assert!(laser.read_scan(30_000_000).is_some());
    assert_eq!(sim.people_positions(), vec![[10.0, 5.0]]);
}

#[test]
fn speeds_follow_the_command_within_the_acceleration_limits() {
    let sim = Simulation::new(room(NOISELESS), Pose::new(2.0, 5.0, 0.0), 1);
    let spec = sim.world().robot;
    let mut motors = sim.devices().motors.unwrap();
    motors.command(0, 5.0, 0.0);
    sim.step(SECOND / 2);
    let gt = sim.ground_truth();
    assert_eq!(gt.stamp_ns, SECOND / 2);
    assert!((gt.v_mps - spec.max_accel_mps2 * 0.5).abs() < 1e-9, "{}", gt.v_mps);
    // distance under constant acceleration, integrated in 10 ms sub-steps
    assert!((gt.pose.x_m - 2.0 - 0.5 * spec.max_accel_mps2 * 0.25).abs() < 0.005, "{}", gt.pose.x_m);
    sim.step(3 * SECOND);
    assert_eq!(sim.ground_truth().v_mps, spec.max_v_mps);
    motors.command(3 * SECOND, 0.0, -10.0);
    sim.step(3 * SECOND + SECOND / 10);
    let gt = sim.ground_truth();
    assert!((gt.omega_radps + spec.max_angular_accel_radps2 * 0.1).abs() < 1e-9);
    assert!((gt.v_mps - (spec.max_v_mps - spec.max_accel_mps2 * 0.1)).abs() < 1e-9);
    sim.step(5 * SECOND);
    let gt = sim.ground_truth();
    assert_eq!((gt.v_mps, gt.omega_radps), (0.0, -spec.max_omega_radps));
    // a non-finite command stops the base
    motors.command(5 * SECOND, f64::NAN, 1.0);
    sim.step(8 * SECOND);
    assert_eq!((sim.ground_truth().v_mps, sim.ground_truth().omega_radps), (0.0, 0.0));
}

#[test]
fn stepping_often_or_rarely_gives_the_same_trajectory() {
    let run = |chunk_ns: u64| {
        let sim = Simulation::new(room(""), Pose::new(2.0, 5.0, 0.0), 4);
        let mut motors = sim.devices().motors.unwrap();
        let mut encoders = sim.devices().encoders.unwrap();
        motors.command(0, 0.7, 0.2);
        let mut t = 0;
        while t < 6 * SECOND {
            t += chunk_ns;
            sim.step(t);
        }
        (sim.ground_truth(), encoders.read(6 * SECOND))
    };
    let fine = run(SUBSTEP_NS);
    assert_eq!(fine, run(7_000_000));
    assert_eq!(fine, run(SECOND));
}

#[test]
fn a_contact_stops_the_robot_and_raises_the_bumper() {
    let world = room(&format!("{NOISELESS}[[obstacles]]\nbox = {{ centre = [10, 5], size = [1, 1] }}\n"));
    let sim = Simulation::new(world, Pose::new(6.0, 5.0, 0.0), 1);
    let r = sim.world().robot.radius_m;
    let mut motors = sim.devices().motors.unwrap();
    motors.command(0, 1.0, 0.0);
    sim.step(SECOND);
    assert_eq!(sim.bumper().contact, 0);
    sim.step(10 * SECOND);
    let (gt, b) = (sim.ground_truth(), sim.bumper());
    assert_eq!((gt.v_mps, gt.omega_radps), (0.0, 0.0));
    let gap = 9.5 - gt.pose.x_m;
    assert!(gap >= r - 1e-5 && gap < r + 0.011, "stopped {gap} m from the box");
    assert_eq!((b.contact, b.contacts), (1, 1));
    assert!((b.x_m - gt.pose.x_m).abs() < 1e-12 && b.stamp_ns == 10 * SECOND);
    // backing off releases the bumper; driving on raises it again
    motors.command(10 * SECOND, -0.3, 0.0);
    sim.step(12 * SECOND);
    assert_eq!((sim.bumper().contact, sim.bumper().contacts), (0, 1));
    assert!(sim.ground_truth().pose.x_m < gt.pose.x_m - 0.3);
    motors.command(12 * SECOND, 0.5, 0.0);
    sim.step(20 * SECOND);
    assert_eq!((sim.bumper().contact, sim.bumper().contacts), (1, 2));
    // turning on the spot while touching is allowed
    motors.command(20 * SECOND, 0.0, 1.0);
    sim.step(21 * SECOND);
    assert!(sim.ground_truth().pose.theta_rad > 0.5);
}

#[test]
fn a_person_in_the_way_is_a_contact_too_and_people_yield() {
    // the person stands still (one-point path); the robot drives into it
    let world = room(&format!("{NOISELESS}[[people]]\npath = [[10, 5]]\n"));
    let sim = Simulation::new(world, Pose::new(6.0, 5.0, 0.0), 1);
    sim.devices().motors.unwrap().command(0, 0.8, 0.0);
    sim.step(10 * SECOND);
    assert_eq!(sim.bumper().contacts, 1);
    assert!(sim.ground_truth().pose.x_m < 10.0 - 0.25 - 0.29);
    // a walking person waits for a robot standing in its way, then turns back
    let world = room(&format!("{NOISELESS}[[people]]\npath = [[2, 5], [18, 5]]\n"));
    let sim = Simulation::new(world, Pose::new(10.0, 5.0, 0.0), 1);
    let (mut waited_near, mut turned_back) = (false, false);
    for k in 1..=200 {
        sim.step(k * SECOND / 10);
        let x = sim.people_positions()[0][0];
        assert!(x < 10.0 - 0.55 + 1e-9, "walked into the robot: {x}");
        waited_near |= x > 9.0;
        turned_back |= waited_near && x < 8.5;
    }
    assert_eq!(sim.bumper().contacts, 0);
    assert!(waited_near && turned_back, "waited near the robot {waited_near}, turned back {turned_back}");
}

#[test]
fn encoders_drift_with_the_wheel_radius_mismatch_and_slip() {
    let world = room("[encoders]\nleft_scale_error = -0.01\nright_scale_error = 0.01\nslip_sigma_m_per_sqrt_m = 0.0\nturn_slip_sigma_m_per_sqrt_rad = 0.0\n");
    let sim = Simulation::new(world, Pose::new(1.0, 5.0, 0.0), 1);
    let mut dev = sim.devices();
    dev.motors.as_mut().unwrap().command(0, 1.0, 0.0);
    let e = dev.encoders.as_mut().unwrap().read(15 * SECOND);
    let gt = sim.ground_truth();
    let travelled = gt.pose.x_m - 1.0;
    assert!(gt.pose.y_m == 5.0 && gt.pose.theta_rad == 0.0, "the true path is straight");
    assert!((e.left_m - 0.99 * travelled).abs() < 1e-9 && (e.right_m - 1.01 * travelled).abs() < 1e-9);
    assert_eq!(e.stamp_ns, 15 * SECOND);
    // dead reckoning from these readings turns left where the robot went straight
    let heading = (e.right_m - e.left_m) / sim.world().robot.wheel_base_m;
    assert!(heading > 0.5, "{heading}");

    // with slip, two seeds read differently after the same motion; the spread grows with turning
    let spread = |omega: f64| {
        let reads: Vec<f64> = (0..40)
            .map(|seed| {
                let sim = Simulation::new(room(""), Pose::new(10.0, 5.0, 0.0), seed);
                let mut dev = sim.devices();
                dev.motors.as_mut().unwrap().command(0, 0.3, omega);
                let e = dev.encoders.as_mut().unwrap().read(10 * SECOND);
                e.right_m - e.left_m
            })
            .collect();
        let m = reads.iter().sum::<f64>() / reads.len() as f64;
        (reads.iter().map(|x| (x - m).powi(2)).sum::<f64>() / reads.len() as f64).sqrt()
    };
    let (straight, turning) = (spread(0.0), spread(1.0));
    assert!(straight > 0.0 && turning > 1.5 * straight, "{straight} {turning}");
}

#[test]
fn the_same_seed_gives_identical_scans_and_trajectories() {
    let world = World::load(Path::new("config/worlds/building.toml")).unwrap();
    let run = |seed: u64| {
        let sim = Simulation::new(world.clone(), Pose::new(2.0, 11.0, 0.0), seed);
        let mut dev = sim.devices();
        let mut out = Vec::new();
        for k in 0..200u64 {
            let t = k * 50_000_000;
            dev.motors.as_mut().unwrap().command(t, 0.8, 0.3 * ((k / 20) as f64).sin());
            let scan = dev.laser.as_mut().unwrap().read_scan(t).unwrap();
            let e = dev.encoders.as_mut().unwrap().read(t);
            out.push((
                scan.ranges_m.map(f32::to_bits).to_vec(),
                sim.ground_truth(),
                e,
                sim.bumper(),
                sim.people_positions(),
            ));
        }
        out
    };
    let a = run(11);
    assert_eq!(a, run(11));
    let b = run(12);
    assert_ne!(a.last().unwrap().0, b.last().unwrap().0, "different seeds, different noise");
}
