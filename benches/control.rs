//! Controller benchmarks (`cargo bench --bench control`), each beside a baseline in the same run:
//!
//! 1. decision latency, observation → π(s0), on a synthetic Σ of 1,000 states
//!    and 10,000 (s, a, s') entries: laser scan + pose → control variables →
//!    control state → topological route → goal projection → focused, ordered
//!    value iteration. Repeated decisions on an unchanged Σ share its compiled
//!    form and warm-start from the last values; "right after a record" first
//!    records a transition (a known outcome: the compiled form is patched in
//!    place), as at a control-state change. Baseline: the same decision with plain Jacobi
//!    value iteration over the whole automaton (no focus, no ordering).
//! 2. `robel mdp solve` on a synthetic Σ of 100,000 states and 5 modalities:
//!    ordered Gauss–Seidel vs plain Jacobi, plus the file parsing it needs
//!    (borrowing parse vs the owned `AutomatonFile`).
//! 3. (`route`) the per-control-step cost of the optional `route_areas`
//!    variable, a topological route from the pose to the goal in the
//!    building world, beside the control variables observed at every step
//!    anyway.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use robel::control::synthetic::{plain_key, synthetic_automaton, SyntheticSpec};
use robel::control::{
    decide, project_route, solve, solve_jacobi, AutomatonFile, ControlConfig, ControlState, ControlVariables, Learning,
    Level, Mdp, Reason, Route, SolveOptions, StateId, StrategyKind,
};
use robel::data::{LaserScan, Pose, PoseEstimate, LASER_BEAMS};
use robel::map::{Cell, CellColour, Edge, Map, Segment, Topology};
use robel::rng::Rng;

fn rect(name: &str, colour: CellColour, x0: f64, y0: f64, x1: f64, y1: f64) -> Cell {
    Cell { name: name.into(), colour, polygon: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]] }
}

/// A 40 m × 30 m hall (open area), a large door and a corridor, with a few pillars.
fn hall() -> Map {
    let mut walls = vec![
        Segment::new([0.0, 0.0], [40.0, 0.0]),
        Segment::new([40.0, 0.0], [40.0, 30.0]),
        Segment::new([40.0, 30.0], [0.0, 30.0]),
        Segment::new([0.0, 30.0], [0.0, 0.0]),
    ];
    for &(x, y) in &[(8.0, 8.0), (8.0, 22.0), (16.0, 8.0), (16.0, 22.0)] {
        let h = 0.25;
        walls.push(Segment::new([x - h, y - h], [x + h, y - h]));
        walls.push(Segment::new([x + h, y - h], [x + h, y + h]));
        walls.push(Segment::new([x + h, y + h], [x - h, y + h]));
        walls.push(Segment::new([x - h, y + h], [x - h, y - h]));
    }
    let topology = Topology {
        cells: vec![
            rect("hall", CellColour::OpenArea, 0.0, 0.0, 24.0, 30.0),
            rect("door", CellColour::LargeDoor, 24.0, 0.0, 26.0, 30.0),
            rect("corridor", CellColour::Corridor, 26.0, 0.0, 40.0, 30.0),
        ],
        edges: vec![Edge { a: 0, b: 1, length_m: 13.0, ease: 1.0 }, Edge { a: 1, b: 2, length_m: 8.0, ease: 0.8 }],
    };
    Map { walls, topology, bounds_m: [0.0, 0.0, 40.0, 30.0] }
}

