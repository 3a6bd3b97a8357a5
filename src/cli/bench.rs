//! `robel bench`: the runtime's benchmarks, each beside its baseline.
//! Build with `--release` for meaningful numbers.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use crate::actor::Catalogue;
use crate::bench::{
    bus_hop, device_latency, htn, mdp, process_hop, realtime, ros2_latency, route_distance, synth, virtual_speed,
};
use crate::error::{Error, Result};
use crate::sim::World;
use crate::supervisor::{load_modalities, world_path};

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub which: Bench,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum Bench {
    /// One actor-to-actor hop through the bus vs raw iceoryx2 (event and poll wake-ups).
    Bus {
        #[arg(long, default_value_t = 20_000)]
        hops: usize,
    },
    /// Virtual-clock speed of whole navigations vs the simulator alone.
    Sim {
        #[arg(long, default_value = "open_hall")]
        world: String,
        #[arg(long, default_value = "M1")]
        modality: String,
        #[arg(long, default_value_t = 5)]
        navigations: u64,
        /// Also run the navigations with every sm function a process actor.
        #[arg(long)]
        processes: bool,
    },
    /// The echo process of the cross-process bus hop (started by `robel bench bus`).
    #[command(hide = true)]
    BusEcho {
        #[arg(long)]
        prefix: String,
        /// Raw iceoryx2 ports instead of robel's.
        #[arg(long)]
        raw: bool,
        #[arg(long, default_value = "event")]
        wake: String,
    },
    /// Real-time mode: per-actor start jitter and overruns, with and without step workers, vs a bare 50 Hz sleeper.
    Realtime {
        /// Seconds of each half (with step workers, then without).
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        #[arg(long, default_value = "open_hall")]
        world: String,
        #[arg(long, default_value = "M1")]
        modality: String,
        /// SCHED_FIFO priority for the executor (and the baseline); needs root or CAP_SYS_NICE.
        #[arg(long)]
        priority: Option<i32>,
    },
    /// The robot outside the executive: a `robel sim serve` base, device stamp to `sick`'s
    /// `laser_scan`, beside the bare hop of a raw scan.
    Devices {
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
        #[arg(long, default_value = "open_hall")]
        world: String,
        #[arg(long, default_value = "M1")]
        modality: String,
    },
    /// The ROS 2 bridge: `/scan` → robel's laser device and robel's command → `/cmd_vel`, p50/p99,
    /// and the bridge's CPU, beside robel's own bus hop.
    Ros2 {
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        #[arg(long, default_value_t = 40.0)]
        scan_hz: f64,
    },
    /// Modality synthesis `--count` (memoized planner count) vs exhaustive count and collect-all.
    Synth {
        /// Only the catalogues whose label contains this (e.g. "outdoor", "3 layers").
        #[arg(long)]
        only: Option<String>,
        /// Counts of the outdoor catalogue per phase.
        #[arg(long, default_value_t = 20_000)]
        outdoor_repeat: u32,
        /// Skip the exhaustive baselines above this many modalities.
        #[arg(long, default_value_t = 5_000_000)]
        exhaustive_max: u64,
        /// Also a layered catalogue of about 10^11 modalities (a minute or more).
        #[arg(long)]
        large: bool,
    },
    /// Progress along the route: building and reading a goal's wavefront, beside one A* plan.
    RouteDistance {
        /// Worlds (names in config/worlds or paths), comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "open_hall,building,warehouse")]
        worlds: Vec<String>,
        #[arg(long, default_value_t = 50)]
        goals: usize,
    },
    /// Σ at a fleet's scale: `robel mdp solve` on a generic automaton as a whole process, the solvers
    /// in process, beside numpy/scipy sparse value iteration on the same file; decisions on a generic Σ.
    Mdp {
        #[arg(long, default_value_t = 100_000)]
        states: usize,
        #[arg(long, default_value_t = 5)]
        modalities: usize,
        /// Mean outcomes per (state, modality).
        #[arg(long, default_value_t = 1.5)]
        outcomes: f64,
        #[arg(long, default_value_t = 0.01)]
        goal_fraction: f64,
        #[arg(long, default_value_t = 0.03)]
        failure_fraction: f64,
        #[arg(long, default_value_t = 0.95)]
        discount: f64,
        #[arg(long, default_value_t = 1000.0)]
        failure_cost: f64,
        #[arg(long, default_value_t = 1e-9)]
        tolerance: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Runs of each `robel mdp solve` process.
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// States of the Σ the decisions are timed on.
        #[arg(long, default_value_t = 20_000)]
        decision_states: usize,
        #[arg(long, default_value_t = 300)]
        decisions: usize,
        /// Only the decisions (by `decide` and by the reference path), not the solves.
        #[arg(long)]
        only_decisions: bool,
        /// The numpy/scipy baseline script.
        #[arg(long, default_value = "tools/mdp_numpy.py")]
        script: PathBuf,
    },
    /// The HTN planner on SHOP3's example domains: first plan and all plans per problem.
    Htn {
        /// The folder of the examples.
        #[arg(long, default_value = "tests/fixtures/shop3")]
        dir: PathBuf,
        /// First-plan runs per problem (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeat: u32,
        /// Enumerate every plan only where there are at most this many.
        #[arg(long, default_value_t = 100_000)]
        all_max: u64,
    },
}

