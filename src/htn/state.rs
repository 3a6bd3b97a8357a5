//! The planner's world state: a set of ground atoms, one table per
//! (predicate, arity), indexed by the symbol at each argument position, with
//! a trail so that backtracking undoes additions and deletions in O(changes)
//! instead of copying the state at every node.
//!
//! Every query sees the matching facts in the order they were added (fact
//! id order), whichever index answers it: the index buckets and the live
//! list are both kept sorted by id. So the facts a query sees, in order,
//! depend only on the facts matching it, never on the rest of the table;
//! the count memo of the search relies on this.

use super::term::Val;

/// One table of facts of the same predicate and arity.
#[derive(Debug, Clone, Default)]
struct Table {
    arity: usize,
    /// arguments, `arity` values per fact
    args: Vec<Val>,
    alive: Vec<bool>,
    live: usize,
    /// live fact ids, in increasing id (insertion) order
    live_ids: Vec<u32>,
    /// per argument position: fact ids by symbol id
    by_sym: Vec<Vec<Vec<u32>>>,
}

#[derive(Debug, Clone, Copy)]
enum Change {
    Added(u32),
    /// table, fact id, its former position in the live list
    Deleted(u32, u32, u32),
}

/// A mark to undo to.
pub type StateMark = usize;

#[derive(Debug, Clone, Default)]
pub struct State {
    tables: Vec<Table>,
    trail: Vec<Change>,
}

/// The candidate facts for a query: one index bucket, or every fact slot.
/// A plain descriptor (no borrow), so the search can modify the state while
/// it walks the candidates; changes made below a candidate are undone before
/// the next one is read, so the bucket is the same at each step.
#[derive(Debug, Clone, Copy)]
pub enum Cand {
    Bucket { pos: u16, sym: u32, len: u32 },
    All(u32),
}

impl Cand {
    #[inline]
    pub fn len(&self) -> u32 {
        match *self {
            Cand::Bucket { len, .. } => len,
            Cand::All(n) => n,
        }
    }
}

impl State {
    pub fn new(arities: impl IntoIterator<Item = usize>) -> State {
        let tables =
            arities.into_iter().map(|a| Table { arity: a, by_sym: vec![Vec::new(); a], ..Table::default() }).collect();
        State { tables, trail: Vec::new() }
    }

    #[inline]
    pub fn mark(&self) -> StateMark {
        self.trail.len()
    }

    /// The arguments of fact `id` of table `t`.
    #[inline]
    pub fn fact(&self, t: u32, id: u32) -> &[Val] {
        let tb = &self.tables[t as usize];
        &tb.args[id as usize * tb.arity..(id as usize + 1) * tb.arity]
    }

    #[inline]
    pub fn alive(&self, t: u32, id: u32) -> bool {
        self.tables[t as usize].alive[id as usize]
    }

    #[cfg(test)]
    pub fn live_count(&self, t: u32) -> usize {
        self.tables[t as usize].live
    }

    /// Candidates for a query whose known symbol arguments are given as
    /// (position, symbol id): the smallest index bucket, or every fact.
    #[inline]
    pub fn candidates(&self, t: u32, known: impl Iterator<Item = (usize, u32)>) -> Cand {
        let tb = &self.tables[t as usize];
        let mut best: Option<Cand> = None;
        for (pos, s) in known {
            let len = tb.by_sym[pos].get(s as usize).map_or(0, |v| v.len() as u32);
            if best.is_none_or(|b| len < b.len()) {
                best = Some(Cand::Bucket { pos: pos as u16, sym: s, len });
            }
        }
        best.unwrap_or(Cand::All(tb.live_ids.len() as u32))
    }

    /// The `j`-th candidate fact id.
    #[inline]
    pub fn cand_at(&self, t: u32, c: Cand, j: u32) -> u32 {
        match c {
            Cand::Bucket { pos, sym, .. } => self.tables[t as usize].by_sym[pos as usize][sym as usize][j as usize],
            Cand::All(_) => self.tables[t as usize].live_ids[j as usize],
        }
    }

    /// The live fact equal to `args` (compared by `eq`), if any.
    #[inline]
    pub fn find(&self, t: u32, args: &[Val], eq: impl Fn(Val, Val) -> bool) -> Option<u32> {
        let known = args.iter().enumerate().filter_map(|(i, v)| if let Val::Sym(s) = v { Some((i, *s)) } else { None });
        let c = self.candidates(t, known);
        (0..c.len())
            .map(|j| self.cand_at(t, c, j))
            .find(|&id| self.alive(t, id) && self.fact(t, id).iter().zip(args).all(|(a, b)| eq(*a, *b)))
    }