/// Ray-casts the map's walls from `pose` (the robot's own laser, 8 m range).
fn scan(map: &Map, pose: &Pose) -> LaserScan {
    let mut s = LaserScan::default();
    for i in 0..LASER_BEAMS {
        let a = pose.theta_rad + s.angle_rad(i);
        let (dx, dy) = (a.cos(), a.sin());
        let mut best = f64::INFINITY;
        for w in &map.walls {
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

/// This thread's on-CPU time, ns (Linux schedstat, updated at scheduler ticks:
/// meaningful for runs of many milliseconds). On a shared machine wall time
/// includes waiting for a core; both are reported for the long solves.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(name: &str, mut samples: Vec<Duration>) -> (Duration, Duration) {
    samples.sort();
    let (p50, p99) = (percentile(&samples, 0.5), percentile(&samples, 0.99));
    println!("  {name:<44} p50 {:>9.1} µs   p99 {:>9.1} µs", p50.as_secs_f64() * 1e6, p99.as_secs_f64() * 1e6);
    (p50, p99)
}

fn decision_latency() {
    let config = ControlConfig::default();
    let map = hall();
    let pose = PoseEstimate {
        pose: Pose::new(5.0, 15.0, 0.0),
        covariance: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.001],
        confidence: 0.9,
        ..Default::default()
    };
    let laser = scan(&map, &pose.pose);
    let goal = (35.0, 15.0);
    let observed = ControlState::from_variables(
        &ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).expect("valid observation"),
        &config,
    );
    // Σ: 1,000 control states along open area → door → corridor, 10,000 (s, a, s') entries
    let spec = SyntheticSpec {
        states: 1000,
        modalities: 5,
        edges: 10_000,
        colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor],
        failure_rate: 0.15,
    };
    let mut used = HashSet::new();
    let first = observed.key();
    let key_of = |i: usize, colour: CellColour, rng: &mut Rng| -> String {
        if i == 0 {
            used.insert(first.clone());
            return first.clone();
        }
        loop {
            let level = |rng: &mut Rng| Level::ALL[rng.below(3)];
            let s = ControlState {
                clutter: level(rng),
                angular: level(rng),
                inaccuracy: level(rng),
                confidence: level(rng),
                unmapped: None,
                route_areas: None,
                colour: Some(colour),
                modality: Some(format!("M{}", 1 + rng.below(5))),
            };
            if used.insert(s.key()) {
                return s.key();
            }
        }
    };
    let synthetic = synthetic_automaton(&spec, key_of, &mut Rng::new(42, 0)).expect("synthetic automaton");
    let mut sigma = synthetic.sigma;
    println!(
        "decision latency: Σ with {} states, {} (s, a, s') entries, {} modalities; s0 = {}",
        sigma.states().len(),
        sigma.edge_count(),
        sigma.modalities().len(),
        first
    );
    let mut rng = Rng::new(7, 0);
    let observe_and_decide = |rng: &mut Rng| {
        let v = ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).expect("valid observation");
        let s0 = ControlState::from_variables(&v, &config).key();
        let route =
            Route::between_points(&map, (pose.pose.x_m, pose.pose.y_m), goal).expect("route").expect("connected");
        decide(&sigma, &s0, &route, StrategyKind::Normal, Learning::On, &config, rng)
    };
    let d = observe_and_decide(&mut rng);
    match &d.reason {
        Reason::Policy { value, explored, sweeps, .. } => println!(
            "  π(s0) = {} (V = {value:.1}), |S_g| = {}, {explored} states explored, {sweeps} sweeps",
            d.modality,
            d.goals.len()
        ),
        r => panic!("the benchmark must reach the policy, got {r:?}"),
    }
    let runs = 2000;
    let mut ordered = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(observe_and_decide(&mut rng));
        ordered.push(t.elapsed());
    }
    // after a record (the supervisor records a transition at each control-state change): Σ's compiled form patched
    let s0_id = sigma.state_id(&first).expect("s0 in Σ");
    let repeat = {
        let action = &sigma.state(s0_id).actions[0];
        let o = &action.outcomes[0];
        (sigma.modality_name(action.modality).to_string(), o.to.map(|t| sigma.state(t).key.clone()), o.mean_cost)
    };
    let mut cold = Vec::with_capacity(runs / 4);
    for _ in 0..runs / 4 {
        sigma.record(&first, &repeat.0, repeat.1.as_ref().map(String::as_str), repeat.2).expect("record");
        let t = Instant::now();
        let v = ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).expect("valid observation");
        let s0 = ControlState::from_variables(&v, &config).key();
        let route =
            Route::between_points(&map, (pose.pose.x_m, pose.pose.y_m), goal).expect("route").expect("connected");
        std::hint::black_box(decide(&sigma, &s0, &route, StrategyKind::Normal, Learning::On, &config, &mut rng));
        cold.push(t.elapsed());
    }
    // baseline: same observation and projection, then Jacobi over the whole automaton
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let opts = SolveOptions::from_config(&config);
    let mut jacobi = Vec::with_capacity(runs / 10);
    let mut baseline_choice = String::new();
    for _ in 0..runs / 10 {
        let t = Instant::now();
        let v = ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).expect("valid observation");
        let s0 = sigma.state_id(&ControlState::from_variables(&v, &config).key()).expect("s0 in Σ");
        let route =
            Route::between_points(&map, (pose.pose.x_m, pose.pose.y_m), goal).expect("route").expect("connected");
        let projection = project_route(&sigma, s0, &route, config.route_cost_ratio);
        let mdp = Mdp::compile(&sigma, &all, config.failure_cost, config.discount);
        let goals: Vec<u32> = projection.goals.clone();
        let solution = solve_jacobi(&mdp, &goals, &opts);
        baseline_choice = sigma.modality_name(solution.modality(&mdp, s0 as usize).expect("policy")).to_string();
        jacobi.push(t.elapsed());
    }
    // where a decision's time goes (one run of each step)
    let t = Instant::now();
    let v = ControlVariables::observe(&laser, &pose, &map, Some("M1"), &config).expect("valid observation");
    let s0 = sigma.state_id(&ControlState::from_variables(&v, &config).key()).expect("s0 in Σ");
    let t_observe = t.elapsed();
    let t = Instant::now();
    let route = Route::between_points(&map, (pose.pose.x_m, pose.pose.y_m), goal).expect("route").expect("connected");
    let t_route = t.elapsed();
    let t = Instant::now();
    let projection = project_route(&sigma, s0, &route, config.route_cost_ratio);
    let t_project = t.elapsed();
    let t = Instant::now();
    let mdp = Mdp::compile(&sigma, &projection.explored, config.failure_cost, config.discount);
    let t_compile = t.elapsed();
    let local_goals: Vec<u32> = (0..projection.explored.len() as u32)
        .filter(|&i| projection.goals.contains(&projection.explored[i as usize]))
        .collect();
    let t = Instant::now();
    let solution = solve(&mdp, &local_goals, &opts);
    let t_solve = t.elapsed();
    println!(
        "  one decision: observe {:.0} µs, route {:.0} µs, projection {:.0} µs, compile {:.0} µs, solve {:.0} µs ({} sweeps)",
        t_observe.as_secs_f64() * 1e6,
        t_route.as_secs_f64() * 1e6,
        t_project.as_secs_f64() * 1e6,
        t_compile.as_secs_f64() * 1e6,
        t_solve.as_secs_f64() * 1e6,
        solution.sweeps
    );
    report("decide (focused, ordered), wall", ordered);
    report("decide right after a record, wall", cold);
    report("baseline: whole-Σ Jacobi, wall", jacobi);
    println!("  choices: decide {} / baseline {}", d.modality, baseline_choice);
}

