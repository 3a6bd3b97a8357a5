//! Terms: interned symbols, the compiled patterns of a domain ([`Pat`]), the
//! run-time values the planner manipulates ([`Val`]) and owned terms
//! ([`Term`]) for the API and for output.
//!
//! Symbols are `u32` ids into a [`Symbols`] table; predicates are further
//! resolved to a fact-table id per (symbol, arity). Symbols are case
//! sensitive; keywords (`:method`, `and`, ...) are matched case-insensitively.

use std::collections::HashMap;
use std::fmt;

/// An interned symbol.
pub type Sym = u32;

/// The symbol table and the predicate (fact table) registry.
#[derive(Debug, Clone, Default)]
pub struct Symbols {
    names: Vec<String>,
    ids: HashMap<String, Sym>,
    tables: HashMap<(Sym, u16), u32>,
    table_keys: Vec<(Sym, u16)>,
}

impl Symbols {
    pub fn intern(&mut self, name: &str) -> Sym {
        if let Some(&id) = self.ids.get(name) {
            return id;
        }
        let id = self.names.len() as Sym;
        self.names.push(name.to_string());
        self.ids.insert(name.to_string(), id);
        id
    }

    pub fn get(&self, name: &str) -> Option<Sym> {
        self.ids.get(name).copied()
    }

    pub fn name(&self, s: Sym) -> &str {
        &self.names[s as usize]
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The fact table of predicate `pred` with `arity` arguments.
    pub fn table(&mut self, pred: Sym, arity: usize) -> u32 {
        let key = (pred, arity as u16);
        if let Some(&t) = self.tables.get(&key) {
            return t;
        }
        let t = self.table_keys.len() as u32;
        self.table_keys.push(key);
        self.tables.insert(key, t);
        t
    }

    pub fn find_table(&self, pred: Sym, arity: usize) -> Option<u32> {
        self.tables.get(&(pred, arity as u16)).copied()
    }

    pub fn table_count(&self) -> usize {
        self.table_keys.len()
    }

    /// (predicate, arity) of a table.
    pub fn table_key(&self, t: u32) -> (Sym, u16) {
        self.table_keys[t as usize]
    }
}

/// A compiled term of a domain: variables are slots of the activation frame
/// of the operator, method or axiom they appear in.
#[derive(Debug, Clone, PartialEq)]
pub enum Pat {
    Sym(Sym),
    Num(f64),
    Nil,
    Var(u16),
    Cons(Box<Pat>, Box<Pat>),
}

impl Pat {
    /// True if the pattern mentions no variable.
    pub fn is_ground(&self) -> bool {
        match self {
            Pat::Var(_) => false,
            Pat::Cons(a, b) => a.is_ground() && b.is_ground(),
            _ => true,
        }
    }
}

/// A run-time value. `Cons` indexes a heap cell, `Var` a binding slot; both
/// live in the planner's store and are undone on backtracking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Val {
    Sym(Sym),
    Num(f64),
    Nil,
    Cons(u32),
    Var(u32),
}

/// An owned term, independent of any store: what the API takes and returns.
#[derive(Debug, Clone, PartialEq)]
pub enum Term {
    Sym(String),
    Num(f64),
    /// An unbound variable (only in output of non-ground plans).
    Var(String),
    /// A list; the tail is `None` for a proper list.
    List(Vec<Term>, Option<Box<Term>>),
}

impl Term {
    pub fn sym(s: impl Into<String>) -> Term {
        Term::Sym(s.into())
    }

    pub fn list(items: Vec<Term>) -> Term {
        Term::List(items, None)
    }

    /// The symbol, if this term is one.
    pub fn as_sym(&self) -> Option<&str> {
        match self {
            Term::Sym(s) => Some(s),
            _ => None,
        }
    }

    pub fn as_num(&self) -> Option<f64> {
        match self {
            Term::Num(n) => Some(*n),
            _ => None,
        }
    }
}

impl fmt::Display for Term {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Term::Sym(s) => write!(f, "{s}"),
            Term::Num(n) => write!(f, "{n}"),
            Term::Var(v) => write!(f, "?{v}"),
            Term::List(items, tail) => {
                if items.is_empty() && tail.is_none() {
                    return write!(f, "nil");
                }
                write!(f, "(")?;
                for (i, t) in items.iter().enumerate() {
                    if i > 0 {
                        write!(f, " ")?;
                    }
                    write!(f, "{t}")?;
                }
                if let Some(t) = tail {
                    write!(f, " . {t}")?;
                }
                write!(f, ")")
            }
        }
    }
}

/// A ground atom: predicate and arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct Atom {
    pub pred: String,
    pub args: Vec<Term>,
}

impl Atom {
    pub fn new(pred: impl Into<String>, args: Vec<Term>) -> Atom {
        Atom { pred: pred.into(), args }
    }
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.pred)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        write!(f, ")")
    }
}