    /// Adds a ground fact (no-op if present; `eq` compares values).
    #[inline]
    pub fn add(&mut self, t: u32, args: &[Val], eq: impl Fn(Val, Val) -> bool) {
        if self.find(t, args, eq).is_some() {
            return;
        }
        let tb = &mut self.tables[t as usize];
        debug_assert_eq!(args.len(), tb.arity);
        let id = tb.alive.len() as u32;
        tb.args.extend_from_slice(args);
        tb.alive.push(true);
        tb.live += 1;
        tb.live_ids.push(id);
        for (pos, v) in args.iter().enumerate() {
            if let Val::Sym(s) = v {
                let idx = &mut tb.by_sym[pos];
                if idx.len() <= *s as usize {
                    idx.resize(*s as usize + 1, Vec::new());
                }
                idx[*s as usize].push(id);
            }
        }
        self.trail.push(Change::Added(t));
    }

    /// Deletes a fact (no-op if absent).
    #[inline]
    pub fn delete(&mut self, t: u32, args: &[Val], eq: impl Fn(Val, Val) -> bool) {
        if let Some(id) = self.find(t, args, eq) {
            let tb = &mut self.tables[t as usize];
            tb.alive[id as usize] = false;
            tb.live -= 1;
            let pos = tb.live_ids.binary_search(&id).expect("a live fact is in the live list");
            tb.live_ids.remove(pos);
            self.trail.push(Change::Deleted(t, id, pos as u32));
        }
    }

    /// Undoes every change made since `mark`.
    #[inline]
    pub fn undo(&mut self, mark: StateMark) {
        while self.trail.len() > mark {
            match self.trail.pop().expect("trail longer than mark") {
                Change::Added(t) => {
                    let tb = &mut self.tables[t as usize];
                    let id = tb.alive.len() - 1;
                    let start = id * tb.arity;
                    for pos in 0..tb.arity {
                        if let Val::Sym(s) = tb.args[start + pos] {
                            let popped = tb.by_sym[pos][s as usize].pop();
                            debug_assert_eq!(popped, Some(id as u32));
                        }
                    }
                    tb.args.truncate(start);
                    tb.alive.pop();
                    tb.live -= 1;
                    let popped = tb.live_ids.pop();
                    debug_assert_eq!(popped, Some(id as u32));
                }
                Change::Deleted(t, id, pos) => {
                    let tb = &mut self.tables[t as usize];
                    tb.alive[id as usize] = true;
                    tb.live += 1;
                    tb.live_ids.insert(pos as usize, id);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn add_delete_and_undo_restore_the_state() {
        let eq = |a: Val, b: Val| a == b;
        let mut s = State::new([2]);
        s.add(0, &[Val::Sym(1), Val::Sym(2)], eq);
        let m = s.mark();
        s.add(0, &[Val::Sym(1), Val::Sym(3)], eq);
        s.add(0, &[Val::Sym(1), Val::Sym(3)], eq);
        s.delete(0, &[Val::Sym(1), Val::Sym(2)], eq);
        assert_eq!(s.live_count(0), 1);
        assert!(s.find(0, &[Val::Sym(1), Val::Sym(3)], eq).is_some());
        s.undo(m);
        assert_eq!(s.live_count(0), 1);
        // deletions in the middle are undone in order
        for k in 3..7 {
            s.add(0, &[Val::Sym(k), Val::Sym(k)], eq);
        }
        let order = |s: &State| {
            (0..s.tables[0].live_ids.len()).map(|j| s.fact(0, s.tables[0].live_ids[j])[0]).collect::<Vec<_>>()
        };
        let before = order(&s);
        let m = s.mark();
        s.delete(0, &[Val::Sym(4), Val::Sym(4)], eq);
        s.delete(0, &[Val::Sym(1), Val::Sym(2)], eq);
        assert_eq!(order(&s).len(), 3);
        s.undo(m);
        assert_eq!(order(&s), before);
        assert!(s.find(0, &[Val::Sym(1), Val::Sym(2)], eq).is_some());
        assert!(s.find(0, &[Val::Sym(1), Val::Sym(3)], eq).is_none());
    }
}
