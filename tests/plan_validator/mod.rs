//! A plan validator written apart from the planner: it reads a SHOP domain
//! file's operators and axioms itself (from the s-expressions) and replays a
//! plan step by step against SHOP's operator semantics: the first satisfier
//! of the precondition, effects computed in the state before the step
//! (`forall` effects, variables standing for atom lists), deletions, then
//! additions, protections counted and checked after every step; PDDL
//! actions with their effects (`and`, `not`, `forall`, `when`). It is
//! stricter than SHOP in one way: an atom a step deletes must hold before
//! the step (a plan deleting what is not there is suspect).

use std::collections::HashMap;
use std::path::Path;

use robel::htn::{parse_sexpr, Sx, SxNode, Term};

/// A term: a symbol (or `?variable`), a number, or a list.
#[derive(Debug, Clone, PartialEq)]
pub enum T {
    S(String),
    N(f64),
    L(Vec<T>),
}

type Env = HashMap<String, T>;

impl T {
    fn from_node(n: &SxNode) -> T {
        match &n.sx {
            Sx::Sym(s) if s == "nil" => T::L(Vec::new()),
            Sx::Sym(s) => T::S(s.clone()),
            Sx::Var(v) => T::S(format!("?{v}")),
            Sx::Num(x) => T::N(*x),
            Sx::List(items, _) => T::L(items.iter().map(T::from_node).collect()),
        }
    }

    pub fn from_term(t: &Term) -> T {
        match t {
            Term::Sym(s) => T::S(s.clone()),
            Term::Num(x) => T::N(*x),
            Term::Var(v) => T::S(format!("?{v}")),
            Term::List(items, _) => T::L(items.iter().map(T::from_term).collect()),
        }
    }

    fn var(&self) -> Option<&str> {
        match self {
            T::S(s) if s.starts_with('?') => Some(s),
            _ => None,
        }
    }

    fn head(&self) -> Option<&str> {
        match self {
            T::L(v) => match v.first() {
                Some(T::S(s)) => Some(s),
                _ => None,
            },
            _ => None,
        }
    }

    fn items(&self) -> &[T] {
        match self {
            T::L(v) => v,
            _ => &[],
        }
    }

    fn subst(&self, env: &Env) -> T {
        match self {
            T::S(_) if self.var().is_some() => env.get(self.var().unwrap()).map_or(self.clone(), |v| v.subst(env)),
            T::L(v) => T::L(v.iter().map(|t| t.subst(env)).collect()),
            _ => self.clone(),
        }
    }
}

impl std::fmt::Display for T {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            T::S(s) => write!(f, "{s}"),
            T::N(x) => write!(f, "{x}"),
            T::L(v) => {
                write!(f, "(")?;
                for (i, t) in v.iter().enumerate() {
                    write!(f, "{}{t}", if i > 0 { " " } else { "" })?;
                }
                write!(f, ")")
            }
        }
    }
}

fn unify(p: &T, v: &T, env: &mut Env) -> bool {
    if let Some(x) = p.var() {
        if let Some(b) = env.get(x).cloned() {
            return unify(&b, v, env);
        }
        if let Some(y) = v.var() {
            if x == y {
                return true;
            }
        }
        env.insert(x.to_string(), v.clone());
        return true;
    }
    if v.var().is_some() {
        return unify(v, p, env);
    }
    match (p, v) {
        (T::L(a), T::L(b)) => a.len() == b.len() && a.iter().zip(b).all(|(x, y)| unify(x, y, env)),
        _ => p == v,
    }
}

struct Operator {
    head: T,
    pre: T,
    del: T,
    add: T,
    /// a PDDL action's effect (then `del` and `add` are empty)
    effect: Option<T>,
}

/// PDDL's `(?a ?b - type ..)`: the variables, and the conjunction of their
/// type atoms.
fn typed(vars: &T) -> (Vec<T>, T) {
    let (mut out, mut bounds, mut pending) = (Vec::new(), vec![T::S("and".into())], Vec::new());
    let items = vars.items();
    let mut i = 0;
    while i < items.len() {
        if items[i] == T::S("-".into()) {
            for v in pending.drain(..) {
                bounds.push(T::L(vec![items[i + 1].clone(), v]));
            }
            i += 2;
            continue;
        }
        out.push(items[i].clone());
        pending.push(items[i].clone());
        i += 1;
    }
    (out, T::L(bounds))
}

