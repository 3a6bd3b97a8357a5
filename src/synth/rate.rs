//! Effective rates of the functions of a modality (the paper's "time"
//! attribute, left there as future work).
//!
//! - A cyclic asynchronous function runs at its `frequency_hz`.
//! - A cyclic synchronous function runs when its inputs are new: at most at
//!   its `frequency_hz` and at most as fast as the slowest producer of its
//!   inputs (data the task makes available do not limit it).
//! - An on-request function runs when its consumers request it: as fast as
//!   its fastest requester, capped by its `frequency_hz` if it has one. With
//!   no requester in the modality (it produces a target) it runs at its cap,
//!   or on demand (unbounded).
//!
//! The rules are mutually recursive (a synchronous function fed by an
//! on-request one that it requests), so the rates are the greatest fixpoint:
//! start from every function's own bound and lower rates until nothing
//! changes. Rates only decrease and take values among the functions'
//! frequencies, so this terminates.

use std::collections::BTreeMap;

use super::index::{CatalogueIndex, NO_PRODUCER};
use crate::actor::{Catalogue, InputSync, Mode};

/// Effective rate of each function (Hz; `f64::INFINITY` for on demand).
/// A function the catalogue does not have runs on demand and limits nothing.
pub fn effective_rates(catalogue: &Catalogue, producers: &BTreeMap<String, String>) -> BTreeMap<String, f64> {
    let index = CatalogueIndex::new(catalogue, None);
    let mut row = vec![NO_PRODUCER; index.data.len()];
    for (d, f) in producers {
        if let (Some(d), Some(f)) = (index.datum_id(d), index.function_id(f)) {
            row[d as usize] = f;
        }
    }
    let mut functions = Vec::new();
    index.functions_of(&row, &mut functions);
    let mut rates = Vec::new();
    effective_rates_of(&index, &row, &functions, &mut rates);
    let mut out: BTreeMap<String, f64> = producers.values().map(|f| (f.clone(), f64::INFINITY)).collect();
    for (&f, r) in functions.iter().zip(rates) {
        out.insert(index.function_names[f as usize].clone(), r);
    }
    out
}

