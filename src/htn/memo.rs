//! The count memo: in count mode the search stores, per search node, the
//! number of plans below it, and reuses it when it meets an equivalent node.
//!
//! It is used for totally ordered networks only (a partially ordered one is
//! counted by search). There the plans below a node depend only on its remaining
//! task list, its state and the depth budget left. The memo does better than
//! comparing whole states: while a node's subtree is searched, every query
//! of a fact table that operators change is logged as a [`QueryKey`] (table,
//! the arguments already bound to symbols, the arguments whose values are
//! read). The set of queries of the subtree is its *footprint*; the *digest*
//! of a footprint in a state hashes, for each query, the sequence of
//! matching facts (read arguments only) in the order the query sees them.
//!
//! Two states with the same digest for a footprint answer every query of the
//! footprint alike, and so, by induction over the search, the same search
//! runs below both (operators change the same facts in both; a query's
//! facts are seen in fact id order, so they keep the same order under the
//! same changes — see `state`). The stored count is reused when the task
//! list and the footprint digest match and the subtree's depth extent still
//! fits under `max_depth`. Tables no operator changes are the same in every
//! state of one search and are not logged. Arguments that bind a variable
//! nothing reads (`AtomPat::unread`) are left out of the digest, so a
//! state where some datum has *a* producer matches every state where it has
//! one, whichever.
//!
//! Keys are 128-bit hashes (task list, footprint, digest); the memo does not
//! keep the states to compare. A wrong reuse needs two different keys with
//! the same 128 bits: about n²/2¹²⁹ over n distinct keys (below 10⁻²⁵ for a
//! billion keys). Memory is bounded: a direct-mapped table of at most
//! [`MAX_SLOTS`] entries (a newer entry replaces an older one in its slot),
//! at most [`MAX_QUERIES`] distinct queries and [`MAX_FOOTPRINT_IDS`]
//! footprint members; past those, new nodes are searched and not stored.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::state::State;
use super::store::Store;
use super::term::Val;

/// Table slots at most (each 40 bytes).
pub const MAX_SLOTS: usize = 1 << 18;
/// Distinct queries logged at most.
pub const MAX_QUERIES: usize = 1 << 16;
/// Query ids over all distinct footprints at most.
pub const MAX_FOOTPRINT_IDS: usize = 1 << 22;
const FIRST_SLOTS: usize = 1 << 10;
/// Footprints remembered per task list.
const GROUP: usize = 4;
const NONE: u32 = u32::MAX;

/// A fast hasher for the memo's maps (keys are small integer tuples).
#[derive(Debug, Default, Clone, Copy)]
pub struct Fx(u64);

impl Hasher for Fx {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..c.len()].copy_from_slice(c);
            self.write_u64(u64::from_le_bytes(w));
        }
    }
    #[inline]
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517C_C1B7_2722_0A95);
    }
    #[inline]
    fn write_u32(&mut self, x: u32) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_u16(&mut self, x: u16) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        splitmix(self.0)
    }
}

type FxMap<K, V> = HashMap<K, V, BuildHasherDefault<Fx>>;

/// A 128-bit order-sensitive hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct H2(pub u64, pub u64);

#[inline]
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[inline]
fn fmix(mut k: u64) -> u64 {
    k ^= k >> 33;
    k = k.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    k ^= k >> 33;
    k = k.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    k ^ (k >> 33)
}

impl H2 {
    pub const SEED: H2 = H2(0x243F_6A88_85A3_08D3, 0x1319_8A2E_0370_7344);

    #[inline]
    pub fn add(&mut self, x: u64) {
        self.0 = splitmix(self.0 ^ x);
        self.1 = fmix(self.1.rotate_left(23).wrapping_add(x) ^ 0x2545_F491_4F6C_DD1D);
    }
}

/// Hashes a value structurally into `h`; false if it is not ground.
pub fn hash_val(store: &Store, v: Val, h: &mut H2) -> bool {
    match store.deref(v) {
        Val::Sym(s) => h.add(1 << 32 | s as u64),
        Val::Num(n) => {
            h.add(2 << 32);
            h.add(n.to_bits())
        }
        Val::Nil => h.add(3 << 32),
        Val::Cons(c) => {
            h.add(4 << 32);
            let (hd, tl) = store.cell(c);
            return hash_val(store, hd, h) && hash_val(store, tl, h);
        }
        Val::Var(_) => return false,
    }
    true
}

/// A logged query: a table, its arguments bound to symbols (compared
/// exactly), and the argument positions whose values the search reads.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct QueryKey {
    pub table: u32,
    pub syms: Vec<(u16, u32)>,
    pub read: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    key: H2,
    count: u64,
    extent: u32,
    gen: u32,
}

