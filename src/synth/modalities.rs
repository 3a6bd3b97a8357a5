//! [`Synthesis`]: every modality of a task, held by id (see [`index`]):
//! per modality a row of producer ids, its distinct functions with their
//! effective rates, and its CPU share. Ranking, selection and the JSON
//! output read these columns; a [`SynthModality`] with names is built only
//! when asked for one.
//!
//! [`index`]: super::index

use std::collections::BTreeMap;

use super::index::{CatalogueIndex, NO_PRODUCER};
use super::rank::{self, Rank, RankInput};
use super::{Rejected, SynthModality};
use crate::htn::{Plan, SearchStats};

/// Every modality of a task.
#[derive(Debug, Clone)]
pub struct Synthesis {
    pub task: String,
    pub rejected: Vec<Rejected>,
    pub stats: SearchStats,
    index: CatalogueIndex,
    /// digits of the plan numbers in the names
    width: usize,
    /// per modality, its plan's number (from 1, rejected plans included)
    numbers: Vec<u32>,
    /// per modality, `index.data.len()` producer ids
    rows: Vec<u32>,
    /// per modality `i`, its functions are `functions[starts[i]..starts[i + 1]]`
    starts: Vec<u32>,
    functions: Vec<u32>,
    /// the effective rate of each entry of `functions`
    rates: Vec<f64>,
    cpu: Vec<f64>,
    /// per modality, its plan, when plans are kept
    plans: Vec<Plan>,
}

/// One modality of a [`Synthesis`] under construction.
pub struct Found<'a> {
    pub number: u32,
    pub row: &'a [u32],
    pub functions: &'a [u32],
    pub rates: &'a [f64],
    pub plan: Option<Plan>,
}

impl Synthesis {
    pub fn new(task: String, index: CatalogueIndex) -> Synthesis {
        Synthesis {
            task,
            rejected: Vec::new(),
            stats: SearchStats::default(),
            index,
            width: 1,
            numbers: Vec::new(),
            rows: Vec::new(),
            starts: vec![0],
            functions: Vec::new(),
            rates: Vec::new(),
            cpu: Vec::new(),
            plans: Vec::new(),
        }
    }

    /// Adds a modality.
    pub fn push(&mut self, m: Found) {
        self.numbers.push(m.number);
        self.rows.extend_from_slice(m.row);
        self.functions.extend_from_slice(m.functions);
        self.rates.extend_from_slice(m.rates);
        self.starts.push(self.functions.len() as u32);
        self.cpu.push(self.index.cpu_of(m.functions));
        self.plans.extend(m.plan);
    }

    /// Names are numbered over `plans` plans (kept and rejected).
    pub fn set_plan_count(&mut self, plans: usize) {
        self.width = plans.to_string().len();
    }

    pub fn len(&self) -> usize {
        self.numbers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.numbers.is_empty()
    }

    pub fn index(&self) -> &CatalogueIndex {
        &self.index
    }

    /// `<task>_s<n>`, n the number of its plan among all plans.
    pub fn name(&self, i: usize) -> String {
        self.name_of(self.numbers[i])
    }

    pub fn name_of(&self, number: u32) -> String {
        format!("{}_s{:0width$}", self.task, number, width = self.width)
    }

    /// Producer id of every datum (`NO_PRODUCER` where none).
    pub fn row(&self, i: usize) -> &[u32] {
        let w = self.index.data.len();
        &self.rows[i * w..(i + 1) * w]
    }

    /// The distinct function ids, ascending (= in name order).
    pub fn functions(&self, i: usize) -> &[u32] {
        &self.functions[self.starts[i] as usize..self.starts[i + 1] as usize]
    }

    /// The effective rate of each of [`Synthesis::functions`].
    pub fn rates(&self, i: usize) -> &[f64] {
        &self.rates[self.starts[i] as usize..self.starts[i + 1] as usize]
    }

    /// Cores.
    pub fn cpu(&self, i: usize) -> f64 {
        self.cpu[i]
    }

    /// Modality `i` with names.
    pub fn modality(&self, i: usize) -> SynthModality {
        materialize(
            &self.index,
            self.name(i),
            self.row(i),
            self.functions(i),
            self.rates(i),
            self.plans.get(i).cloned(),
        )
    }

