//! `robel experiment fleet`: R simulated robots learn the paper's phase 1
//! in the open hall together, each on its own bus prefix and thread, each
//! with its own state directory and zenoh node (peers on 127.0.0.1), each
//! deciding on the merged Σ; beside one robot alone on the same total
//! number of navigations. Reports, per robot, the navigations until π's M1
//! share in open (not high-clutter) states stays ≥ 90 %, and the failures.
//!
//! Robots run at the virtual clock's pace, concurrently, so what a robot
//! has received from the others when it decides depends on the threads'
//! timing: runs of the fleet are not bit-for-bit repeatable (the single
//! robot is).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::chart::{write, LineChart, Series};
use super::paper::{self, ExperimentSetup, NavRecord, Phase};
use crate::actor::Catalogue;
use crate::control::{ControlConfig, PersistentAutomaton};
use crate::error::{Error, Result};
use crate::fleet::{FleetConfig, FleetLogs, FleetNode, FleetSigma};
use crate::modality::ModalitySet;
use crate::sim::World;
use crate::supervisor::{LearningController, SigmaStore};

/// π's M1 share in open states must stay at least this high.
pub const SETTLED_SHARE: f64 = 0.9;

/// What the experiment runs.
#[derive(Clone)]
pub struct FleetSetup {
    pub world: World,
    pub catalogue: Catalogue,
    pub modalities: ModalitySet,
    pub control: ControlConfig,
    pub robots: usize,
    /// Navigations of each fleet robot (the single robot makes `robots` times as many).
    pub navigations: usize,
    pub out: PathBuf,
}

/// One robot's run.
#[derive(Debug, Clone, Serialize)]
pub struct RobotRun {
    pub robot: String,
    pub navigations: usize,
    pub reached: usize,
    pub failures: usize,
    /// The navigation (1-based, of this robot) from which π's M1 share in
    /// open states stays ≥ 90 %; `None`: not by the end of the run.
    pub settled_at: Option<usize>,
    /// Failures before `settled_at` (all of them when never settled).
    pub failures_before_settled: usize,
    /// Σ's observations at the end: the merged Σ for a fleet robot.
    pub observations: u64,
    pub own_observations: u64,
    /// π's M1 share in open states over the robot's last 10 navigations
    /// (choices pooled), when π chose there.
    pub last10_m1_open_share: Option<f64>,
    /// π's M1 share in open states, per navigation (None: π chose nothing there).
    pub m1_open_share: Vec<Option<f64>>,
}

/// One seed: the fleet's robots and the single robot.
#[derive(Debug, Clone, Serialize)]
pub struct FleetSeedReport {
    pub seed: u64,
    pub fleet: Vec<RobotRun>,
    pub single: RobotRun,
    /// Every fleet robot ended with the same merged observations, the sum of their own.
    pub merged_equal: bool,
    pub wall_s: f64,
}

/// π's share of `modality` among its choices in states that are not high clutter.
pub fn open_share(r: &NavRecord, modality: &str) -> Option<f64> {
    pooled_open_share(std::slice::from_ref(r), modality)
}

/// The 1-based navigation from which every defined share is ≥ `threshold`;
/// `None` when the last defined share is below it (or none is defined).
pub fn settled_at(shares: &[Option<f64>], threshold: f64) -> Option<usize> {
    let last_below = shares.iter().rposition(|s| s.is_some_and(|s| s < threshold));
    let first_defined_after = |from: usize| shares[from..].iter().position(Option::is_some).map(|i| from + i + 1);
    match last_below {
        Some(i) => first_defined_after(i + 1),
        None => first_defined_after(0),
    }
}

fn robot_run(robot: &str, records: &[NavRecord], controller: &LearningController) -> RobotRun {
    let shares: Vec<Option<f64>> = records.iter().map(|r| open_share(r, "M1")).collect();
    let settled = settled_at(&shares, SETTLED_SHARE);
    let before = settled.map_or(records.len(), |n| n - 1);
    RobotRun {
        robot: robot.to_string(),
        navigations: records.len(),
        reached: records.iter().filter(|r| r.reached).count(),
        failures: records.iter().map(|r| r.failures).sum(),
        settled_at: settled,
        failures_before_settled: records[..before].iter().map(|r| r.failures).sum(),
        observations: controller.sigma.automaton().transition_count(),
        own_observations: controller.sigma.own_automaton().transition_count(),
        last10_m1_open_share: pooled_open_share(&records[records.len().saturating_sub(10)..], "M1"),
        m1_open_share: shares,
    }
}

