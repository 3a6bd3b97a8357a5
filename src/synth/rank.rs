//! Choosing a good set of modalities (the paper leaves it to the designer).
//!
//! **Rank.** Modalities are ordered by cost: CPU (cores), then the number
//! of functions, then the number of devices claimed, then name. Cheaper
//! comes first: it leaves more of the robot free and has fewer parts that
//! can fail.
//!
//! **Dominance.** Modality A dominates B when B runs every function A
//! runs and more (A's functions are a strict subset of B's), and A's slowest
//! target rate is no lower than B's. Then B costs at least as much CPU and
//! devices and has more parts that can fail, for no gain the model can see.
//! The extra functions may still buy robustness the model does not capture
//! (a fusion of two localizations, say), which the controller learns, so a
//! dominated modality is only marked, as the first candidate to drop when
//! the set is too large to learn. Cheaper is not enough to dominate: M2
//! (ND) does not dominate M1 (elastic band and m2d), it does a different
//! thing.
//!
//! **Selection.** `select(K)` proposes K modalities that together use the
//! most distinct functions, so that the controller can learn about as many
//! functions as possible from K modalities. It is the greedy algorithm for
//! maximum coverage (within 1 - 1/e of the optimum): repeatedly take the
//! modality adding the most functions not yet covered, preferring a
//! non-dominated one, then the better rank, on ties.

use std::collections::{BTreeSet, HashMap};

use super::SynthModality;

/// Rank and dominance of one modality.
#[derive(Debug, Clone, PartialEq)]
pub struct Rank {
    /// index into the modality list
    pub index: usize,
    /// 1 = cheapest
    pub position: usize,
    /// a modality that dominates it, if any
    pub dominated_by: Option<usize>,
}

/// The slowest target rate (the criterion to maximize).
fn target_rate(m: &SynthModality, targets: &[String]) -> f64 {
    targets.iter().filter_map(|d| m.datum_rate(d)).fold(f64::INFINITY, f64::min)
}

fn cost(m: &SynthModality) -> (i64, usize, usize) {
    ((m.cpu * 1e6).round() as i64, m.functions.len(), m.devices.len())
}

/// The function sets of the modalities: function ids (most used first)
/// and bitsets.
struct FunctionSets {
    words: usize,
    bits: Vec<u64>,
    /// per modality, its function ids, most used first
    ids: Vec<Vec<usize>>,
}

impl FunctionSets {
    fn new(ms: &[SynthModality]) -> FunctionSets {
        let mut uses: HashMap<&str, usize> = HashMap::new();
        for f in ms.iter().flat_map(|m| &m.functions) {
            *uses.entry(f.as_str()).or_default() += 1;
        }
        let mut names: Vec<(&str, usize)> = uses.into_iter().collect();
        names.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
        let id: HashMap<&str, usize> = names.iter().enumerate().map(|(i, (n, _))| (*n, i)).collect();
        let words = names.len().div_ceil(64).max(1);
        let mut bits = vec![0u64; words * ms.len()];
        let mut ids = Vec::with_capacity(ms.len());
        for (i, m) in ms.iter().enumerate() {
            let mut fs: Vec<usize> = m.functions.iter().map(|f| id[f.as_str()]).collect();
            fs.sort_unstable();
            for &f in &fs {
                bits[i * words + f / 64] |= 1 << (f % 64);
            }
            ids.push(fs);
        }
        FunctionSets { words, bits, ids }
    }

    fn has(&self, i: usize, f: usize) -> bool {
        self.bits[i * self.words + f / 64] & (1 << (f % 64)) != 0
    }
}

/// The non-dominated modalities seen so far, as a trie of their function
/// ids (most used first): the sets that are subsets of a modality's are
/// the paths whose every label it has, so a query visits only those.
#[derive(Default)]
struct SetTrie {
    /// per node: children (function id, node) and the front positions ending here
    children: Vec<Vec<(usize, usize)>>,
    here: Vec<Vec<usize>>,
}

impl SetTrie {
    fn new() -> SetTrie {
        SetTrie { children: vec![Vec::new()], here: vec![Vec::new()] }
    }

    fn insert(&mut self, ids: &[usize], pos: usize) {
        let mut node = 0;
        for &f in ids {
            node = match self.children[node].iter().find(|(g, _)| *g == f) {
                Some(&(_, n)) => n,
                None => {
                    let n = self.here.len();
                    self.children.push(Vec::new());
                    self.here.push(Vec::new());
                    self.children[node].push((f, n));
                    n
                }
            };
        }
        self.here[node].push(pos);
    }

