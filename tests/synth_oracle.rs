//! The synthesis (the HTN planner running modalities/synthesis.shop) against
//! an independent brute-force enumerator on random catalogues: the same
//! modalities, each exactly once.
//!
//! The oracle does not search: it enumerates every full assignment of a
//! producer to every producible datum, keeps the part reachable from the
//! targets, checks devices and CPU, and collects the distinct results.

use std::collections::{BTreeMap, BTreeSet};

use robel::actor::{Catalogue, InputSync, Manifest, Mode, Resources};
use robel::rng::Rng;
use robel::synth::{builtin_domain, layered, problem::micro_cores, Synthesizer, Task};

type Assignment = BTreeMap<String, String>;

fn oracle(cat: &Catalogue, task: &Task) -> BTreeSet<Assignment> {
    let mut data: BTreeSet<&str> = BTreeSet::new();
    for m in cat.functions.values() {
        data.extend(m.produces.iter().map(String::as_str));
    }
    let data: Vec<&str> = data.into_iter().filter(|d| !task.available.iter().any(|a| a == d)).collect();
    let choices: Vec<Vec<&str>> = data
        .iter()
        .map(|d| {
            cat.functions.values().filter(|m| m.produces.iter().any(|p| p == d)).map(|m| m.name.as_str()).collect()
        })
        .collect();
    let budget = task.cpu_budget.map_or(f64::INFINITY, micro_cores);
    let mut out = BTreeSet::new();
    let mut idx = vec![0usize; data.len()];
    loop {
        let full: BTreeMap<&str, &str> =
            data.iter().zip(&idx).map(|(d, &i)| (*d, choices[data.iter().position(|x| x == d).unwrap()][i])).collect();
        // the part reachable from the targets
        let mut reach: Assignment = BTreeMap::new();
        let mut stack: Vec<&str> = task.targets.iter().map(String::as_str).collect();
        let mut complete = true;
        while let Some(d) = stack.pop() {
            if task.available.iter().any(|a| a == d) || reach.contains_key(d) {
                continue;
            }
            let Some(f) = full.get(d) else {
                complete = false;
                break;
            };
            reach.insert(d.to_string(), f.to_string());
            stack.extend(cat.functions[*f].needs.iter().map(String::as_str));
        }
        if complete {
            let fs: BTreeSet<&String> = reach.values().collect();
            let cpu: f64 = fs.iter().map(|f| micro_cores(cat.functions[*f].resources.cpu)).sum();
            let mut devices = BTreeSet::new();
            let distinct = fs.iter().all(|f| {
                let own: BTreeSet<&String> = cat.functions[*f].resources.devices.iter().collect();
                own.into_iter().all(|d| devices.insert(d))
            });
            if distinct && cpu <= budget {
                out.insert(reach);
            }
        }
        // next full assignment
        let mut k = 0;
        loop {
            if k == idx.len() {
                return out;
            }
            idx[k] += 1;
            if idx[k] < choices[k].len() {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
    }
}

fn manifest(name: String, needs: Vec<String>, produces: Vec<String>, devices: Vec<String>, cpu: f64) -> Manifest {
    Manifest {
        name,
        description: String::new(),
        needs,
        produces,
        mode: Mode::Cyclic,
        frequency_hz: Some(10.0),
        sync: InputSync::Asynchronous,
        resources: Resources { devices, cpu, memory_mb: None },
        inputs: Default::default(),
        exec: None,
        process: None,
        dir: Default::default(),
    }
}

/// A random catalogue: shared data, functions producing one or two data and
/// needing up to three (cycles allowed), shared devices, a CPU budget.
fn random_catalogue(rng: &mut Rng) -> (Catalogue, Task) {
    let n_data = 3 + rng.below(5);
    let data: Vec<String> = (0..n_data).map(|i| format!("d{i}")).collect();
    let available: Vec<String> = if rng.below(2) == 0 { vec!["given".into()] } else { Vec::new() };
    let mut functions = BTreeMap::new();
    let n_fun = 3 + rng.below(7);
    for i in 0..n_fun {
        let mut produces = vec![data[rng.below(n_data)].clone()];
        if rng.below(3) == 0 {
            let extra = data[rng.below(n_data)].clone();
            if !produces.contains(&extra) {
                produces.push(extra);
            }
        }
        let mut needs = Vec::new();
        for _ in 0..rng.below(4) {
            let d = if !available.is_empty() && rng.below(4) == 0 {
                available[0].clone()
            } else {
                data[rng.below(n_data)].clone()
            };
            if !produces.contains(&d) && !needs.contains(&d) {
                needs.push(d);
            }
        }
        let devices: Vec<String> = (0..3).filter(|_| rng.below(4) == 0).map(|k| format!("dev{k}")).collect();
        let cpu = (1 + rng.below(9)) as f64 / 10.0;
        let m = manifest(format!("f{i}"), needs, produces, devices, cpu);
        functions.insert(m.name.clone(), m);
    }
    // every datum needed is produced: a sensor for each datum nobody produces
    let needed: BTreeSet<String> = functions.values().flat_map(|m: &Manifest| m.needs.clone()).collect();
    for d in needed.iter().chain(data.iter().take(1)) {
        if !available.contains(d) && !functions.values().any(|m| m.produces.contains(d)) {
            let m = manifest(format!("sensor_{d}"), Vec::new(), vec![d.clone()], Vec::new(), 0.05);
            functions.insert(m.name.clone(), m);
        }
    }
    let mut targets = vec![data[0].clone()];
    if rng.below(3) == 0 && n_data > 1 && functions.values().any(|m| m.produces.contains(&data[1])) {
        targets.push(data[1].clone());
    }
    let cpu_budget = if rng.below(4) == 0 { None } else { Some(0.5 + rng.below(25) as f64 / 10.0) };
    let task = Task { name: "random".into(), available, targets, cpu_budget, min_rate_hz: None };
    (Catalogue { functions }, task)
}

fn planner_modalities(cat: &Catalogue, task: &Task) -> Vec<Assignment> {
    let domain = builtin_domain().unwrap();
    let s = Synthesizer::new(&domain, cat, task).unwrap().synthesize(false).unwrap();
    s.iter().map(|m| m.producers).collect()
}

#[test]
fn the_planner_finds_exactly_the_oracle_modalities_each_once_on_random_catalogues() {
    let mut rng = Rng::new(2026, 7);
    let (mut nonempty, mut total) = (0, 0);
    for case in 0..150 {
        let (cat, task) = random_catalogue(&mut rng);
        let got = planner_modalities(&cat, &task);
        let unique: BTreeSet<Assignment> = got.iter().cloned().collect();
        assert_eq!(unique.len(), got.len(), "case {case}: a modality was produced twice");
        let want = oracle(&cat, &task);
        assert_eq!(unique, want, "case {case}: {cat:#?} {task:#?}");
        // --count streams the same plans
        let domain = builtin_domain().unwrap();
        let count = Synthesizer::new(&domain, &cat, &task).unwrap().count().unwrap();
        assert_eq!(count.plans as usize, want.len(), "case {case}");
        nonempty += usize::from(!want.is_empty());
        total += want.len();
    }
    // the random catalogues exercise the search: most have modalities, several each
    assert!(nonempty > 100, "{nonempty}");
    assert!(total > 300, "{total}");
}

#[test]
fn a_layered_catalogue_matches_the_oracle() {
    let (cat, task) = layered::layered(layered::Layered { layers: 2, width: 3, producers: 2, needs: 2 });
    let got = planner_modalities(&cat, &task);
    let want = oracle(&cat, &task);
    assert_eq!(got.len(), want.len());
    assert_eq!(got.into_iter().collect::<BTreeSet<_>>(), want);
}
