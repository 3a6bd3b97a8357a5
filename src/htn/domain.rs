//! SHOP domains and problems: `(defdomain NAME (items))` with `:operator`,
//! `:op`, `:method` and `:-` (axiom) items, and `(defproblem NAME DOMAIN
//! (facts) (tasks))`, compiled from s-expressions into patterns whose
//! variables are frame slots and whose predicates are fact-table ids.
//!
//! What is not supported is refused with its position: `:unordered` and
//! `:immediate` task lists, `:sort-by`, `setof`/`bagof`/`enforce`,
//! `forall` in effects, protections. Every task used in a method or in the
//! problem must have an operator (`!name`, same arity) or a method.

use std::collections::HashMap;
use std::path::Path;

use super::sexpr::{self, Node, Pos, Sx};
use super::term::{Atom, Pat, Sym, Symbols, Term};
use super::unused;
use crate::error::{Error, Result};

/// A compiled atom pattern.
#[derive(Debug, Clone)]
pub struct AtomPat {
    pub table: u32,
    pub pred: Sym,
    pub args: Vec<Pat>,
    pub pos: Pos,
    /// Argument positions (bit i: argument i) holding a variable that
    /// nothing else in its scope reads (set by `unused`).
    pub unread: u64,
}

/// A compiled task in a method body or problem.
#[derive(Debug, Clone)]
pub struct TaskPat {
    pub name: Sym,
    pub args: Vec<Pat>,
    pub primitive: bool,
    pub pos: Pos,
}

/// A built-in function of `call`, `eval` and `assign` expressions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    Add,
    Sub,
    Mul,
    Div,
    Lt,
    Le,
    Gt,
    Ge,
    NumEq,
    NumNe,
    Equal,
    Min,
    Max,
    Abs,
    Not,
    List,
    Cons,
    First,
    Rest,
    Member,
    Length,
}

impl Func {
    fn from_name(s: &str) -> Option<Func> {
        Some(match s.to_ascii_lowercase().as_str() {
            "+" => Func::Add,
            "-" => Func::Sub,
            "*" => Func::Mul,
            "/" => Func::Div,
            "<" => Func::Lt,
            "<=" => Func::Le,
            ">" => Func::Gt,
            ">=" => Func::Ge,
            "=" => Func::NumEq,
            "/=" => Func::NumNe,
            "eq" | "eql" | "equal" => Func::Equal,
            "min" => Func::Min,
            "max" => Func::Max,
            "abs" => Func::Abs,
            "not" | "null" => Func::Not,
            "list" => Func::List,
            "cons" => Func::Cons,
            "car" | "first" => Func::First,
            "cdr" | "rest" => Func::Rest,
            "member" => Func::Member,
            "length" => Func::Length,
            _ => return None,
        })
    }
}

/// An expression of `call`, `eval` or `assign`.
#[derive(Debug, Clone)]
pub enum Expr {
    /// A constant or variable term, taken as it is.
    Term(Pat),
    App(Func, Vec<Expr>, Pos),
}

/// A precondition.
#[derive(Debug, Clone)]
pub enum Cond {
    True,
    Atom(AtomPat),
    And(Vec<Cond>),
    Or(Vec<Cond>),
    Not(Box<Cond>),
    /// `(imply a b)`: no satisfier of `a` fails `b`; binds nothing.
    Imply(Box<Cond>, Box<Cond>),
    /// `(forall (?v..) a b)`: every satisfier of `a` satisfies `b`; binds nothing.
    Forall(Box<Cond>, Box<Cond>),
    /// `(assign ?v expr)`.
    Assign(u16, Expr),
    /// `(call f args..)` / `(eval expr)`: true when the value is not `nil`.
    Call(Expr),
    /// `(:first c..)`: only the first satisfier.
    First(Box<Cond>),
}

