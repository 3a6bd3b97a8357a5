//! The memoized count (`Planner::count`) against the plans the search
//! streams (`Planner::run`) and the exhaustive count, on domains written to
//! trip a memo up: facts deleted and added again (so their order changes),
//! operators taking the first satisfier, `:first`, counters in the state,
//! axioms, `forall`, depth and plan limits.

use std::path::Path;

use robel::htn::{Domain, Flow, Limits, Planner};
use robel::rng::Rng;

/// `(play K)` toggles lamps: switch one on (every off lamp an
/// alternative), switch one off, drop the first lit lamp (whichever is first
/// in the state: order matters), or wait when all are off; some branches
/// tick a clock.
const TOGGLES: &str = "(defdomain toggles (
  (:operator (!on ?x) ((off ?x)) ((off ?x)) ((on ?x)))
  (:operator (!off ?x) ((on ?x)) ((on ?x)) ((off ?x)))
  (:operator (!drop_first) ((on ?x)) ((on ?x)) ((off ?x) (dropped ?x)))
  (:operator (!tick ?c ?n) ((clock ?c)) ((clock ?c)) ((clock ?n)))
  (:- (lit ?x) ((on ?x)))
  (:method (play ?k)
    turn_on ((call > ?k 0) (assign ?m (- ?k 1)) (item ?x) (off ?x)) ((!on ?x) (play ?m)))
  (:method (play ?k)
    turn_off ((call > ?k 0) (assign ?m (- ?k 1)) (lit ?x)) ((!off ?x) (play ?m)))
  (:method (play ?k)
    drop ((call > ?k 0) (assign ?m (- ?k 1)) (:first (lit ?y)) (clock ?c) (assign ?n (+ ?c 1)) (call < ?n 3))
         ((!drop_first) (!tick ?c ?n) (play ?m)))
  (:method (play ?k)
    wait ((call > ?k 0) (assign ?m (- ?k 1)) (forall (?z) ((item ?z)) ((off ?z))))
         ((play ?m))
    stop ((call = ?k 0)) ())
  (:method (check)
    some ((dropped ?d) (item ?d)) ()
    none () ())))";

fn problem(rng: &mut Rng, k: usize) -> String {
    let mut facts = Vec::new();
    let n = 2 + rng.below(3);
    for i in 0..n {
        facts.push(format!("(item l{i})"));
        facts.push(if rng.below(2) == 0 { format!("(on l{i})") } else { format!("(off l{i})") });
    }
    // a random fact order
    for i in (1..facts.len()).rev() {
        facts.swap(i, rng.below(i + 1));
    }
    facts.push("(clock 0)".into());
    format!("(defproblem p toggles ({}) ((play {k}) (check)))", facts.join(" "))
}

fn counts(dom: &Domain, text: &str, limits: &Limits) -> (u64, u64, u64, bool, bool) {
    let p = dom.problem(Path::new("p.shop"), text).unwrap();
    let streamed = Planner::new(dom, &p).run(limits, |_| Flow::Continue).unwrap();
    let mut planner = Planner::new(dom, &p);
    let memo = planner.count(limits).unwrap();
    let exhaustive = planner.count_exhaustive(limits).unwrap();
    assert_eq!(memo.depth_cut, streamed.depth_cut, "{text}");
    assert_eq!(memo.stopped, streamed.stopped, "{text}");
    (streamed.plans, memo.plans, exhaustive.plans, memo.memo_hits > 0, streamed.depth_cut)
}

#[test]
fn the_memoized_count_is_the_number_of_plans_streamed() {
    let dom = Domain::parse(Path::new("toggles.shop"), TOGGLES).unwrap();
    let mut rng = Rng::new(7, 1);
    let mut hits = 0;
    for case in 0..60 {
        let k = 1 + rng.below(6);
        let text = problem(&mut rng, k);
        let (streamed, memo, exhaustive, hit, _) = counts(&dom, &text, &Limits::default());
        assert_eq!((memo, exhaustive), (streamed, streamed), "case {case}: {text}");
        hits += usize::from(hit);
    }
    // the memo is exercised, not bypassed
    assert!(hits > 30, "{hits}");
}

#[test]
fn depth_and_plan_limits_apply_to_the_memoized_count() {
    let dom = Domain::parse(Path::new("toggles.shop"), TOGGLES).unwrap();
    let mut rng = Rng::new(11, 2);
    let mut cuts = 0;
    for case in 0..40 {
        let k = 3 + rng.below(3);
        let text = problem(&mut rng, k);
        for max_depth in [3, 6, 9, 12, 15] {
            let limits = Limits { max_depth, max_plans: None };
            let (streamed, memo, exhaustive, _, cut) = counts(&dom, &text, &limits);
            assert_eq!((memo, exhaustive), (streamed, streamed), "case {case}, depth {max_depth}: {text}");
            cuts += usize::from(cut);
        }
        for max_plans in [1, 7, 50] {
            let limits = Limits { max_plans: Some(max_plans), ..Limits::default() };
            let (streamed, memo, exhaustive, _, _) = counts(&dom, &text, &limits);
            assert_eq!((memo, exhaustive), (streamed, streamed), "case {case}, {max_plans} plans: {text}");
        }
    }
    assert!(cuts > 20, "{cuts}");
}

#[test]
fn the_first_satisfier_follows_the_fact_order_after_deletions() {
    // (!take) takes the first (p ?x); putting a fact back moves it last, so
    // which fact is taken second depends on the path: the counts differ by
    // path and the memo must not merge them
    let d = "(defdomain order (
        (:operator (!take_first) ((p ?x)) ((p ?x)) ((held ?x)))
        (:operator (!put_back ?x) ((held ?x)) ((held ?x)) ((p ?x)))
        (:operator (!note ?x) () () ())
        (:method (go) cycle ((p ?x)) ((!take_first) (!put_back ?x) (after)))
        (:method (go) skip () ((after)))
        (:method (after) () ((!take_first) (branch)))
        (:method (branch) ((held ?x) (wide ?x) (opt ?o)) ((!note ?o)))
        (:method (branch) ((held ?x) (narrow ?x)) ((!note ?x)))))";
    let dom = Domain::parse(Path::new("order.shop"), d).unwrap();
    let text = "(defproblem p order ((p a) (p b) (wide a) (narrow b) (opt 1) (opt 2) (opt 3)) ((go)))".to_string();
    let (streamed, memo, exhaustive, _, _) = counts(&dom, &text, &Limits::default());
    // cycle: a is put back last, so b is taken next: 1 plan; skip: a is taken: 3 plans
    assert_eq!((streamed, memo, exhaustive), (4, 4, 4));
}