    /// The first front position (by `accept`) among the sets of fewer
    /// than `size` functions that are subsets of modality `i`'s.
    fn first_subset(
        &self,
        sets: &FunctionSets,
        i: usize,
        size: usize,
        accept: &dyn Fn(usize) -> bool,
    ) -> Option<usize> {
        let mut best: Option<usize> = None;
        let mut stack = vec![(0usize, 0usize)];
        while let Some((node, depth)) = stack.pop() {
            if depth < size {
                for &p in &self.here[node] {
                    if best.is_none_or(|b| p < b) && accept(p) {
                        best = Some(p);
                    }
                }
            }
            for &(f, child) in &self.children[node] {
                if sets.has(i, f) {
                    stack.push((child, depth + 1));
                }
            }
        }
        best
    }
}

/// Ranks every modality (returned in rank order) and marks the dominated.
///
/// Dominance is found without comparing every pair: a dominator has fewer
/// functions, so modalities are visited by function count and compared
/// only with the non-dominated ones seen so far (dominance is transitive),
/// kept in a trie of function sets that yields just the subsets of a
/// modality's functions.
pub fn rank(ms: &[SynthModality], targets: &[String]) -> Vec<Rank> {
    let rates: Vec<f64> = ms.iter().map(|m| target_rate(m, targets)).collect();
    let costs: Vec<_> = ms.iter().map(cost).collect();
    let mut order: Vec<usize> = (0..ms.len()).collect();
    order.sort_by(|&a, &b| {
        costs[a].cmp(&costs[b]).then(rates[b].total_cmp(&rates[a])).then(ms[a].name.cmp(&ms[b].name))
    });
    let sets = FunctionSets::new(ms);
    let mut by_size: Vec<usize> = (0..ms.len()).collect();
    by_size.sort_by_key(|&i| ms[i].functions.len());
    let mut front: Vec<usize> = Vec::new();
    let mut trie = SetTrie::new();
    let mut dominated_by = vec![None; ms.len()];
    for &i in &by_size {
        let accept = |p: usize| rates[front[p]] >= rates[i];
        let first = trie.first_subset(&sets, i, ms[i].functions.len(), &accept);
        dominated_by[i] = first.map(|p| front[p]);
        if first.is_none() {
            trie.insert(&sets.ids[i], front.len());
            front.push(i);
        }
    }
    order
        .iter()
        .enumerate()
        .map(|(pos, &i)| Rank { index: i, position: pos + 1, dominated_by: dominated_by[i] })
        .collect()
}

/// K modalities (indices) covering the most distinct functions, greedily.
pub fn select(ms: &[SynthModality], ranking: &[Rank], k: usize) -> Vec<usize> {
    let mut covered: BTreeSet<&str> = BTreeSet::new();
    let mut chosen: Vec<usize> = Vec::new();
    while chosen.len() < k.min(ms.len()) {
        let best = ranking
            .iter()
            .filter(|r| !chosen.contains(&r.index))
            .map(|r| {
                let gain = ms[r.index].functions.iter().filter(|f| !covered.contains(f.as_str())).count();
                (gain, r.dominated_by.is_none(), std::cmp::Reverse(r.position), r.index)
            })
            .max();
        let Some((_, _, _, i)) = best else { break };
        covered.extend(ms[i].functions.iter().map(String::as_str));
        chosen.push(i);
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn m(name: &str, cpu: f64, fs: &[&str], rate: f64) -> SynthModality {
        SynthModality {
            name: name.into(),
            producers: [("motion".to_string(), fs[0].to_string())].into(),
            functions: fs.iter().map(|s| s.to_string()).collect(),
            cpu,
            devices: BTreeSet::new(),
            rates: fs.iter().map(|f| (f.to_string(), rate)).collect::<BTreeMap<_, _>>(),
            plan: None,
        }
    }

    #[test]
    fn cheaper_ranks_first_and_dominated_ones_are_marked() {
        let ms = vec![
            m("big", 1.0, &["e", "a", "b", "c"], 10.0),
            m("small", 0.5, &["e", "a"], 10.0),
            m("fast", 0.8, &["e", "d", "f"], 50.0),
            m("faster_big", 0.9, &["e", "a", "g"], 60.0),
        ];
        let r = rank(&ms, &["motion".to_string()]);
        let order: Vec<&str> = r.iter().map(|x| ms[x.index].name.as_str()).collect();
        assert_eq!(order, vec!["small", "fast", "faster_big", "big"]);
        let dom =
            |name: &str| r.iter().find(|x| ms[x.index].name == name).unwrap().dominated_by.map(|d| ms[d].name.as_str());
        assert_eq!(dom("big"), Some("small"), "a strict superset at the same rate");
        assert_eq!(dom("fast"), None, "different functions: not comparable");
        assert_eq!(dom("faster_big"), None, "a superset, but faster");
        assert_eq!(dom("small"), None);
        // two modalities: the ones covering the most functions
        let pick = select(&ms, &r, 2);
        let names: BTreeSet<&str> = pick.iter().map(|&i| ms[i].name.as_str()).collect();
        assert_eq!(names, ["big", "fast"].into());
    }
}