#[derive(Debug, Clone)]
pub struct Operator {
    pub name: Sym,
    pub params: Vec<Pat>,
    pub nvars: u16,
    pub var_names: Vec<String>,
    pub pre: Cond,
    pub delete: Vec<AtomPat>,
    pub add: Vec<AtomPat>,
    pub cost: Expr,
    pub pos: Pos,
}

#[derive(Debug, Clone)]
pub struct Branch {
    pub name: String,
    pub pre: Cond,
    pub tasks: Vec<TaskPat>,
}

#[derive(Debug, Clone)]
pub struct Method {
    pub task: Sym,
    pub params: Vec<Pat>,
    pub nvars: u16,
    pub var_names: Vec<String>,
    pub branches: Vec<Branch>,
    pub pos: Pos,
}

#[derive(Debug, Clone)]
pub struct Axiom {
    pub head: AtomPat,
    pub nvars: u16,
    pub branches: Vec<(String, Cond)>,
    pub pos: Pos,
}

/// A compiled domain.
#[derive(Debug, Clone)]
pub struct Domain {
    pub name: String,
    pub symbols: Symbols,
    pub operators: Vec<Operator>,
    pub methods: Vec<Method>,
    pub axioms: Vec<Axiom>,
    /// operator index by task symbol
    pub operator_of: HashMap<Sym, usize>,
    /// method indices by task symbol, in file order
    pub methods_of: HashMap<Sym, Vec<usize>>,
    /// axiom indices by fact table
    pub axioms_of: HashMap<u32, Vec<usize>>,
}

/// A compiled problem; its symbol table extends the domain's.
#[derive(Debug, Clone)]
pub struct Problem {
    pub name: String,
    pub domain: String,
    pub symbols: Symbols,
    /// Initial facts: table and ground arguments.
    pub facts: Vec<(u32, Vec<Pat>)>,
    pub tasks: Vec<TaskPat>,
}

type CResult<T> = std::result::Result<T, (Pos, String)>;

fn fail<T>(pos: Pos, msg: impl Into<String>) -> CResult<T> {
    Err((pos, msg.into()))
}

#[derive(Default)]
struct Scope {
    vars: HashMap<String, u16>,
    names: Vec<String>,
}

impl Scope {
    fn slot(&mut self, name: &str) -> u16 {
        if let Some(&s) = self.vars.get(name) {
            return s;
        }
        let s = self.names.len() as u16;
        self.names.push(name.to_string());
        self.vars.insert(name.to_string(), s);
        s
    }
}

fn with_file<T>(path: &Path, r: CResult<T>) -> Result<T> {
    r.map_err(|(pos, msg)| Error::file(path, format!("{pos}: {msg}")))
}

fn parse_file(path: &Path, text: &str) -> Result<Vec<Node>> {
    sexpr::parse(text).map_err(|e| Error::file(path, e.to_string()))
}

impl Domain {
    /// Reads and compiles a domain file.
    pub fn load(path: &Path) -> Result<Domain> {
        let text = crate::error::read_file(path)?;
        Domain::parse(path, &text)
    }

