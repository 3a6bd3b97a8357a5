//! SHOP domains and problems as SHOP2 and SHOP3 write them: `(defdomain
//! NAME (items))` (NAME may carry options, `(name :redefine-ok t)`; the form
//! may sit inside Lisp wrappers such as `(defun f () (let (..) (defdomain
//! ..)))`) with `:operator` (SHOP2 and SHOP1 forms), `:op`, `:method` and
//! `:-` (axiom) items, and `(defproblem NAME DOMAIN (facts) (tasks))` or
//! `(make-problem 'NAME 'DOMAIN '(facts) '(tasks))` forms, several to a
//! file. They are compiled from s-expressions into patterns whose variables
//! are frame slots and whose predicates are fact-table ids; task lists into
//! networks of `:ordered` and `:unordered` parts.
//!
//! What is not supported is refused with its position and the construct's
//! name (`enforce`, `assign*`, arbitrary Lisp in `eval`, Lisp templates).
//! Every task used in a method or in the problem must have an operator
//! (`!name`, same arity) or a method.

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
    /// `(:immediate ...)` / `(:task :immediate ...)`: chosen before the
    /// other tasks without a predecessor.
    pub immediate: bool,
    pub pos: Pos,
}

/// A task network: tasks in order, with unordered parts nested.
#[derive(Debug, Clone)]
pub enum Net {
    Task(TaskPat),
    Ordered(Vec<Net>),
    Unordered(Vec<Net>),
}

impl Net {
    /// Every task, in the order written.
    pub fn tasks(&self) -> Vec<TaskPat> {
        let mut out = Vec::new();
        self.collect(&mut out);
        out
    }

    fn collect(&self, out: &mut Vec<TaskPat>) {
        match self {
            Net::Task(t) => out.push(t.clone()),
            Net::Ordered(ns) | Net::Unordered(ns) => ns.iter().for_each(|n| n.collect(out)),
        }
    }

    /// True if some part is unordered (more than one task in it).
    pub fn is_partial(&self) -> bool {
        match self {
            Net::Task(_) => false,
            Net::Ordered(ns) => ns.iter().any(Net::is_partial),
            Net::Unordered(ns) => {
                ns.iter().filter(|n| !n.tasks().is_empty()).count() > 1 || ns.iter().any(Net::is_partial)
            }
        }
    }
}

/// An add or delete list item.
#[derive(Debug, Clone)]
pub enum Effect {
    Atom(AtomPat),
    /// `(:protection a)`: in an add list, protects `a` (no later operator
    /// may make it false) until a delete list's `(:protection a)` removes it.
    Protect(AtomPat),
    /// `(forall (?v..) cond (effects))`: the effects for every satisfier of
    /// `cond` in the state before the operator.
    Forall(Cond, Vec<Effect>),
    /// A variable bound to a whole list of atoms.
    Var(u16, Pos),
    /// `(:protection ?g)`: a variable bound to the atom to protect.
    ProtectVar(u16, Pos),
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
    Inc,
    Dec,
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
            "1+" => Func::Inc,
            "1-" => Func::Dec,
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
    /// A variable standing for a whole goal atom, bound at run time.
    Goal(u16, Pos),
    /// `(setof ?t c ?out)` / `(bagof ..)`: `?out` is the list of `?t` over
    /// the satisfiers of `c` (duplicates removed for `setof`); fails when
    /// there is none.
    Collect {
        template: Pat,
        cond: Box<Cond>,
        out: u16,
        distinct: bool,
    },
    /// `(:sort-by ?key [#'<|#'>] c..)`: the satisfiers of `c` in order of
    /// the key's value (stable).
    SortBy {
        key: Expr,
        descending: bool,
        cond: Box<Cond>,
        pos: Pos,
    },
    /// `(exists (?v..) c)`: true when `c` has a satisfier; binds nothing.
    Exists(Box<Cond>),
}

#[derive(Debug, Clone)]
pub struct Operator {
    pub name: Sym,
    pub params: Vec<Pat>,
    pub nvars: u16,
    pub var_names: Vec<String>,
    pub pre: Cond,
    pub delete: Vec<Effect>,
    pub add: Vec<Effect>,
    pub cost: Expr,
    pub pos: Pos,
}