/// [`open_share`] over several navigations' choices pooled.
fn pooled_open_share(records: &[NavRecord], modality: &str) -> Option<f64> {
    let (mut of, mut open) = (0u32, 0u32);
    for r in records {
        let get = |m: &std::collections::BTreeMap<String, u32>, k: &str| *m.get(k).unwrap_or(&0);
        of += get(&r.policy_choices, modality) - get(&r.policy_choices_high_clutter, modality);
        open += r.policy_choices.values().sum::<u32>() - r.policy_choices_high_clutter.values().sum::<u32>();
    }
    (open > 0).then(|| of as f64 / open as f64)
}

fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| Error::invalid(format!("no free port: {e}")))?;
    Ok(l.local_addr().map_err(|e| Error::invalid(e.to_string()))?.port())
}

fn phase_setup(
    setup: &FleetSetup,
    navigations: usize,
    seed: u64,
    out: &Path,
    sigma: Option<SigmaStore>,
) -> ExperimentSetup {
    ExperimentSetup {
        phases: vec![Phase { world: setup.world.clone(), navigations }],
        catalogue: setup.catalogue.clone(),
        modalities: setup.modalities.clone(),
        control: setup.control.clone(),
        expansion_navigations: 0,
        seed,
        out: Some(out.to_path_buf()),
        initial_automaton: sigma,
        progress: false,
        plots: Default::default(),
    }
}

/// Opens robot `k`'s Σ and zenoh node in `dir` (cleared first).
fn fleet_robot(
    setup: &FleetSetup,
    fleet: &str,
    k: usize,
    ports: &[u16],
    dir: &Path,
) -> Result<(FleetSigma, FleetNode)> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot clear: {e}")))?;
    }
    let robot = format!("r{}", k + 1);
    let names = setup.modalities.names();
    let c = &setup.control;
    let own = PersistentAutomaton::open(&dir.join("automaton"), &names, c.failure_cost, c.snapshot_every)?;
    let logs = Arc::new(Mutex::new(FleetLogs::open(&dir.join("fleet"), &robot)?));
    let (outbox, published) = std::sync::mpsc::channel();
    let sigma = FleetSigma::open(own, logs.clone(), 1, outbox)?;
    let config = FleetConfig {
        enabled: true,
        name: fleet.to_string(),
        robot_id: robot,
        listen: vec![format!("tcp/127.0.0.1:{}", ports[k])],
        connect: ports[..k].iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect(),
        catch_up_interval_s: 0.2,
        ..FleetConfig::default()
    };
    let node = FleetNode::start(&config, logs, names, published, sigma.sink())?;
    Ok((sigma, node))
}

