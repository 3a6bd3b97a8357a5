//! Which atom arguments of a precondition bind a variable nothing else
//! reads: a variable occurring once in its scope (an operator; a method's
//! head plus one branch; an axiom's head plus one branch). Matching such an
//! argument can only succeed, and its binding is never looked at, so what
//! the search does next cannot depend on the value there; the count memo of
//! the search leaves those arguments out of what it compares
//! (`AtomPat::unread`).
//!
//! A method's branches share one frame, but a branch's precondition runs
//! with the bindings of earlier branches undone, so each branch is its own
//! scope together with the head.

use super::domain::{Axiom, Cond, Effect, Expr, Method, Operator, TaskPat};
use super::term::Pat;

fn pat(p: &Pat, n: &mut [u32]) {
    match p {
        Pat::Var(v) => n[*v as usize] += 1,
        Pat::Cons(h, t) => {
            pat(h, n);
            pat(t, n);
        }
        _ => {}
    }
}

fn expr(e: &Expr, n: &mut [u32]) {
    match e {
        Expr::Term(p) => pat(p, n),
        Expr::App(_, args, _) => args.iter().for_each(|a| expr(a, n)),
    }
}

fn cond(c: &Cond, n: &mut [u32]) {
    match c {
        Cond::True => {}
        Cond::Atom(a) => a.args.iter().for_each(|p| pat(p, n)),
        Cond::And(cs) | Cond::Or(cs) => cs.iter().for_each(|c| cond(c, n)),
        Cond::Not(c) | Cond::First(c) => cond(c, n),
        Cond::Imply(a, b) | Cond::Forall(a, b) => {
            cond(a, n);
            cond(b, n);
        }
        Cond::Assign(v, e) => {
            n[*v as usize] += 1;
            expr(e, n);
        }
        Cond::Call(e) => expr(e, n),
        // a goal variable is read whole: count it twice so nothing it binds is unread
        Cond::Goal(v, _) => n[*v as usize] += 2,
        Cond::Collect { template, cond: c, out, .. } => {
            pat(template, n);
            cond(c, n);
            n[*out as usize] += 1;
        }
        Cond::SortBy { key, cond: c, .. } => {
            expr(key, n);
            cond(c, n);
        }
        Cond::Exists(c) => cond(c, n),
    }
}

fn tasks(ts: &[TaskPat], n: &mut [u32]) {
    ts.iter().flat_map(|t| &t.args).for_each(|p| pat(p, n));
}

fn effects(es: &[Effect], n: &mut [u32]) {
    for e in es {
        match e {
            Effect::Atom(a) | Effect::Protect(a) => a.args.iter().for_each(|p| pat(p, n)),
            Effect::Forall(c, inner) => {
                cond(c, n);
                effects(inner, n);
            }
            Effect::Var(v, _) | Effect::ProtectVar(v, _) => n[*v as usize] += 2,
        }
    }
}

/// Sets `unread` on every atom of `c` from the occurrence counts `n`.
fn mark(c: &mut Cond, n: &[u32]) {
    match c {
        Cond::True | Cond::Assign(..) | Cond::Call(_) | Cond::Goal(..) => {}
        Cond::Atom(a) => {
            a.unread = 0;
            for (i, p) in a.args.iter().enumerate().take(64) {
                if let Pat::Var(v) = p {
                    if n[*v as usize] == 1 {
                        a.unread |= 1 << i;
                    }
                }
            }
        }
        Cond::And(cs) | Cond::Or(cs) => cs.iter_mut().for_each(|c| mark(c, n)),
        Cond::Not(c) | Cond::First(c) => mark(c, n),
        Cond::Imply(a, b) | Cond::Forall(a, b) => {
            mark(a, n);
            mark(b, n);
        }
        Cond::Collect { cond: c, .. } | Cond::SortBy { cond: c, .. } | Cond::Exists(c) => mark(c, n),
    }
}

pub fn operator(op: &mut Operator) {
    let mut n = vec![0; op.nvars as usize];
    op.params.iter().for_each(|p| pat(p, &mut n));
    cond(&op.pre, &mut n);
    effects(&op.delete, &mut n);
    effects(&op.add, &mut n);
    expr(&op.cost, &mut n);
    mark(&mut op.pre, &n);
}

pub fn method(m: &mut Method) {
    let mut head = vec![0; m.nvars as usize];
    m.params.iter().for_each(|p| pat(p, &mut head));
    for b in &mut m.branches {
        let mut n = head.clone();
        cond(&b.pre, &mut n);
        tasks(&b.tasks, &mut n);
        mark(&mut b.pre, &n);
    }
}

pub fn axiom(ax: &mut Axiom) {
    let mut head = vec![0; ax.nvars as usize];
    ax.head.args.iter().for_each(|p| pat(p, &mut head));
    for (_, body) in &mut ax.branches {
        let mut n = head.clone();
        cond(body, &mut n);
        mark(body, &n);
    }
}

#[cfg(test)]
mod tests {
    use super::super::domain::{Cond, Domain};
    use std::path::Path;

    fn unread_of(c: &Cond) -> Vec<u64> {
        match c {
            Cond::Atom(a) => vec![a.unread],
            Cond::And(cs) => cs.iter().flat_map(unread_of).collect(),
            _ => Vec::new(),
        }
    }

    #[test]
    fn a_variable_read_nowhere_else_in_its_branch_is_unread() {
        let d = Domain::parse(
            Path::new("d.shop"),
            "(defdomain d ((:operator (!o ?x) ((p ?x ?y) (q ?z ?z)) () ())
               (:method (m ?a) one ((r ?a ?f ?g)) ((!o ?f)) two ((s ?f)) ())
               (:- (ax ?h) ((t ?h ?k)))))",
        )
        .unwrap();
        // ?y once; ?z twice
        assert_eq!(unread_of(&d.operators[0].pre), vec![0b10, 0]);
        // branch one: ?a is the head's, ?f is read by a task, ?g nowhere; branch two: ?f only there
        assert_eq!(unread_of(&d.methods[0].branches[0].pre), vec![0b100]);
        assert_eq!(unread_of(&d.methods[0].branches[1].pre), vec![0b1]);
        assert_eq!(unread_of(&d.axioms[0].branches[0].1), vec![0b10]);
    }
}