fn setup(world: &str, modality: &str, seeds: Vec<u64>, processes: bool) -> Result<virtual_speed::SpeedSetup> {
    Ok(virtual_speed::SpeedSetup {
        world: World::load(&world_path(&PathBuf::from("config"), world))?,
        catalogue: Catalogue::load_dir(&crate::shipped::locate(Path::new("sm_functions")))?,
        modalities: load_modalities(
            &crate::shipped::locate(Path::new("modalities/handwritten")),
            &[modality.to_string()],
        )?,
        modality: modality.to_string(),
        seeds,
        processes,
    })
}

fn print(json: bool, value: &impl serde::Serialize, text: String) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(value).map_err(|e| Error::invalid(e.to_string()))?);
    } else {
        println!("{text}");
    }
    Ok(())
}

pub fn run(args: BenchArgs) -> Result<i32> {
    match args.which {
        Bench::RouteDistance { worlds, goals } => {
            for w in &worlds {
                let r = route_distance::run(&World::load(&world_path(&PathBuf::from("config"), w))?, goals);
                let text = format!(
                    "{}: map grid {:.0} us once; goal wavefront p50 {:.0} us p99 {:.0} us, read p50 {:.2} us p99 {:.2} us | baseline one A* plan p50 {:.0} us p99 {:.0} us ({} goals)",
                    r.world, r.grid_build_us, r.field_build_p50_us, r.field_build_p99_us, r.read_p50_us, r.read_p99_us, r.astar_p50_us, r.astar_p99_us, r.goals
                );
                print(args.json, &r, text)?;
            }
        }
        Bench::Bus { hops } => {
            for mode in [bus_hop::WakeMode::Event, bus_hop::WakeMode::Poll] {
                let r = bus_hop::run(mode, hops)?;
                let text = format!(
                    "bus hop ({:?}, {} hops, LaserScan ping / pose echo): robel p50 {:.2} us p99 {:.2} us | raw iceoryx2 p50 {:.2} us p99 {:.2} us | ratio p50 {:.2}x p99 {:.2}x",
                    r.mode, r.hops, r.robel_p50_us, r.robel_p99_us, r.raw_p50_us, r.raw_p99_us, r.ratio_p50, r.ratio_p99
                );
                print(args.json, &r, text)?;
            }
            for mode in [bus_hop::WakeMode::Event, bus_hop::WakeMode::Poll] {
                let r = process_hop::run(mode, hops)?;
                let text = format!(
                    "bus hop between processes ({:?}, {} hops): robel p50 {:.2} us p99 {:.2} us | raw iceoryx2 p50 {:.2} us p99 {:.2} us | ratio p50 {:.2}x p99 {:.2}x",
                    r.mode, r.hops, r.robel_p50_us, r.robel_p99_us, r.raw_p50_us, r.raw_p99_us, r.ratio_p50, r.ratio_p99
                );
                print(args.json, &r, text)?;
            }
        }
        Bench::BusEcho { prefix, raw, wake } => {
            let mode = match wake.as_str() {
                "event" => bus_hop::WakeMode::Event,
                "poll" => bus_hop::WakeMode::Poll,
                other => return Err(Error::invalid(format!("--wake: expected event or poll, found \"{other}\""))),
            };
            process_hop::echo(&prefix, raw, mode)?;
        }
        Bench::Sim { world, modality, navigations, processes } => {
            let r = virtual_speed::run(setup(&world, &modality, (1..=navigations).collect(), processes)?)?;
            let mut text = format!(
                "virtual clock, {} x {} navigations in {world} ({} reached): {:.1} s simulated in {:.2} s wall = {:.0}x real time | simulator alone {:.0}x",
                r.navigations, r.modality, r.reached, r.sim_time_s, r.wall_time_s, r.speed_x, r.simulator_only_speed_x
            );
            if let Some(p) = &r.processes {
                text += &format!(
                    "\n  every sm function a process actor: {:.2} s wall = {:.0}x real time, same trajectories: {}",
                    p.wall_time_s, p.speed_x, p.same_trajectories
                );
            }
            print(args.json, &r, text)?;
        }
        Bench::Realtime { seconds, world, modality, priority } => {
            let r = realtime::run(setup(&world, &modality, vec![1], false)?, seconds, priority)?;
            let mut text = String::new();
            for p in &r.phases {
                text += &format!(
                    "real time, {modality} in {world} for {:.0} s ({} navigations), step workers {}, SCHED_FIFO priority {:?}; \
                     baseline 50 Hz sleeper start jitter p50 {:.0} us p99 {:.0} us\n",
                    p.seconds,
                    p.navigations,
                    if p.step_workers { "on" } else { "off (all on the executor thread)" },
                    r.realtime_priority,
                    p.baseline_50hz_jitter_p50_us,
                    p.baseline_50hz_jitter_p99_us
                );
                for a in &p.actors {
                    text += &format!(
                        "  {:<14} {:>6.1} Hz  ticks {:>6}  overruns {:>3}  step p50 {:>8.1} us p99 {:>8.1} us  start jitter p99 {:>7.1} us\n",
                        a.name,
                        a.frequency_hz.unwrap_or(0.0),
                        a.ticks,
                        a.overruns,
                        a.step_p50_us,
                        a.step_p99_us,
                        a.start_jitter_p99_us
                    );
                }
            }
            print(args.json, &r, text)?;
        }
        Bench::Devices { seconds, world, modality } => {
            let r = device_latency::run(setup(&world, &modality, vec![1], false)?, seconds)?;
            let text = format!(
                "robel sim serve base + {modality} in {world}, {:.0} s ({} navigations): {} raw scans, {} laser_scan matched, {} unmatched\n  \
                 base stamp -> raw scan received (bare hop):    p50 {:>8.1} us  p99 {:>8.1} us\n  \
                 base stamp -> laser_scan from sick received:   p50 {:>8.1} us  p99 {:>8.1} us",
                r.seconds, r.navigations, r.base_scans, r.matched, r.unmatched, r.hop_p50_us, r.hop_p99_us,
                r.device_to_actor_p50_us, r.device_to_actor_p99_us
            );
            print(args.json, &r, text)?;
        }
        Bench::Ros2 { seconds, scan_hz } => {
            let r = ros2_latency::run(seconds, scan_hz)?;
            let text = format!(
                "robel ros2 bridge (a process), loopback DDS, {:.0} s, /scan at {:.0} Hz, commands at 50 Hz\n  \
                 /scan published -> device/laser received:   p50 {:>8.1} us  p99 {:>8.1} us ({} of {} scans)\n  \
                 device/motors published -> /cmd_vel received: p50 {:>8.1} us  p99 {:>8.1} us ({} of {} commands)\n  \
                 bridge CPU {:.1} % of one core | baseline robel bus hop p50 {:.1} us p99 {:.1} us",
                r.seconds,
                r.scan_hz,
                r.scan_p50_us,
                r.scan_p99_us,
                r.scans_received,
                r.scans_sent,
                r.command_p50_us,
                r.command_p99_us,
                r.commands_received,
                r.commands_sent,
                r.bridge_cpu_percent,
                r.bus_hop_p50_us,
                r.bus_hop_p99_us
            );
            print(args.json, &r, text)?;
        }
        Bench::Synth { only, outdoor_repeat, exhaustive_max, large } => {
            let opts = synth::Options { filter: only, outdoor_repeat, exhaustive_max, large };
            let json = args.json;
            let r = synth::run(std::path::Path::new("."), &opts, &mut |line| {
                if !json {
                    println!("{line}")
                }
            })?;
            if json {
                print(true, &r, String::new())?;
            }
        }
        Bench::Mdp {
            states,
            modalities,
            outcomes,
            goal_fraction,
            failure_fraction,
            discount,
            failure_cost,
            tolerance,
            seed,
            runs,
            decision_states,
            decisions,
            only_decisions,
            script,
        } => {
            let spec = crate::control::synthetic_generic::GenericSpec {
                states,
                modalities,
                outcomes,
                goal_fraction,
                failure_fraction,
                ..Default::default()
            };
            let opts = mdp::MdpBenchOptions {
                spec,
                discount,
                failure_cost,
                tolerance,
                seed,
                runs,
                decision_states,
                decisions,
                script,
            };
            let json = args.json;
            let mut progress = |line: &str| {
                if !json {
                    println!("{line}")
                }
            };
            if only_decisions {
                let r = mdp::decisions(&opts, &mut progress);
                if json {
                    print(true, &r, String::new())?;
                }
                return Ok(0);
            }
            let r = mdp::run(&opts, &mut progress)?;
            if json {
                print(true, &r, String::new())?;
            } else {
                match r.ratio_numpy_solve_to_process {
                    Some(x) => println!("numpy's solve alone / whole `robel mdp solve` process: {x:.1}x"),
                    None => println!("numpy's solve alone / whole `robel mdp solve` process: no baseline"),
                }
            }
        }
        Bench::Htn { dir, repeat, all_max } => {
            let json = args.json;
            let r = htn::run(&dir, repeat, all_max, &mut |line| {
                if !json {
                    println!("{line}")
                }
            })?;
            if json {
                print(true, &r, String::new())?;
            }
        }
    }
    Ok(0)
}
