//! The unifier's store: binding slots (one frame per operator, method or
//! axiom activation), heap cells for lists built at run time, and the
//! binding trail. Everything is undone to a [`StoreMark`] on backtracking,
//! so the store's size is bounded by the search depth.

use super::term::{Pat, Sym, Symbols, Term, Val};

/// Marks a cons cell in an exported value ([`Store::export`]).
pub const CONS_MARK: Val = Val::Cons(u32::MAX);

#[derive(Debug, Clone, Copy)]
pub struct StoreMark {
    slots: u32,
    heap: u32,
    trail: u32,
}

#[derive(Debug, Clone, Default)]
pub struct Store {
    /// an unbound slot `s` holds `Val::Var(s)`
    slots: Vec<Val>,
    heap: Vec<(Val, Val)>,
    trail: Vec<u32>,
}

impl Store {
    #[inline]
    pub fn mark(&self) -> StoreMark {
        StoreMark { slots: self.slots.len() as u32, heap: self.heap.len() as u32, trail: self.trail.len() as u32 }
    }

    #[inline]
    pub fn undo(&mut self, m: StoreMark) {
        while self.trail.len() > m.trail as usize {
            let s = self.trail.pop().expect("trail longer than mark");
            if (s as usize) < self.slots.len() {
                self.slots[s as usize] = Val::Var(s);
            }
        }
        self.slots.truncate(m.slots as usize);
        self.heap.truncate(m.heap as usize);
    }

    /// Allocates a frame of `n` unbound slots; returns its base.
    #[inline]
    pub fn frame(&mut self, n: u16) -> u32 {
        let base = self.slots.len() as u32;
        for i in 0..n as u32 {
            self.slots.push(Val::Var(base + i));
        }
        base
    }

    #[inline]
    pub fn deref(&self, mut v: Val) -> Val {
        while let Val::Var(s) = v {
            let b = self.slots[s as usize];
            if b == Val::Var(s) {
                return v;
            }
            v = b;
        }
        v
    }

    /// The value of slot `base + i`, dereferenced.
    #[inline]
    pub fn slot(&self, base: u32, i: u16) -> Val {
        self.deref(Val::Var(base + i as u32))
    }

    #[inline]
    fn bind(&mut self, s: u32, v: Val) {
        self.slots[s as usize] = v;
        self.trail.push(s);
    }

    #[inline]
    pub fn cons(&mut self, head: Val, tail: Val) -> Val {
        self.heap.push((head, tail));
        Val::Cons(self.heap.len() as u32 - 1)
    }

    /// Head and tail of a cons value.
    #[inline]
    pub fn cell(&self, c: u32) -> (Val, Val) {
        self.heap[c as usize]
    }

    /// Builds the value of a pattern in a frame.
    #[inline]
    pub fn inst(&mut self, p: &Pat, base: u32) -> Val {
        match p {
            Pat::Sym(s) => Val::Sym(*s),
            Pat::Num(n) => Val::Num(*n),
            Pat::Nil => Val::Nil,
            Pat::Var(i) => self.slot(base, *i),
            Pat::Cons(h, t) => {
                let h = self.inst(h, base);
                let t = self.inst(t, base);
                self.cons(h, t)
            }
        }
    }

    /// Unifies a pattern (in frame `base`) with a value, binding variables.
    /// On failure some bindings may remain: the caller undoes to its mark.
    #[inline]
    pub fn match_pat(&mut self, p: &Pat, base: u32, v: Val) -> bool {
        match p {
            Pat::Sym(s) => match self.deref(v) {
                Val::Sym(s2) => *s == s2,
                Val::Var(x) => {
                    self.bind(x, Val::Sym(*s));
                    true
                }
                _ => false,
            },
            Pat::Var(i) => self.unify(Val::Var(base + *i as u32), v),
            Pat::Num(n) => match self.deref(v) {
                Val::Num(m) => *n == m,
                Val::Var(x) => {
                    self.bind(x, Val::Num(*n));
                    true
                }
                _ => false,
            },
            Pat::Nil => match self.deref(v) {
                Val::Nil => true,
                Val::Var(x) => {
                    self.bind(x, Val::Nil);
                    true
                }
                _ => false,
            },
            Pat::Cons(h, t) => match self.deref(v) {
                Val::Cons(c) => {
                    let (vh, vt) = self.cell(c);
                    self.match_pat(h, base, vh) && self.match_pat(t, base, vt)
                }
                Val::Var(x) => {
                    let built = self.inst(p, base);
                    self.bind(x, built);
                    true
                }
                _ => false,
            },
        }
    }