/// The effective rates of a modality given by ids: `row` gives each datum's
/// producer, `functions` the modality's distinct functions (ascending);
/// `rates[k]` becomes the rate of `functions[k]`.
pub fn effective_rates_of(index: &CatalogueIndex, row: &[u32], functions: &[u32], rates: &mut Vec<f64>) {
    let at = |f: u32| functions.binary_search(&f).ok();
    rates.clear();
    rates.extend(functions.iter().map(|&f| index.functions[f as usize].own_rate));
    for _ in 0..=functions.len() * (functions.len() + 1) {
        let mut changed = false;
        for (k, &f) in functions.iter().enumerate() {
            let m = &index.functions[f as usize];
            let new = match (m.mode, m.sync) {
                (Mode::Cyclic, InputSync::Asynchronous) => m.own_rate,
                (Mode::Cyclic, InputSync::Synchronous) => {
                    m.needs.iter().filter_map(|&d| at(row[d as usize])).map(|p| rates[p]).fold(m.own_rate, f64::min)
                }
                (Mode::OnRequest, _) => {
                    let requesters = functions
                        .iter()
                        .enumerate()
                        .filter(|(_, &c)| index.functions[c as usize].needs.iter().any(|&d| row[d as usize] == f));
                    let mut any = false;
                    let mut fastest = f64::NEG_INFINITY;
                    for (j, _) in requesters {
                        any = true;
                        fastest = fastest.max(rates[j]);
                    }
                    if any {
                        m.own_rate.min(fastest)
                    } else {
                        m.own_rate
                    }
                }
            };
            if new < rates[k] {
                rates[k] = new;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Whether a modality given by ids (see [`effective_rates_of`]) meets
/// every `required` (datum id, Hz) rate.
pub fn meets_rates(functions: &[u32], rates: &[f64], row: &[u32], required: &[(u32, f64)]) -> bool {
    required.iter().all(|&(d, need)| {
        let p = row[d as usize];
        match functions.binary_search(&p) {
            Ok(k) => rates[k] + 1e-9 >= need,
            Err(_) => true,
        }
    })
}

/// The functions of the modality that consume something `f` produces for it.
fn consumers<'a>(
    catalogue: &Catalogue,
    producers: &BTreeMap<String, String>,
    f: &str,
    functions: &[&'a str],
) -> Vec<&'a str> {
    functions
        .iter()
        .copied()
        .filter(|c| catalogue.get(c).is_some_and(|m| m.needs.iter().any(|d| producers.get(d).is_some_and(|p| p == f))))
        .collect()
}

fn describe(catalogue: &Catalogue, f: &str, rate: f64) -> String {
    let Some(m) = catalogue.get(f) else { return f.to_string() };
    let kind = match (m.mode, m.sync) {
        (Mode::OnRequest, _) => "on request",
        (Mode::Cyclic, InputSync::Synchronous) => "synchronous",
        (Mode::Cyclic, InputSync::Asynchronous) => "asynchronous",
    };
    let cap = m.frequency_hz.map_or(String::new(), |h| format!(", {h} Hz own"));
    format!("{f} ({kind}{cap}) at {}", hz(rate))
}

/// A rate as text.
pub fn hz(r: f64) -> String {
    if r.is_infinite() {
        "on demand".to_string()
    } else {
        format!("{r} Hz")
    }
}

/// Why a modality fails the task's rate requirements, if it does: each
/// datum too slow, with the chain of functions that limits it.
pub fn check_rates(
    catalogue: &Catalogue,
    producers: &BTreeMap<String, String>,
    required: &BTreeMap<String, f64>,
) -> Option<String> {
    if required.is_empty() {
        return None;
    }
    let rates = effective_rates(catalogue, producers);
    let mut reasons = Vec::new();
    for (d, &need) in required {
        let Some(p) = producers.get(d) else { continue };
        let got = rates[p.as_str()];
        if got + 1e-9 < need {
            let chain = limiting_chain(catalogue, producers, &rates, p);
            reasons.push(format!("{d} at {} < {need} Hz required (limited by {chain})", hz(got)));
        }
    }
    (!reasons.is_empty()).then(|| reasons.join("; "))
}

/// Follows, from `f`, the input (synchronous) or requester (on request)
/// that sets its rate, down to a function running at its own bound.
fn limiting_chain(
    catalogue: &Catalogue,
    producers: &BTreeMap<String, String>,
    rates: &BTreeMap<String, f64>,
    f: &str,
) -> String {
    let functions: Vec<&str> = rates.keys().map(String::as_str).collect();
    let mut chain = vec![describe(catalogue, f, rates[f])];
    let mut cur = f.to_string();
    let mut seen = vec![cur.clone()];
    while let Some(m) = catalogue.get(&cur) {
        let r = rates[cur.as_str()];
        if m.frequency_hz.is_some_and(|h| (h - r).abs() < 1e-9) || r.is_infinite() {
            break;
        }
        let next = match m.mode {
            Mode::Cyclic => m
                .needs
                .iter()
                .filter_map(|d| producers.get(d).map(|p| (d, p)))
                .find(|(_, p)| (rates[p.as_str()] - r).abs() < 1e-9)
                .map(|(d, p)| (format!("input {d} from"), p.clone())),
            Mode::OnRequest => consumers(catalogue, producers, &cur, &functions)
                .into_iter()
                .find(|c| (rates[*c] - r).abs() < 1e-9)
                .map(|c| ("requested by".to_string(), c.to_string())),
        };
        let Some((how, p)) = next else { break };
        if seen.contains(&p) {
            break;
        }
        chain.push(format!("{how} {}", describe(catalogue, &p, rates[p.as_str()])));
        seen.push(p.clone());
        cur = p;
    }
    chain.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::Manifest;
    use std::path::Path;

    fn m(name: &str, needs: &[&str], produces: &[&str], mode: &str, hz: f64, sync: &str) -> Manifest {
        let list = |v: &[&str]| v.iter().map(|s| format!("\"{s}\"")).collect::<Vec<_>>().join(",");
        let text = format!(
            "name=\"{name}\"\nneeds=[{}]\nproduces=[{}]\nmode=\"{mode}\"\nfrequency_hz={hz}\nsync=\"{sync}\"\n",
            list(needs),
            list(produces)
        );
        Manifest::parse(Path::new(&format!("{name}.toml")), &text).unwrap()
    }

    fn cat(ms: Vec<Manifest>) -> Catalogue {
        Catalogue { functions: ms.into_iter().map(|m| (m.name.clone(), m)).collect() }
    }

    fn producers(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs.iter().map(|(d, f)| (d.to_string(), f.to_string())).collect()
    }

    #[test]
    fn synchronous_functions_follow_their_slowest_input_and_on_request_ones_their_requester() {
        let c = cat(vec![
            m("cam", &[], &["img"], "cyclic", 15.0, "asynchronous"),
            m("stereo", &["img"], &["img3d"], "cyclic", 30.0, "synchronous"),
            m("odo", &["img3d"], &["pose"], "cyclic", 20.0, "synchronous"),
            m("plan", &["pose"], &["path"], "on_request", 5.0, "asynchronous"),
            m("follow", &["path", "pose"], &["motion"], "cyclic", 2.0, "asynchronous"),
        ]);
        let p =
            producers(&[("img", "cam"), ("img3d", "stereo"), ("pose", "odo"), ("path", "plan"), ("motion", "follow")]);
        let r = effective_rates(&c, &p);
        assert_eq!(r["stereo"], 15.0);
        assert_eq!(r["odo"], 15.0);
        assert_eq!(r["plan"], 2.0);
        assert!(check_rates(&c, &p, &BTreeMap::new()).is_none());
        let need: BTreeMap<String, f64> = [("pose".to_string(), 18.0)].into();
        let why = check_rates(&c, &p, &need).unwrap();
        assert!(why.contains("pose at 15 Hz < 18 Hz") && why.contains("cam"), "{why}");
    }

    #[test]
    fn a_synchronous_loop_through_an_on_request_function_settles_at_the_lowest_bound() {
        let c = cat(vec![
            m("a", &["y"], &["x"], "cyclic", 10.0, "synchronous"),
            m("b", &["x"], &["y"], "on_request", 4.0, "asynchronous"),
        ]);
        let r = effective_rates(&c, &producers(&[("x", "a"), ("y", "b")]));
        assert_eq!((r["a"], r["b"]), (4.0, 4.0));
    }
}