#[derive(Debug, Clone, Copy)]
struct Group {
    tasks: H2,
    fps: [u32; GROUP],
    next: u8,
    gen: u32,
}

/// One node being searched with its result to be stored.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub log_start: u32,
    pub plans: u64,
    pub deep: usize,
    pub cut: bool,
    pub ok: bool,
}

/// The memo of one count search (reset by [`CountMemo::reset`]).
#[derive(Debug, Default)]
pub struct CountMemo {
    /// per fact table: some operator adds or deletes its facts
    pub dynamic: Vec<bool>,
    queries: FxMap<QueryKey, u32>,
    keys: Vec<QueryKey>,
    last: Vec<u32>,
    log: Vec<u32>,
    pub frames: Vec<Frame>,
    fps: FxMap<Box<[u32]>, u32>,
    scratch: Vec<u32>,
    fp_list: Vec<Box<[u32]>>,
    fp_ids: usize,
    slots: Vec<Slot>,
    groups: Vec<Group>,
    gen: u32,
    stored: usize,
    pub hits: u64,
}

/// What the memo knows of a node.
pub enum Lookup {
    Hit { count: u64, extent: u32, fp: u32 },
    Miss,
}

impl CountMemo {
    pub fn new(dynamic: Vec<bool>) -> CountMemo {
        CountMemo { dynamic, gen: 1, ..CountMemo::default() }
    }