impl Operator {
    /// An operator of `name` from its head's parameters, its variables
    /// (`scope`) and its (precondition, delete list, add list, cost).
    fn new(name: Sym, params: Vec<Pat>, scope: Scope, body: (Cond, Vec<Effect>, Vec<Effect>, Expr), pos: Pos) -> Self {
        let (pre, delete, add, cost) = body;
        Operator { name, params, nvars: scope.names.len() as u16, var_names: scope.names, pre, delete, add, cost, pos }
    }
}

#[derive(Debug, Clone)]
pub struct Branch {
    pub name: String,
    pub pre: Cond,
    /// every task of the network, in the order written
    pub tasks: Vec<TaskPat>,
    pub net: Net,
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
    /// some method's task network has an unordered part
    pub partial: bool,
    /// what is suspicious but not wrong: tasks used with no method or
    /// operator (an error only if the search reaches them), with positions
    pub warnings: Vec<String>,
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
    pub net: Net,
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

    /// Compiles domain text; `path` names it in errors. The first
    /// `defdomain` form is read, wherever it is nested.
    pub fn parse(path: &Path, text: &str) -> Result<Domain> {
        let forms = parse_file(path, text)?;
        let mut found = Vec::new();
        find_forms(&forms, &["defdomain"], &mut found);
        let Some(form) = found.first() else {
            let pos = forms.first().map_or(Pos { line: 1, col: 1 }, |f| f.pos);
            return Err(Error::file(path, format!("{pos}: expected a (defdomain NAME (...)) form")));
        };
        with_file(path, compile_domain(form))
    }

    /// Compiles the first problem of `text` against this domain.
    pub fn problem(&self, path: &Path, text: &str) -> Result<Problem> {
        self.problem_named(path, text, None)
    }

    /// Compiles the problem called `name` (the first if `None`) of a text
    /// holding one or more `defproblem` / `make-problem` forms.
    pub fn problem_named(&self, path: &Path, text: &str, name: Option<&str>) -> Result<Problem> {
        let forms = parse_file(path, text)?;
        let mut found = Vec::new();
        find_forms(&forms, &["defproblem", "make-problem"], &mut found);
        let Some(first) = found.first() else {
            let pos = forms.first().map_or(Pos { line: 1, col: 1 }, |f| f.pos);
            return Err(Error::file(path, format!("{pos}: expected a (defproblem NAME DOMAIN (facts) (tasks)) form")));
        };
        let form = match name {
            None => first,
            Some(want) => {
                let want = want.to_ascii_lowercase();
                let names: Vec<String> = found.iter().filter_map(|f| problem_name(f)).collect();
                match found.iter().find(|f| problem_name(f).is_some_and(|n| n == want)) {
                    Some(f) => f,
                    None => {
                        return Err(Error::file(
                            path,
                            format!("no problem named {want}; the file has: {}", names.join(", ")),
                        ))
                    }
                }
            }
        };
        with_file(path, self.compile_problem(form))
    }

    /// The names of the problems in a text, in file order.
    pub fn problem_names(path: &Path, text: &str) -> Result<Vec<String>> {
        let forms = parse_file(path, text)?;
        let mut found = Vec::new();
        find_forms(&forms, &["defproblem", "make-problem"], &mut found);
        Ok(found.iter().filter_map(|f| problem_name(f)).collect())
    }

    /// Reads and compiles the first problem of a file against this domain.
    pub fn load_problem(&self, path: &Path) -> Result<Problem> {
        self.load_problem_named(path, None)
    }