    /// Compiles domain text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Domain> {
        let forms = parse_file(path, text)?;
        let form = forms.iter().find(|f| f.items().and_then(|i| i.first()).is_some_and(|h| h.is_sym("defdomain")));
        let Some(form) = form else {
            let pos = forms.first().map_or(Pos { line: 1, col: 1 }, |f| f.pos);
            return Err(Error::file(path, format!("{pos}: expected a (defdomain NAME (...)) form")));
        };
        with_file(path, compile_domain(form))
    }

    /// Compiles a problem against this domain.
    pub fn problem(&self, path: &Path, text: &str) -> Result<Problem> {
        let forms = parse_file(path, text)?;
        let form = forms.iter().find(|f| f.items().and_then(|i| i.first()).is_some_and(|h| h.is_sym("defproblem")));
        let Some(form) = form else {
            let pos = forms.first().map_or(Pos { line: 1, col: 1 }, |f| f.pos);
            return Err(Error::file(path, format!("{pos}: expected a (defproblem NAME DOMAIN (facts) (tasks)) form")));
        };
        with_file(path, self.compile_problem(form))
    }

    /// Reads and compiles a problem file against this domain.
    pub fn load_problem(&self, path: &Path) -> Result<Problem> {
        let text = crate::error::read_file(path)?;
        self.problem(path, &text)
    }

    /// A problem built from owned facts and tasks (tasks are atoms whose
    /// predicate is the task name).
    pub fn problem_from(&self, name: &str, facts: &[Atom], tasks: &[Atom]) -> Result<Problem> {
        let mut symbols = self.symbols.clone();
        let mut out_facts = Vec::with_capacity(facts.len());
        for a in facts {
            let pred = symbols.intern(&a.pred);
            let table = symbols.table(pred, a.args.len());
            let args = a.args.iter().map(|t| term_pat(t, &mut symbols)).collect::<Result<Vec<_>>>()?;
            out_facts.push((table, args));
        }
        let mut out_tasks = Vec::new();
        for t in tasks {
            let name = symbols.intern(&t.pred);
            let args = t.args.iter().map(|t| term_pat(t, &mut symbols)).collect::<Result<Vec<_>>>()?;
            let task = TaskPat { name, args, primitive: t.pred.starts_with('!'), pos: Pos::default() };
            self.check_task(&task, &symbols).map_err(|(_, m)| Error::invalid(format!("problem \"{name}\": {m}")))?;
            out_tasks.push(task);
        }
        Ok(Problem { name: name.to_string(), domain: self.name.clone(), symbols, facts: out_facts, tasks: out_tasks })
    }

    fn compile_problem(&self, form: &Node) -> CResult<Problem> {
        let items = form.items().unwrap_or(&[]);
        let (name, dom, facts, tasks) = match items.len() {
            5 => (&items[1], Some(&items[2]), &items[3], &items[4]),
            4 => (&items[1], None, &items[2], &items[3]),
            _ => return fail(form.pos, "expected (defproblem NAME DOMAIN (facts) (tasks))"),
        };
        let name = name.sym().ok_or((name.pos, "expected the problem name".to_string()))?.to_string();
        let domain = match dom {
            Some(d) => {
                let d_name = d.sym().ok_or((d.pos, "expected the domain name".to_string()))?;
                if !d_name.eq_ignore_ascii_case(&self.name) {
                    return fail(d.pos, format!("problem is for domain \"{d_name}\", not \"{}\"", self.name));
                }
                d_name.to_string()
            }
            None => self.name.clone(),
        };
        let mut symbols = self.symbols.clone();
        let mut scope = Scope::default();
        let mut out_facts = Vec::new();
        for f in facts.items().ok_or((facts.pos, "expected a list of initial facts".to_string()))? {
            let a = atom(f, &mut scope, &mut symbols)?;
            if let Some(v) = a.args.iter().find(|p| !p.is_ground()) {
                return fail(f.pos, format!("initial fact {f} is not ground ({v:?})"));
            }
            out_facts.push((a.table, a.args));
        }
        let tasks = task_list(tasks, &mut scope, &mut symbols)?;
        for t in &tasks {
            if t.args.iter().any(|p| !p.is_ground()) {
                return fail(t.pos, "a problem task must be ground");
            }
            self.check_task(t, &symbols)?;
        }
        Ok(Problem { name, domain, symbols, facts: out_facts, tasks })
    }

    fn check_task(&self, t: &TaskPat, symbols: &Symbols) -> CResult<()> {
        check_task(t, symbols, &self.operator_of, &self.operators, &self.methods_of)
    }
}

