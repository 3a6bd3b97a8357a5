//! The catalogue by number: its functions, data and devices each get an
//! id, in name order (so a sorted list of ids is a sorted list of names),
//! with what synthesis reads of each function (CPU share, devices, inputs,
//! rate rule). A synthesized modality is then a row of function ids, one per
//! datum, instead of maps of strings: tens of thousands of modalities fit
//! in a few megabytes and are ranked and written without a string lookup.

use std::collections::{BTreeSet, HashMap};

use super::Task;
use crate::actor::{Catalogue, InputSync, Mode};

/// "No producer" in a modality's row.
pub const NO_PRODUCER: u32 = u32::MAX;

/// One function, as synthesis sees it.
#[derive(Debug, Clone)]
pub struct IndexedFunction {
    pub cpu: f64,
    /// device ids, ascending
    pub devices: Vec<u32>,
    /// datum ids of its inputs, in manifest order
    pub needs: Vec<u32>,
    /// its own rate bound (Hz; infinite when it has none)
    pub own_rate: f64,
    pub mode: Mode,
    pub sync: InputSync,
}

/// Functions, data and devices of one catalogue (and task) by id.
#[derive(Debug, Clone, Default)]
pub struct CatalogueIndex {
    pub function_names: Vec<String>,
    pub functions: Vec<IndexedFunction>,
    pub data: Vec<String>,
    pub devices: Vec<String>,
    function_ids: HashMap<String, u32>,
    datum_ids: HashMap<String, u32>,
}

fn ids_of(names: &[String]) -> HashMap<String, u32> {
    names.iter().enumerate().map(|(i, n)| (n.clone(), i as u32)).collect()
}

impl CatalogueIndex {
    /// The index of `catalogue`; `task`'s available and target data are
    /// data too, even when no function mentions them.
    pub fn new(catalogue: &Catalogue, task: Option<&Task>) -> CatalogueIndex {
        let mut data: BTreeSet<&str> = BTreeSet::new();
        let mut devices: BTreeSet<&str> = BTreeSet::new();
        for m in catalogue.functions.values() {
            data.extend(m.needs.iter().chain(&m.produces).map(String::as_str));
            devices.extend(m.resources.devices.iter().map(String::as_str));
        }
        if let Some(t) = task {
            data.extend(t.available.iter().chain(&t.targets).map(String::as_str));
        }
        let data: Vec<String> = data.into_iter().map(str::to_string).collect();
        let devices: Vec<String> = devices.into_iter().map(str::to_string).collect();
        let (datum_ids, device_ids) = (ids_of(&data), ids_of(&devices));
        let functions = catalogue
            .functions
            .values()
            .map(|m| {
                let mut devs: Vec<u32> = m.resources.devices.iter().map(|d| device_ids[d]).collect();
                devs.sort_unstable();
                devs.dedup();
                IndexedFunction {
                    cpu: m.resources.cpu,
                    devices: devs,
                    needs: m.needs.iter().map(|d| datum_ids[d]).collect(),
                    own_rate: m.frequency_hz.unwrap_or(f64::INFINITY),
                    mode: m.mode,
                    sync: m.sync,
                }
            })
            .collect();
        let function_names: Vec<String> = catalogue.functions.keys().cloned().collect();
        CatalogueIndex { function_ids: ids_of(&function_names), function_names, functions, data, devices, datum_ids }
    }

    pub fn function_id(&self, name: &str) -> Option<u32> {
        self.function_ids.get(name).copied()
    }

    pub fn datum_id(&self, name: &str) -> Option<u32> {
        self.datum_ids.get(name).copied()
    }

    /// The distinct functions of a row, ascending (= in name order).
    pub fn functions_of(&self, row: &[u32], out: &mut Vec<u32>) {
        out.clear();
        out.extend(row.iter().copied().filter(|&f| f != NO_PRODUCER));
        out.sort_unstable();
        out.dedup();
    }

    /// The CPU share of `functions`, summed in their order.
    pub fn cpu_of(&self, functions: &[u32]) -> f64 {
        functions.iter().map(|&f| self.functions[f as usize].cpu).sum()
    }

    /// The distinct devices `functions` claim, ascending.
    pub fn devices_of(&self, functions: &[u32], out: &mut Vec<u32>) {
        out.clear();
        out.extend(functions.iter().flat_map(|&f| self.functions[f as usize].devices.iter().copied()));
        out.sort_unstable();
        out.dedup();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn ids_follow_name_order_and_cover_the_task_data() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let cat = Catalogue::load_dir(&root.join("sm_functions")).unwrap();
        let task = Task::load(&root.join("modalities/tasks/navigate.toml")).unwrap();
        let ix = CatalogueIndex::new(&cat, Some(&task));
        assert!(ix.function_names.windows(2).all(|w| w[0] < w[1]));
        assert!(ix.data.windows(2).all(|w| w[0] < w[1]));
        assert!(ix.datum_id("goal").is_some(), "an available datum is a datum");
        let sick = ix.function_id("sick").unwrap();
        assert_eq!(ix.function_names[sick as usize], "sick");
        assert_eq!(ix.functions[sick as usize].cpu, cat.get("sick").unwrap().resources.cpu);
        let mut fs = Vec::new();
        ix.functions_of(&[sick, NO_PRODUCER, sick], &mut fs);
        assert_eq!(fs, vec![sick]);
    }
}