fn mdp_solve() {
    let spec = SyntheticSpec {
        states: 100_000,
        modalities: 5,
        edges: 1_000_000,
        colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor, CellColour::OpenArea],
        failure_rate: 0.1,
    };
    let t = Instant::now();
    let synthetic = synthetic_automaton(&spec, plain_key, &mut Rng::new(1, 0)).expect("synthetic automaton");
    let sigma = synthetic.sigma;
    println!(
        "mdp solve: Σ with {} states, {} modalities, {} (s, a, s') entries, {} goals (generated in {:.0} ms)",
        sigma.states().len(),
        sigma.modalities().len(),
        sigma.edge_count(),
        synthetic.goals.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let goal_keys: Vec<String> = synthetic.goals.iter().map(|&g| sigma.state(g).key.clone()).collect();
    let json = serde_json::to_string(&AutomatonFile::from_automaton(&sigma, &goal_keys, 1000.0)).expect("json");
    let t = Instant::now();
    let file = AutomatonFile::parse(std::path::Path::new("bench.json"), &json).expect("parse");
    let reread = file.to_automaton(std::path::Path::new("bench.json")).expect("import");
    let parse = t.elapsed();
    assert_eq!(reread.edge_count(), sigma.edge_count());
    let t = Instant::now();
    let (borrowed, _, _) = AutomatonFile::parse_automaton(std::path::Path::new("bench.json"), &json).expect("parse");
    let parse_borrowed = t.elapsed();
    assert!(borrowed == reread, "both parses give the same Σ");
    let threads = robel::control::solve_threads(0);
    let opts = SolveOptions { failure_cost: 1000.0, discount: 1.0, tolerance: 1e-9, max_sweeps: 100_000, threads };
    let serial_opts = SolveOptions { threads: 1, ..opts };
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let t = Instant::now();
    let mdp = Mdp::compile(&sigma, &all, opts.failure_cost, opts.discount);
    let compile = t.elapsed();
    let t = Instant::now();
    let (_, order) = robel::control::distances_to_goals(&mdp, &synthetic.goals);
    println!(
        "  backward Dijkstra from the goals (part of the solve): {:.1} ms, {} states reach a goal",
        t.elapsed().as_secs_f64() * 1e3,
        order.len()
    );
    let mut best_ordered = Duration::MAX;
    let mut best_ordered_cpu = Duration::MAX;
    let mut ordered = None;
    for _ in 0..5 {
        let c = cpu_ns();
        let t = Instant::now();
        let s = solve(&mdp, &synthetic.goals, &opts);
        best_ordered = best_ordered.min(t.elapsed());
        best_ordered_cpu = best_ordered_cpu.min(Duration::from_nanos(cpu_ns() - c));
        ordered = Some(s);
    }
    let ordered = ordered.expect("ran");
    let mut best_serial = Duration::MAX;
    let mut serial = None;
    for _ in 0..5 {
        let t = Instant::now();
        let s = solve(&mdp, &synthetic.goals, &serial_opts);
        best_serial = best_serial.min(t.elapsed());
        serial = Some(s);
    }
    let serial = serial.expect("ran");
    let serial_diff = ordered.values.iter().zip(&serial.values).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let c = cpu_ns();
    let t = Instant::now();
    let jacobi = solve_jacobi(&mdp, &synthetic.goals, &opts);
    let jacobi_time = t.elapsed();
    let jacobi_cpu = Duration::from_nanos(cpu_ns() - c);
    let max_diff = ordered.values.iter().zip(&jacobi.values).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let same_policy = (0..mdp.len()).filter(|&s| ordered.policy[s] == jacobi.policy[s]).count();
    println!(
        "  JSON ({:.0} MB) parse + import: borrowing {:.0} ms (`mdp solve`), baseline owned {:.0} ms; compile to CSR {:.1} ms",
        json.len() as f64 / 1e6,
        parse_borrowed.as_secs_f64() * 1e3,
        parse.as_secs_f64() * 1e3,
        compile.as_secs_f64() * 1e3
    );
    println!(
        "  ordered Gauss–Seidel, {threads} thread(s)    {:>8.1} ms wall, {:>8.1} ms on-CPU (this thread)  ({} sweeps, converged {})",
        best_ordered.as_secs_f64() * 1e3,
        best_ordered_cpu.as_secs_f64() * 1e3,
        ordered.sweeps,
        ordered.converged
    );
    println!(
        "  same, serial (1 thread)                {:>8.1} ms wall                   ({} sweeps, converged {}); max |ΔV| {serial_diff:.1e}",
        best_serial.as_secs_f64() * 1e3,
        serial.sweeps,
        serial.converged
    );
    println!(
        "  baseline: Jacobi value iteration       {:>8.1} ms wall, {:>8.1} ms on-CPU (this thread)  ({} sweeps, converged {})",
        jacobi_time.as_secs_f64() * 1e3,
        jacobi_cpu.as_secs_f64() * 1e3,
        jacobi.sweeps,
        jacobi.converged
    );
    println!("  max |V_ordered − V_jacobi| = {max_diff:.2e}; same policy in {same_policy} of {} states", mdp.len());
}