/// Runs one seed: the fleet, then the single robot.
pub fn run_seed(setup: &FleetSetup, seed: u64) -> Result<FleetSeedReport> {
    let started = Instant::now();
    let out = setup.out.join(format!("seed{seed}"));
    let fleet_name = format!("exp{}s{seed}", std::process::id());
    let ports = (0..setup.robots).map(|_| free_port()).collect::<Result<Vec<u16>>>()?;
    let mut robots = Vec::new();
    for k in 0..setup.robots {
        robots.push(fleet_robot(setup, &fleet_name, k, &ports, &out.join(format!("fleet/r{}", k + 1)))?);
    }
    wait_connected(&robots.iter().map(|(_, n)| n).collect::<Vec<_>>())?;
    let (sigmas, nodes): (Vec<FleetSigma>, Vec<FleetNode>) = robots.into_iter().unzip();
    let results: Vec<Result<(Vec<NavRecord>, LearningController)>> = std::thread::scope(|s| {
        let handles: Vec<_> = sigmas
            .into_iter()
            .enumerate()
            .map(|(k, sigma)| {
                let dir = out.join(format!("fleet/r{}", k + 1));
                let robot_seed = seed * 1000 + k as u64;
                s.spawn(move || {
                    paper::run(phase_setup(setup, setup.navigations, robot_seed, &dir, Some(SigmaStore::Fleet(sigma))))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(Error::invalid("a fleet robot panicked"))))
            .collect()
    });
    let mut runs = Vec::new();
    for r in results {
        runs.push(r?);
    }
    let merged_equal = converge(&mut runs)?;
    drop(nodes);
    let fleet = runs.iter().enumerate().map(|(k, (rec, c))| robot_run(&format!("r{}", k + 1), rec, c)).collect();
    let single_dir = out.join("single");
    let (records, controller) =
        paper::run(phase_setup(setup, setup.navigations * setup.robots, seed * 1000, &single_dir, None))?;
    let single = robot_run("single", &records, &controller);
    Ok(FleetSeedReport { seed, fleet, single, merged_equal, wall_s: started.elapsed().as_secs_f64() })
}

/// Waits until every node sees every other alive.
fn wait_connected(nodes: &[&FleetNode]) -> Result<()> {
    let begun = Instant::now();
    while nodes.iter().any(|n| n.peers_alive() + 1 < nodes.len()) {
        if begun.elapsed() > Duration::from_secs(20) {
            return Err(Error::invalid("fleet experiment: the robots' zenoh nodes did not see each other in 20 s"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// After the runs, waits until every merged Σ holds every robot's
/// transitions (at most 10 s); whether they all did.
fn converge(runs: &mut [(Vec<NavRecord>, LearningController)]) -> Result<bool> {
    let total: u64 = runs.iter().map(|(_, c)| c.sigma.own_automaton().transition_count()).sum();
    let begun = Instant::now();
    loop {
        for (_, c) in runs.iter_mut() {
            c.sigma.sync();
        }
        if runs.iter().all(|(_, c)| c.sigma.automaton().transition_count() == total) {
            return Ok(true);
        }
        if begun.elapsed() > Duration::from_secs(10) {
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `fleet_m1_share.svg`: π's M1 share in open states per navigation, each
/// fleet robot and the single robot.
pub fn write_figure(dir: &Path, report: &FleetSeedReport) -> Result<()> {
    const COLOURS: [&str; 6] = ["#2a9d8f", "#e9c46a", "#f4a261", "#264653", "#8ab17d", "#e76f51"];
    let series_of = |run: &RobotRun, label: String, colour| Series {
        label,
        colour,
        points: run.m1_open_share.iter().enumerate().map(|(i, s)| ((i + 1) as f64, s.map(|s| 100.0 * s))).collect(),
    };
    let mut series: Vec<Series> = report
        .fleet
        .iter()
        .enumerate()
        .map(|(k, r)| series_of(r, format!("fleet {}", r.robot), COLOURS[k % COLOURS.len()]))
        .collect();
    series.push(series_of(&report.single, "single robot".into(), "#e63946"));
    let chart = LineChart {
        title: format!(
            "π's M1 share in open states, {} robots sharing vs one alone (seed {})",
            report.fleet.len(),
            report.seed
        ),
        x_label: "navigation of the robot".into(),
        y_label: "% of π's choices".into(),
        series,
        markers: vec![(report.fleet.first().map_or(0, |r| r.navigations) as f64 + 0.5, "fleet ends".into())],
        y_range: Some((0.0, 105.0)),
    };
    write(&dir.join("fleet_m1_share.svg"), &chart.to_svg())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settled_is_the_start_of_the_last_run_above_the_threshold() {
        let s = |v: &[Option<f64>]| settled_at(v, 0.9);
        assert_eq!(s(&[Some(0.5), None, Some(0.95), Some(1.0)]), Some(3));
        assert_eq!(s(&[Some(0.95), Some(0.5), None, Some(0.92)]), Some(4));
        assert_eq!(s(&[Some(1.0), Some(1.0)]), Some(1));
        assert_eq!(s(&[Some(1.0), Some(0.2)]), None, "below at the end: not settled");
        assert_eq!(s(&[None, None]), None);
        assert_eq!(s(&[Some(0.3), None]), None, "nothing defined after the last low one");
    }
}
