//! The bus over real iceoryx2 shared memory: typed pub/sub, latest-sample
//! reads, event wake-ups into tokio, isolation by prefix, and the actor
//! graph's lock-step execution over it. Each test has its own prefix.

use std::time::Duration;

use robel::actor::{ActorFactory, ActorGraph, Catalogue, Manifest, SmFunction, StepIo};
use robel::bus::{Bus, Wakeup};
use robel::data::{Goal, PoseEstimate, SpeedRef};
use robel::modality::Modality;

fn prefix(test: &str) -> String {
    format!("robel_t{}_{test}_", std::process::id())
}

/// Removes a test prefix's leftovers when the test ends (even on failure).
struct Cleanup(String);
impl Drop for Cleanup {
    fn drop(&mut self) {
        let _ = robel::bus::remove_unused_prefix(&self.0);
    }
}

fn shm_files_with(prefix: &str) -> usize {
    std::fs::read_dir("/dev/shm")
        .map(|d| d.filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().starts_with(prefix)).count())
        .unwrap_or(0)
}

#[test]
fn latest_sample_wins_and_late_subscribers_get_history() {
    let p = prefix("latest");
    {
        let bus = Bus::open("r1", &p).unwrap();
        let publisher = bus.publisher::<SpeedRef>().unwrap();
        let mut early = bus.subscriber::<SpeedRef>().unwrap();
        for i in 0..5 {
            publisher.publish(&SpeedRef { stamp_ns: i, v_mps: i as f64, omega_radps: 0.0 }).unwrap();
        }
        assert!(early.refresh().unwrap());
        assert_eq!(early.latest().unwrap().stamp_ns, 4);
        assert!(!early.refresh().unwrap(), "nothing new");
        let mut late = bus.subscriber::<SpeedRef>().unwrap();
        publisher.update_connections().unwrap();
        assert!(late.refresh().unwrap());
        assert_eq!(late.latest().unwrap().stamp_ns, 4, "history of one sample");
    }
    assert!(robel::bus::remove_unused_prefix(&p).unwrap() <= 1, "only the management segment outlives the node");
    assert_eq!(shm_files_with(&p), 0, "nothing left behind");
}

#[test]
fn instances_and_prefixes_are_isolated() {
    let (pa, pb) = (prefix("iso_a"), prefix("iso_b"));
    let _cleanup = (Cleanup(pa.clone()), Cleanup(pb.clone()));
    let a = Bus::open("r1", &pa).unwrap();
    let b = Bus::open("r1", &pb).unwrap();
    let other_instance = Bus::open("r2", &pa).unwrap();
    let mut sub_b = b.subscriber::<Goal>().unwrap();
    let mut sub_r2 = other_instance.subscriber::<Goal>().unwrap();
    a.publisher::<Goal>().unwrap().publish(&Goal { goal_id: 7, ..Default::default() }).unwrap();
    assert!(!sub_b.refresh().unwrap());
    assert!(!sub_r2.refresh().unwrap());
    assert_eq!(a.service_name("goal"), "robel/r1/goal");
}

#[test]
fn bad_instance_names_are_refused() {
    let _cleanup = Cleanup(prefix("bad"));
    let e = Bus::open("a/b", &prefix("bad")).err().unwrap().to_string();
    assert!(e.contains("a/b"), "{e}");
}

#[test]
fn a_publish_wakes_a_tokio_task() {
    let p = prefix("wake");
    let _cleanup = Cleanup(p.clone());
    let bus = Bus::open("r1", &p).unwrap();
    let publisher = bus.publisher::<PoseEstimate>().unwrap();
    let mut sub = bus.subscriber::<PoseEstimate>().unwrap();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        use robel::bus::InputPort;
        let wake = Wakeup::new(&[InputPort::wakeup_fd(&sub)]).unwrap();
        assert!(!wake.wait(Duration::from_millis(20)).await, "no publish yet: times out");
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            publisher.publish(&PoseEstimate { stamp_ns: 42, ..Default::default() }).unwrap();
            publisher
        });
        assert!(wake.wait(Duration::from_secs(5)).await, "woken by the publish");
        sub.drain_wakeups();
        assert!(sub.refresh().unwrap());
        assert_eq!(sub.latest().unwrap().stamp_ns, 42);
        drop(t.join().unwrap());
    });
}

