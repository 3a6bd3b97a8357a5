//! Classic SHOP domains with known plans, run through the library and the
//! `robel htn plan` command.

mod common;
use common::robel;

use std::path::Path;

use robel::htn::{with_stack, Domain, Limits, Planner};

const BASIC: &str = "; the SHOP2 distribution's first example
(defdomain basic (
  (:operator (!pickup ?a) () () ((have ?a)))
  (:operator (!drop ?a) ((have ?a)) ((have ?a)) ())
  (:method (swap ?x ?y)
    ((have ?x)) ((!drop ?x) (!pickup ?y))
    ((have ?y)) ((!drop ?y) (!pickup ?x)))))";

const HANOI: &str = "(defdomain hanoi (
  (:operator (!move ?disk ?from ?to) ((on ?disk ?from)) ((on ?disk ?from)) ((on ?disk ?to)))
  (:method (hanoi ?n ?from ?to ?via)
    done ((call = ?n 0)) ()
    recurse ((assign ?m (- ?n 1)))
      ((hanoi ?m ?from ?via ?to) (!move ?n ?from ?to) (hanoi ?m ?via ?to ?from)))))";

// the travel example of the SHOP family's tutorials: walk if near, else take a taxi and pay
const TRAVEL: &str = "(defdomain travel (
  (:operator (!walk ?a ?x ?y) ((at ?a ?x)) ((at ?a ?x)) ((at ?a ?y)))
  (:operator (!call_taxi ?a ?x) () () ((taxi_at ?x)))
  (:operator (!ride_taxi ?a ?x ?y)
    ((at ?a ?x) (taxi_at ?x) (dist ?x ?y ?d) (assign ?fare (+ 1.5 (* 0.5 ?d))))
    ((at ?a ?x) (taxi_at ?x))
    ((at ?a ?y) (taxi_at ?y) (owe ?a ?fare)))
  (:operator (!pay_driver ?a)
    ((cash ?a ?c) (owe ?a ?o) (call >= ?c ?o) (assign ?left (- ?c ?o)))
    ((cash ?a ?c) (owe ?a ?o))
    ((cash ?a ?left)))
  (:op (!note_cash ?a ?c) :precond ((cash ?a ?c)) :cost 0)
  (:method (travel ?a ?x ?y)
    by_foot ((dist ?x ?y ?d) (call <= ?d 2)) ((!walk ?a ?x ?y))
    by_taxi ((cash ?a ?c) (dist ?x ?y ?d) (call >= ?c (+ 1.5 (* 0.5 ?d))))
      ((!call_taxi ?a ?x) (!ride_taxi ?a ?x ?y) (!pay_driver ?a)))
  (:method (report ?a) ((cash ?a ?c)) ((!note_cash ?a ?c)))))";

fn plans(domain: &str, problem: &str) -> Vec<Vec<String>> {
    let d = Domain::parse(Path::new("d.shop"), domain).unwrap();
    let p = d.problem(Path::new("p.shop"), problem).unwrap();
    with_stack(64 << 20, || {
        let ps = Planner::new(&d, &p).all_plans(&Limits::default()).unwrap();
        ps.iter().map(|p| p.steps.iter().map(|s| s.to_string()).collect()).collect()
    })
}

#[test]
fn basic_swaps_what_it_has() {
    let got = plans(BASIC, "(defproblem problem1 basic ((have kiwi)) ((swap banjo kiwi)))");
    assert_eq!(got, vec![vec!["(!drop kiwi)", "(!pickup banjo)"]]);
}

#[test]
fn hanoi_moves_three_disks_in_seven_moves_and_ten_in_1023() {
    let got = plans(HANOI, "(defproblem h3 hanoi ((on 1 a) (on 2 a) (on 3 a)) ((hanoi 3 a c b)))");
    let want = [
        "(!move 1 a c)",
        "(!move 2 a b)",
        "(!move 1 c b)",
        "(!move 3 a c)",
        "(!move 1 b a)",
        "(!move 2 b c)",
        "(!move 1 a c)",
    ];
    assert_eq!(got, vec![want.to_vec()]);
    let facts: String = (1..=10).map(|i| format!("(on {i} a) ")).collect();
    let got = plans(HANOI, &format!("(defproblem h10 hanoi ({facts}) ((hanoi 10 a c b)))"));
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].len(), 1023);
    assert_eq!(got[0][511], "(!move 10 a c)");
}

#[test]
fn travel_walks_when_near_and_takes_a_taxi_when_far() {
    let near = "(defproblem p travel ((at me home) (cash me 20) (dist home park 2)) ((travel me home park)))";
    assert_eq!(plans(TRAVEL, near), vec![vec!["(!walk me home park)"]]);
    let far = "(defproblem p travel ((at me home) (cash me 20) (dist home park 8))
                 ((travel me home park) (report me)))";
    let want = ["(!call_taxi me home)", "(!ride_taxi me home park)", "(!pay_driver me)", "(!note_cash me 14.5)"];
    assert_eq!(plans(TRAVEL, far), vec![want.to_vec()]);
    let poor = "(defproblem p travel ((at me home) (cash me 3) (dist home park 8)) ((travel me home park)))";
    assert!(plans(TRAVEL, poor).is_empty());
}

#[test]
fn the_htn_plan_command_prints_plans_trees_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("basic.shop");
    let p = dir.path().join("problem.shop");
    std::fs::write(&d, BASIC).unwrap();
    std::fs::write(&p, "(defproblem problem1 basic ((have kiwi)) ((swap banjo kiwi)))").unwrap();
    let (code, out, _) = robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap(), "--tree"]);
    assert_eq!(code, 0);
    assert!(out.contains("(!drop kiwi)") && out.contains("(swap banjo kiwi)  [branch1]"), "{out}");
    let (code, out, _) = robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap(), "--all", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["count"], 1);
    assert_eq!(v["plans"][0]["steps"][1], "(!pickup banjo)");
    // no plan: exit code 1
    std::fs::write(&p, "(defproblem problem1 basic () ((swap banjo kiwi)))").unwrap();
    let (code, out, _) = robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap()]);
    assert_eq!((code, out.trim()), (1, "0 plan(s), 0 reductions"));
    // a parse error: file, line and column, exit code 2
    std::fs::write(&p, "(defproblem problem1 basic\n  ((have kiwi)\n").unwrap();
    let (code, _, err) = robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("problem.shop") && err.contains("line 2, column 3"), "{err}");
}
