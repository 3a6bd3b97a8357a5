//! The document of `robel synth --json`, written straight from a
//! [`Synthesis`]'s columns by serde, one modality at a time: the text is
//! that of `serde_json::to_string_pretty` of the whole document (keys in
//! sorted order at every level), which is never built in memory.
//!
//! ```text
//! {"count": n, "modalities": [{"cpu", "devices", "dominated_by"?,
//!   "functions", "name", "producers", "rank"?, "rates_hz"}, ...],
//!  "task": ..., <extra fields>}
//! ```

use std::collections::BTreeMap;

use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use serde::Serialize;
use serde_json::Value;

use super::index::NO_PRODUCER;
use super::modalities::Synthesis;
use super::rank::Rank;

/// A rate in the JSON: Hz, or `"on_demand"`.
pub struct RateJson(pub f64);

impl Serialize for RateJson {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            s.serialize_f64(self.0)
        } else {
            s.serialize_str("on_demand")
        }
    }
}

/// A CPU share rounded to micro-cores, as the JSON gives it.
pub fn cpu_json(cpu: f64) -> f64 {
    (cpu * 1e6).round() / 1e6
}

/// A list of names given by ids.
struct Names<'a> {
    names: &'a [String],
    ids: &'a [u32],
}

impl Serialize for Names<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.ids.iter().map(|&i| &self.names[i as usize]))
    }
}

/// One modality of the document.
struct ModalityJson<'a> {
    synthesis: &'a Synthesis,
    i: usize,
    /// its rank and the name of a modality dominating it, if any
    rank: Option<(&'a Rank, Option<String>)>,
}

impl Serialize for ModalityJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (syn, i) = (self.synthesis, self.i);
        let index = syn.index();
        let functions = syn.functions(i);
        let mut devices = Vec::new();
        index.devices_of(functions, &mut devices);
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("cpu", &cpu_json(syn.cpu(i)))?;
        m.serialize_entry("devices", &Names { names: &index.devices, ids: &devices })?;
        if let Some((_, d)) = &self.rank {
            m.serialize_entry("dominated_by", d)?;
        }
        m.serialize_entry("functions", &Names { names: &index.function_names, ids: functions })?;
        m.serialize_entry("name", &syn.name(i))?;
        m.serialize_entry("producers", &Producers { synthesis: syn, i })?;
        if let Some((r, _)) = &self.rank {
            m.serialize_entry("rank", &r.position)?;
        }
        m.serialize_entry("rates_hz", &Rates { synthesis: syn, i })?;
        m.end()
    }
}

struct Producers<'a> {
    synthesis: &'a Synthesis,
    i: usize,
}

impl Serialize for Producers<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let index = self.synthesis.index();
        let row = self.synthesis.row(self.i);
        s.collect_map(
            row.iter()
                .enumerate()
                .filter(|(_, &f)| f != NO_PRODUCER)
                .map(|(d, &f)| (&index.data[d], &index.function_names[f as usize])),
        )
    }
}

struct Rates<'a> {
    synthesis: &'a Synthesis,
    i: usize,
}

impl Serialize for Rates<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let names = &self.synthesis.index().function_names;
        let fs = self.synthesis.functions(self.i);
        s.collect_map(fs.iter().zip(self.synthesis.rates(self.i)).map(|(&f, &r)| (&names[f as usize], RateJson(r))))
    }
}

struct ModalitiesJson<'a> {
    synthesis: &'a Synthesis,
    ranking: Option<&'a [Rank]>,
}

impl Serialize for ModalitiesJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let syn = self.synthesis;
        let mut rank_of: Vec<Option<&Rank>> = vec![None; syn.len()];
        for r in self.ranking.unwrap_or(&[]) {
            rank_of[r.index] = Some(r);
        }
        let mut seq = s.serialize_seq(Some(syn.len()))?;
        for (i, r) in rank_of.iter().enumerate() {
            let rank = r.map(|r| (r, r.dominated_by.map(|d| syn.name(d))));
            seq.serialize_element(&ModalityJson { synthesis: syn, i, rank })?;
        }
        seq.end()
    }
}

/// One field of the document.
enum Field<'a> {
    Value(Value),
    Modalities(ModalitiesJson<'a>),
}

impl Serialize for Field<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Field::Value(v) => v.serialize(s),
            Field::Modalities(m) => m.serialize(s),
        }
    }
}

/// Writes the document of `synthesis` (with `ranking` marked on each
/// modality, and the `extra` fields) to `w`, ending with a newline.
pub fn write_json(
    synthesis: &Synthesis,
    ranking: Option<&[Rank]>,
    extra: BTreeMap<&str, Value>,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    let mut fields: BTreeMap<&str, Field> = extra.into_iter().map(|(k, v)| (k, Field::Value(v))).collect();
    fields.insert("count", Field::Value(synthesis.len().into()));
    fields.insert("task", Field::Value(synthesis.task.clone().into()));
    fields.insert("modalities", Field::Modalities(ModalitiesJson { synthesis, ranking }));
    let mut ser = serde_json::Serializer::pretty(&mut *w);
    let mut map = ser.serialize_map(Some(fields.len())).map_err(std::io::Error::other)?;
    for (k, v) in &fields {
        map.serialize_entry(k, v).map_err(std::io::Error::other)?;
    }
    SerializeMap::end(map).map_err(std::io::Error::other)?;
    writeln!(w)
}