/// Publishes a goal each step; a follower turns it into a speed reference.
struct GoalSource(u32);
impl SmFunction for GoalSource {
    fn step(&mut self, io: &mut StepIo<'_>) -> robel::Result<()> {
        self.0 += 1;
        io.publish(Goal { stamp_ns: io.now_ns(), goal_id: self.0, ..Default::default() });
        Ok(())
    }
}
struct Follower;
impl SmFunction for Follower {
    fn step(&mut self, io: &mut StepIo<'_>) -> robel::Result<()> {
        if let Some(g) = io.latest::<Goal>() {
            io.publish(SpeedRef { stamp_ns: io.now_ns(), v_mps: g.goal_id as f64, omega_radps: 0.0 });
        }
        Ok(())
    }
}
struct Factory;
impl ActorFactory for Factory {
    fn create(&mut self, m: &Manifest, _: &toml::Table) -> robel::Result<Box<dyn SmFunction>> {
        Ok(match m.name.as_str() {
            "source" => Box::new(GoalSource(0)),
            _ => Box::new(Follower),
        })
    }
}

fn manifest(name: &str, needs: &[&str], produces: &[&str], hz: f64, devices: &[&str]) -> Manifest {
    let text = format!(
        "name = \"{name}\"\nneeds = {needs:?}\nproduces = {produces:?}\nmode = \"cyclic\"\nfrequency_hz = {hz:?}\n[resources]\ndevices = {devices:?}\n"
    );
    Manifest::parse(std::path::Path::new(&format!("{name}.toml")), &text).unwrap()
}

#[test]
fn lockstep_carries_data_down_the_graph_in_one_tick_and_refuses_double_claims() {
    let p = prefix("graph");
    let _cleanup = Cleanup(p.clone());
    let bus = Bus::open("r1", &p).unwrap();
    let mut catalogue = Catalogue::default();
    for m in [
        manifest("follower", &["goal"], &["speed_ref"], 10.0, &["motors"]),
        manifest("source", &[], &["goal"], 10.0, &["motors"]),
    ] {
        catalogue.functions.insert(m.name.clone(), m);
    }
    let mut graph = ActorGraph::new(catalogue.clone());
    let mut out = bus.subscriber::<SpeedRef>().unwrap();
    let mut modality = Modality {
        name: "m".into(),
        task: "t".into(),
        description: String::new(),
        producers: [("goal".to_string(), "source".to_string()), ("speed_ref".to_string(), "follower".to_string())]
            .into(),
        parameters: Default::default(),
    };
    let e = graph.switch_to(&bus, &modality, &[], &mut Factory, 0).unwrap_err().to_string();
    assert!(e.contains("device \"motors\""), "{e}");

    catalogue.functions.get_mut("source").unwrap().resources.devices.clear();
    let mut graph = ActorGraph::new(catalogue);
    modality.name = "m2".into();
    graph.switch_to(&bus, &modality, &[], &mut Factory, 0).unwrap();
    for tick in 0..10u64 {
        graph.step_due(tick * 10_000_000, robel::actor::StepOrder::DataFlow).unwrap();
    }
    assert!(out.refresh().unwrap());
    // 10 Hz over 0..90 ms: one step at t=0; the follower saw the source's goal of the same tick.
    assert_eq!(out.latest().unwrap().v_mps, 1.0);
    graph.step_due(100_000_000, robel::actor::StepOrder::DataFlow).unwrap();
    out.refresh().unwrap();
    assert_eq!(out.latest().unwrap().v_mps, 2.0);
    let reports = graph.reports();
    assert_eq!(reports.iter().map(|r| r.ticks).collect::<Vec<_>>(), vec![2, 2]);
    assert_eq!(reports[0].name, "source", "producers step before consumers");
}
