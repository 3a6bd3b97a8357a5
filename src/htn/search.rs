//! Depth-first HTN search with SHOP2 semantics.
//!
//! - A task with no predecessor is reduced: in a totally ordered network,
//!   the first; in a partially ordered one (`:unordered` parts), every top
//!   task in turn is an alternative, except that an `:immediate` one is
//!   chosen first, and after a method's reduction one of its own top tasks
//!   is reduced next (SHOP2's rule). A primitive task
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
//! - Effects are computed in the state before the operator (`forall`
//!   effects, variables standing for atom lists), deletions applied, then
//!   additions; the operator fails if a protected atom no longer holds.
//!
//! Plans are streamed to a callback, each once, while the search runs: the
//! search keeps only the current path (state changes, bindings, plan prefix
//! and decomposition tree on trails undone on backtracking), so its memory is
//! bounded by the depth of the search, not by the number of plans.

use super::domain::{AtomPat, Axiom, Branch, Cond, Domain, Effect, Expr, Func, Method, Net, Operator, Problem};
use super::memo::{hash_val, CountMemo, Lookup, QueryKey, H2};
use super::network::{NetMark, Network, END};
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
    /// partial order: the task's id in the network (else `NONE`)
    id: u32,
    /// partial order: chosen before the other top tasks
    immediate: bool,
}

/// The arguments of a query: patterns in a frame, or values.
#[derive(Clone, Copy)]
enum Args<'a> {
    Pat(&'a [Pat], u32),
    Val(&'a [Val]),
}

impl Args<'_> {
    fn len(&self) -> usize {
        match self {
            Args::Pat(ps, _) => ps.len(),
            Args::Val(vs) => vs.len(),
        }
    }
}

/// An effect computed before it is applied: table, arguments exported
/// (`Store::export`) at `start..start + len` of the effect buffer.
#[derive(Debug, Clone, Copy)]
struct PendingEffect {
    table: u32,
    start: u32,
    len: u32,
    add: bool,
    protect: bool,
}