    /// Unifies two values.
    #[inline]
    pub fn unify(&mut self, a: Val, b: Val) -> bool {
        let (a, b) = (self.deref(a), self.deref(b));
        match (a, b) {
            (Val::Var(x), Val::Var(y)) if x == y => true,
            (Val::Var(x), Val::Var(y)) => {
                if x > y {
                    self.bind(x, b)
                } else {
                    self.bind(y, a)
                }
                true
            }
            (Val::Var(x), v) | (v, Val::Var(x)) => {
                self.bind(x, v);
                true
            }
            (Val::Cons(c), Val::Cons(d)) => {
                let ((ah, at), (bh, bt)) = (self.cell(c), self.cell(d));
                self.unify(ah, bh) && self.unify(at, bt)
            }
            (x, y) => x == y,
        }
    }

    /// Structural equality without binding (unbound variables equal only themselves).
    #[inline]
    pub fn equal(&self, a: Val, b: Val) -> bool {
        match (self.deref(a), self.deref(b)) {
            (Val::Cons(c), Val::Cons(d)) => {
                let ((ah, at), (bh, bt)) = (self.cell(c), self.cell(d));
                self.equal(ah, bh) && self.equal(at, bt)
            }
            (x, y) => x == y,
        }
    }

    /// Fully dereferences a value into a fresh copy that no longer refers to
    /// variable slots (needed before storing it in the state).
    #[inline]
    pub fn resolve(&mut self, v: Val) -> Val {
        match self.deref(v) {
            Val::Cons(c) => {
                let (h, t) = self.cell(c);
                let (h2, t2) = (self.resolve(h), self.resolve(t));
                if h2 == h && t2 == t {
                    Val::Cons(c)
                } else {
                    self.cons(h2, t2)
                }
            }
            x => x,
        }
    }

    /// An owned copy of a value.
    pub fn to_term(&self, v: Val, symbols: &Symbols) -> Term {
        match self.deref(v) {
            Val::Sym(s) => Term::Sym(symbols.name(s).to_string()),
            Val::Num(n) => Term::Num(n),
            Val::Nil => Term::List(Vec::new(), None),
            Val::Var(s) => Term::Var(format!("_{s}")),
            Val::Cons(mut c) => {
                let mut items = Vec::new();
                loop {
                    let (h, t) = self.cell(c);
                    items.push(self.to_term(h, symbols));
                    match self.deref(t) {
                        Val::Cons(d) => c = d,
                        Val::Nil => return Term::List(items, None),
                        other => return Term::List(items, Some(Box::new(self.to_term(other, symbols)))),
                    }
                }
            }
        }
    }

    /// Appends `v` flattened (prefix order; a cons cell is [`CONS_MARK`],
    /// then its head, then its tail) to `out`, so that it outlives the
    /// bindings and cells it was built from; false if it holds an unbound
    /// variable.
    pub fn export(&self, v: Val, out: &mut Vec<Val>) -> bool {
        match self.deref(v) {
            Val::Var(_) => false,
            Val::Cons(c) => {
                let (h, t) = self.cell(c);
                out.push(CONS_MARK);
                self.export(h, out) && self.export(t, out)
            }
            x => {
                out.push(x);
                true
            }
        }
    }

    /// Rebuilds the value exported at `flat[*i..]`, advancing `i` past it.
    pub fn import(&mut self, flat: &[Val], i: &mut usize) -> Val {
        let v = flat[*i];
        *i += 1;
        if v == CONS_MARK {
            let h = self.import(flat, i);
            let t = self.import(flat, i);
            self.cons(h, t)
        } else {
            v
        }
    }

    /// The symbol a value dereferences to, if any.
    #[inline]
    pub fn as_sym(&self, v: Val) -> Option<Sym> {
        match self.deref(v) {
            Val::Sym(s) => Some(s),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dotted_patterns_split_lists_and_undo_restores() {
        let mut st = Store::default();
        let list = {
            let nil = Val::Nil;
            let c = st.cons(Val::Sym(3), nil);
            let b = st.cons(Val::Sym(2), c);
            st.cons(Val::Sym(1), b)
        };
        let m = st.mark();
        let base = st.frame(2);
        let p = Pat::Cons(Box::new(Pat::Var(0)), Box::new(Pat::Var(1)));
        assert!(st.match_pat(&p, base, list));
        assert_eq!(st.slot(base, 0), Val::Sym(1));
        let rest = st.slot(base, 1);
        let mut syms = Symbols::default();
        for n in ["nil", "t", "b", "c"] {
            syms.intern(n);
        }
        assert!(matches!(st.to_term(rest, &syms), Term::List(ref v, None) if v.len() == 2));
        st.undo(m);
        assert_eq!(st.mark().slots, 0);
    }

    #[test]
    fn variables_unify_with_each_other_then_with_a_value() {
        let mut st = Store::default();
        let base = st.frame(2);
        assert!(st.unify(Val::Var(base), Val::Var(base + 1)));
        assert!(st.unify(Val::Var(base + 1), Val::Num(4.0)));
        assert_eq!(st.slot(base, 0), Val::Num(4.0));
        assert!(!st.unify(Val::Var(base), Val::Num(5.0)));
    }
}