    /// Forgets everything (O(1) for the table).
    pub fn reset(&mut self) {
        self.queries.clear();
        self.keys.clear();
        self.last.clear();
        self.log.clear();
        self.frames.clear();
        self.fps.clear();
        self.fp_list.clear();
        self.fp_ids = 0;
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            self.slots.iter_mut().for_each(|s| s.gen = 0);
            self.groups.iter_mut().for_each(|g| g.gen = 0);
            self.gen = 1;
        }
        self.stored = 0;
        self.hits = 0;
    }

    /// Bytes held by the memo's tables (capacity).
    pub fn bytes(&self) -> usize {
        self.slots.capacity() * std::mem::size_of::<Slot>()
            + self.groups.capacity() * std::mem::size_of::<Group>()
            + self.fp_ids * 4
            + self.keys.len() * (std::mem::size_of::<QueryKey>() + 16)
            + self.log.capacity() * 4
    }

    /// Logs a query in the innermost frame (and so in every enclosing one).
    pub fn log_query(&mut self, key: &QueryKey) {
        let q = match self.queries.get(key) {
            Some(&q) => q,
            None => {
                if self.keys.len() >= MAX_QUERIES {
                    self.frames.iter_mut().for_each(|f| f.ok = false);
                    return;
                }
                let q = self.keys.len() as u32;
                self.queries.insert(key.clone(), q);
                self.keys.push(key.clone());
                self.last.push(NONE);
                q
            }
        };
        self.log_id(q);
    }

    #[inline]
    fn log_id(&mut self, q: u32) {
        let Some(f) = self.frames.last() else { return };
        let at = self.last[q as usize];
        let present = at != NONE && at >= f.log_start && (at as usize) < self.log.len() && self.log[at as usize] == q;
        if !present {
            self.last[q as usize] = self.log.len() as u32;
            self.log.push(q);
        }
    }

    /// Starts a node.
    pub fn push(&mut self, plans: u64, deep: usize, cut: bool) {
        self.frames.push(Frame { log_start: self.log.len() as u32, plans, deep, cut, ok: true });
    }

    /// Ends a node: its footprint (interned; `None` when over the caps or
    /// the node was marked not storable) and its frame.
    pub fn pop(&mut self) -> (Frame, Option<u32>) {
        let f = self.frames.pop().expect("a memo frame");
        let start = f.log_start as usize;
        let mut ids = std::mem::take(&mut self.scratch);
        ids.clear();
        ids.extend_from_slice(&self.log[start..]);
        ids.sort_unstable();
        ids.dedup();
        self.log.truncate(start);
        for &q in &ids {
            self.last[q as usize] = self.log.len() as u32;
            self.log.push(q);
        }
        let r = self.intern(&f, &ids);
        self.scratch = ids;
        (f, r)
    }

    fn intern(&mut self, f: &Frame, ids: &[u32]) -> Option<u32> {
        if !f.ok {
            if let Some(outer) = self.frames.last_mut() {
                outer.ok = false;
            }
            return None;
        }
        match self.fps.get(ids) {
            Some(&fp) => Some(fp),
            None if self.fp_ids + ids.len() <= MAX_FOOTPRINT_IDS => {
                let fp = self.fp_list.len() as u32;
                self.fp_ids += ids.len();
                let b: Box<[u32]> = ids.into();
                self.fps.insert(b.clone(), fp);
                self.fp_list.push(b);
                Some(fp)
            }
            None => None,
        }
    }

    /// Logs the footprint of a reused node into the enclosing frames.
    pub fn log_footprint(&mut self, fp: u32) {
        for i in 0..self.fp_list[fp as usize].len() {
            let q = self.fp_list[fp as usize][i];
            self.log_id(q);
        }
    }

    /// The digest of footprint `fp` in the current state.
    pub fn digest(&self, fp: u32, state: &State, store: &Store) -> H2 {
        let mut h = H2::SEED;
        for &q in self.fp_list[fp as usize].iter() {
            h.add(q as u64);
            self.query_digest(&self.keys[q as usize], state, store, &mut h);
        }
        h
    }

    fn query_digest(&self, k: &QueryKey, state: &State, store: &Store, h: &mut H2) {
        let t = k.table;
        let cand = state.candidates(t, k.syms.iter().map(|&(p, s)| (p as usize, s)));
        let mut n = 0u64;
        for j in 0..cand.len() {
            let id = state.cand_at(t, cand, j);
            if !state.alive(t, id) {
                continue;
            }
            let fact = state.fact(t, id);
            if !k.syms.iter().all(|&(p, s)| fact[p as usize] == Val::Sym(s)) {
                continue;
            }
            n += 1;
            for (i, v) in fact.iter().enumerate() {
                if i < 64 && k.read & (1 << i) != 0 {
                    hash_val(store, *v, h);
                }
            }
            h.add(0xFACE);
        }
        h.add(n);
    }

    #[inline]
    fn key(tasks: H2, fp: u32, digest: H2) -> H2 {
        let mut h = tasks;
        h.add(fp as u64);
        h.add(digest.0);
        h.add(digest.1);
        h
    }

    fn group_slot(&self, tasks: H2) -> Option<usize> {
        (!self.groups.is_empty()).then(|| (tasks.0 as usize) & (self.groups.len() - 1))
    }

    /// The stored count of a node with task list hash `tasks`, if any.
    pub fn lookup(&self, tasks: H2, state: &State, store: &Store) -> Lookup {
        let Some(gi) = self.group_slot(tasks) else { return Lookup::Miss };
        let g = self.groups[gi];
        if g.gen != self.gen || g.tasks != tasks {
            return Lookup::Miss;
        }
        let mask = self.slots.len() - 1;
        for &fp in g.fps.iter().filter(|&&fp| fp != NONE) {
            let key = Self::key(tasks, fp, self.digest(fp, state, store));
            let s = self.slots[(key.0 as usize) & mask];
            if s.gen == self.gen && s.key == key {
                return Lookup::Hit { count: s.count, extent: s.extent, fp };
            }
        }
        Lookup::Miss
    }

    /// Stores the count of a node (its state is the current one).
    pub fn store(&mut self, tasks: H2, fp: u32, state: &State, store: &Store, count: u64, extent: u32) {
        if self.slots.is_empty() {
            self.slots = vec![Slot::default(); FIRST_SLOTS];
            self.groups = vec![Group { tasks: H2::default(), fps: [NONE; GROUP], next: 0, gen: 0 }; FIRST_SLOTS];
        } else if self.stored * 2 > self.slots.len() && self.slots.len() < MAX_SLOTS {
            self.grow();
        }
        let key = Self::key(tasks, fp, self.digest(fp, state, store));
        let mask = self.slots.len() - 1;
        let s = &mut self.slots[(key.0 as usize) & mask];
        if s.gen != self.gen {
            self.stored += 1;
        }
        *s = Slot { key, count, extent, gen: self.gen };
        let gi = (tasks.0 as usize) & (self.groups.len() - 1);
        let g = &mut self.groups[gi];
        if g.gen != self.gen || g.tasks != tasks {
            *g = Group { tasks, fps: [NONE; GROUP], next: 0, gen: self.gen };
        }
        if !g.fps.contains(&fp) {
            g.fps[g.next as usize] = fp;
            g.next = (g.next + 1) % GROUP as u8;
        }
    }

    fn grow(&mut self) {
        let n = self.slots.len() * 2;
        let old = std::mem::replace(&mut self.slots, vec![Slot::default(); n]);
        self.stored = 0;
        for s in old.into_iter().filter(|s| s.gen == self.gen) {
            let d = &mut self.slots[(s.key.0 as usize) & (n - 1)];
            if d.gen != self.gen {
                self.stored += 1;
            }
            *d = s;
        }
        let old = std::mem::replace(
            &mut self.groups,
            vec![Group { tasks: H2::default(), fps: [NONE; GROUP], next: 0, gen: 0 }; n],
        );
        for g in old.into_iter().filter(|g| g.gen == self.gen) {
            self.groups[(g.tasks.0 as usize) & (n - 1)] = g;
        }
    }
}
