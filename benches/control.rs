//! Controller micro-benchmarks on divan (`cargo bench --bench control`, a
//! filter such as `-- decision` runs one group), each beside its baseline in
//! the same run:
//!
//! 1. `decision`: observation → π(s0) on a synthetic Σ of 1,000 states and
//!    10,000 (s, a, s') entries: laser scan + pose → control variables →
//!    control state → topological route → goal projection → focused, ordered
//!    value iteration. Repeated decisions on an unchanged Σ share its compiled
//!    form and warm-start from the last values; `after_a_record` first
//!    records a transition (a known outcome: the compiled form is patched in
//!    place; the record is not timed), as at a control-state change.
//!    Baseline: `baseline_whole_sigma_jacobi`, the same decision with plain
//!    Jacobi value iteration over the whole automaton (no focus, no
//!    ordering). The `step_*` benches split one decision into its parts.
//! 2. `solve`: `robel mdp solve` on a synthetic Σ of 100,000 states and 5
//!    modalities: ordered Gauss–Seidel (on the machine's threads and serial)
//!    vs `baseline_jacobi`, plus the file parsing it needs (borrowing parse
//!    vs `baseline_parse_owned`, the owned `AutomatonFile`).
//! 3. `route`: the per-control-step cost of the optional `route_areas`
//!    variable, a topological route from the pose to the goal in the
//!    building world, beside `baseline_control_variables`, observed at every
//!    step anyway.
//!
//! Times are wall time: on a shared machine they include waiting for a core.

use std::cell::RefCell;
use std::path::Path;
use std::sync::LazyLock;

use divan::Bencher;
use robel::control::synthetic::{plain_key, synthetic_automaton, Synthetic, SyntheticSpec};
use robel::control::{
    decide, project_route, solve, solve_jacobi, Automaton, AutomatonFile, ControlConfig, ControlState,
    ControlVariables, Learning, Level, Mdp, Reason, Route, SolveOptions, StateId, StrategyKind,
};
use robel::data::{LaserScan, Pose, PoseEstimate, LASER_BEAMS};
use robel::map::{Cell, CellColour, Edge, Map, Segment, Topology};
use robel::rng::Rng;

fn main() {
    divan::main();
}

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

/// The hall, the robot's pose and scan in it, and Σ of 1,000 states whose first is the observed one.
struct DecisionFixture {
    config: ControlConfig,
    map: Map,
    pose: PoseEstimate,
    laser: LaserScan,
    goal: (f64, f64),
    sigma: Automaton,
    s0: String,
}

impl DecisionFixture {
    fn new() -> Self {
        let config = ControlConfig::default();
        let map = hall();
        let pose = PoseEstimate {
            pose: Pose::new(5.0, 15.0, 0.0),
            covariance: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.001],
            confidence: 0.9,
            ..Default::default()
        };
        let laser = scan(&map, &pose.pose);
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
        let s0 = observed.key();
        let mut used = std::collections::HashSet::new();
        let key_of = |i: usize, colour: CellColour, rng: &mut Rng| -> String {
            if i == 0 {
                used.insert(s0.clone());
                return s0.clone();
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
        let sigma = synthetic_automaton(&spec, key_of, &mut Rng::new(42, 0)).expect("synthetic automaton").sigma;
        let fixture = Self { config, map, pose, laser, goal: (35.0, 15.0), sigma, s0 };
        let d = fixture.observe_and_decide(&mut Rng::new(7, 0));
        assert!(matches!(d.reason, Reason::Policy { .. }), "the benchmark must reach the policy, got {:?}", d.reason);
        fixture
    }

    fn observe(&self) -> String {
        let v = ControlVariables::observe(&self.laser, &self.pose, &self.map, Some("M1"), &self.config)
            .expect("valid observation");
        ControlState::from_variables(&v, &self.config).key()
    }

    fn route(&self) -> Route {
        let from = (self.pose.pose.x_m, self.pose.pose.y_m);
        Route::between_points(&self.map, from, self.goal).expect("route").expect("connected")
    }

    fn observe_and_decide(&self, rng: &mut Rng) -> robel::control::Decision {
        let s0 = self.observe();
        let route = self.route();
        decide(&self.sigma, &s0, &route, StrategyKind::Normal, Learning::On, &self.config, rng)
    }

    /// The sorted state ids of what the decision's projection explored, and its goals among them.
    fn projection(&self) -> (Vec<StateId>, Vec<u32>) {
        let s0 = self.sigma.state_id(&self.s0).expect("s0 in Σ");
        let projection = project_route(&self.sigma, s0, &self.route(), self.config.route_cost_ratio);
        let local_goals = (0..projection.explored.len() as u32)
            .filter(|&i| projection.goals.contains(&projection.explored[i as usize]))
            .collect();
        (projection.explored, local_goals)
    }
}

#[divan::bench_group]
mod decision {
    use super::*;