/// A domain's operators and axioms, read from its file.
pub struct Validator {
    ops: HashMap<String, Operator>,
    axioms: Vec<(T, Vec<T>)>,
    rename: std::cell::Cell<u64>,
}

fn find<'a>(nodes: &'a [SxNode], head: &str) -> Option<&'a SxNode> {
    for n in nodes {
        if let Sx::List(items, _) = &n.sx {
            if matches!(items.first().map(|h| &h.sx), Some(Sx::Sym(s)) if s == head) {
                return Some(n);
            }
            if let Some(f) = find(items, head) {
                return Some(f);
            }
        }
    }
    None
}

/// A state: a set of ground atoms.
pub type State = Vec<T>;

/// The initial facts and the task list of problem `name` (the first if
/// `None`) of a problem file (`defproblem` or `make-problem`).
pub fn problem(path: &Path, name: Option<&str>) -> (State, T) {
    let text = std::fs::read_to_string(path).unwrap();
    let forms = parse_sexpr(&text).unwrap();
    let unquote = |t: &T| match t.head() {
        Some("quote") => t.items()[1].clone(),
        _ => t.clone(),
    };
    for f in forms.iter().map(T::from_node) {
        if !matches!(f.head(), Some("defproblem" | "make-problem")) {
            continue;
        }
        let it: Vec<T> = f.items().iter().map(unquote).collect();
        let this = match &it[1] {
            T::S(s) => s.clone(),
            other => other.head().unwrap_or("").to_string(),
        };
        if name.is_none_or(|n| n == this) {
            let n = it.len();
            return (it[n - 2].items().to_vec(), it[n - 1].clone());
        }
    }
    panic!("no problem {name:?} in {}", path.display());
}

impl Validator {
    pub fn load(path: &Path) -> Validator {
        let text = std::fs::read_to_string(path).unwrap();
        let forms = parse_sexpr(&text).unwrap();
        let dom = T::from_node(find(&forms, "defdomain").expect("a defdomain form"));
        let mut ops = HashMap::new();
        let mut axioms = Vec::new();
        for item in dom.items()[2].items() {
            let it = item.items();
            match item.head() {
                Some(":operator") => {
                    let shop1 = it.len() == 4 || (it.len() == 5 && matches!(it[4], T::N(_)));
                    let (pre, del, add) = if shop1 {
                        (T::L(vec![]), it[2].clone(), it[3].clone())
                    } else {
                        (it[2].clone(), it[3].clone(), it[4].clone())
                    };
                    let name = it[1].head().unwrap().to_string();
                    ops.insert(name, Operator { head: it[1].clone(), pre, del, add, effect: None });
                }
                Some(":op") => {
                    let mut o = Operator {
                        head: it[1].clone(),
                        pre: T::L(vec![]),
                        del: T::L(vec![]),
                        add: T::L(vec![]),
                        effect: None,
                    };
                    for kv in it[2..].chunks(2) {
                        match &kv[0] {
                            T::S(k) if k == ":precond" => o.pre = kv[1].clone(),
                            T::S(k) if k == ":delete" => o.del = kv[1].clone(),
                            T::S(k) if k == ":add" => o.add = kv[1].clone(),
                            _ => {}
                        }
                    }
                    ops.insert(it[1].head().unwrap().to_string(), o);
                }
                Some(":action") => {
                    let name = format!("!{}", it[1]);
                    let mut o = Operator {
                        head: T::L(vec![T::S(name.clone())]),
                        pre: T::L(vec![]),
                        del: T::L(vec![]),
                        add: T::L(vec![]),
                        effect: Some(T::L(vec![])),
                    };
                    for kv in it[2..].chunks(2) {
                        match &kv[0] {
                            T::S(k) if k == ":parameters" => {
                                let mut h = vec![T::S(name.clone())];
                                h.extend(typed(&kv[1]).0);
                                o.head = T::L(h);
                            }
                            T::S(k) if k == ":precondition" => o.pre = kv[1].clone(),
                            T::S(k) if k == ":effect" => o.effect = Some(kv[1].clone()),
                            _ => {}
                        }
                    }
                    ops.insert(name, o);
                }
                Some(":-") => {
                    // bodies, optionally named
                    let bodies = it[2..].iter().filter(|b| !matches!(b, T::S(s) if s != "nil")).cloned().collect();
                    axioms.push((it[1].clone(), bodies));
                }
                _ => {}
            }
        }
        Validator { ops, axioms, rename: std::cell::Cell::new(0) }
    }

