//! Back-off for unseen control states: the seen state of Σ that stands in
//! for a state Σ has no outcome for.
//!
//! The key's fields are dropped one after another in the configured order
//! (`ControlConfig::backoff`, most specific first); at each step, the seen
//! states (those with a recorded outcome) whose remaining fields all equal
//! s0's match. The first step with a match wins, and among its matches the
//! best supported one (most recorded transitions; the first in Σ on a tie)
//! is the proxy: the decision projects the route and solves from it. A field
//! never dropped (the default keeps `clutter`) must always match, so no
//! proxy is found when even the coarsest key is unseen.

use super::{Automaton, StateId};

/// The fields of a state key, by the names of [`super::ControlState::key`].
pub const KEY_FIELDS: [&str; 8] = ["clutter", "angular", "inacc", "conf", "unmapped", "areas", "colour", "modality"];

/// The default back-off order: the most specific variables first, the
/// clutter (what separates the modalities' fortunes most) never.
pub fn default_backoff_order() -> Vec<String> {
    ["areas", "unmapped", "colour", "inacc", "conf", "angular", "modality"].map(String::from).to_vec()
}

/// The seen state standing in for an unseen one.
#[derive(Debug, Clone, PartialEq)]
pub struct Proxy {
    pub state: StateId,
    /// The fields dropped to find it, in order.
    pub dropped: Vec<String>,
    /// How many seen states matched at that step.
    pub matched: usize,
}

/// The `(name, value)` fields of a key, in order.
type Fields<'a> = Vec<(&'a str, &'a str)>;

fn fields(key: &str) -> Fields<'_> {
    key.split(',').map(|f| f.split_once('=').unwrap_or((f, ""))).collect()
}

/// Whether two keys agree on every field not in `dropped` (a field present
/// in one key only disagrees, unless dropped).
fn agree(a: &[(&str, &str)], b: &[(&str, &str)], dropped: &[String]) -> bool {
    let kept = |f: &&(&str, &str)| !dropped.iter().any(|d| d == f.0);
    a.iter().filter(kept).eq(b.iter().filter(kept))
}

/// The proxy of `s0` in Σ, dropping the fields of `order` one by one; `None`
/// when no step matches a seen state (or `order` is empty).
pub fn find_proxy(sigma: &Automaton, s0: &str, order: &[String]) -> Option<Proxy> {
    let own = fields(s0);
    let seen: Vec<(StateId, Fields<'_>, u64)> = sigma
        .states()
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.actions.is_empty())
        .map(|(id, s)| (id as StateId, fields(&s.key), s.actions.iter().map(|a| a.count).sum()))
        .collect();
    for step in 1..=order.len() {
        let dropped = &order[..step];
        let mut best: Option<(StateId, u64)> = None;
        let mut matched = 0;
        for (id, key, samples) in &seen {
            if agree(&own, key, dropped) {
                matched += 1;
                if best.is_none_or(|(_, n)| *samples > n) {
                    best = Some((*id, *samples));
                }
            }
        }
        if let Some((state, _)) = best {
            return Some(Proxy { state, dropped: dropped.to_vec(), matched });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Successor;

    const HALL: &str = "clutter=low,angular=low,inacc=low,conf=high,areas=1,colour=open_area,modality=M1";

    #[test]
    fn the_most_specific_fields_go_first_and_the_best_supported_match_wins() {
        let mut sigma = Automaton::new(vec!["M1".into(), "M2".into()]).unwrap();
        let medium = HALL.replace("angular=low", "angular=medium");
        sigma.record(HALL, "M1", Successor::Arrival, 5.0).unwrap();
        for _ in 0..3 {
            sigma.record(&medium, "M1", Successor::Arrival, 5.0).unwrap();
        }
        let order = default_backoff_order();
        // only the areas differ: one step, one match
        let p = find_proxy(&sigma, &HALL.replace("areas=1", "areas=3"), &order).unwrap();
        assert_eq!((sigma.state(p.state).key.as_str(), p.dropped.as_slice(), p.matched), (HALL, &order[..1], 1));
        // the colour differs too: areas, unmapped (absent) and colour dropped
        let p = find_proxy(&sigma, &HALL.replace("areas=1", "areas=2").replace("open_area", "corridor"), &order);
        assert_eq!(p.unwrap().dropped, ["areas", "unmapped", "colour"]);
        // angular=high matches both hall states once angular is dropped; the one with 3 samples wins
        let p = find_proxy(&sigma, &HALL.replace("angular=low", "angular=high"), &order).unwrap();
        assert_eq!((sigma.state(p.state).key.clone(), p.matched, p.dropped.len()), (medium.clone(), 2, 6));
        // the clutter is never dropped, and nothing is found without an order
        assert_eq!(find_proxy(&sigma, &HALL.replace("clutter=low", "clutter=high"), &order), None);
        assert_eq!(find_proxy(&sigma, &HALL.replace("areas=1", "areas=3"), &[]), None);
    }

    #[test]
    fn states_without_an_outcome_are_not_proxies() {
        let mut sigma = Automaton::new(vec!["M1".into()]).unwrap();
        sigma.ensure_state(HALL).unwrap();
        assert_eq!(find_proxy(&sigma, &HALL.replace("areas=1", "areas=2"), &default_backoff_order()), None);
    }
}
