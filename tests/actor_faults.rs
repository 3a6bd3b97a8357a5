//! Faulty actors on the virtual clock: a panicking actor is re-created
//! after its backoff, a budget runs out, a silent producer makes its
//! consumer's input stale (but not during a producer's start-up); and the
//! simulated robot with deliberately faulty sm functions (injected through
//! `[faults.inject]`) still reaches its goal, or fails the modality and
//! recovers with another. Each test has its own iceoryx2 prefix.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use robel::actor::{
    run_lockstep, ActorFactory, ActorFault, ActorGraph, Catalogue, ControlHook, FaultConfig, Injection, LoopEnd,
    Manifest, Restart, SmFunction, StepIo,
};
use robel::bus::{Bus, PrefixGuard};
use robel::clock::{Clock, VirtualClock};
use robel::data::{Goal, SpeedRef};
use robel::modality::{Modality, ModalitySet};
use robel::sim::World;
use robel::supervisor::{
    load_modalities, ClockMode, FailureReason, FixedModality, ModalityPolicy, NavLog, NavResult, Observation,
    RobotSetup, SimRobot,
};

const MS: u64 = 1_000_000;

fn prefix(test: &str) -> String {
    format!("robel_tf{}_{test}_", std::process::id())
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

// ---- the actor graph alone, with test functions -------------------------------------------------

/// Publishes a goal every step, from `from_ns` on.
struct Source {
    from_ns: u64,
}
impl SmFunction for Source {
    fn step(&mut self, io: &mut StepIo<'_>) -> robel::Result<()> {
        if io.now_ns() >= self.from_ns {
            io.publish(Goal { stamp_ns: io.now_ns(), ..Default::default() });
        }
        Ok(())
    }
}

/// Follows the goal; always fails when `broken`.
struct Sink {
    broken: bool,
}
impl SmFunction for Sink {
    fn step(&mut self, io: &mut StepIo<'_>) -> robel::Result<()> {
        if self.broken {
            return Err(robel::Error::invalid("the sink is broken"));
        }
        if let Some(g) = io.latest::<Goal>() {
            io.publish(SpeedRef { stamp_ns: g.stamp_ns, ..Default::default() });
        }
        Ok(())
    }
}

struct Factory {
    source_from_ns: u64,
    broken_sink: bool,
    created: Vec<String>,
}
impl ActorFactory for Factory {
    fn create(&mut self, m: &Manifest, _: &toml::Table) -> robel::Result<Box<dyn SmFunction>> {
        self.created.push(m.name.clone());
        Ok(match m.name.as_str() {
            "source" => Box::new(Source { from_ns: self.source_from_ns }),
            _ => Box::new(Sink { broken: self.broken_sink }),
        })
    }
}

/// Starts the modality at the first control step, records the faults, runs `until`.
struct Hook {
    bus: Bus,
    modality: Modality,
    factory: Factory,
    faults: Vec<(u64, ActorFault)>,
    started: bool,
}
impl ControlHook for Hook {
    fn period_ns(&self) -> u64 {
        100 * MS
    }
    fn control(&mut self, now_ns: u64, graph: &mut ActorGraph) -> robel::Result<LoopEnd> {
        if !self.started {
            graph.switch_to(&self.bus, &self.modality, &[], &mut self.factory, now_ns)?;
            self.started = true;
        }
        Ok(LoopEnd::Continue)
    }
    fn factory(&mut self) -> Option<&mut dyn ActorFactory> {
        Some(&mut self.factory)
    }
    fn actor_fault(&mut self, now_ns: u64, fault: ActorFault, _: &mut ActorGraph) -> robel::Result<()> {
        self.faults.push((now_ns, fault));
        Ok(())
    }
}

fn manifest(name: &str, needs: &[&str], produces: &[&str]) -> Manifest {
    let text = format!(
        "name = \"{name}\"\nneeds = {needs:?}\nproduces = {produces:?}\nmode = \"cyclic\"\nfrequency_hz = 10.0\n"
    );
    Manifest::parse(Path::new(&format!("{name}.toml")), &text).unwrap()
}

/// What a run of the graph gave.
struct Run {
    end: robel::Result<u64>,
    faults: Vec<(u64, ActorFault)>,
    created: Vec<String>,
    reports: Vec<robel::actor::ActorReport>,
}

impl Run {
    fn report(&self, name: &str) -> robel::actor::ActorReport {
        self.reports.iter().find(|r| r.name == name).cloned().unwrap()
    }
}

/// The graph of the functions `source` (produces goal) and `sink` (goal -> speed_ref) with
/// `faults`, and the modality that wires them.
fn source_sink(faults: FaultConfig) -> (ActorGraph, Modality) {
    let mut catalogue = Catalogue::default();
    for m in [manifest("source", &[], &["goal"]), manifest("sink", &["goal"], &["speed_ref"])] {
        catalogue.functions.insert(m.name.clone(), m);
    }
    let mut graph = ActorGraph::new(catalogue);
    graph.set_faults(faults);
    let modality = Modality {
        name: "m".into(),
        task: "t".into(),
        description: String::new(),
        producers: [("goal".to_string(), "source".to_string()), ("speed_ref".to_string(), "sink".to_string())].into(),
        parameters: Default::default(),
    };
    (graph, modality)
}

/// Runs source -> sink for `until_ns` of virtual time with `faults`; the
/// bus is gone (and the prefix cleaned) when it returns.
fn run_graph(test: &str, faults: FaultConfig, factory: Factory, until_ns: u64) -> Run {
    let p = prefix(test);
    let _cleanup = PrefixGuard(p.clone());
    let bus = Bus::open("g", &p).unwrap();
    let (mut graph, modality) = source_sink(faults);
    let mut hook = Hook { bus, modality, factory, faults: Vec::new(), started: false };
    let clock = VirtualClock::new();
    let end = run_lockstep(&mut graph, &mut hook, &clock, 10 * MS, until_ns);
    graph.stop_all(clock.now_ns());
    let reports = graph.reports();
    drop(graph);
    Run { end, faults: hook.faults, created: hook.factory.created, reports }
}

#[test]
fn a_panicking_actor_is_recreated_after_its_backoff_on_virtual_time() {
    let mut faults = FaultConfig::default();
    faults.inject.insert("source".into(), Injection { panic_at_tick: Some(3), ..Default::default() });
    let factory = Factory { source_from_ns: 0, broken_sink: false, created: Vec::new() };
    let run = run_graph("panic", faults, factory, 2000 * MS);
    assert_eq!(run.end.as_ref().ok(), Some(&(2000 * MS)));
    // Steps at 10 (the first tick after the start), 100 and 200 ms on the 10 Hz grid: the third
    // panics; the restart comes 100 ms later, on the virtual clock.
    let got = &run.faults;
    assert_eq!(got.len(), 2, "{got:?}");
    assert_eq!(got[0].0, 200 * MS);
    match &got[0].1 {
        ActorFault::Restarting { actor, error, restart: 1, delay_ms: 100 } => {
            assert_eq!(actor, "source");
            assert!(error.contains("panicked in step") && error.contains("injected panic"), "{error}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(got[1], (300 * MS, ActorFault::Restarted { actor: "source".into(), restart: 1 }));
    assert_eq!(run.created, ["sink", "source", "source"], "a fresh instance from the factory");
    let (source, sink) = (run.report("source"), run.report("sink"));
    assert_eq!((source.errors, source.restarts, source.stale_inputs), (1, 1, 0));
    // 10, 100, 200 (the panic), then the restart re-anchors the grid at 300 ms: 300..=2000 is 18 more.
    assert_eq!(source.ticks, 21);
    assert_eq!(sink.stale_inputs, 0, "the consumer's watch pauses while its producer restarts");
}

#[test]
fn an_exhausted_budget_fails_the_actor_and_the_default_hook_ends_the_run() {
    let mut faults =
        FaultConfig { max_restarts: 2, backoff_initial_ms: 100, backoff_max_ms: 150, ..Default::default() };
    let factory = Factory { source_from_ns: 0, broken_sink: true, created: Vec::new() };
    let run = run_graph("budget", faults.clone(), factory, 2000 * MS);
    // The modality starts at the first control step (0 ms); its actors first step in the next tick (10 ms).
    let kinds: Vec<String> = run.faults.iter().map(|(t, f)| format!("{}:{f}", t / MS)).collect();
    assert_eq!(
        kinds,
        [
            "10:actor \"sink\" failed (the sink is broken); restart 1 in 100 ms",
            "110:actor \"sink\" restarted (restart 1)",
            "110:actor \"sink\" failed (the sink is broken); restart 2 in 150 ms",
            "260:actor \"sink\" restarted (restart 2)",
            "260:actor \"sink\" failed after 2 restart(s): the sink is broken",
        ]
    );
    let sink = run.report("sink");
    assert_eq!((sink.errors, sink.restarts, sink.running), (3, 2, false));

    // With `never`, the first failure is final; ControlHook's default turns it into the run's error.
    faults
        .actors
        .insert("sink".into(), robel::actor::ActorFaults { restart: Some(Restart::Never), ..Default::default() });
    let p = prefix("never");
    let _cleanup = PrefixGuard(p.clone());
    struct Plain(Hook);
    impl ControlHook for Plain {
        fn period_ns(&self) -> u64 {
            self.0.period_ns()
        }
        fn control(&mut self, now_ns: u64, graph: &mut ActorGraph) -> robel::Result<LoopEnd> {
            self.0.control(now_ns, graph)
        }
    }
    let bus = Bus::open("g", &p).unwrap();
    let (mut graph, modality) = source_sink(faults);
    let factory = Factory { source_from_ns: 0, broken_sink: true, created: Vec::new() };
    let mut hook = Plain(Hook { bus, modality, factory, faults: Vec::new(), started: false });
    let e = run_lockstep(&mut graph, &mut hook, &VirtualClock::new(), 10 * MS, 2000 * MS).unwrap_err().to_string();
    assert!(e.contains("sink") && e.contains("the sink is broken"), "{e}");
    graph.stop_all(0);
}

#[test]
fn a_silent_producer_makes_the_input_stale_once_and_a_slow_start_does_not() {
    let mut faults = FaultConfig::default();
    faults.inject.insert("source".into(), Injection { silent_from_tick: Some(3), ..Default::default() });
    let factory = Factory { source_from_ns: 0, broken_sink: false, created: Vec::new() };
    let run = run_graph("silent", faults, factory, 3000 * MS);
    // Last goal at 100 ms; the derived timeout is 5 periods of the 10 Hz source = 500 ms; the sink
    // sees no update at its steps from 200 ms on and reports at 700 ms (age 600 > 500), once.
    assert_eq!(
        run.faults,
        [(700 * MS, ActorFault::StaleInput { actor: "sink".into(), datum: "goal".into(), age_ms: 600 })]
    );
    assert_eq!(run.report("sink").stale_inputs, 1);

    // A producer that needs 1.2 s for its first sample is within the start-up grace (1 s + 500 ms).
    let factory = Factory { source_from_ns: 1200 * MS, broken_sink: false, created: Vec::new() };
    let run = run_graph("slow_start", FaultConfig::default(), factory, 3000 * MS);
    assert_eq!(run.faults, []);
    // ... and is stale without the grace.
    let factory = Factory { source_from_ns: 1200 * MS, broken_sink: false, created: Vec::new() };
    let no_grace = FaultConfig { stale_grace_ms: 0, ..Default::default() };
    let run = run_graph("no_grace", no_grace, factory, 3000 * MS);
    assert_eq!(
        run.faults,
        [(600 * MS, ActorFault::StaleInput { actor: "sink".into(), datum: "goal".into(), age_ms: 600 })]
    );
}

// ---- the simulated robot with faulty sm functions -----------------------------------------------

/// Tries the modalities in order: the first, then the next on each failure.
struct InOrder {
    order: Vec<String>,
    at: usize,
    faults: Vec<ActorFault>,
}
impl ModalityPolicy for InOrder {
    fn choose(&mut self, _: &Observation<'_>) -> String {
        self.order[self.at].clone()
    }
    fn recover(&mut self, _: &Observation<'_>, _: &FailureReason) -> Option<String> {
        self.at += 1;
        self.order.get(self.at).cloned()
    }
    fn actor_fault(&mut self, fault: &ActorFault) {
        self.faults.push(fault.clone());
    }
}

fn navigate(
    test: &str,
    modalities: &[&str],
    faults: FaultConfig,
    policy: &mut dyn ModalityPolicy,
) -> (NavResult, Vec<robel::actor::ActorReport>) {
    let p = prefix(test);
    let _cleanup = PrefixGuard(p.clone());
    let world = World::load(&repo("config/worlds/open_hall.toml")).unwrap();
    let catalogue = Catalogue::load_dir(&repo("sm_functions")).unwrap();
    let names: Vec<String> = modalities.iter().map(|m| m.to_string()).collect();
    let set: ModalitySet = load_modalities(&repo("modalities/handwritten"), &names).unwrap();
    let (start, goal) = robel::sim::draw::start_and_goal(&world, 1, None, None);
    let setup = RobotSetup { faults, ..RobotSetup::navigation(&world, &catalogue, &set, start, 1, "f", &p) };
    let mut robot = SimRobot::new(setup, ClockMode::Virtual(VirtualClock::new())).unwrap();
    let result = robot.navigate(goal, policy, &mut NavLog::new(), &AtomicBool::new(false)).unwrap();
    let reports = robot.actor_reports();
    (result, reports)
}

fn inject(function: &str, injection: Injection) -> FaultConfig {
    let mut f = FaultConfig::default();
    f.inject.insert(function.into(), injection);
    f
}

#[test]
fn a_panicking_nd_is_restarted_and_the_navigation_reaches_the_goal() {
    let faults = inject("nd", Injection { panic_at_tick: Some(50), ..Default::default() });
    let mut policy = FixedModality::new("M2");
    let (r, actors) = navigate("nav_panic", &["M2"], faults, &mut policy);
    assert!(r.reached, "{r:?}");
    assert!(r.failures.is_empty(), "a restart is not a modality failure: {:?}", r.failures);
    let nd = actors.iter().find(|a| a.name == "nd").unwrap();
    assert_eq!((nd.errors, nd.restarts, nd.stale_inputs), (1, 1, 0), "{nd:?}");
    assert!(actors.iter().all(|a| a.stale_inputs == 0), "{actors:?}");
}

#[test]
fn with_never_the_modality_fails_and_the_supervisor_recovers_with_the_other() {
    let mut faults = inject("nd", Injection { panic_at_tick: Some(50), ..Default::default() });
    faults
        .actors
        .insert("nd".into(), robel::actor::ActorFaults { restart: Some(Restart::Never), ..Default::default() });
    let mut policy = InOrder { order: vec!["M2".into(), "M1".into()], at: 0, faults: Vec::new() };
    let (r, actors) = navigate("nav_never", &["M1", "M2"], faults, &mut policy);
    assert_eq!(r.failures.len(), 1, "{r:?}");
    assert!(r.failures[0].starts_with("actor_error: actor \"nd\" failed: panicked in step"), "{:?}", r.failures);
    assert_eq!(r.modalities_used, ["M2", "M1"]);
    assert!(r.reached, "M1 takes over: {r:?}");
    assert!(
        matches!(&policy.faults[..], [ActorFault::Failed { actor, restarts: 0, .. }] if actor == "nd"),
        "{:?}",
        policy.faults
    );
    let nd = actors.iter().find(|a| a.name == "nd").unwrap();
    assert_eq!((nd.errors, nd.restarts, nd.running), (1, 0, false));
}

#[test]
fn a_localizer_that_stops_publishing_raises_a_stale_input_failure() {
    let faults = inject("segment_loc", Injection { silent_from_tick: Some(100), ..Default::default() });
    let mut policy = FixedModality::new("M2");
    let (r, actors) = navigate("nav_stale", &["M2"], faults, &mut policy);
    assert!(!r.reached);
    assert_eq!(r.failure.as_deref(), Some("global_failure"), "{r:?}");
    assert_eq!(r.failures.len(), 1, "{r:?}");
    assert!(r.failures[0].starts_with("stale_input{actor=nd, datum=pose, age_ms="), "{:?}", r.failures);
    let nd = actors.iter().find(|a| a.name == "nd").unwrap();
    assert_eq!(nd.stale_inputs, 1);
    // The failure came well before the no-progress watch (12 s) could notice.
    assert!(r.sim_time_s < 12.0, "{r:?}");
}

#[test]
fn the_learning_controller_recovers_from_each_failed_motion_generator_and_reaches_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let names = vec!["M1".to_string(), "M2".to_string()];
    let control = robel::control::ControlConfig::default();
    let sigma = robel::supervisor::SigmaStore::open(dir.path(), &names, &control).unwrap();
    let mut controller = robel::supervisor::LearningController::new(sigma, control, 1);
    // When both failures come from one control state, the recovery rule
    // (`unfailed`) has nothing left there; the budget (as `experiment
    // compare` gives every policy) then restarts the modality that failed
    // least, so the controller goes back to a modality whose function failed.
    let mut controller = robel::experiment::RecoveryBudget::new(&mut controller, 2, names.clone());
    // The motion generator of each modality panics at its 50th step, and is never restarted:
    // each failure fails the modality running at the time.
    let mut faults = FaultConfig::default();
    for f in ["nd", "elastic_band"] {
        faults.inject.insert(f.into(), Injection { panic_at_tick: Some(50), ..Default::default() });
        faults
            .actors
            .insert(f.into(), robel::actor::ActorFaults { restart: Some(Restart::Never), ..Default::default() });
    }
    let (r, actors) = navigate("nav_learning", &["M1", "M2"], faults, &mut controller);
    let mut failed: Vec<&str> = r
        .failures
        .iter()
        .map(|f| {
            if f.contains("actor \"nd\" failed: panicked") {
                "nd"
            } else if f.contains("actor \"elastic_band\" failed: panicked") {
                "elastic_band"
            } else {
                f
            }
        })
        .collect();
    failed.sort();
    assert_eq!(failed, ["elastic_band", "nd"], "{r:?}");
    let mut used = r.modalities_used.clone();
    used.sort();
    assert_eq!(used, ["M1", "M2"]);
    // Recovery re-created the failed function when the controller went back to its modality
    // (the injected panic is spent), so the navigation still arrives.
    assert!(r.reached, "{r:?}");
    for f in ["nd", "elastic_band"] {
        let a = actors.iter().find(|a| a.name == f).unwrap();
        assert_eq!((a.errors, a.restarts), (1, 0), "{a:?}");
    }
}

#[test]
fn robel_sim_reads_a_faults_file_and_names_bad_keys() {
    let robel = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_robel"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("RUST_BACKTRACE", "0")
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("faults.toml");
    std::fs::write(&file, "[faults]\nmax_restarts = 2\n[faults.actors.nd]\nbackof_max_ms = 10\n").unwrap();
    let (code, _, err) = robel(&["sim", "--modality", "M2", "--faults", file.to_str().unwrap()]);
    assert_ne!(code, Some(0));
    assert!(err.contains("faults.toml") && err.contains("line 4") && err.contains("backof_max_ms"), "{err}");

    std::fs::write(&file, "[faults.inject.nd]\nerror_at_tick = 30\n").unwrap();
    let (code, out, err) =
        robel(&["sim", "--modality", "M2", "--json", "--actors", "--faults", file.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let nd = r["actors"].as_array().unwrap().iter().find(|a| a["name"] == "nd").unwrap().clone();
    assert_eq!(
        (nd["errors"].as_u64(), nd["restarts"].as_u64(), nd["stale_inputs"].as_u64()),
        (Some(1), Some(1), Some(0)),
        "{nd}"
    );
}
