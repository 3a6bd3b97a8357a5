//! Depth-first total-order HTN search with SHOP2 semantics.
//!
//! - The task at the front of the network is reduced. A primitive task
//!   `(!op ...)` unifies with its operator's head; the operator's
//!   precondition is satisfied by its first binding (as SHOP2 does), then its
//!   delete list and its add list are applied and its cost added.
//! - A compound task is tried against each of its `:method`s in file order
//!   (alternatives, by backtracking). Inside one method the (precondition,
//!   tasks) branches are if-then-else: the first branch whose precondition
//!   has a satisfier is the only one used, and every satisfier of it is an
//!   alternative, except under `(:first ...)`.
//! - Atoms in preconditions match state facts and axiom heads; axioms'
//!   branches are if-then-else too. `not`, `imply`, `forall` bind nothing.
//!
//! Plans are streamed to a callback, each once, while the search runs: the
//! search keeps only the current path (state changes, bindings, plan prefix
//! and decomposition tree on trails undone on backtracking), so its memory is
//! bounded by the depth of the search, not by the number of plans.

use super::domain::{Axiom, Branch, Cond, Domain, Expr, Func, Method, Operator, Problem};
use super::memo::{hash_val, CountMemo, Lookup, QueryKey, H2};
use super::plan::{Plan, TreeNode};
use super::state::State;
use super::store::{Store, StoreMark};
use super::term::{Atom, Pat, Sym, Symbols, Val};
use crate::error::{Error, Result};

/// What the plan callback (and the search internally) says next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// Search limits.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Task reductions along one path beyond which the search backtracks.
    pub max_depth: usize,
    /// Stop after this many plans.
    pub max_plans: Option<u64>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_depth: 20_000, max_plans: None }
    }
}

/// What a search did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SearchStats {
    pub plans: u64,
    /// Method and operator applications.
    pub reductions: u64,
    /// Some path was cut by `max_depth` (the plans may not be all plans).
    pub depth_cut: bool,
    /// The callback or `max_plans` stopped the search early.
    pub stopped: bool,
    /// Count mode: nodes whose plans were counted from the memo instead of
    /// searched again (their reductions are not in `reductions`).
    pub memo_hits: u64,
}

const NONE: u32 = u32::MAX;
const SYM_T: Sym = 1;
const MAX_AXIOM_NESTING: u32 = 10_000;

#[derive(Debug, Clone, Copy)]
struct Entry {
    name: Sym,
    args: u32,
    argc: u16,
    primitive: bool,
    parent: u32,
    /// count mode: hash of the task list from the bottom up to this entry
    /// (`None` when some task is not ground)
    hash: Option<H2>,
}

#[derive(Debug, Clone, Copy)]
struct Step {
    name: Sym,
    args: u32,
    argc: u16,
    cost: f64,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    parent: u32,
    name: Sym,
    args: u32,
    argc: u16,
    method: u32,
    branch: u16,
}

struct Mark {
    store: StoreMark,
    state: usize,
    tasks: usize,
    agenda: usize,
    plan: usize,
    tree: usize,
    cost: f64,
}

/// A planner for one problem of one domain.
pub struct Planner<'d> {
    dom: &'d Domain,
    syms: &'d Symbols,
    methods_of: Vec<&'d [usize]>,
    operator_of: Vec<u32>,
    axioms_of: Vec<&'d [usize]>,
    store: Store,
    state: State,
    tasks: Vec<Val>,
    agenda: Vec<Entry>,
    plan: Vec<Step>,
    tree: Vec<Node>,
    cost: f64,
    scratch: Vec<Val>,
    limits: Limits,
    stats: SearchStats,
    error: Option<String>,
    axiom_nesting: u32,
    /// Counting only: no plan, tree or step arguments are recorded.
    counting: bool,
    /// Counting with the memo (see `memo`).
    memo_on: bool,
    memo: CountMemo,
    /// count mode: deepest search depth reached in the current memo frame
    deep: usize,
    query_key: QueryKey,
}

/// The plan the search has just found, valid during the callback.
pub struct PlanView<'a, 'd> {
    p: &'a Planner<'d>,
}