    /// Reads and compiles the problem `name` (the first if `None`) of a file.
    pub fn load_problem_named(&self, path: &Path, name: Option<&str>) -> Result<Problem> {
        let text = crate::error::read_file(path)?;
        self.problem_named(path, &text, name)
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
            let task =
                TaskPat { name, args, primitive: t.pred.starts_with('!'), immediate: false, pos: Pos::default() };
            self.check_task(&task, &symbols).map_err(|(_, m)| Error::invalid(format!("problem \"{name}\": {m}")))?;
            out_tasks.push(task);
        }
        let net = Net::Ordered(out_tasks.iter().cloned().map(Net::Task).collect());
        Ok(Problem {
            name: name.to_string(),
            domain: self.name.clone(),
            symbols,
            facts: out_facts,
            tasks: out_tasks,
            net,
        })
    }

    fn compile_problem(&self, form: &Node) -> CResult<Problem> {
        let items = form.items().unwrap_or(&[]);
        let items: Vec<&Node> = items.iter().map(unquote).collect();
        let (name, dom, facts, tasks) = match items.len() {
            5 => (items[1], Some(items[2]), items[3], items[4]),
            4 => (items[1], None, items[2], items[3]),
            _ => return fail(form.pos, "expected (defproblem NAME DOMAIN (facts) (tasks))"),
        };
        let name = name_of(name).ok_or((name.pos, "expected the problem name".to_string()))?.to_string();
        let domain = match dom {
            Some(d) => {
                let d_name = name_of(d).ok_or((d.pos, "expected the domain name".to_string()))?;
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
        let net = task_list(tasks, &mut scope, &mut symbols)?;
        let tasks = net.tasks();
        for t in &tasks {
            if t.args.iter().any(|p| !p.is_ground()) {
                return fail(t.pos, "a problem task must be ground");
            }
            self.check_task(t, &symbols)?;
        }
        Ok(Problem { name, domain, symbols, facts: out_facts, tasks, net })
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

/// Collects the forms headed by one of `heads`, wherever they are nested
/// (SHOP3 files wrap `defdomain` in `defun`, `let`, `eval-when`).
fn find_forms<'a>(forms: &'a [Node], heads: &[&str], out: &mut Vec<&'a Node>) {
    for f in forms {
        let Some(items) = f.items() else { continue };
        if items.first().is_some_and(|h| heads.iter().any(|k| h.is_sym(k))) {
            out.push(f);
        } else {
            find_forms(items, heads, out);
        }
    }
}

/// `'x` read as `(quote x)` is `x`.
fn unquote(n: &Node) -> &Node {
    match n.items() {
        Some([q, x]) if q.is_sym("quote") => x,
        _ => n,
    }
}

/// A name, or the name of `(name :option value ..)`.
fn name_of(n: &Node) -> Option<&str> {
    n.sym().or_else(|| n.items().and_then(|i| i.first()).and_then(Node::sym))
}

fn problem_name(form: &Node) -> Option<String> {
    form.items().and_then(|i| i.get(1)).map(unquote).and_then(name_of).map(str::to_string)
}

fn compile_domain(form: &Node) -> CResult<Domain> {
    let items = form.items().unwrap_or(&[]);
    if items.len() != 3 {
        return fail(form.pos, "expected (defdomain NAME (items...))");
    }
    let name = name_of(&items[1]).ok_or((items[1].pos, "expected the domain name".to_string()))?.to_string();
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
        partial: false,
        warnings: Vec::new(),
    };
    for item in body {
        let head = item.items().and_then(|i| i.first());
        let Some(kw) = head.and_then(|h| h.sym()) else {
            return fail(item.pos, format!("expected a domain item (:operator, :op, :method, :-), found {item}"));
        };
        match kw.to_ascii_lowercase().as_str() {
            ":operator" | ":op" | ":action" => {
                let mut op = match kw.to_ascii_lowercase().as_str() {
                    ":op" => op_form(item, &mut symbols)?,
                    ":action" => action(item, &mut symbols)?,
                    _ => operator(item, &mut symbols)?,
                };
                unused::operator(&mut op);
                if d.operator_of.insert(op.name, d.operators.len()).is_some() {
                    return fail(item.pos, format!("operator {} is defined twice", symbols.name(op.name)));
                }
                d.operators.push(op);
            }
            ":method" | ":pddl-method" => {
                let mut m = method(item, &mut symbols)?;
                d.partial |= m.branches.iter().any(|b| b.net.is_partial());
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
            // PDDL declarations: types are facts of the problem, as SHOP3's translated problems state them
            ":requirements" | ":predicates" | ":static" | ":constants" | ":types" => {}
            other => return fail(item.pos, format!("unsupported domain item '{other}'")),
        }
    }
    // As in SHOP3, a task without a method or operator, or calling an
    // operator with the wrong number of arguments, is an error only when
    // the search reaches it (UM-Translog names a `!!do-nothing` it never
    // defines, rovers a 5-argument `!communicate_image_data` in a method it
    // never uses); the domain keeps a warning for each.
    for m in &d.methods {
        for b in &m.branches {
            for t in &b.tasks {
                if let Err((pos, msg)) = check_task(t, &symbols, &d.operator_of, &d.operators, &d.methods_of) {
                    d.warnings.push(format!("{pos}: {msg}"));
                }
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

/// A delete or add list: atoms, `(:protection a)`, `(forall (?v..) cond
/// (effects))`, or a variable standing for the whole list.
fn effects(n: &Node, scope: &mut Scope, symbols: &mut Symbols, what: &str) -> CResult<Vec<Effect>> {
    if let Sx::Var(v) = &n.sx {
        return Ok(vec![Effect::Var(scope.slot(v), n.pos)]);
    }
    let items = n.items().ok_or((n.pos, format!("expected a {what} list of atoms, found {n}")))?;
    let mut out = Vec::new();
    for a in items {
        if let Sx::Var(v) = &a.sx {
            out.push(Effect::Var(scope.slot(v), a.pos));
            continue;
        }
        let head = a.items().and_then(|i| i.first());
        if head.is_some_and(|h| h.is_sym("forall")) {
            let parts = a.items().unwrap_or(&[]);
            if parts.len() != 4 || parts[1].items().is_none() {
                return fail(a.pos, format!("expected (forall (?v ...) condition ({what} atoms)) in a {what} list"));
            }
            let c = cond(&parts[2], scope, symbols)?;
            out.push(Effect::Forall(c, effects(&parts[3], scope, symbols, what)?));
        } else if head.is_some_and(|h| h.is_sym(":protection")) {
            let parts = a.items().unwrap_or(&[]);
            if parts.len() != 2 {
                return fail(a.pos, "expected (:protection atom)");
            }
            if let Sx::Var(v) = &parts[1].sx {
                out.push(Effect::ProtectVar(scope.slot(v), parts[1].pos));
            } else {
                out.push(Effect::Protect(atom(&parts[1], scope, symbols)?));
            }
        } else {
            out.push(Effect::Atom(atom(a, scope, symbols)?));
        }
    }
    Ok(out)
}

/// `(:operator head pre delete add [cost])`, or SHOP1's `(:operator head
/// delete add [number])` (no precondition), as SHOP2 and SHOP3 read them.
fn operator(n: &Node, symbols: &mut Symbols) -> CResult<Operator> {
    let items = n.items().unwrap_or(&[]);
    let shop1 = items.len() == 4 || (items.len() == 5 && matches!(items[4].sx, Sx::Num(_)));
    if !(4..=6).contains(&items.len()) {
        return fail(n.pos, "expected (:operator (!name ?args) precondition delete add [cost])");
    }
    let mut scope = Scope::default();
    let (name, params) = head(&items[1], &mut scope, symbols, true)?;
    let (pre, rest) =
        if shop1 { (Cond::True, &items[2..]) } else { (cond(&items[2], &mut scope, symbols)?, &items[3..]) };
    let delete = effects(&rest[0], &mut scope, symbols, "delete")?;
    let add = effects(&rest[1], &mut scope, symbols, "add")?;
    let cost = match rest.get(2) {
        Some(c) => expr(c, &mut scope, symbols)?,
        None => Expr::Term(Pat::Num(1.0)),
    };
    Ok(Operator::new(name, params, scope, (pre, delete, add, cost), n.pos))
}

fn op_form(n: &Node, symbols: &mut Symbols) -> CResult<Operator> {
    let items = n.items().unwrap_or(&[]);
    if items.len() < 2 {
        return fail(n.pos, "expected (:op (!name ?args) :precond .. :delete .. :add .. :cost ..)");
    }
    let mut scope = Scope::default();
    let (name, params) = head(&items[1], &mut scope, symbols, true)?;
    let (mut pre, mut delete, mut add, mut cost) = (Cond::True, Vec::new(), Vec::new(), Expr::Term(Pat::Num(1.0)));
    for (key, val) in keywords(&items[2..])? {
        match key.sym().map(str::to_ascii_lowercase).as_deref() {
            Some(":precond") => pre = cond(val, &mut scope, symbols)?,
            Some(":delete") => delete = effects(val, &mut scope, symbols, "delete")?,
            Some(":add") => add = effects(val, &mut scope, symbols, "add")?,
            Some(":cost") => cost = expr(val, &mut scope, symbols)?,
            _ => return fail(key.pos, format!("unsupported :op keyword {key}")),
        }
    }
    Ok(Operator::new(name, params, scope, (pre, delete, add, cost), n.pos))
}

/// `:key value` pairs.
fn keywords(items: &[Node]) -> CResult<Vec<(&Node, &Node)>> {
    if items.len() % 2 == 1 {
        let last = &items[items.len() - 1];
        return fail(last.pos, format!("keyword {last} has no value"));
    }
    Ok(items.chunks(2).map(|kv| (&kv[0], &kv[1])).collect())
}

/// A PDDL `(:action name :parameters (?a - type ..) :precondition P
/// :effect E)`: the operator `!name`. Parameter types are not checked
/// (the methods that call an action bind its parameters).
fn action(n: &Node, symbols: &mut Symbols) -> CResult<Operator> {
    let items = n.items().unwrap_or(&[]);
    let Some(name) = items.get(1).and_then(Node::sym) else {
        return fail(n.pos, "expected (:action NAME :parameters (..) :precondition .. :effect ..)");
    };
    let name = symbols.intern(&format!("!{name}"));
    let mut scope = Scope::default();
    let (mut params, mut pre, mut delete, mut add) = (Vec::new(), Cond::True, Vec::new(), Vec::new());
    for (key, val) in keywords(&items[2..])? {
        match key.sym().map(str::to_ascii_lowercase).as_deref() {
            Some(":parameters") => {
                params = typed_vars(val)?.into_iter().map(|(v, _)| Pat::Var(scope.slot(v))).collect();
            }
            Some(":precondition") => pre = cond(val, &mut scope, symbols)?,
            Some(":effect") => pddl_effect(val, &mut scope, symbols, &mut delete, &mut add)?,
            _ => return fail(key.pos, format!("unsupported :action keyword {key}")),
        }
    }
    let cost = Expr::Term(Pat::Num(1.0));
    Ok(Operator::new(name, params, scope, (pre, delete, add, cost), n.pos))
}

/// `(?a ?b - type ?c)`: each variable with its type, if given.
fn typed_vars(n: &Node) -> CResult<Vec<(&str, Option<&str>)>> {
    let items = n.items().ok_or((n.pos, format!("expected a list of variables, found {n}")))?;
    let mut out: Vec<(&str, Option<&str>)> = Vec::new();
    let mut untyped = 0;
    let mut i = 0;
    while i < items.len() {
        match &items[i].sx {
            Sx::Var(v) => out.push((v.as_str(), None)),
            Sx::Sym(s) if s == "-" => {
                let ty = items.get(i + 1).and_then(Node::sym);
                for v in &mut out[untyped..] {
                    v.1 = ty;
                }
                untyped = out.len();
                i += 1;
            }
            _ => return fail(items[i].pos, format!("expected a variable or '- type', found {}", items[i])),
        }
        i += 1;
    }
    Ok(out)
}

/// The type atoms `(type ?v)` of PDDL's typed variables, as a conjunction:
/// what a PDDL `forall` or `exists` ranges over.
fn type_bounds(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Cond> {
    let mut atoms = Vec::new();
    for (v, ty) in typed_vars(n)? {
        let Some(ty) = ty else {
            return fail(n.pos, format!("?{v} has no type: a PDDL quantifier over every object is not supported"));
        };
        let pred = symbols.intern(ty);
        let table = symbols.table(pred, 1);
        atoms.push(Cond::Atom(AtomPat { table, pred, args: vec![Pat::Var(scope.slot(v))], pos: n.pos, unread: 0 }));
    }
    Ok(Cond::And(atoms))
}

/// A PDDL effect: `(and ..)`, `(not atom)`, an atom, `(forall (?v - t) e)`,
/// `(when c e)`; split into delete and add lists.
fn pddl_effect(
    n: &Node,
    scope: &mut Scope,
    symbols: &mut Symbols,
    delete: &mut Vec<Effect>,
    add: &mut Vec<Effect>,
) -> CResult<()> {
    let items = n.items().ok_or((n.pos, format!("expected an effect, found {n}")))?;
    let Some(head) = items.first() else { return Ok(()) };
    let kw = head.sym().map(str::to_ascii_lowercase);
    let scoped = |c: Cond,
                  e: &Node,
                  scope: &mut Scope,
                  symbols: &mut Symbols,
                  delete: &mut Vec<Effect>,
                  add: &mut Vec<Effect>|
     -> CResult<()> {
        let (mut d, mut a) = (Vec::new(), Vec::new());
        pddl_effect(e, scope, symbols, &mut d, &mut a)?;
        if !d.is_empty() {
            delete.push(Effect::Forall(c.clone(), d));
        }
        if !a.is_empty() {
            add.push(Effect::Forall(c, a));
        }
        Ok(())
    };
    match kw.as_deref() {
        Some("and") => items[1..].iter().try_for_each(|e| pddl_effect(e, scope, symbols, delete, add)),
        Some("not") if items.len() == 2 => {
            delete.push(Effect::Atom(atom(&items[1], scope, symbols)?));
            Ok(())
        }
        Some("forall") if items.len() == 3 => {
            let c = type_bounds(&items[1], scope, symbols)?;
            scoped(c, &items[2], scope, symbols, delete, add)
        }
        Some("when") if items.len() == 3 => {
            let c = cond(&items[1], scope, symbols)?;
            scoped(c, &items[2], scope, symbols, delete, add)
        }
        Some(k @ ("increase" | "decrease" | "assign" | "scale-up" | "scale-down")) => {
            fail(head.pos, format!("PDDL numeric effect '{k}' is not supported"))
        }
        _ => {
            add.push(Effect::Atom(atom(n, scope, symbols)?));
            Ok(())
        }
    }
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
        let net = task_list(parts[1], &mut scope, symbols)?;
        out.push(Branch { name, pre, tasks: net.tasks(), net });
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

/// A task list: `()`, one task, a list of task lists, or `(:ordered ..)` /
/// `(:unordered ..)` of task lists; a task is `(name args..)`, `(:task
/// name args..)`, `(:immediate name args..)` or `(:task :immediate name
/// args..)`. The result is always `Net::Ordered` at the root.
fn task_list(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Net> {
    Ok(match task_net(n, scope, symbols)? {
        t @ Net::Task(_) => Net::Ordered(vec![t]),
        u @ Net::Unordered(_) => Net::Ordered(vec![u]),
        o => o,
    })
}

fn task_net(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Net> {
    let items = n.items().ok_or((n.pos, format!("expected a task list, found {n}")))?;
    let Some(h) = items.first() else { return Ok(Net::Ordered(Vec::new())) };
    let parts = |scope: &mut Scope, symbols: &mut Symbols| {
        items[1..].iter().map(|t| task_net(t, scope, symbols)).collect::<CResult<Vec<_>>>()
    };
    match h.sym() {
        Some(k) if k.eq_ignore_ascii_case(":ordered") => Ok(Net::Ordered(parts(scope, symbols)?)),
        Some(k) if k.eq_ignore_ascii_case(":unordered") => Ok(Net::Unordered(parts(scope, symbols)?)),
        Some(k) if k.eq_ignore_ascii_case(":task") || k.eq_ignore_ascii_case(":immediate") => {
            let immediate =
                k.eq_ignore_ascii_case(":immediate") || items.get(1).is_some_and(|i| i.is_sym(":immediate"));
            let skip = if k.eq_ignore_ascii_case(":task") && immediate { 2 } else { 1 };
            Ok(Net::Task(task(n, &items[skip..], immediate, scope, symbols)?))
        }
        Some(k) if k.starts_with(':') => {
            fail(h.pos, format!("unknown task list keyword {k} (expected :ordered, :unordered, :task or :immediate)"))
        }
        Some(_) => Ok(Net::Task(task(n, items, false, scope, symbols)?)),
        None => Ok(Net::Ordered(items.iter().map(|t| task_net(t, scope, symbols)).collect::<CResult<Vec<_>>>()?)),
    }
}

fn task(n: &Node, items: &[Node], immediate: bool, scope: &mut Scope, symbols: &mut Symbols) -> CResult<TaskPat> {
    let Some(first) = items.first() else { return fail(n.pos, format!("expected a task (name args...), found {n}")) };
    let name = first.sym().ok_or((first.pos, format!("expected a task name, found {first}")))?;
    let primitive = name.starts_with('!');
    let name = symbols.intern(name);
    let args = items[1..].iter().map(|a| pat(a, scope, symbols)).collect::<CResult<Vec<_>>>()?;
    Ok(TaskPat { name, args, primitive, immediate, pos: n.pos })
}

fn conj(ns: &[Node], scope: &mut Scope, symbols: &mut Symbols) -> CResult<Cond> {
    Ok(Cond::And(ns.iter().map(|c| cond(c, scope, symbols)).collect::<CResult<_>>()?))
}

fn cond(n: &Node, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Cond> {
    if let Sx::Var(v) = &n.sx {
        return Ok(Cond::Goal(scope.slot(v), n.pos));
    }
    let Some(items) = n.items() else {
        return fail(n.pos, format!("expected a precondition (a list), found {n}"));
    };
    let Some(first) = items.first() else { return Ok(Cond::True) };
    if first.items().is_some() || matches!(first.sx, Sx::Var(_)) {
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
        // PDDL's (forall (?v - type ..) c) ranges over the type's facts
        "forall" if args.len() == 2 => {
            let bounds = type_bounds(&args[0], scope, symbols)?;
            Cond::Forall(Box::new(bounds), Box::new(cond(&args[1], scope, symbols)?))
        }
        "forall" => {
            arity(3)?;
            if args[0].items().is_none_or(|vs| vs.iter().any(|v| !matches!(v.sx, Sx::Var(_)))) {
                return fail(args[0].pos, "forall expects a list of variables first");
            }
            Cond::Forall(Box::new(cond(&args[1], scope, symbols)?), Box::new(cond(&args[2], scope, symbols)?))
        }
        "exists" => {
            if !(2..=3).contains(&args.len()) || args[0].items().is_none() {
                return fail(n.pos, "expected (exists (?v ...) condition) or (exists (?v ...) bounds condition)");
            }
            let typed = typed_vars(&args[0])?.iter().any(|(_, t)| t.is_some());
            let mut parts = if typed { vec![type_bounds(&args[0], scope, symbols)?] } else { Vec::new() };
            parts.extend(args[1..].iter().map(|c| cond(c, scope, symbols)).collect::<CResult<Vec<_>>>()?);
            Cond::Exists(Box::new(Cond::And(parts)))
        }
        // PDDL equality
        "=" => {
            arity(2)?;
            let (a, b) = (pat(&args[0], scope, symbols)?, pat(&args[1], scope, symbols)?);
            Cond::Call(Expr::App(Func::Equal, vec![Expr::Term(a), Expr::Term(b)], n.pos))
        }
        "setof" | "bagof" => {
            arity(3)?;
            let Sx::Var(out) = &args[2].sx else { return fail(args[2].pos, format!("{kw} expects a variable last")) };
            let template = pat(&args[0], scope, symbols)?;
            let c = cond(&args[1], scope, symbols)?;
            let out = scope.slot(out);
            Cond::Collect { template, cond: Box::new(c), out, distinct: kw.eq_ignore_ascii_case("setof") }
        }
        ":sort-by" => {
            if !(2..=3).contains(&args.len()) {
                return fail(n.pos, "expected (:sort-by ?key [#'< or #'>] (conditions))");
            }
            let key = expr(&args[0], scope, symbols)?;
            let descending = match args.len() {
                3 => match unquote(&args[1]).sym() {
                    Some("<" | "<=") => false,
                    Some(">" | ">=") => true,
                    _ => return fail(args[1].pos, format!(":sort-by orders by #'< or #'>, found {}", args[1])),
                },
                _ => false,
            };
            let c = cond(&args[args.len() - 1], scope, symbols)?;
            Cond::SortBy { key, descending, cond: Box::new(c), pos: n.pos }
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
        ":first" => Cond::First(Box::new(conj(args, scope, symbols)?)),
        k @ ("enforce" | "assign*" | ":random" | "external") => {
            return fail(first.pos, format!("unsupported precondition construct '{k}' (SHOP3-only)"))
        }
        _ => Cond::Atom(atom(n, scope, symbols)?),
    })
}

fn call(args: &[Node], pos: Pos, scope: &mut Scope, symbols: &mut Symbols) -> CResult<Expr> {
    let fname = args[0].sym().ok_or((
        args[0].pos,
        format!("expected a function name, found {}: arbitrary Lisp functions are not supported", args[0]),
    ))?;
    let f = Func::from_name(fname).ok_or((
        args[0].pos,
        format!(
            "unknown function '{fname}': arbitrary Lisp is not supported, only the built-in functions (docs/htn.md)"
        ),
    ))?;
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
    fn an_undefined_task_or_operator_is_a_warning_with_its_position() {
        let d = dom("(defdomain d ((:method (m) () ((!zap)))))").unwrap();
        assert!(d.warnings[0].contains("!zap") && d.warnings[0].contains("line 1"), "{:?}", d.warnings);
        let d = dom("(defdomain d ((:method (m) () ((other 1)))))").unwrap();
        assert!(d.warnings[0].contains("undefined task other"), "{:?}", d.warnings);
        let d = dom("(defdomain d ((:operator (!a ?x) () () ()) (:method (m) () ((!a)))))").unwrap();
        assert!(d.warnings[0].contains("takes 1 arguments"), "{:?}", d.warnings);
    }

    #[test]
    fn task_networks_nest_ordered_and_unordered_parts() {
        let d = dom("(defdomain d ((:operator (!a) () () ()) (:method (m) () (:unordered (!a) (:ordered (:task !a) (:immediate !a))))))")
            .unwrap();
        assert!(d.partial);
        let b = &d.methods[0].branches[0];
        assert_eq!(b.tasks.len(), 3);
        assert!(b.tasks[2].immediate && !b.tasks[1].immediate);
        let e = dom("(defdomain d ((:operator (!a) () () ()) (:method (m) () (:sometimes (!a)))))")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":sometimes") && e.contains("column"), "{e}");
    }

    #[test]
    fn shop1_operators_and_variable_effect_lists() {
        let d = dom("(defdomain d ((:operator (!drive ?x ?y ?z) ((at ?x ?y)) ((at ?x ?z)))
             (:operator (!!assert ?g) () ?g 0)
             (:op (!!retract ?g) :delete ?g)))")
        .unwrap();
        assert!(matches!(d.operators[0].pre, Cond::True));
        assert!(matches!(d.operators[1].add[..], [Effect::Var(0, _)]));
        assert!(matches!(d.operators[1].cost, Expr::Term(Pat::Num(c)) if c == 0.0));
        assert!(matches!(d.operators[2].delete[..], [Effect::Var(0, _)]));
    }

    #[test]
    fn the_domain_is_found_inside_lisp_wrappers_and_problems_by_name() {
        let d = dom("(in-package :shop-user) (defun f () (let ((x 1)) (defdomain (D :redefine-ok t) ((:operator (!A) () () ())))))").unwrap();
        assert_eq!(d.name, "d");
        let text = "(defproblem p1 D () ((!a))) (make-problem 'P2 'd '((x)) '((!A)))";
        let p = d.problem_named(Path::new("p"), text, Some("P2")).unwrap();
        assert_eq!((p.name.as_str(), p.facts.len()), ("p2", 1));
        assert_eq!(d.problem(Path::new("p"), text).unwrap().name, "p1");
        let e = d.problem_named(Path::new("p"), text, Some("p3")).unwrap_err().to_string();
        assert!(e.contains("p1, p2"), "{e}");
    }
}
