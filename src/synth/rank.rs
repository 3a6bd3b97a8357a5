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

/// What ranking reads of each modality, by index.
#[derive(Debug, Clone, Default)]
pub struct RankInput<'a> {
    /// (CPU in micro-cores, number of functions, number of devices)
    pub costs: Vec<(i64, usize, usize)>,
    /// the slowest target rate (the criterion to maximize)
    pub rates: Vec<f64>,
    /// each modality's function ids, ascending, below `function_count`;
    /// ids in name order (ties between equally used functions go by id)
    pub sets: Vec<&'a [u32]>,
    pub function_count: usize,
    /// each modality's place in name order (the last tie-break)
    pub name_order: Vec<u32>,
}

/// The cost criteria of a modality of `cpu` cores.
pub fn cost_of(cpu: f64, functions: usize, devices: usize) -> (i64, usize, usize) {
    ((cpu * 1e6).round() as i64, functions, devices)
}

/// The function sets of the modalities: function ids (most used first)
/// and bitsets.
struct FunctionSets {
    words: usize,
    bits: Vec<u64>,
    /// per modality `i`, its function ids, most used first: `ids[starts[i]..starts[i + 1]]`
    ids: Vec<u32>,
    starts: Vec<usize>,
}

impl FunctionSets {
    fn new(sets: &[&[u32]], function_count: usize) -> FunctionSets {
        let mut uses = vec![0usize; function_count];
        for &f in sets.iter().flat_map(|s| s.iter()) {
            uses[f as usize] += 1;
        }
        let mut by_use: Vec<usize> = (0..function_count).filter(|&f| uses[f] > 0).collect();
        by_use.sort_by(|&a, &b| uses[b].cmp(&uses[a]).then(a.cmp(&b)));
        let mut id = vec![usize::MAX; function_count];
        for (i, &f) in by_use.iter().enumerate() {
            id[f] = i;
        }
        let words = by_use.len().div_ceil(64).max(1);
        let mut bits = vec![0u64; words * sets.len()];
        let mut ids = Vec::with_capacity(sets.iter().map(|s| s.len()).sum());
        let mut starts = Vec::with_capacity(sets.len() + 1);
        starts.push(0);
        let mut fs: Vec<usize> = Vec::new();
        for (i, set) in sets.iter().enumerate() {
            fs.clear();
            fs.extend(set.iter().map(|&f| id[f as usize]));
            fs.sort_unstable();
            for &f in &fs {
                bits[i * words + f / 64] |= 1 << (f % 64);
            }
            ids.extend(fs.iter().map(|&f| f as u32));
            starts.push(ids.len());
        }
        FunctionSets { words, bits, ids, starts }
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

    fn insert(&mut self, ids: &[u32], pos: usize) {
        let mut node = 0;
        for &f in ids {
            let f = f as usize;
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
pub fn rank_input(input: &RankInput) -> Vec<Rank> {
    let (costs, rates) = (&input.costs, &input.rates);
    let n = costs.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        costs[a].cmp(&costs[b]).then(rates[b].total_cmp(&rates[a])).then(input.name_order[a].cmp(&input.name_order[b]))
    });
    let sets = FunctionSets::new(&input.sets, input.function_count);
    let mut by_size: Vec<usize> = (0..n).collect();
    by_size.sort_by_key(|&i| input.sets[i].len());
    let mut front: Vec<usize> = Vec::new();
    let mut trie = SetTrie::new();
    let mut dominated_by = vec![None; n];
    for &i in &by_size {
        let accept = |p: usize| rates[front[p]] >= rates[i];
        let first = trie.first_subset(&sets, i, input.sets[i].len(), &accept);
        dominated_by[i] = first.map(|p| front[p]);
        if first.is_none() {
            trie.insert(&sets.ids[sets.starts[i]..sets.starts[i + 1]], front.len());
            front.push(i);
        }
    }
    order
        .iter()
        .enumerate()
        .map(|(pos, &i)| Rank { index: i, position: pos + 1, dominated_by: dominated_by[i] })
        .collect()
}

/// K modalities (indices) covering the most distinct functions, greedily:
/// `sets` as in [`RankInput`].
pub fn select_sets(sets: &[&[u32]], function_count: usize, ranking: &[Rank], k: usize) -> Vec<usize> {
    let mut covered = vec![false; function_count];
    let mut chosen: Vec<usize> = Vec::new();
    while chosen.len() < k.min(sets.len()) {
        let best = ranking
            .iter()
            .filter(|r| !chosen.contains(&r.index))
            .map(|r| {
                let gain = sets[r.index].iter().filter(|&&f| !covered[f as usize]).count();
                (gain, r.dominated_by.is_none(), std::cmp::Reverse(r.position), r.index)
            })
            .max();
        let Some((_, _, _, i)) = best else { break };
        for &f in sets[i] {
            covered[f as usize] = true;
        }
        chosen.push(i);
    }
    chosen
}

/// Function ids (in name order) of materialized modalities.
fn local_sets(ms: &[SynthModality]) -> (Vec<Vec<u32>>, usize) {
    let names: BTreeSet<&str> = ms.iter().flat_map(|m| m.functions.iter().map(String::as_str)).collect();
    let id: HashMap<&str, u32> = names.iter().enumerate().map(|(i, n)| (*n, i as u32)).collect();
    let sets = ms.iter().map(|m| m.functions.iter().map(|f| id[f.as_str()]).collect()).collect();
    (sets, names.len())
}

/// [`rank_input`] for materialized modalities.
pub fn rank(ms: &[SynthModality], targets: &[String]) -> Vec<Rank> {
    let (sets, function_count) = local_sets(ms);
    let mut by_name: Vec<usize> = (0..ms.len()).collect();
    by_name.sort_by(|&a, &b| ms[a].name.cmp(&ms[b].name));
    let mut name_order = vec![0u32; ms.len()];
    for (pos, &i) in by_name.iter().enumerate() {
        name_order[i] = pos as u32;
    }
    rank_input(&RankInput {
        costs: ms.iter().map(|m| cost_of(m.cpu, m.functions.len(), m.devices.len())).collect(),
        rates: ms
            .iter()
            .map(|m| targets.iter().filter_map(|d| m.datum_rate(d)).fold(f64::INFINITY, f64::min))
            .collect(),
        sets: sets.iter().map(Vec::as_slice).collect(),
        function_count,
        name_order,
    })
}

/// [`select_sets`] for materialized modalities.
pub fn select(ms: &[SynthModality], ranking: &[Rank], k: usize) -> Vec<usize> {
    let (sets, function_count) = local_sets(ms);
    select_sets(&sets.iter().map(Vec::as_slice).collect::<Vec<_>>(), function_count, ranking, k)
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