fn check_task(
    t: &TaskPat,
    symbols: &Symbols,
    operator_of: &HashMap<Sym, usize>,
    operators: &[Operator],
    methods_of: &HashMap<Sym, Vec<usize>>,
) -> CResult<()> {
    let name = symbols.name(t.name);
    if t.primitive {
        match operator_of.get(&t.name) {
            None => fail(t.pos, format!("undefined operator {name}: no (:operator ({name} ...)) in the domain")),
            Some(&o) if operators[o].params.len() != t.args.len() => fail(
                t.pos,
                format!("operator {name} takes {} arguments, task gives {}", operators[o].params.len(), t.args.len()),
            ),
            _ => Ok(()),
        }
    } else if !methods_of.contains_key(&t.name) {
        fail(t.pos, format!("undefined task {name}: no (:method ({name} ...)) in the domain"))
    } else {
        Ok(())
    }
}

fn term_pat(t: &Term, symbols: &mut Symbols) -> Result<Pat> {
    Ok(match t {
        Term::Sym(s) if s.eq_ignore_ascii_case("nil") => Pat::Nil,
        Term::Sym(s) => Pat::Sym(symbols.intern(s)),
        Term::Num(n) => Pat::Num(*n),
        Term::Var(v) => return Err(Error::invalid(format!("fact or task argument ?{v} is not ground"))),
        Term::List(items, tail) => {
            let mut p = match tail {
                Some(t) => term_pat(t, symbols)?,
                None => Pat::Nil,
            };
            for it in items.iter().rev() {
                p = Pat::Cons(Box::new(term_pat(it, symbols)?), Box::new(p));
            }
            p
        }
    })
}

fn compile_domain(form: &Node) -> CResult<Domain> {
    let items = form.items().unwrap_or(&[]);
    if items.len() != 3 {
        return fail(form.pos, "expected (defdomain NAME (items...))");
    }
    let name = items[1].sym().ok_or((items[1].pos, "expected the domain name".to_string()))?.to_string();
    let body = items[2].items().ok_or((items[2].pos, "expected a list of domain items".to_string()))?;
    let mut symbols = Symbols::default();
    symbols.intern("nil");
    symbols.intern("t");
    let mut d = Domain {
        name,
        symbols: Symbols::default(),
        operators: Vec::new(),
        methods: Vec::new(),
        axioms: Vec::new(),
        operator_of: HashMap::new(),
        methods_of: HashMap::new(),
        axioms_of: HashMap::new(),
    };
    for item in body {
        let head = item.items().and_then(|i| i.first());
        let Some(kw) = head.and_then(|h| h.sym()) else {
            return fail(item.pos, format!("expected a domain item (:operator, :op, :method, :-), found {item}"));
        };
        match kw.to_ascii_lowercase().as_str() {
            ":operator" | ":op" => {
                let mut op = if kw.eq_ignore_ascii_case(":op") {
                    op_form(item, &mut symbols)?
                } else {
                    operator(item, &mut symbols)?
                };
                unused::operator(&mut op);
                if d.operator_of.insert(op.name, d.operators.len()).is_some() {
                    return fail(item.pos, format!("operator {} is defined twice", symbols.name(op.name)));
                }
                d.operators.push(op);
            }
            ":method" => {
                let mut m = method(item, &mut symbols)?;
                unused::method(&mut m);
                d.methods_of.entry(m.task).or_default().push(d.methods.len());
                d.methods.push(m);
            }
            ":-" => {
                let mut a = axiom(item, &mut symbols)?;
                unused::axiom(&mut a);
                d.axioms_of.entry(a.head.table).or_default().push(d.axioms.len());
                d.axioms.push(a);
            }
            other => return fail(item.pos, format!("unsupported domain item '{other}'")),
        }
    }
    for m in &d.methods {
        for b in &m.branches {
            for t in &b.tasks {
                check_task(t, &symbols, &d.operator_of, &d.operators, &d.methods_of)?;
            }
        }
    }
    d.symbols = symbols;
    Ok(d)
}