fn route_per_step() {
    let world = robel::sim::World::load(std::path::Path::new("config/worlds/building.toml")).expect("building world");
    let map = &world.map;
    let config = ControlConfig::default();
    let pose = PoseEstimate { pose: Pose::new(5.0, 15.0, 0.0), confidence: 0.9, ..Default::default() };
    let laser = scan(map, &pose.pose);
    let goal = (25.0, 5.0); // an office across the corridor: five areas
    let runs = 2000;
    let mut observe = Vec::with_capacity(runs);
    let mut route = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(ControlVariables::observe(&laser, &pose, map, Some("M1"), &config).expect("valid"));
        observe.push(t.elapsed());
        let t = Instant::now();
        std::hint::black_box(Route::between_points(map, (5.0, 15.0), goal).expect("valid map"));
        route.push(t.elapsed());
    }
    println!("per control step, building ({} cells), {runs} runs:", map.topology.cells.len());
    report("control variables (baseline, every step)", observe);
    report("route to the goal (route_areas on)", route);
}

/// `cargo bench --bench control [-- decision|solve|route]`: all parts, or those named.
fn main() {
    let only: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let wanted = |name: &str| only.is_empty() || only.iter().any(|o| o == name);
    if wanted("decision") {
        decision_latency();
    }
    if wanted("solve") {
        mdp_solve();
    }
    if wanted("route") {
        route_per_step();
    }
}