impl<'d> Planner<'d> {
    /// Sets up the initial state and task network of `problem`.
    pub fn new(dom: &'d Domain, problem: &'d Problem) -> Planner<'d> {
        let syms = &problem.symbols;
        let mut methods_of: Vec<&'d [usize]> = vec![&[]; syms.len()];
        for (s, v) in &dom.methods_of {
            methods_of[*s as usize] = v;
        }
        let mut operator_of = vec![NONE; syms.len()];
        for (s, &o) in &dom.operator_of {
            operator_of[*s as usize] = o as u32;
        }
        let mut axioms_of: Vec<&'d [usize]> = vec![&[]; syms.table_count()];
        for (t, v) in &dom.axioms_of {
            axioms_of[*t as usize] = v;
        }
        let mut store = Store::default();
        let mut state = State::new((0..syms.table_count() as u32).map(|t| syms.table_key(t).1 as usize));
        for (t, args) in &problem.facts {
            let vals: Vec<Val> = args.iter().map(|p| store.inst(p, 0)).collect();
            state.add(*t, &vals, |a, b| store.equal(a, b));
        }
        let mut tasks = Vec::new();
        let mut agenda: Vec<Entry> = Vec::new();
        for t in problem.tasks.iter().rev() {
            let start = tasks.len() as u32;
            for a in &t.args {
                let v = store.inst(a, 0);
                tasks.push(v);
            }
            let below = agenda.last().map_or(Some(H2::SEED), |e| e.hash);
            agenda.push(Entry {
                name: t.name,
                args: start,
                argc: t.args.len() as u16,
                primitive: t.primitive,
                parent: NONE,
                hash: task_hash(&store, below, t.name, &tasks[start as usize..]),
            });
        }
        let mut dynamic = vec![false; syms.table_count()];
        for op in &dom.operators {
            for a in op.add.iter().chain(&op.delete) {
                dynamic[a.table as usize] = true;
            }
        }
        Planner {
            dom,
            syms,
            methods_of,
            operator_of,
            axioms_of,
            store,
            state,
            tasks,
            agenda,
            plan: Vec::new(),
            tree: Vec::new(),
            cost: 0.0,
            scratch: Vec::new(),
            limits: Limits::default(),
            stats: SearchStats::default(),
            error: None,
            axiom_nesting: 0,
            counting: false,
            memo_on: false,
            memo: CountMemo::new(dynamic),
            deep: 0,
            query_key: QueryKey::default(),
        }
    }

    /// Runs the search, handing every plan to `on_plan` as it is found.
    pub fn run(&mut self, limits: &Limits, mut on_plan: impl FnMut(&PlanView) -> Flow) -> Result<SearchStats> {
        self.search(limits, false, false, &mut on_plan)
    }

    /// Counts the plans without handing them out: the number of plans
    /// [`Planner::run`] would stream under the same limits (each plan once;
    /// `max_plans` and `max_depth` apply alike; a search error is an error
    /// here too). Plans, step arguments and decomposition trees are not
    /// recorded, and the count of every node is memoized (see `memo` in
    /// `docs/htn.md`): a node equivalent to one already searched is counted
    /// from the memo instead of searched again, so `reductions` can be far
    /// below `plans`. Memory is bounded by the memo's caps, whatever the
    /// count.
    pub fn count(&mut self, limits: &Limits) -> Result<SearchStats> {
        self.memo.reset();
        self.search(limits, true, true, &mut |_| Flow::Continue)
    }

    /// Counts the plans by visiting every one of them: [`Planner::count`]
    /// without the memo (the same search as [`Planner::run`], with nothing
    /// recorded). For comparison and measurement.
    pub fn count_exhaustive(&mut self, limits: &Limits) -> Result<SearchStats> {
        self.search(limits, true, false, &mut |_| Flow::Continue)
    }

    /// Bytes held by the count memo.
    pub fn memo_bytes(&self) -> usize {
        self.memo.bytes()
    }

    fn search(
        &mut self,
        limits: &Limits,
        counting: bool,
        memo: bool,
        on_plan: &mut dyn FnMut(&PlanView) -> Flow,
    ) -> Result<SearchStats> {
        self.limits = limits.clone();
        self.stats = SearchStats::default();
        self.error = None;
        self.counting = counting;
        self.memo_on = counting && memo;
        self.deep = 0;
        self.seek(0, on_plan);
        self.stats.memo_hits = if self.memo_on { self.memo.hits } else { 0 };
        self.memo.frames.clear();
        self.memo_on = false;
        self.counting = false;
        match self.error.take() {
            Some(e) => Err(Error::invalid(format!("planning failed: {e}"))),
            None => Ok(self.stats.clone()),
        }
    }

    /// The first plan, if any.
    pub fn first_plan(&mut self) -> Result<Option<Plan>> {
        let mut out = None;
        self.run(&Limits::default(), |v| {
            out = Some(v.to_plan());
            Flow::Stop
        })?;
        Ok(out)
    }

    /// Every plan, collected (up to `limits.max_plans`).
    pub fn all_plans(&mut self, limits: &Limits) -> Result<Vec<Plan>> {
        let mut out = Vec::new();
        self.run(limits, |v| {
            out.push(v.to_plan());
            Flow::Continue
        })?;
        Ok(out)
    }

    pub fn symbols(&self) -> &Symbols {
        self.syms
    }

    #[inline]
    fn mark(&self) -> Mark {
        Mark {
            store: self.store.mark(),
            state: self.state.mark(),
            tasks: self.tasks.len(),
            agenda: self.agenda.len(),
            plan: self.plan.len(),
            tree: self.tree.len(),
            cost: self.cost,
        }
    }

    #[inline]
    fn undo(&mut self, m: &Mark) {
        self.state.undo(m.state);
        self.store.undo(m.store);
        self.tasks.truncate(m.tasks);
        self.agenda.truncate(m.agenda);
        self.plan.truncate(m.plan);
        self.tree.truncate(m.tree);
        self.cost = m.cost;
    }

    fn fail(&mut self, msg: String) -> Flow {
        if self.error.is_none() {
            self.error = Some(msg);
        }
        Flow::Stop
    }

    fn seek(&mut self, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        if self.memo_on {
            self.deep = self.deep.max(depth);
            if let Some(&Entry { primitive: false, hash: Some(h), .. }) = self.agenda.last() {
                if depth < self.limits.max_depth {
                    return self.seek_memo(h, depth, out);
                }
            }
        }
        self.seek_node(depth, out)
    }

    /// A node with a ground task list and a compound task first, in count
    /// mode: its count from the memo, or searched and stored.
    fn seek_memo(&mut self, h: H2, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        if let Lookup::Hit { count, extent, fp } = self.memo.lookup(h, &self.state, &self.store) {
            if depth + (extent as usize) < self.limits.max_depth {
                self.memo.hits += 1;
                self.memo.log_footprint(fp);
                self.deep = self.deep.max(depth + extent as usize);
                self.stats.plans = self.stats.plans.saturating_add(count);
                if self.limits.max_plans.is_some_and(|m| self.stats.plans >= m) {
                    self.stats.plans = self.limits.max_plans.unwrap_or(self.stats.plans);
                    self.stats.stopped = true;
                    return Flow::Stop;
                }
                return Flow::Continue;
            }
        }
        self.memo.push(self.stats.plans, self.deep, self.stats.depth_cut);
        self.deep = depth;
        self.stats.depth_cut = false;
        let r = self.seek_node(depth, out);
        let (f, fp) = self.memo.pop();
        if let Some(fp) = fp {
            if r == Flow::Continue && !self.stats.depth_cut && self.error.is_none() {
                let extent = (self.deep - depth) as u32;
                self.memo.store(h, fp, &self.state, &self.store, self.stats.plans - f.plans, extent);
            }
        }
        self.deep = self.deep.max(f.deep);
        self.stats.depth_cut |= f.cut;
        r
    }

    fn seek_node(&mut self, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        let Some(e) = self.agenda.pop() else { return self.found(out) };
        let r = if depth >= self.limits.max_depth {
            self.stats.depth_cut = true;
            Flow::Continue
        } else if e.primitive {
            self.reduce_operator(e, depth, out)
        } else {
            self.reduce_method(e, depth, out)
        };
        self.agenda.push(e);
        r
    }

    fn found(&mut self, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        self.stats.plans += 1;
        let f = if self.counting { Flow::Continue } else { out(&PlanView { p: self }) };
        if f == Flow::Stop || self.limits.max_plans.is_some_and(|m| self.stats.plans >= m) {
            self.stats.stopped = true;
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn reduce_operator(&mut self, e: Entry, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        let oi = self.operator_of[e.name as usize];
        if oi == NONE {
            return self.fail(format!("undefined operator {}", self.syms.name(e.name)));
        }
        let op: &'d Operator = &self.dom.operators[oi as usize];
        if op.params.len() != e.argc as usize {
            return Flow::Continue;
        }
        if (0..e.argc as usize).any(|i| !self.match_param(&op.params[i], self.tasks[e.args as usize + i])) {
            return Flow::Continue;
        }
        let m = self.mark();
        let base = self.store.frame(op.nvars);
        for i in 0..e.argc as usize {
            let v = self.tasks[e.args as usize + i];
            if !self.store.match_pat(&op.params[i], base, v) {
                self.undo(&m);
                return Flow::Continue;
            }
        }
        if matches!(op.pre, Cond::True) {
            let r = self.apply(op, base, e, depth, out);
            self.undo(&m);
            return r;
        }
        let mut result = None;
        self.sat(&op.pre, base, &mut |p| {
            result = Some(p.apply(op, base, e, depth, out));
            Flow::Stop
        });
        self.undo(&m);
        if self.error.is_some() {
            return Flow::Stop;
        }
        result.unwrap_or(Flow::Continue)
    }

    /// Quick rejection test used before allocating a frame: the pattern's
    /// constants and list shape against the value, without binding.
    #[inline]
    fn match_param(&self, p: &Pat, v: Val) -> bool {
        match (p, self.store.deref(v)) {
            (Pat::Var(_), _) | (_, Val::Var(_)) => true,
            (Pat::Sym(a), Val::Sym(b)) => *a == b,
            (Pat::Num(a), Val::Num(b)) => *a == b,
            (Pat::Nil, Val::Nil) => true,
            (Pat::Cons(h, t), Val::Cons(c)) => {
                let (vh, vt) = self.store.cell(c);
                self.match_param(h, vh) && self.match_param(t, vt)
            }
            _ => false,
        }
    }

    fn apply(
        &mut self,
        op: &'d Operator,
        base: u32,
        e: Entry,
        depth: usize,
        out: &mut dyn FnMut(&PlanView) -> Flow,
    ) -> Flow {
        let c = match self.eval(&op.cost, base) {
            Ok(v) => match self.store.deref(v) {
                Val::Num(c) => c,
                other => {
                    let t = self.store.to_term(other, self.syms);
                    return self.fail(format!("operator {}: cost {t} is not a number", self.syms.name(op.name)));
                }
            },
            Err(msg) => return self.fail(msg),
        };
        for a in &op.delete {
            if let Err(msg) = self.effect(op, a, base, false) {
                return self.fail(msg);
            }
        }
        for a in &op.add {
            if let Err(msg) = self.effect(op, a, base, true) {
                return self.fail(msg);
            }
        }
        if !self.counting {
            let start = self.tasks.len() as u32;
            for i in 0..e.argc as usize {
                let v = self.tasks[e.args as usize + i];
                let v = self.store.resolve(v);
                self.tasks.push(v);
            }
            self.tree.push(Node { parent: e.parent, name: e.name, args: start, argc: e.argc, method: NONE, branch: 0 });
            self.plan.push(Step { name: e.name, args: start, argc: e.argc, cost: c });
        }
        self.cost += c;
        self.stats.reductions += 1;
        self.seek(depth + 1, out)
    }

    fn effect(
        &mut self,
        op: &Operator,
        a: &super::domain::AtomPat,
        base: u32,
        add: bool,
    ) -> std::result::Result<(), String> {
        let mut vals = std::mem::take(&mut self.scratch);
        vals.clear();
        for p in &a.args {
            let v = self.store.inst(p, base);
            let v = self.store.resolve(v);
            if !self.store.is_ground(v) {
                self.scratch = vals;
                return Err(format!(
                    "{}: operator {} {} a non-ground atom of {} (an unbound variable)",
                    a.pos,
                    self.syms.name(op.name),
                    if add { "adds" } else { "deletes" },
                    self.syms.name(a.pred)
                ));
            }
            vals.push(v);
        }
        let store = &self.store;
        if add {
            self.state.add(a.table, &vals, |x, y| store.equal(x, y));
        } else {
            self.state.delete(a.table, &vals, |x, y| store.equal(x, y));
        }
        self.scratch = vals;
        Ok(())
    }

    fn reduce_method(&mut self, e: Entry, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        let ms: &'d [usize] = self.methods_of[e.name as usize];
        if ms.is_empty() {
            return self.fail(format!("undefined task {}: no method", self.syms.name(e.name)));
        }
        for &mi in ms {
            let method: &'d Method = &self.dom.methods[mi];
            if method.params.len() != e.argc as usize {
                continue;
            }
            if (0..e.argc as usize).any(|i| !self.match_param(&method.params[i], self.tasks[e.args as usize + i])) {
                continue;
            }
            let m = self.mark();
            let base = self.store.frame(method.nvars);
            let ok = (0..e.argc as usize).all(|i| {
                let v = self.tasks[e.args as usize + i];
                self.store.match_pat(&method.params[i], base, v)
            });
            if ok {
                for (bi, br) in method.branches.iter().enumerate() {
                    if matches!(br.pre, Cond::True) {
                        let r = self.expand(mi, bi, br, base, e, depth, out);
                        if r == Flow::Stop {
                            self.undo(&m);
                            return Flow::Stop;
                        }
                        break;
                    }
                    let mut any = false;
                    let r = self.sat(&br.pre, base, &mut |p| {
                        any = true;
                        p.expand(mi, bi, br, base, e, depth, out)
                    });
                    if r == Flow::Stop {
                        self.undo(&m);
                        return Flow::Stop;
                    }
                    if any {
                        break;
                    }
                }
            }
            self.undo(&m);
        }
        Flow::Continue
    }

    #[allow(clippy::too_many_arguments)]
    fn expand(
        &mut self,
        mi: usize,
        bi: usize,
        br: &'d Branch,
        base: u32,
        e: Entry,
        depth: usize,
        out: &mut dyn FnMut(&PlanView) -> Flow,
    ) -> Flow {
        let m = self.mark();
        let node = if self.counting {
            NONE
        } else {
            self.tree.push(Node {
                parent: e.parent,
                name: e.name,
                args: e.args,
                argc: e.argc,
                method: mi as u32,
                branch: bi as u16,
            });
            self.tree.len() as u32 - 1
        };
        for t in br.tasks.iter().rev() {
            let start = self.tasks.len() as u32;
            for a in &t.args {
                let v = self.store.inst(a, base);
                self.tasks.push(v);
            }
            let hash = if self.memo_on {
                let below = self.agenda.last().map_or(Some(H2::SEED), |e| e.hash);
                task_hash(&self.store, below, t.name, &self.tasks[start as usize..])
            } else {
                None
            };
            self.agenda.push(Entry {
                name: t.name,
                args: start,
                argc: t.args.len() as u16,
                primitive: t.primitive,
                parent: node,
                hash,
            });
        }
        self.stats.reductions += 1;
        let r = self.seek(depth + 1, out);
        self.undo(&m);
        r
    }

    /// Calls `k` once per satisfier of `c` (frame `base`), with the bindings
    /// in place; every binding is undone before returning.
    fn sat(&mut self, c: &'d Cond, base: u32, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        match c {
            Cond::True => k(self),
            Cond::Atom(a) => self.sat_atom(a, base, k),
            Cond::And(cs) => self.sat_all(cs, base, k),
            Cond::Or(cs) => {
                for c in cs {
                    if self.sat(c, base, k) == Flow::Stop {
                        return Flow::Stop;
                    }
                }
                Flow::Continue
            }
            Cond::Not(c) => {
                let found = self.holds(c, base);
                if self.error.is_some() {
                    return Flow::Stop;
                }
                if found {
                    Flow::Continue
                } else {
                    k(self)
                }
            }
            Cond::Imply(a, b) | Cond::Forall(a, b) => {
                let mut violated = false;
                self.sat(a, base, &mut |p| {
                    if p.holds(b, base) {
                        Flow::Continue
                    } else {
                        violated = true;
                        Flow::Stop
                    }
                });
                if self.error.is_some() {
                    return Flow::Stop;
                }
                if violated {
                    Flow::Continue
                } else {
                    k(self)
                }
            }
            Cond::Assign(slot, e) => match self.eval(e, base) {
                Err(msg) => self.fail(msg),
                Ok(v) => {
                    let m = self.store.mark();
                    let r = if self.store.unify(Val::Var(base + *slot as u32), v) { k(self) } else { Flow::Continue };
                    self.store.undo(m);
                    r
                }
            },
            Cond::Call(e) => match self.eval(e, base) {
                Err(msg) => self.fail(msg),
                Ok(v) => {
                    if self.truthy(v) {
                        k(self)
                    } else {
                        Flow::Continue
                    }
                }
            },
            Cond::First(c) => {
                let mut res = None;
                self.sat(c, base, &mut |p| {
                    res = Some(k(p));
                    Flow::Stop
                });
                if self.error.is_some() {
                    return Flow::Stop;
                }
                res.unwrap_or(Flow::Continue)
            }
        }
    }

    /// True if `c` has a satisfier (bindings undone).
    fn holds(&mut self, c: &'d Cond, base: u32) -> bool {
        let mut found = false;
        self.sat(c, base, &mut |_| {
            found = true;
            Flow::Stop
        });
        found
    }

    fn sat_all(&mut self, cs: &'d [Cond], base: u32, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        match cs {
            [] => k(self),
            [c] => self.sat(c, base, k),
            [c, rest @ ..] => self.sat(c, base, &mut |p| p.sat_all(rest, base, k)),
        }
    }

    /// Logs a query of a changing table in the count memo's open frames.
    fn log_query(&mut self, a: &super::domain::AtomPat, base: u32) {
        if a.args.len() > 64 {
            self.memo.frames.iter_mut().for_each(|f| f.ok = false);
            return;
        }
        let mut key = std::mem::take(&mut self.query_key);
        key.table = a.table;
        key.syms.clear();
        key.read = 0;
        for (i, p) in a.args.iter().enumerate() {
            match p {
                Pat::Sym(s) => key.syms.push((i as u16, *s)),
                Pat::Var(v) => match self.store.deref(Val::Var(base + *v as u32)) {
                    Val::Sym(s) => key.syms.push((i as u16, s)),
                    Val::Var(_) if a.unread & (1 << i) != 0 => {}
                    _ => key.read |= 1 << i,
                },
                _ => key.read |= 1 << i,
            }
        }
        self.memo.log_query(&key);
        self.query_key = key;
    }

    fn sat_atom(&mut self, a: &'d super::domain::AtomPat, base: u32, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        let t = a.table;
        if self.memo_on && !self.memo.frames.is_empty() && self.memo.dynamic[t as usize] {
            self.log_query(a, base);
        }
        let cand = {
            let store = &self.store;
            let known = a.args.iter().enumerate().filter_map(|(i, p)| match p {
                Pat::Sym(s) => Some((i, *s)),
                Pat::Var(v) => store.as_sym(Val::Var(base + *v as u32)).map(|s| (i, s)),
                _ => None,
            });
            self.state.candidates(t, known)
        };
        for j in 0..cand.len() {
            let id = self.state.cand_at(t, cand, j);
            if !self.state.alive(t, id) {
                continue;
            }
            let m = self.store.mark();
            let mut ok = true;
            for (i, p) in a.args.iter().enumerate() {
                let v = self.state.fact(t, id)[i];
                if !self.store.match_pat(p, base, v) {
                    ok = false;
                    break;
                }
            }
            let r = if ok { k(self) } else { Flow::Continue };
            self.store.undo(m);
            if r == Flow::Stop {
                return Flow::Stop;
            }
        }
        let axs: &'d [usize] = self.axioms_of[t as usize];
        for &ai in axs {
            let ax: &'d Axiom = &self.dom.axioms[ai];
            if self.sat_axiom(a, base, ax, k) == Flow::Stop {
                return Flow::Stop;
            }
        }
        Flow::Continue
    }

    fn sat_axiom(
        &mut self,
        a: &'d super::domain::AtomPat,
        base: u32,
        ax: &'d Axiom,
        k: &mut dyn FnMut(&mut Self) -> Flow,
    ) -> Flow {
        if self.axiom_nesting >= MAX_AXIOM_NESTING {
            return self.fail(format!("{}: axiom recursion deeper than {MAX_AXIOM_NESTING}", ax.pos));
        }
        let m = self.store.mark();
        let b2 = self.store.frame(ax.nvars);
        let mut ok = true;
        for (i, p) in a.args.iter().enumerate() {
            let v = self.store.inst(p, base);
            if !self.store.match_pat(&ax.head.args[i], b2, v) {
                ok = false;
                break;
            }
        }
        let mut r = Flow::Continue;
        if ok {
            self.axiom_nesting += 1;
            for (_, body) in &ax.branches {
                let mut any = false;
                r = self.sat(body, b2, &mut |p| {
                    any = true;
                    p.axiom_nesting -= 1;
                    let r = k(p);
                    p.axiom_nesting += 1;
                    r
                });
                if r == Flow::Stop || any {
                    break;
                }
            }
            self.axiom_nesting -= 1;
        }
        self.store.undo(m);
        r
    }

    #[inline]
    fn truthy(&self, v: Val) -> bool {
        !matches!(self.store.deref(v), Val::Nil)
    }

    fn boolean(b: bool) -> Val {
        if b {
            Val::Sym(SYM_T)
        } else {
            Val::Nil
        }
    }

    fn num(&mut self, e: &Expr, base: u32, f: Func, pos: super::sexpr::Pos) -> std::result::Result<f64, String> {
        let v = self.eval(e, base)?;
        match self.store.deref(v) {
            Val::Num(n) => Ok(n),
            other => {
                let t = self.store.to_term(other, self.syms);
                Err(format!("{pos}: {f:?} expects numbers, found {t}"))
            }
        }
    }

    fn eval(&mut self, e: &Expr, base: u32) -> std::result::Result<Val, String> {
        let (f, args, pos) = match e {
            Expr::Term(p) => return Ok(self.store.inst(p, base)),
            Expr::App(f, args, pos) => (*f, args, *pos),
        };
        let arity = |n: usize| -> std::result::Result<(), String> {
            if args.len() == n {
                Ok(())
            } else {
                Err(format!("{pos}: {f:?} expects {n} argument(s), found {}", args.len()))
            }
        };
        Ok(match f {
            Func::Add | Func::Mul => {
                let mut acc = if f == Func::Add { 0.0 } else { 1.0 };
                for a in args {
                    let x = self.num(a, base, f, pos)?;
                    acc = if f == Func::Add { acc + x } else { acc * x };
                }
                Val::Num(acc)
            }
            Func::Sub | Func::Div => {
                if args.is_empty() {
                    return Err(format!("{pos}: {f:?} expects at least one argument"));
                }
                let first = self.num(&args[0], base, f, pos)?;
                let mut acc = if args.len() == 1 {
                    if f == Func::Sub {
                        -first
                    } else {
                        1.0 / first
                    }
                } else {
                    first
                };
                for a in &args[1..] {
                    let x = self.num(a, base, f, pos)?;
                    if f == Func::Div && x == 0.0 {
                        return Err(format!("{pos}: division by zero"));
                    }
                    acc = if f == Func::Sub { acc - x } else { acc / x };
                }
                Val::Num(acc)
            }
            Func::Lt | Func::Le | Func::Gt | Func::Ge | Func::NumEq => {
                if args.len() < 2 {
                    return Err(format!("{pos}: {f:?} expects at least two arguments"));
                }
                let mut prev = self.num(&args[0], base, f, pos)?;
                let mut ok = true;
                for a in &args[1..] {
                    let x = self.num(a, base, f, pos)?;
                    ok &= match f {
                        Func::Lt => prev < x,
                        Func::Le => prev <= x,
                        Func::Gt => prev > x,
                        Func::Ge => prev >= x,
                        _ => prev == x,
                    };
                    prev = x;
                }
                Self::boolean(ok)
            }
            Func::NumNe => {
                arity(2)?;
                let (a, b) = (self.num(&args[0], base, f, pos)?, self.num(&args[1], base, f, pos)?);
                Self::boolean(a != b)
            }
            Func::Equal => {
                arity(2)?;
                let (a, b) = (self.eval(&args[0], base)?, self.eval(&args[1], base)?);
                Self::boolean(self.store.equal(a, b))
            }
            Func::Min | Func::Max => {
                if args.is_empty() {
                    return Err(format!("{pos}: {f:?} expects at least one argument"));
                }
                let mut acc = self.num(&args[0], base, f, pos)?;
                for a in &args[1..] {
                    let x = self.num(a, base, f, pos)?;
                    acc = if f == Func::Min { acc.min(x) } else { acc.max(x) };
                }
                Val::Num(acc)
            }
            Func::Abs => {
                arity(1)?;
                Val::Num(self.num(&args[0], base, f, pos)?.abs())
            }
            Func::Not => {
                arity(1)?;
                let v = self.eval(&args[0], base)?;
                Self::boolean(!self.truthy(v))
            }
            Func::List => {
                let mut vals = Vec::with_capacity(args.len());
                for a in args {
                    vals.push(self.eval(a, base)?);
                }
                vals.into_iter().rev().fold(Val::Nil, |tail, h| self.store.cons(h, tail))
            }
            Func::Cons => {
                arity(2)?;
                let (h, t) = (self.eval(&args[0], base)?, self.eval(&args[1], base)?);
                self.store.cons(h, t)
            }
            Func::First | Func::Rest => {
                arity(1)?;
                let v = self.eval(&args[0], base)?;
                match self.store.deref(v) {
                    Val::Cons(c) => {
                        let (h, t) = self.store.cell(c);
                        if f == Func::First {
                            h
                        } else {
                            t
                        }
                    }
                    Val::Nil => Val::Nil,
                    other => {
                        let t = self.store.to_term(other, self.syms);
                        return Err(format!("{pos}: {f:?} expects a list, found {t}"));
                    }
                }
            }
            Func::Member | Func::Length => {
                let (x, list) = if f == Func::Member {
                    arity(2)?;
                    (Some(self.eval(&args[0], base)?), self.eval(&args[1], base)?)
                } else {
                    arity(1)?;
                    (None, self.eval(&args[0], base)?)
                };
                let mut cur = self.store.deref(list);
                let mut n = 0.0;
                while let Val::Cons(c) = cur {
                    let (h, t) = self.store.cell(c);
                    if x.is_some_and(|x| self.store.equal(x, h)) {
                        return Ok(Val::Sym(SYM_T));
                    }
                    n += 1.0;
                    cur = self.store.deref(t);
                }
                if f == Func::Member {
                    Val::Nil
                } else {
                    Val::Num(n)
                }
            }
        })
    }
}

