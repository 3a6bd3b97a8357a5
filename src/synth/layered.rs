//! Generated layered catalogues, for benchmarks and scale tests: the
//! effector needs every datum of layer 0; each datum of layer `i` has
//! `producers` functions, each needing `needs` data of layer `i + 1`
//! (different producers of a datum need different data); the functions of
//! the last layer are sensors. The number of modalities grows as the
//! product of the producer choices over every datum reached.

use std::collections::BTreeMap;

use super::Task;
use crate::actor::{Catalogue, InputSync, Manifest, Mode, Resources};

/// The shape of a layered catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layered {
    pub layers: usize,
    pub width: usize,
    pub producers: usize,
    pub needs: usize,
}

fn datum(layer: usize, j: usize) -> String {
    format!("d{layer}_{j}")
}

fn manifest(name: String, needs: Vec<String>, produces: Vec<String>) -> Manifest {
    Manifest {
        name,
        description: "generated".into(),
        needs,
        produces,
        mode: Mode::Cyclic,
        frequency_hz: Some(10.0),
        sync: InputSync::Asynchronous,
        resources: Resources { devices: Vec::new(), cpu: 0.01, memory_mb: None },
        inputs: Default::default(),
        exec: None,
        process: None,
        dir: Default::default(),
    }
}

/// The catalogue and its task (target `motion`, no budget).
pub fn layered(p: Layered) -> (Catalogue, Task) {
    let mut functions = BTreeMap::new();
    let effector = manifest("effector".into(), (0..p.width).map(|j| datum(0, j)).collect(), vec!["motion".into()]);
    functions.insert(effector.name.clone(), effector);
    for layer in 0..p.layers {
        for j in 0..p.width {
            for k in 0..p.producers {
                let needs = if layer + 1 < p.layers {
                    let mut v: Vec<String> = (0..p.needs).map(|m| datum(layer + 1, (j + k + m) % p.width)).collect();
                    v.dedup();
                    v
                } else {
                    Vec::new()
                };
                let f = manifest(format!("f{layer}_{j}_{k}"), needs, vec![datum(layer, j)]);
                functions.insert(f.name.clone(), f);
            }
        }
    }
    let task = Task {
        name: "layered".into(),
        available: Vec::new(),
        targets: vec!["motion".into()],
        cpu_budget: None,
        min_rate_hz: None,
    };
    (Catalogue { functions }, task)
}