fn pat(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Pat> {
    Ok(match &n.sx {
        Sx::Var(v) => Pat::Var(scope.slot(v)),
        Sx::Num(x) => Pat::Num(*x),
        Sx::Sym(s) if s.eq_ignore_ascii_case("nil") => Pat::Nil,
        Sx::Sym(s) => Pat::Sym(symbols.intern(s)),
        Sx::List(items, tail) => {
            let mut p = match tail {
                Some(t) => pat(t, scope, symbols)?,
                None => Pat::Nil,
            };
            for it in items.iter().rev() {
                p = Pat::Cons(Box::new(pat(it, scope, symbols)?), Box::new(p));
            }
            p
        }
    })
}

fn atom(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<AtomPat> {
    let Some(items) = n.items() else {
        return fail(n.pos, format!("expected an atom (predicate args...), found {n}"));
    };
    let Some(pred) = items.first().and_then(|h| h.sym()) else {
        return fail(n.pos, format!("expected an atom (predicate args...), found {n}"));
    };
    let pred = symbols.intern(pred);
    let args = items[1..].iter().map(|a| pat(a, scope, symbols)).collect::<CResult<Vec<_>>>()?;
    let table = symbols.table(pred, args.len());
    Ok(AtomPat { table, pred, args, pos: n.pos, unread: 0 })
}

fn head(n: &Node, scope: &mut Scope, symbols: &mut Symbols, primitive: bool) -> CResult<(Sym, Vec<Pat>)> {
    let items = n.items().filter(|i| !i.is_empty()).ok_or((n.pos, format!("expected a task head, found {n}")))?;
    let name = items[0].sym().ok_or((items[0].pos, "expected a task name".to_string()))?;
    if primitive != name.starts_with('!') {
        let what =
            if primitive { "an operator name must start with '!'" } else { "a method's task must not start with '!'" };
        return fail(items[0].pos, format!("{what}: {name}"));
    }
    let s = symbols.intern(name);
    let args = items[1..].iter().map(|a| pat(a, scope, symbols)).collect::<CResult<Vec<_>>>()?;
    Ok((s, args))
}

fn atom_list(n: &Node, scope: &mut Scope, symbols: &mut Symbols, what: &str) -> CResult<Vec<AtomPat>> {
    let items = n.items().ok_or((n.pos, format!("expected a {what} list of atoms, found {n}")))?;
    let mut out = Vec::new();
    for a in items {
        if let Some(h) = a.items().and_then(|i| i.first()) {
            if h.is_sym("forall") || h.is_sym(":protection") {
                return fail(a.pos, format!("unsupported in a {what} list: {}", h.sym().unwrap_or("")));
            }
        }
        out.push(atom(a, scope, symbols)?);
    }
    Ok(out)
}

fn operator(n: &Node, symbols: &mut Symbols) -> CResult<Operator> {
    let items = n.items().unwrap_or(&[]);
    if !(5..=6).contains(&items.len()) {
        return fail(n.pos, "expected (:operator (!name ?args) precondition delete add [cost])");
    }
    let mut scope = Scope::default();
    let (name, params) = head(&items[1], &mut scope, symbols, true)?;
    let pre = cond(&items[2], &mut scope, symbols)?;
    let delete = atom_list(&items[3], &mut scope, symbols, "delete")?;
    let add = atom_list(&items[4], &mut scope, symbols, "add")?;
    let cost = match items.get(5) {
        Some(c) => expr(c, &mut scope, symbols)?,
        None => Expr::Term(Pat::Num(1.0)),
    };
    Ok(Operator {
        name,
        params,
        nvars: scope.names.len() as u16,
        var_names: scope.names,
        pre,
        delete,
        add,
        cost,
        pos: n.pos,
    })
}

fn op_form(n: &Node, symbols: &mut Symbols) -> CResult<Operator> {
    let items = n.items().unwrap_or(&[]);
    if items.len() < 2 {
        return fail(n.pos, "expected (:op (!name ?args) :precond .. :delete .. :add .. :cost ..)");
    }
    let mut scope = Scope::default();
    let (name, params) = head(&items[1], &mut scope, symbols, true)?;
    let (mut pre, mut delete, mut add, mut cost) = (Cond::True, Vec::new(), Vec::new(), Expr::Term(Pat::Num(1.0)));
    let mut i = 2;
    while i < items.len() {
        let key = items[i].sym().map(str::to_ascii_lowercase);
        let Some(val) = items.get(i + 1) else {
            return fail(items[i].pos, format!("keyword {} has no value", items[i]));
        };
        match key.as_deref() {
            Some(":precond") => pre = cond(val, &mut scope, symbols)?,
            Some(":delete") => delete = atom_list(val, &mut scope, symbols, "delete")?,
            Some(":add") => add = atom_list(val, &mut scope, symbols, "add")?,
            Some(":cost") => cost = expr(val, &mut scope, symbols)?,
            _ => return fail(items[i].pos, format!("unsupported :op keyword {}", items[i])),
        }
        i += 2;
    }
    Ok(Operator {
        name,
        params,
        nvars: scope.names.len() as u16,
        var_names: scope.names,
        pre,
        delete,
        add,
        cost,
        pos: n.pos,
    })
}

/// Splits `[name1] a1 b1 [name2] a2 b2 ...` (pairs when `pair`, else single
/// bodies) into named groups.
fn branches<'a>(rest: &'a [Node], pair: bool, what: &str, pos: Pos) -> CResult<Vec<(String, Vec<&'a Node>)>> {
    let per = if pair { 2 } else { 1 };
    let mut out = Vec::new();
    let mut i = 0;
    while i < rest.len() {
        let named = rest[i].sym().is_some_and(|s| !s.eq_ignore_ascii_case("nil"));
        let name = if named {
            i += 1;
            rest[i - 1].sym().unwrap_or_default().to_string()
        } else {
            format!("{what}{}", out.len())
        };
        if i + per > rest.len() {
            let at = rest.get(i).map_or(pos, |n| n.pos);
            let expect = if pair { "a precondition and a task list" } else { "a body" };
            return fail(at, format!("{what} branch \"{name}\" needs {expect}"));
        }
        out.push((name, rest[i..i + per].iter().collect()));
        i += per;
    }
    if out.is_empty() {
        return fail(pos, format!("{what} has no branch"));
    }
    Ok(out)
}

fn method(n: &Node, symbols: &mut Symbols) -> CResult<Method> {
    let items = n.items().unwrap_or(&[]);
    if items.len() < 2 {
        return fail(n.pos, "expected (:method (task ?args) [name] precondition tasks ...)");
    }
    let mut scope = Scope::default();
    let (task, params) = head(&items[1], &mut scope, symbols, false)?;
    let mut out = Vec::new();
    for (name, parts) in branches(&items[2..], true, "branch", n.pos)? {
        let pre = cond(parts[0], &mut scope, symbols)?;
        let tasks = task_list(parts[1], &mut scope, symbols)?;
        out.push(Branch { name, pre, tasks });
    }
    Ok(Method { task, params, nvars: scope.names.len() as u16, var_names: scope.names, branches: out, pos: n.pos })
}

fn axiom(n: &Node, symbols: &mut Symbols) -> CResult<Axiom> {
    let items = n.items().unwrap_or(&[]);
    if items.len() < 2 {
        return fail(n.pos, "expected (:- (head ?args) body ...)");
    }
    let mut scope = Scope::default();
    let h = atom(&items[1], &mut scope, symbols)?;
    let mut out = Vec::new();
    if items.len() == 2 {
        out.push(("axiom0".to_string(), Cond::True));
    } else {
        for (name, parts) in branches(&items[2..], false, "axiom", n.pos)? {
            out.push((name, cond(parts[0], &mut scope, symbols)?));
        }
    }
    Ok(Axiom { head: h, nvars: scope.names.len() as u16, branches: out, pos: n.pos })
}

fn task_list(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Vec<TaskPat>> {
    let items = n.items().ok_or((n.pos, format!("expected a task list, found {n}")))?;
    let mut out = Vec::new();
    match items.first() {
        None => {}
        Some(h) if h.is_sym(":ordered") => {
            for t in &items[1..] {
                out.extend(task_list_item(t, scope, symbols)?);
            }
        }
        Some(h) if h.is_sym(":unordered") || h.is_sym(":immediate") || h.is_sym(":task") => {
            return fail(h.pos, format!("unsupported task list keyword {h}: this planner is total-order"));
        }
        Some(h) if h.sym().is_some() => out.push(task(n, scope, symbols)?),
        Some(_) => {
            for t in items {
                out.extend(task_list_item(t, scope, symbols)?);
            }
        }
    }
    Ok(out)
}

fn task_list_item(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Vec<TaskPat>> {
    match n.items().and_then(|i| i.first()) {
        Some(h) if h.sym().is_some_and(|s| s.starts_with(':')) => task_list(n, scope, symbols),
        Some(h) if h.items().is_some() => task_list(n, scope, symbols),
        _ => Ok(vec![task(n, scope, symbols)?]),
    }
}

fn task(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<TaskPat> {
    let items =
        n.items().filter(|i| !i.is_empty()).ok_or((n.pos, format!("expected a task (name args...), found {n}")))?;
    let name = items[0].sym().ok_or((items[0].pos, format!("expected a task name, found {}", items[0])))?;
    let primitive = name.starts_with('!');
    let name = symbols.intern(name);
    let args = items[1..].iter().map(|a| pat(a, scope, symbols)).collect::<CResult<Vec<_>>>()?;
    Ok(TaskPat { name, args, primitive, pos: n.pos })
}

fn cond(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Cond> {
    let Some(items) = n.items() else {
        return fail(n.pos, format!("expected a precondition (a list), found {n}"));
    };
    let Some(first) = items.first() else { return Ok(Cond::True) };
    if first.items().is_some() {
        // an implicit conjunction: ((a) (b) ...)
        return Ok(Cond::And(items.iter().map(|c| cond(c, scope, symbols)).collect::<CResult<_>>()?));
    }
    let Some(kw) = first.sym() else {
        return fail(first.pos, format!("expected a predicate or logical operator, found {first}"));
    };
    let args = &items[1..];
    let arity = |k: usize| -> CResult<()> {
        if args.len() != k {
            return fail(n.pos, format!("'{kw}' expects {k} argument(s), found {}", args.len()));
        }
        Ok(())
    };
    Ok(match kw.to_ascii_lowercase().as_str() {
        "and" => Cond::And(args.iter().map(|c| cond(c, scope, symbols)).collect::<CResult<_>>()?),
        "or" => Cond::Or(args.iter().map(|c| cond(c, scope, symbols)).collect::<CResult<_>>()?),
        "not" => {
            arity(1)?;
            Cond::Not(Box::new(cond(&args[0], scope, symbols)?))
        }
        "imply" => {
            arity(2)?;
            Cond::Imply(Box::new(cond(&args[0], scope, symbols)?), Box::new(cond(&args[1], scope, symbols)?))
        }
        "forall" => {
            arity(3)?;
            if args[0].items().is_none_or(|vs| vs.iter().any(|v| !matches!(v.sx, Sx::Var(_)))) {
                return fail(args[0].pos, "forall expects a list of variables first");
            }
            Cond::Forall(Box::new(cond(&args[1], scope, symbols)?), Box::new(cond(&args[2], scope, symbols)?))
        }
        "assign" => {
            arity(2)?;
            let Sx::Var(v) = &args[0].sx else { return fail(args[0].pos, "assign expects a variable first") };
            let slot = scope.slot(v);
            Cond::Assign(slot, expr(&args[1], scope, symbols)?)
        }
        "call" => {
            if args.is_empty() {
                return fail(n.pos, "call expects a function name");
            }
            Cond::Call(call(args, n.pos, scope, symbols)?)
        }
        "eval" => {
            arity(1)?;
            Cond::Call(expr(&args[0], scope, symbols)?)
        }
        ":first" => {
            Cond::First(Box::new(Cond::And(args.iter().map(|c| cond(c, scope, symbols)).collect::<CResult<_>>()?)))
        }
        k @ (":sort-by" | "setof" | "bagof" | "enforce" | "exists") => {
            return fail(first.pos, format!("unsupported precondition construct '{k}'"))
        }
        _ => Cond::Atom(atom(n, scope, symbols)?),
    })
}

fn call(args: &[Node], pos: Pos, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Expr> {
    let fname = args[0].sym().ok_or((args[0].pos, "expected a function name".to_string()))?;
    let f = Func::from_name(fname).ok_or((args[0].pos, format!("unknown function '{fname}'")))?;
    let xs = args[1..].iter().map(|a| arg_expr(a, scope, symbols)).collect::<CResult<Vec<_>>>()?;
    Ok(Expr::App(f, xs, pos))
}

/// An argument inside a call: nested lists are applications.
fn arg_expr(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Expr> {
    match n.items() {
        Some(items) if !items.is_empty() => expr(n, scope, symbols),
        _ => Ok(Expr::Term(pat(n, scope, symbols)?)),
    }
}

fn expr(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Expr> {
    let Some(items) = n.items().filter(|i| !i.is_empty()) else {
        return Ok(Expr::Term(pat(n, scope, symbols)?));
    };
    if matches!(n.sx, Sx::List(_, Some(_))) {
        return Ok(Expr::Term(pat(n, scope, symbols)?));
    }
    let Some(h) = items[0].sym() else {
        return fail(items[0].pos, format!("expected a function name, found {}", items[0]));
    };
    match h.to_ascii_lowercase().as_str() {
        "quote" if items.len() == 2 => Ok(Expr::Term(pat(&items[1], scope, symbols)?)),
        "call" if items.len() >= 2 => call(&items[1..], n.pos, scope, symbols),
        "eval" if items.len() == 2 => expr(&items[1], scope, symbols),
        _ => call(items, n.pos, scope, symbols),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dom(text: &str) -> Result<Domain> {
        Domain::parse(Path::new("d.shop"), text)
    }

    #[test]
    fn compiles_operators_methods_and_axioms() {
        let d = dom("(defdomain d ((:operator (!a ?x) ((p ?x)) ((p ?x)) ((q ?x)) 2)
               (:op (!b) :precond ((q ?y)) :add ((r ?y)))
               (:method (m ?x) first ((p ?x)) ((!a ?x)) second nil ((!b)))
               (:- (s ?x) ((q ?x)))))")
        .unwrap();
        assert_eq!(d.operators.len(), 2);
        assert_eq!(d.methods[0].branches.len(), 2);
        assert_eq!(d.methods[0].branches[1].name, "second");
        assert_eq!(d.axioms.len(), 1);
    }

    #[test]
    fn an_undefined_task_or_operator_is_named_with_its_position() {
        let e = dom("(defdomain d ((:method (m) () ((!zap)))))").unwrap_err().to_string();
        assert!(e.contains("!zap") && e.contains("line 1"), "{e}");
        let e = dom("(defdomain d ((:method (m) () ((other 1)))))").unwrap_err().to_string();
        assert!(e.contains("undefined task other"), "{e}");
    }

    #[test]
    fn unordered_is_refused() {
        let e = dom("(defdomain d ((:operator (!a) () () ()) (:method (m) () (:unordered (!a) (!a)))))")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":unordered") && e.contains("column"), "{e}");
    }
}