    /// Focused, ordered value iteration on an unchanged Σ (warm).
    #[divan::bench]
    fn focused_ordered(bencher: Bencher) {
        let f = DecisionFixture::new();
        let mut rng = Rng::new(7, 0);
        bencher.bench_local(|| f.observe_and_decide(&mut rng));
    }

    /// The same, right after Σ recorded a known outcome of s0 (one record, untimed, before each decision).
    #[divan::bench(sample_size = 1)]
    fn after_a_record(bencher: Bencher) {
        let f = RefCell::new(DecisionFixture::new());
        let repeat = {
            let f = f.borrow();
            let s0 = f.sigma.state_id(&f.s0).expect("s0 in Σ");
            let action = &f.sigma.state(s0).actions[0];
            let o = &action.outcomes[0];
            (
                f.sigma.modality_name(action.modality).to_string(),
                o.to.map(|t| f.sigma.state(t).key.clone()),
                o.mean_cost,
            )
        };
        let mut rng = Rng::new(7, 0);
        bencher
            .with_inputs(|| {
                let mut f = f.borrow_mut();
                let s0 = f.s0.clone();
                f.sigma.record(&s0, &repeat.0, repeat.1.as_ref().map(String::as_str), repeat.2).expect("record");
            })
            .bench_local_values(|()| f.borrow().observe_and_decide(&mut rng));
    }

    /// Baseline: the same observation and projection, then Jacobi over the whole automaton.
    #[divan::bench]
    fn baseline_whole_sigma_jacobi(bencher: Bencher) {
        let f = DecisionFixture::new();
        let all: Vec<StateId> = (0..f.sigma.states().len() as StateId).collect();
        let opts = SolveOptions::from_config(&f.config);
        bencher.bench_local(|| {
            let s0 = f.sigma.state_id(&f.observe()).expect("s0 in Σ");
            let projection = project_route(&f.sigma, s0, &f.route(), f.config.route_cost_ratio);
            let mdp = Mdp::compile(&f.sigma, &all, f.config.failure_cost, f.config.discount);
            let solution = solve_jacobi(&mdp, &projection.goals, &opts);
            solution.modality(&mdp, s0 as usize).expect("policy")
        });
    }

    #[divan::bench]
    fn step_observe(bencher: Bencher) {
        let f = DecisionFixture::new();
        bencher.bench_local(|| f.observe());
    }

    #[divan::bench]
    fn step_route(bencher: Bencher) {
        let f = DecisionFixture::new();
        bencher.bench_local(|| f.route());
    }

    #[divan::bench]
    fn step_projection(bencher: Bencher) {
        let f = DecisionFixture::new();
        let s0 = f.sigma.state_id(&f.s0).expect("s0 in Σ");
        let route = f.route();
        bencher.bench_local(|| project_route(&f.sigma, s0, &route, f.config.route_cost_ratio));
    }

    #[divan::bench]
    fn step_compile_focused(bencher: Bencher) {
        let f = DecisionFixture::new();
        let (explored, _) = f.projection();
        bencher.bench_local(|| Mdp::compile(&f.sigma, &explored, f.config.failure_cost, f.config.discount));
    }

    /// The focused solve from cold values (a decision warm-starts from the last one's).
    #[divan::bench]
    fn step_solve_focused(bencher: Bencher) {
        let f = DecisionFixture::new();
        let (explored, goals) = f.projection();
        let mdp = Mdp::compile(&f.sigma, &explored, f.config.failure_cost, f.config.discount);
        let opts = SolveOptions::from_config(&f.config);
        bencher.bench_local(|| solve(&mdp, &goals, &opts));
    }
}

/// Σ of 100,000 states compiled whole, its goals, and its JSON file (about 120 MB).
struct SolveFixture {
    synthetic: Synthetic,
    mdp: Mdp,
    json: String,
    opts: SolveOptions,
}

static SOLVE: LazyLock<SolveFixture> = LazyLock::new(|| {
    let spec = SyntheticSpec {
        states: 100_000,
        modalities: 5,
        edges: 1_000_000,
        colours: vec![CellColour::OpenArea, CellColour::LargeDoor, CellColour::Corridor, CellColour::OpenArea],
        failure_rate: 0.1,
    };
    let synthetic = synthetic_automaton(&spec, plain_key, &mut Rng::new(1, 0)).expect("synthetic automaton");
    let sigma = &synthetic.sigma;
    let goal_keys: Vec<String> = synthetic.goals.iter().map(|&g| sigma.state(g).key.clone()).collect();
    let json = serde_json::to_string(&AutomatonFile::from_automaton(sigma, &goal_keys, 1000.0)).expect("json");
    let opts = SolveOptions {
        failure_cost: 1000.0,
        discount: 1.0,
        tolerance: 1e-9,
        max_sweeps: 100_000,
        threads: robel::control::solve_threads(0),
    };
    let all: Vec<StateId> = (0..sigma.states().len() as StateId).collect();
    let mdp = Mdp::compile(sigma, &all, opts.failure_cost, opts.discount);
    SolveFixture { synthetic, mdp, json, opts }
});

const BENCH_FILE: &str = "bench.json";

/// Each sample is one call: these take from milliseconds to half a second.
#[divan::bench_group(sample_count = 5, sample_size = 1)]
mod solve {
    use super::*;

