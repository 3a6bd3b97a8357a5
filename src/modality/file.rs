//! The modality file format (`modalities/**/<name>.toml`).
//!
//! ```toml
//! name = "M1"
//! task = "navigate"
//! description = "Path planner + elastic band + segment localization."
//! [producers]            # datum -> the function that produces it
//! motion = "effector"
//! speed_ref = "elastic_band"
//! [parameters.elastic_band]   # passed to that function when created
//! max_v_mps = 0.9
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{parse_toml, read_file, Error, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Modality {
    pub name: String,
    #[serde(default = "default_task")]
    pub task: String,
    #[serde(default)]
    pub description: String,
    /// For each datum the modality uses, the function that produces it.
    pub producers: BTreeMap<String, String>,
    /// Per-function parameters, passed to the function when it is created.
    #[serde(default)]
    pub parameters: BTreeMap<String, toml::Table>,
}

fn default_task() -> String {
    "navigate".to_string()
}

impl Modality {
    /// Reads a modality file; the error names the file, line and key.
    pub fn load(path: &Path) -> Result<Modality> {
        let text = read_file(path)?;
        let m: Modality = parse_toml(path, &text)?;
        if m.name.is_empty() {
            return Err(Error::file(path, "key 'name': expected a non-empty name"));
        }
        if m.producers.is_empty() {
            return Err(Error::file(path, "key 'producers': expected at least one datum = \"function\" entry"));
        }
        if let Some(f) = m.parameters.keys().find(|f| !m.producers.values().any(|p| p == *f)) {
            return Err(Error::file(
                path,
                format!("key 'parameters.{f}': function \"{f}\" is not a producer of this modality"),
            ));
        }
        Ok(m)
    }

    /// Writes the modality in the documented format.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self).map_err(|e| Error::file(path, format!("cannot serialize: {e}")))?;
        std::fs::write(path, text).map_err(|e| Error::file(path, format!("cannot write: {e}")))
    }

    /// The functions the modality runs, in name order.
    pub fn functions(&self) -> BTreeSet<&str> {
        self.producers.values().map(String::as_str).collect()
    }

    /// The parameters for one function (empty if none).
    pub fn parameters_of(&self, function: &str) -> toml::Table {
        self.parameters.get(function).cloned().unwrap_or_default()
    }
}

/// The modalities available to the supervisor, in a fixed order (the order
/// of the automaton's modality list).
#[derive(Debug, Clone, Default)]
pub struct ModalitySet {
    pub modalities: Vec<Modality>,
}

impl ModalitySet {
    /// Loads the named modality files (`<dir>/<name>.toml`).
    pub fn load(dir: &Path, names: &[String]) -> Result<ModalitySet> {
        let mut modalities = Vec::new();
        for n in names {
            modalities.push(Modality::load(&dir.join(format!("{n}.toml")))?);
        }
        Ok(ModalitySet { modalities })
    }

    pub fn get(&self, name: &str) -> Option<&Modality> {
        self.modalities.iter().find(|m| m.name == name)
    }

    pub fn names(&self) -> Vec<String> {
        self.modalities.iter().map(|m| m.name.clone()).collect()
    }
}