impl PlanView<'_, '_> {
    /// Number of operator instances in the plan.
    pub fn len(&self) -> usize {
        self.p.plan.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.plan.is_empty()
    }

    pub fn cost(&self) -> f64 {
        self.p.cost
    }

    /// Operator name and arguments of step `i`.
    pub fn step(&self, i: usize) -> (Sym, &[Val]) {
        let s = self.p.plan[i];
        (s.name, &self.p.tasks[s.args as usize..s.args as usize + s.argc as usize])
    }

    /// The symbol a value stands for, if it is one.
    pub fn sym(&self, v: Val) -> Option<Sym> {
        self.p.store.as_sym(v)
    }

    pub fn symbols(&self) -> &Symbols {
        self.p.syms
    }

    fn atom(&self, name: Sym, args: u32, argc: u16) -> Atom {
        let vals = &self.p.tasks[args as usize..args as usize + argc as usize];
        Atom::new(self.p.syms.name(name), vals.iter().map(|v| self.p.store.to_term(*v, self.p.syms)).collect())
    }

    /// An owned copy of the plan with its decomposition tree.
    pub fn to_plan(&self) -> Plan {
        let p = self.p;
        let steps = p.plan.iter().map(|s| self.atom(s.name, s.args, s.argc)).collect();
        let step_costs = p.plan.iter().map(|s| s.cost).collect();
        let mut tree: Vec<TreeNode> = p
            .tree
            .iter()
            .map(|n| TreeNode {
                task: self.atom(n.name, n.args, n.argc),
                method: (n.method != NONE).then(|| {
                    let m = &p.dom.methods[n.method as usize];
                    (p.syms.name(m.task).to_string(), m.branches[n.branch as usize].name.clone())
                }),
                parent: (n.parent != NONE).then_some(n.parent as usize),
                children: Vec::new(),
            })
            .collect();
        for i in 0..tree.len() {
            if let Some(par) = tree[i].parent {
                tree[par].children.push(i);
            }
        }
        Plan { steps, step_costs, cost: p.cost, tree }
    }
}

/// The hash of a task list: `below` (the tasks under it) extended with one
/// task; `None` if `below` is or the task's arguments are not ground.
fn task_hash(store: &Store, below: Option<H2>, name: Sym, args: &[Val]) -> Option<H2> {
    let mut h = below?;
    h.add(name as u64 | (args.len() as u64) << 32);
    args.iter().all(|v| hash_val(store, *v, &mut h)).then_some(h)
}

/// Runs `f` on a thread with a stack of `bytes` (deep plans recurse deeply).
pub fn with_stack<T: Send>(bytes: usize, f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(bytes)
            .spawn_scoped(s, f)
            .expect("cannot spawn the planner thread")
            .join()
            .unwrap_or_else(|e| std::panic::resume_unwind(e))
    })
}