    /// On `solve_threads(0)` threads (the machine's cores).
    #[divan::bench]
    fn ordered_gauss_seidel(bencher: Bencher) {
        let f = &*SOLVE;
        bencher.bench_local(|| solve(&f.mdp, &f.synthetic.goals, &f.opts));
    }

    #[divan::bench]
    fn ordered_gauss_seidel_serial(bencher: Bencher) {
        let f = &*SOLVE;
        let serial = SolveOptions { threads: 1, ..f.opts };
        bencher.bench_local(|| solve(&f.mdp, &f.synthetic.goals, &serial));
    }

    #[divan::bench]
    fn baseline_jacobi(bencher: Bencher) {
        let f = &*SOLVE;
        bencher.bench_local(|| solve_jacobi(&f.mdp, &f.synthetic.goals, &f.opts));
    }

    /// Backward Dijkstra from the goals (a part of the ordered solve).
    #[divan::bench]
    fn distances_to_goals(bencher: Bencher) {
        let f = &*SOLVE;
        bencher.bench_local(|| robel::control::distances_to_goals(&f.mdp, &f.synthetic.goals));
    }

    #[divan::bench]
    fn compile_to_csr(bencher: Bencher) {
        let f = &*SOLVE;
        let all: Vec<StateId> = (0..f.synthetic.sigma.states().len() as StateId).collect();
        bencher.bench_local(|| Mdp::compile(&f.synthetic.sigma, &all, f.opts.failure_cost, f.opts.discount));
    }

    /// The JSON file to Σ, borrowing from the text (what `robel mdp solve` does).
    #[divan::bench]
    fn parse_borrowing(bencher: Bencher) {
        let f = &*SOLVE;
        bencher.bench_local(|| AutomatonFile::parse_automaton(Path::new(BENCH_FILE), &f.json).expect("parse"));
    }

    /// Baseline: the owned `AutomatonFile`, then Σ from it.
    #[divan::bench]
    fn baseline_parse_owned(bencher: Bencher) {
        let f = &*SOLVE;
        bencher.bench_local(|| {
            let file = AutomatonFile::parse(Path::new(BENCH_FILE), &f.json).expect("parse");
            file.to_automaton(Path::new(BENCH_FILE)).expect("import")
        });
    }
}

/// The building world (34 cells), the pose and its scan, the goal an office across the corridor (five areas).
struct RouteFixture {
    world: robel::sim::World,
    config: ControlConfig,
    pose: PoseEstimate,
    laser: LaserScan,
}

impl RouteFixture {
    fn new() -> Self {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/worlds/building.toml");
        let world = robel::sim::World::load(&path).expect("building world");
        let pose = PoseEstimate { pose: Pose::new(5.0, 15.0, 0.0), confidence: 0.9, ..Default::default() };
        let laser = scan(&world.map, &pose.pose);
        Self { world, config: ControlConfig::default(), pose, laser }
    }
}

#[divan::bench_group]
mod route {
    use super::*;

    /// The `route_areas` variable: a route to the goal at every control step.
    #[divan::bench]
    fn route_to_the_goal(bencher: Bencher) {
        let f = RouteFixture::new();
        bencher.bench_local(|| Route::between_points(&f.world.map, (5.0, 15.0), (25.0, 5.0)).expect("valid map"));
    }

    /// Baseline: the control variables, observed at every step anyway.
    #[divan::bench]
    fn baseline_control_variables(bencher: Bencher) {
        let f = RouteFixture::new();
        bencher.bench_local(|| {
            ControlVariables::observe(&f.laser, &f.pose, &f.world.map, Some("M1"), &f.config).expect("valid")
        });
    }
}