/// A protected atom: table, arguments in the value arena, how many times
/// protected.
#[derive(Debug, Clone, Copy)]
struct Protection {
    table: u32,
    args: u32,
    argc: u16,
    count: u32,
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
    net: NetMark,
    ptasks: usize,
    topv: usize,
    root: u32,
    top: (u32, u32),
    prot: usize,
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
    /// The network has unordered parts: tasks are chosen among its top tasks.
    po: bool,
    net: Network,
    /// partial order: task entries by id
    ptasks: Vec<Entry>,
    /// partial order: the remaining network and its top tasks (a range of
    /// `topv`), in SHOP2's order: those left from before, then new ones
    root: u32,
    top: (u32, u32),
    topv: Vec<u32>,
    scratch_tops: Vec<u32>,
    /// protected atoms and the trail of their counts (index, former count;
    /// `u32::MAX`: pushed)
    prot: Vec<Protection>,
    prot_trail: Vec<(u32, u32)>,
    effect_buf: Vec<PendingEffect>,
    effect_vals: Vec<Val>,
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
                id: NONE,
                immediate: false,
            });
        }
        let mut dynamic = vec![false; syms.table_count()];
        for op in &dom.operators {
            mark_dynamic(op.add.iter().chain(&op.delete), &mut dynamic);
        }
        let po = dom.partial || problem.net.is_partial();
        let mut p = Planner {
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
            po,
            net: Network::default(),
            ptasks: Vec::new(),
            root: END,
            top: (0, 0),
            topv: Vec::new(),
            scratch_tops: Vec::new(),
            prot: Vec::new(),
            prot_trail: Vec::new(),
            effect_buf: Vec::new(),
            effect_vals: Vec::new(),
        };
        if po {
            p.agenda.clear();
            p.root = p.build(&problem.net, 0, NONE, END);
            let mut tops = Vec::new();
            p.net.tops(p.root, &mut tops);
            p.top = (0, tops.len() as u32);
            p.topv = tops;
        }
        p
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
        self.memo_on = counting && memo && !self.po;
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
            net: self.net.mark(),
            ptasks: self.ptasks.len(),
            topv: self.topv.len(),
            root: self.root,
            top: self.top,
            prot: self.prot_trail.len(),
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
        if self.po {
            self.net.undo(m.net);
            self.ptasks.truncate(m.ptasks);
            self.topv.truncate(m.topv);
            self.root = m.root;
            self.top = m.top;
        }
        while self.prot_trail.len() > m.prot {
            let (i, old) = self.prot_trail.pop().expect("trail longer than mark");
            if old == u32::MAX {
                self.prot.truncate(i as usize);
            } else {
                self.prot[i as usize].count = old;
            }
        }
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
        if self.po {
            return self.seek_top(depth, out);
        }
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

    /// Partial order: reduces the first `:immediate` top task, or else every
    /// top task in turn.
    fn seek_top(&mut self, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        let (start, len) = self.top;
        if len == 0 {
            return self.found(out);
        }
        if depth >= self.limits.max_depth {
            self.stats.depth_cut = true;
            return Flow::Continue;
        }
        let range = start as usize..(start + len) as usize;
        if let Some(t) = self.topv[range.clone()].iter().copied().find(|&t| self.ptasks[t as usize].immediate) {
            return self.reduce_top(t, depth, out);
        }
        for i in range {
            let t = self.topv[i];
            if self.reduce_top(t, depth, out) == Flow::Stop {
                return Flow::Stop;
            }
        }
        Flow::Continue
    }

    fn reduce_top(&mut self, t: u32, depth: usize, out: &mut dyn FnMut(&PlanView) -> Flow) -> Flow {
        let e = self.ptasks[t as usize];
        if !e.primitive {
            return self.reduce_method(e, depth, out);
        }
        let m = self.mark();
        self.advance(t, END);
        let r = self.reduce_operator(e, depth, out);
        self.undo(&m);
        r
    }

    /// Replaces top task `t` by the sequence `repl` and sets the top tasks:
    /// those still on top in their former order, then the new ones in the
    /// order written (as SHOP2 appends them).
    fn advance(&mut self, t: u32, repl: u32) {
        let root = self.net.replace(self.root, t, repl).expect("a top task is in the network");
        let mut now = std::mem::take(&mut self.scratch_tops);
        now.clear();
        self.net.tops(root, &mut now);
        let (start, len) = (self.top.0 as usize, self.top.1 as usize);
        let new_start = self.topv.len();
        for i in start..start + len {
            let x = self.topv[i];
            if x != t && now.contains(&x) {
                self.topv.push(x);
            }
        }
        for &x in &now {
            if !self.topv[start..start + len].contains(&x) {
                self.topv.push(x);
            }
        }
        self.top = (new_start as u32, (self.topv.len() - new_start) as u32);
        self.root = root;
        self.scratch_tops = now;
    }

    /// Builds the network `n` (arguments in frame `base`) in front of `tail`.
    fn build(&mut self, n: &'d Net, base: u32, parent: u32, tail: u32) -> u32 {
        match n {
            Net::Task(t) => {
                let start = self.tasks.len() as u32;
                for a in &t.args {
                    let v = self.store.inst(a, base);
                    self.tasks.push(v);
                }
                let id = self.ptasks.len() as u32;
                self.ptasks.push(Entry {
                    name: t.name,
                    args: start,
                    argc: t.args.len() as u16,
                    primitive: t.primitive,
                    parent,
                    hash: None,
                    id,
                    immediate: t.immediate,
                });
                self.net.task(id, tail)
            }
            Net::Ordered(items) => {
                let mut seq = tail;
                for it in items.iter().rev() {
                    seq = self.build(it, base, parent, seq);
                }
                seq
            }
            Net::Unordered(kids) => {
                let seqs: Vec<u32> = kids.iter().map(|k| self.build(k, base, parent, END)).collect();
                self.net.group(&seqs, tail)
            }
        }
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
            return self
                .fail(format!("undefined operator {}: no (:operator ...) in the domain", self.syms.name(e.name)));
        }
        let op: &'d Operator = &self.dom.operators[oi as usize];
        if op.params.len() != e.argc as usize {
            let name = self.syms.name(e.name);
            return self.fail(format!("operator {name} takes {} arguments, task gives {}", op.params.len(), e.argc));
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
        match self.apply_effects(op, base) {
            Err(msg) => return self.fail(msg),
            Ok(false) => return Flow::Continue,
            Ok(true) => {}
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

    /// Computes the operator's effects in the current state, then deletes,
    /// adds and updates protections; `Ok(false)` if a protected atom no
    /// longer holds (the caller undoes the changes).
    fn apply_effects(&mut self, op: &'d Operator, base: u32) -> std::result::Result<bool, String> {
        let mut buf = std::mem::take(&mut self.effect_buf);
        let mut vals = std::mem::take(&mut self.effect_vals);
        buf.clear();
        vals.clear();
        let r = self
            .pending(op, &op.delete, base, false, &mut buf, &mut vals)
            .and_then(|_| self.pending(op, &op.add, base, true, &mut buf, &mut vals))
            .and_then(|_| self.error.clone().map_or(Ok(()), Err));
        let r = r.and_then(|_| self.commit(op, &buf, &vals));
        self.effect_buf = buf;
        self.effect_vals = vals;
        r
    }

    fn commit(&mut self, op: &Operator, buf: &[PendingEffect], vals: &[Val]) -> std::result::Result<bool, String> {
        let mut args = std::mem::take(&mut self.scratch);
        for pass in [false, true] {
            for e in buf.iter().filter(|e| e.add == pass && !(pass && e.protect)) {
                args.clear();
                let mut i = e.start as usize;
                while i < (e.start + e.len) as usize {
                    let v = self.store.import(vals, &mut i);
                    args.push(v);
                }
                if e.protect {
                    self.unprotect(e.table, &args);
                    continue;
                }
                let store = &self.store;
                if e.add {
                    self.state.add(e.table, &args, |x, y| store.equal(x, y));
                } else {
                    self.state.delete(e.table, &args, |x, y| store.equal(x, y));
                }
            }
        }
        let mut ok = self.protections_hold();
        for e in buf.iter().filter(|e| e.add && e.protect) {
            if !ok {
                break;
            }
            args.clear();
            let mut i = e.start as usize;
            while i < (e.start + e.len) as usize {
                let v = self.store.import(vals, &mut i);
                args.push(v);
            }
            if !self.holds_vals(e.table, &args) {
                let atom = self.atom_text(e.table, &args);
                self.scratch = args;
                return Err(format!("operator {} protects {atom}, which does not hold", self.syms.name(op.name)));
            }
            self.protect(e.table, &args);
        }
        ok &= self.error.is_none();
        self.scratch = args;
        Ok(ok)
    }

    fn atom_text(&self, table: u32, args: &[Val]) -> String {
        let pred = self.syms.name(self.syms.table_key(table).0).to_string();
        Atom::new(pred, args.iter().map(|v| self.store.to_term(*v, self.syms)).collect()).to_string()
    }

    /// Appends the effects `effs` of `op` to `buf` (arguments exported to `vals`).
    #[allow(clippy::too_many_arguments)]
    fn pending(
        &mut self,
        op: &'d Operator,
        effs: &'d [Effect],
        base: u32,
        add: bool,
        buf: &mut Vec<PendingEffect>,
        vals: &mut Vec<Val>,
    ) -> std::result::Result<(), String> {
        let verb = if add { "adds" } else { "deletes" };
        for eff in effs {
            match eff {
                Effect::Atom(a) | Effect::Protect(a) => {
                    let start = vals.len() as u32;
                    for p in &a.args {
                        let v = self.store.inst(p, base);
                        if !self.store.export(v, vals) {
                            return Err(format!(
                                "{}: operator {} {verb} a non-ground atom of {} (an unbound variable)",
                                a.pos,
                                self.syms.name(op.name),
                                self.syms.name(a.pred)
                            ));
                        }
                    }
                    let protect = matches!(eff, Effect::Protect(_));
                    let len = vals.len() as u32 - start;
                    buf.push(PendingEffect { table: a.table, start, len, add, protect });
                }
                Effect::Forall(c, inner) => {
                    let mut err = None;
                    self.sat(c, base, &mut |p| match p.pending(op, inner, base, add, buf, vals) {
                        Ok(()) => Flow::Continue,
                        Err(m) => {
                            err = Some(m);
                            Flow::Stop
                        }
                    });
                    if let Some(m) = err {
                        return Err(m);
                    }
                }
                Effect::ProtectVar(slot, pos) => {
                    let atom = self.store.deref(Val::Var(base + *slot as u32));
                    self.pending_value(op, atom, *pos, add, true, buf, vals)?;
                }
                Effect::Var(slot, pos) => {
                    let list = self.store.deref(Val::Var(base + *slot as u32));
                    let mut cur = list;
                    while let Val::Cons(c) = cur {
                        let (atom, rest) = self.store.cell(c);
                        self.pending_value(op, atom, *pos, add, false, buf, vals)?;
                        cur = self.store.deref(rest);
                    }
                    if cur != Val::Nil {
                        let t = self.store.to_term(list, self.syms);
                        return Err(format!(
                            "{pos}: operator {} {verb} {t}, which is not a list of atoms",
                            self.syms.name(op.name)
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// One atom of a variable effect list: `(pred args..)` or `(:protection (pred args..))`.
    #[allow(clippy::too_many_arguments)]
    fn pending_value(
        &mut self,
        op: &Operator,
        atom: Val,
        pos: super::sexpr::Pos,
        add: bool,
        mut protect: bool,
        buf: &mut Vec<PendingEffect>,
        vals: &mut Vec<Val>,
    ) -> std::result::Result<(), String> {
        let (mut pred, mut args) = self.value_atom(atom).ok_or_else(|| {
            let t = self.store.to_term(atom, self.syms);
            format!("{pos}: operator {}: {t} is not an atom", self.syms.name(op.name))
        })?;
        if !protect && self.syms.name(pred) == ":protection" && args.len() == 1 {
            (pred, args) = self.value_atom(args[0]).ok_or_else(|| format!("{pos}: (:protection x) needs an atom"))?;
            protect = true;
        }
        let Some(table) = self.syms.find_table(pred, args.len()) else {
            if add {
                return Err(format!(
                    "{pos}: operator {} adds an atom of {}/{}, a predicate the domain and problem never mention",
                    self.syms.name(op.name),
                    self.syms.name(pred),
                    args.len()
                ));
            }
            return Ok(());
        };
        let start = vals.len() as u32;
        for a in &args {
            if !self.store.export(*a, vals) {
                return Err(format!(
                    "{pos}: operator {}: a non-ground atom (an unbound variable)",
                    self.syms.name(op.name)
                ));
            }
        }
        let len = vals.len() as u32 - start;
        buf.push(PendingEffect { table, start, len, add, protect });
        Ok(())
    }

    /// A value `(pred args..)` as its predicate and arguments.
    fn value_atom(&self, v: Val) -> Option<(Sym, Vec<Val>)> {
        let Val::Cons(c) = self.store.deref(v) else { return None };
        let (h, mut cur) = self.store.cell(c);
        let pred = self.store.as_sym(h)?;
        let mut args = Vec::new();
        while let Val::Cons(c) = self.store.deref(cur) {
            let (a, rest) = self.store.cell(c);
            args.push(a);
            cur = rest;
        }
        (self.store.deref(cur) == Val::Nil).then_some((pred, args))
    }

    fn find_protection(&self, table: u32, args: &[Val]) -> Option<usize> {
        self.prot.iter().position(|p| {
            p.count > 0
                && p.table == table
                && self.tasks[p.args as usize..p.args as usize + p.argc as usize]
                    .iter()
                    .zip(args)
                    .all(|(a, b)| self.store.equal(*a, *b))
        })
    }

    fn protect(&mut self, table: u32, args: &[Val]) {
        if let Some(i) = self.find_protection(table, args) {
            self.prot_trail.push((i as u32, self.prot[i].count));
            self.prot[i].count += 1;
            return;
        }
        let start = self.tasks.len() as u32;
        self.tasks.extend_from_slice(args);
        self.prot_trail.push((self.prot.len() as u32, u32::MAX));
        self.prot.push(Protection { table, args: start, argc: args.len() as u16, count: 1 });
    }

    fn unprotect(&mut self, table: u32, args: &[Val]) {
        if let Some(i) = self.find_protection(table, args) {
            self.prot_trail.push((i as u32, self.prot[i].count));
            self.prot[i].count -= 1;
        }
    }

    /// True if every protected atom holds.
    fn protections_hold(&mut self) -> bool {
        if self.prot.is_empty() {
            return true;
        }
        if self.memo_on {
            self.memo.frames.iter_mut().for_each(|f| f.ok = false);
        }
        for i in 0..self.prot.len() {
            let p = self.prot[i];
            if p.count == 0 {
                continue;
            }
            let args: Vec<Val> = self.tasks[p.args as usize..p.args as usize + p.argc as usize].to_vec();
            if !self.holds_vals(p.table, &args) {
                return false;
            }
        }
        true
    }

    /// True if the atom of `table` with arguments `args` holds (facts or axioms).
    fn holds_vals(&mut self, table: u32, args: &[Val]) -> bool {
        let m = self.store.mark();
        let mut found = false;
        self.sat_table(table, Args::Val(args), &mut |_| {
            found = true;
            Flow::Stop
        });
        self.store.undo(m);
        found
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
        if self.po {
            let r = self.build(&br.net, base, node, END);
            let mut rtops = Vec::new();
            self.net.tops(r, &mut rtops);
            self.advance(e.id, r);
            self.stats.reductions += 1;
            // SHOP2 reduces one of the reduction's own top tasks next
            let forced = !rtops.is_empty() && !rtops.iter().any(|&x| self.ptasks[x as usize].immediate);
            let mut res = Flow::Continue;
            if forced {
                for &f in &rtops {
                    self.ptasks[f as usize].immediate = true;
                    res = self.seek(depth + 1, out);
                    self.ptasks[f as usize].immediate = false;
                    if res == Flow::Stop {
                        break;
                    }
                }
            } else {
                res = self.seek(depth + 1, out);
            }
            self.undo(&m);
            return res;
        }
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
                id: NONE,
                immediate: false,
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
            Cond::Exists(c) => {
                let found = self.holds(c, base);
                if self.error.is_some() {
                    return Flow::Stop;
                }
                if found {
                    k(self)
                } else {
                    Flow::Continue
                }
            }
            Cond::Goal(slot, pos) => {
                let v = self.store.deref(Val::Var(base + *slot as u32));
                if v == Val::Nil {
                    return k(self);
                }
                let Some((pred, args)) = self.value_atom(v) else {
                    let t = self.store.to_term(v, self.syms);
                    return self.fail(format!("{pos}: a goal variable stands for {t}, not an atom"));
                };
                if self.memo_on {
                    self.memo.frames.iter_mut().for_each(|f| f.ok = false);
                }
                match self.syms.find_table(pred, args.len()) {
                    Some(t) => self.sat_table(t, Args::Val(&args), k),
                    None => Flow::Continue,
                }
            }
            Cond::Collect { template, cond, out, distinct } => {
                self.sat_collect(template, cond, *out, *distinct, base, k)
            }
            Cond::SortBy { key, descending, cond, pos } => self.sat_sorted(key, *descending, cond, *pos, base, k),
        }
    }

    /// `setof` / `bagof`: binds `out` to the list of `template` over the
    /// satisfiers of `c`; no satisfier when there is none.
    fn sat_collect(
        &mut self,
        template: &'d Pat,
        c: &'d Cond,
        out: u16,
        distinct: bool,
        base: u32,
        k: &mut dyn FnMut(&mut Self) -> Flow,
    ) -> Flow {
        let mut flat: Vec<Val> = Vec::new();
        let mut items: Vec<(usize, usize)> = Vec::new();
        let mut unbound = false;
        self.sat(c, base, &mut |p| {
            let v = p.store.inst(template, base);
            let start = flat.len();
            if !p.store.export(v, &mut flat) {
                unbound = true;
                return Flow::Stop;
            }
            if distinct && items.iter().any(|&(a, b)| flat[a..b] == flat[start..]) {
                flat.truncate(start);
            } else {
                items.push((start, flat.len()));
            }
            Flow::Continue
        });
        if self.error.is_some() {
            return Flow::Stop;
        }
        if unbound {
            return self.fail("setof/bagof collected a term with an unbound variable".to_string());
        }
        if items.is_empty() {
            return Flow::Continue;
        }
        let m = self.store.mark();
        let mut list = Val::Nil;
        for &(a, _) in items.iter().rev() {
            let mut i = a;
            let v = self.store.import(&flat, &mut i);
            list = self.store.cons(v, list);
        }
        let r = if self.store.unify(Val::Var(base + out as u32), list) { k(self) } else { Flow::Continue };
        self.store.undo(m);
        r
    }

    /// `:sort-by`: the satisfiers of `c` in the order of `key` (stable).
    fn sat_sorted(
        &mut self,
        key: &'d Expr,
        descending: bool,
        c: &'d Cond,
        pos: super::sexpr::Pos,
        base: u32,
        k: &mut dyn FnMut(&mut Self) -> Flow,
    ) -> Flow {
        let mut keys: Vec<(f64, usize)> = Vec::new();
        let mut err = None;
        self.sat(c, base, &mut |p| {
            let v = p.eval(key, base).map(|v| p.store.deref(v));
            match v {
                Ok(Val::Num(x)) => keys.push((x, keys.len())),
                Ok(other) => {
                    let t = p.store.to_term(other, p.syms);
                    err = Some(format!("{pos}: :sort-by key {t} is not a number"));
                    return Flow::Stop;
                }
                Err(m) => {
                    err = Some(m);
                    return Flow::Stop;
                }
            }
            Flow::Continue
        });
        if let Some(m) = err {
            return self.fail(m);
        }
        if self.error.is_some() {
            return Flow::Stop;
        }
        keys.sort_by(|a, b| if descending { b.0.total_cmp(&a.0) } else { a.0.total_cmp(&b.0) });
        for (_, want) in keys {
            let mut j = 0;
            let mut r = Flow::Continue;
            self.sat(c, base, &mut |p| {
                j += 1;
                if j - 1 == want {
                    r = k(p);
                    return Flow::Stop;
                }
                Flow::Continue
            });
            if r == Flow::Stop || self.error.is_some() {
                return Flow::Stop;
            }
        }
        Flow::Continue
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
    fn log_query(&mut self, a: &AtomPat, base: u32) {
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

    fn sat_atom(&mut self, a: &'d AtomPat, base: u32, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        if self.memo_on && !self.memo.frames.is_empty() && self.memo.dynamic[a.table as usize] {
            self.log_query(a, base);
        }
        self.sat_table(a.table, Args::Pat(&a.args, base), k)
    }

    /// Calls `k` per fact and per axiom derivation of table `t` matching `args`.
    fn sat_table(&mut self, t: u32, args: Args<'_>, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        let cand = {
            let store = &self.store;
            let known = (0..args.len()).filter_map(|i| match args {
                Args::Pat(ps, base) => match &ps[i] {
                    Pat::Sym(s) => Some((i, *s)),
                    Pat::Var(v) => store.as_sym(Val::Var(base + *v as u32)).map(|s| (i, s)),
                    _ => None,
                },
                Args::Val(vs) => store.as_sym(vs[i]).map(|s| (i, s)),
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
            for i in 0..args.len() {
                let v = self.state.fact(t, id)[i];
                let matched = match args {
                    Args::Pat(ps, base) => self.store.match_pat(&ps[i], base, v),
                    Args::Val(vs) => self.store.unify(vs[i], v),
                };
                if !matched {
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
            if self.sat_axiom(args, ax, k) == Flow::Stop {
                return Flow::Stop;
            }
        }
        Flow::Continue
    }

    fn sat_axiom(&mut self, args: Args<'_>, ax: &'d Axiom, k: &mut dyn FnMut(&mut Self) -> Flow) -> Flow {
        if self.axiom_nesting >= MAX_AXIOM_NESTING {
            return self.fail(format!("{}: axiom recursion deeper than {MAX_AXIOM_NESTING}", ax.pos));
        }
        let m = self.store.mark();
        let b2 = self.store.frame(ax.nvars);
        let mut ok = true;
        for i in 0..args.len() {
            let v = match args {
                Args::Pat(ps, base) => self.store.inst(&ps[i], base),
                Args::Val(vs) => vs[i],
            };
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
            Func::Inc | Func::Dec => {
                arity(1)?;
                let x = self.num(&args[0], base, f, pos)?;
                Val::Num(if f == Func::Inc { x + 1.0 } else { x - 1.0 })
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

/// Marks the tables an operator's effects can change (a variable effect
/// list: every table).
fn mark_dynamic<'a>(effs: impl Iterator<Item = &'a Effect>, dynamic: &mut [bool]) {
    for e in effs {
        match e {
            Effect::Atom(a) | Effect::Protect(a) => dynamic[a.table as usize] = true,
            Effect::Forall(_, inner) => mark_dynamic(inner.iter(), dynamic),
            Effect::Var(..) => dynamic.iter_mut().for_each(|d| *d = true),
            Effect::ProtectVar(..) => {}
        }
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
