//! A general SHOP-style HTN planner, for totally and partially ordered
//! task networks.
//!
//! It reads SHOP2/SHOP3 domains and problems as SHOP3 writes them
//! ([`Domain::parse`], [`Domain::problem`], [`Domain::problem_named`]: the
//! Lisp reader's case folding, `defdomain` options and wrappers, several
//! problems per file, SHOP1 operators, PDDL actions), and searches
//! depth-first with backtracking ([`Planner`]): the first plan, or every
//! plan streamed to a callback, each once, with its cost and decomposition
//! tree, under depth and plan-count limits. The semantics (if-then-else
//! method branches, backtracking over bindings, `:first`, axioms, `forall`,
//! `call`, `:unordered` and `:immediate` task choice, protections, `setof`,
//! `:sort-by`) are SHOP2's; what is supported and what is refused (Lisp
//! evaluation) is listed in `docs/htn.md`.
//!
//! ```
//! use robel::htn::{Domain, Planner};
//! use std::path::Path;
//! let d = Domain::parse(Path::new("d.shop"), "(defdomain d ((:operator (!say ?x) () () ())
//!     (:method (greet ?x) ((friend ?x)) ((!say ?x)))))").unwrap();
//! let p = d.problem(Path::new("p.shop"), "(defproblem p d ((friend ann)) ((greet ann)))").unwrap();
//! let plan = Planner::new(&d, &p).first_plan().unwrap().unwrap();
//! assert_eq!(plan.steps[0].to_string(), "(!say ann)");
//! ```
//!
//! The planner knows nothing of robots: modality synthesis is one domain
//! file it runs (`crate::synth`).

mod domain;
mod memo;
mod network;
mod plan;
mod search;
mod sexpr;
mod state;
mod store;
mod term;
mod unused;

pub use domain::{Domain, Problem};
pub use plan::{Plan, TreeNode};
pub use search::{with_stack, Flow, Limits, PlanView, Planner, SearchStats};
pub use sexpr::{parse as parse_sexpr, Node as SxNode, Pos, Sx, SyntaxError};
pub use term::{Atom, Sym, Symbols, Term, Val};