    /// Replays `plan` from `state`; the final state, or what went wrong.
    pub fn replay(&self, mut state: State, plan: &[T]) -> Result<State, String> {
        let mut protections: Vec<(T, u32)> = Vec::new();
        for (i, step) in plan.iter().enumerate() {
            let name = step.head().unwrap();
            if name == "!!inop" {
                continue;
            }
            let op = self.ops.get(name).ok_or(format!("step {i} {step}: no such operator"))?;
            let mut env = Env::new();
            if !unify(&op.head, step, &mut env) {
                return Err(format!("step {i} {step} does not match {}", op.head));
            }
            let env = self
                .solve(&op.pre, env, &state)
                .into_iter()
                .next()
                .ok_or(format!("step {i} {step}: precondition {} does not hold", op.pre.subst(&Env::new())))?;
            let (mut dels, mut adds) = (self.effects(&op.del, &env, &state), self.effects(&op.add, &env, &state));
            if let Some(e) = &op.effect {
                self.pddl_effects(e, &env, &state, &mut dels, &mut adds);
            }
            for d in &dels {
                if d.head() == Some(":protection") {
                    let a = &d.items()[1];
                    if let Some(p) = protections.iter_mut().find(|(x, c)| x == a && *c > 0) {
                        p.1 -= 1;
                    }
                } else {
                    let before = state.len();
                    state.retain(|f| f != d);
                    if state.len() == before {
                        return Err(format!("step {i} {step} deletes {d}, which does not hold"));
                    }
                }
            }
            for a in adds.iter().filter(|a| a.head() != Some(":protection")) {
                if !state.contains(a) {
                    state.push(a.clone());
                }
            }
            for (p, c) in &protections {
                if *c > 0 && self.solve(p, Env::new(), &state).is_empty() {
                    return Err(format!("step {i} {step} violates the protection of {p}"));
                }
            }
            for a in adds.iter().filter(|a| a.head() == Some(":protection")) {
                let a = a.items()[1].clone();
                match protections.iter_mut().find(|(x, c)| *x == a && *c > 0) {
                    Some(p) => p.1 += 1,
                    None => protections.push((a, 1)),
                }
            }
        }
        Ok(state)
    }

    fn pddl_effects(&self, e: &T, env: &Env, state: &State, dels: &mut Vec<T>, adds: &mut Vec<T>) {
        let it = e.items();
        match e.head() {
            None => {}
            Some("and") => it[1..].iter().for_each(|x| self.pddl_effects(x, env, state, dels, adds)),
            Some("not") => dels.push(it[1].subst(env)),
            Some("forall") => {
                for env2 in self.solve(&typed(&it[1]).1, env.clone(), state) {
                    self.pddl_effects(&it[2], &env2, state, dels, adds);
                }
            }
            Some("when") => {
                if let Some(env2) = self.solve(&it[1], env.clone(), state).into_iter().next() {
                    self.pddl_effects(&it[2], &env2, state, dels, adds);
                }
            }
            Some(_) => adds.push(e.subst(env)),
        }
    }

    fn effects(&self, list: &T, env: &Env, state: &State) -> Vec<T> {
        let list = list.subst(env);
        let mut out = Vec::new();
        for e in list.items() {
            if e.head() == Some("forall") {
                let it = e.items();
                for env2 in self.solve(&it[2], env.clone(), state) {
                    out.extend(it[3].subst(&env2).items().iter().cloned());
                }
            } else {
                out.push(e.subst(env));
            }
        }
        out
    }