    /// Every modality with names, in the planner's order.
    pub fn iter(&self) -> impl Iterator<Item = SynthModality> + '_ {
        (0..self.len()).map(|i| self.modality(i))
    }

    /// The rate of the producer of datum `d` in modality `i`.
    fn datum_rate(&self, i: usize, d: u32) -> Option<f64> {
        let p = self.row(i)[d as usize];
        self.functions(i).binary_search(&p).ok().map(|k| self.rates(i)[k])
    }

    /// Ranks the modalities (see [`rank`]).
    pub fn rank(&self, targets: &[String]) -> Vec<Rank> {
        let targets: Vec<u32> = targets.iter().filter_map(|d| self.index.datum_id(d)).collect();
        let mut devices = Vec::new();
        let costs = (0..self.len())
            .map(|i| {
                self.index.devices_of(self.functions(i), &mut devices);
                rank::cost_of(self.cpu[i], self.functions(i).len(), devices.len())
            })
            .collect();
        let rates = (0..self.len())
            .map(|i| targets.iter().filter_map(|&d| self.datum_rate(i, d)).fold(f64::INFINITY, f64::min))
            .collect();
        rank::rank_input(&RankInput {
            costs,
            rates,
            sets: (0..self.len()).map(|i| self.functions(i)).collect(),
            function_count: self.index.function_names.len(),
            // names are numbered in order, with the same number of digits
            name_order: self.numbers.clone(),
        })
    }

    /// Writes the `robel synth --json` document (see [`super::json`]).
    pub fn write_json(
        &self,
        ranking: Option<&[Rank]>,
        extra: BTreeMap<&str, serde_json::Value>,
        w: &mut dyn std::io::Write,
    ) -> std::io::Result<()> {
        super::json::write_json(self, ranking, extra, w)
    }

    /// The names of modality `i`'s functions, in name order.
    pub fn function_names(&self, i: usize) -> impl Iterator<Item = &str> {
        self.functions(i).iter().map(|&f| self.index.function_names[f as usize].as_str())
    }

    /// `k` modalities covering the most functions (see [`rank::select_sets`]).
    pub fn select(&self, ranking: &[Rank], k: usize) -> Vec<usize> {
        let sets: Vec<&[u32]> = (0..self.len()).map(|i| self.functions(i)).collect();
        rank::select_sets(&sets, self.index.function_names.len(), ranking, k)
    }
}

/// A modality given by ids, with names.
pub fn materialize(
    index: &CatalogueIndex,
    name: String,
    row: &[u32],
    functions: &[u32],
    rates: &[f64],
    plan: Option<Plan>,
) -> SynthModality {
    let fname = |f: u32| index.function_names[f as usize].clone();
    let producers: BTreeMap<String, String> = row
        .iter()
        .enumerate()
        .filter(|(_, &f)| f != NO_PRODUCER)
        .map(|(d, &f)| (index.data[d].clone(), fname(f)))
        .collect();
    let mut devices = Vec::new();
    index.devices_of(functions, &mut devices);
    SynthModality {
        name,
        producers,
        functions: functions.iter().map(|&f| fname(f)).collect(),
        cpu: index.cpu_of(functions),
        devices: devices.iter().map(|&d| index.devices[d as usize].clone()).collect(),
        rates: functions.iter().zip(rates).map(|(&f, &r)| (fname(f), r)).collect(),
        plan,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::Catalogue;
    use crate::synth::{builtin_domain, layered, Synthesizer, Task};
    use serde_json::{json, Value};
    use std::path::Path;

    fn outdoor() -> (Catalogue, Task) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let cat = Catalogue::load_dir(&root.join("sm_functions/outdoor")).unwrap();
        let task = Task::load(&root.join("modalities/tasks/navigate_outdoor.toml")).unwrap();
        (cat, task)
    }

    /// A layered catalogue whose producers differ in CPU, under a budget.
    fn budgeted() -> (Catalogue, Task) {
        let (mut cat, mut task) = layered::layered(layered::Layered { layers: 2, width: 4, producers: 3, needs: 2 });
        for (i, f) in cat.functions.values_mut().enumerate() {
            f.resources.cpu = 0.01 * (1 + i % 5) as f64;
            f.resources.devices = if i % 7 == 0 { vec!["bus".into()] } else { Vec::new() };
        }
        task.cpu_budget = Some(0.2);
        (cat, task)
    }

    /// The document as one value, from the named modalities.
    fn document(s: &Synthesis, ranking: &[Rank]) -> Value {
        let mut ms: Vec<Value> = s.iter().map(|m| m.to_json()).collect();
        for r in ranking {
            ms[r.index]["rank"] = json!(r.position);
            ms[r.index]["dominated_by"] = r.dominated_by.map_or(Value::Null, |d| json!(s.name(d)));
        }
        json!({"task": s.task, "count": s.len(), "modalities": ms, "selected": ["x"]})
    }

    #[test]
    fn the_streamed_json_is_the_pretty_printed_document() {
        let domain = builtin_domain().unwrap();
        for (cat, task) in [outdoor(), budgeted()] {
            let s = Synthesizer::new(&domain, &cat, &task).unwrap().synthesize(false).unwrap();
            assert!(s.len() > 1);
            let ranking = s.rank(&task.targets);
            let mut text = Vec::new();
            s.write_json(Some(&ranking), [("selected", json!(["x"]))].into(), &mut text).unwrap();
            let want = serde_json::to_string_pretty(&document(&s, &ranking)).unwrap() + "\n";
            assert_eq!(String::from_utf8(text).unwrap(), want);
        }
    }

    #[test]
    fn ranking_by_ids_agrees_with_ranking_the_named_modalities() {
        let domain = builtin_domain().unwrap();
        for (cat, task) in [outdoor(), budgeted()] {
            let s = Synthesizer::new(&domain, &cat, &task).unwrap().synthesize(false).unwrap();
            let named: Vec<SynthModality> = s.iter().collect();
            let by_ids = s.rank(&task.targets);
            assert_eq!(by_ids, rank::rank(&named, &task.targets));
            assert_eq!(s.select(&by_ids, 3), rank::select(&named, &by_ids, 3));
            for (i, m) in named.iter().enumerate() {
                assert!(m.cpu <= task.cpu_budget.unwrap_or(f64::INFINITY) + 1e-9);
                assert_eq!(m.functions.len(), s.functions(i).len());
            }
        }
    }
}