    /// Every extension of `env` satisfying goal `g` in `state`.
    pub fn solve(&self, g: &T, env: Env, state: &State) -> Vec<Env> {
        let g = g.subst(&env);
        let items = g.items();
        if items.is_empty() {
            return vec![env];
        }
        let conj = |gs: &[T], env: Env| {
            let mut envs = vec![env];
            for c in gs {
                envs = envs.into_iter().flat_map(|e| self.solve(c, e, state)).collect();
            }
            envs
        };
        match g.head() {
            None => conj(items, env),
            Some("and") => conj(&items[1..], env),
            Some(":first") => conj(&items[1..], env).into_iter().take(1).collect(),
            Some("or") => items[1..].iter().flat_map(|c| self.solve(c, env.clone(), state)).collect(),
            Some("not") => {
                if self.solve(&items[1], env.clone(), state).is_empty() {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some("imply") => {
                let ok = self
                    .solve(&items[1], env.clone(), state)
                    .into_iter()
                    .all(|e| !self.solve(&items[2], e, state).is_empty());
                if ok {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some("forall") => {
                // SHOP's (forall vars bounds c), or PDDL's (forall (?v - type) c)
                let (bounds, c) =
                    if items.len() == 3 { (typed(&items[1]).1, &items[2]) } else { (items[2].clone(), &items[3]) };
                let ok =
                    self.solve(&bounds, env.clone(), state).into_iter().all(|e| !self.solve(c, e, state).is_empty());
                if ok {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some("exists") => {
                let bounds = typed(&items[1]).1;
                let found = self
                    .solve(&bounds, env.clone(), state)
                    .into_iter()
                    .any(|e| !self.solve(&T::L(items[2..].to_vec()), e, state).is_empty());
                if found {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some("=") => {
                if items[1] == items[2] {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some("call") => {
                let v = eval(&T::L(items[1..].to_vec()));
                if v == T::L(vec![]) {
                    vec![]
                } else {
                    vec![env]
                }
            }
            Some("eval") => {
                if eval(&items[1]) == T::L(vec![]) {
                    vec![]
                } else {
                    vec![env]
                }
            }
            Some("assign") => {
                let mut env = env;
                let v = eval(&items[2]);
                if unify(&items[1], &v, &mut env) {
                    vec![env]
                } else {
                    vec![]
                }
            }
            Some(_) => {
                let mut out = Vec::new();
                for f in state {
                    let mut e = env.clone();
                    if unify(&g, f, &mut e) {
                        out.push(e);
                    }
                }
                for (head, bodies) in &self.axioms {
                    let n = self.rename.get() + 1;
                    self.rename.set(n);
                    let fresh = |t: &T| rename(t, n);
                    let mut e = env.clone();
                    if !unify(&fresh(head), &g, &mut e) {
                        continue;
                    }
                    for b in bodies {
                        let sols = self.solve(&fresh(b), e.clone(), state);
                        if !sols.is_empty() {
                            out.extend(sols);
                            break;
                        }
                    }
                }
                out
            }
        }
    }
}

fn rename(t: &T, n: u64) -> T {
    match t {
        T::S(s) if s.starts_with('?') => T::S(format!("{s}#{n}")),
        T::L(v) => T::L(v.iter().map(|x| rename(x, n)).collect()),
        _ => t.clone(),
    }
}

fn truth(b: bool) -> T {
    if b {
        T::S("t".into())
    } else {
        T::L(vec![])
    }
}

fn num(t: &T) -> f64 {
    match eval(t) {
        T::N(x) => x,
        other => panic!("not a number: {other}"),
    }
}

/// The value of a ground expression.
fn eval(e: &T) -> T {
    let T::L(items) = e else { return e.clone() };
    let Some(T::S(f)) = items.first() else { return e.clone() };
    let args = &items[1..];
    let nums = || args.iter().map(num).collect::<Vec<_>>();
    match f.as_str() {
        "quote" => args[0].clone(),
        "call" => eval(&T::L(args.to_vec())),
        "+" => T::N(nums().iter().sum()),
        "*" => T::N(nums().iter().product()),
        "-" if args.len() == 1 => T::N(-num(&args[0])),
        "-" => T::N(nums()[1..].iter().fold(num(&args[0]), |a, b| a - b)),
        "/" => T::N(nums()[1..].iter().fold(num(&args[0]), |a, b| a / b)),
        "1+" => T::N(num(&args[0]) + 1.0),
        "1-" => T::N(num(&args[0]) - 1.0),
        "<" | "<=" | ">" | ">=" | "=" => {
            let v = nums();
            truth(v.windows(2).all(|w| match f.as_str() {
                "<" => w[0] < w[1],
                "<=" => w[0] <= w[1],
                ">" => w[0] > w[1],
                ">=" => w[0] >= w[1],
                _ => w[0] == w[1],
            }))
        }
        "eq" | "eql" | "equal" => truth(eval(&args[0]) == eval(&args[1])),
        "not" | "null" => truth(eval(&args[0]) == T::L(vec![])),
        "member" => truth(eval(&args[1]).items().contains(&eval(&args[0]))),
        _ => panic!("the validator does not know the function {f}"),
    }
}
