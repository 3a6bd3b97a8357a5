//! The planner's SHOP semantics, each on a small domain written for it.

use std::path::Path;

use robel::htn::{Domain, Flow, Limits, Plan, Planner};

fn plans(domain: &str, problem: &str) -> Vec<String> {
    plans_with(domain, problem, &Limits::default()).into_iter().map(|p| steps(&p)).collect()
}

fn plans_with(domain: &str, problem: &str, limits: &Limits) -> Vec<Plan> {
    let d = Domain::parse(Path::new("test.shop"), domain).unwrap();
    let p = d.problem(Path::new("problem.shop"), problem).unwrap();
    let all = Planner::new(&d, &p).all_plans(limits).unwrap();
    // counting runs the same search without recording plans
    let mut planner = Planner::new(&d, &p);
    let counted = planner.count(limits).unwrap();
    assert_eq!(counted.plans, all.len() as u64, "Planner::count disagrees with all_plans");
    assert_eq!(planner.all_plans(limits).unwrap(), all, "counting left the planner changed");
    all
}

fn steps(p: &Plan) -> String {
    p.steps.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(" ")
}

const PICK: &str = "(defdomain pick (
    (:operator (!take ?x) () () ((taken ?x)))
    (:method (pick) ((item ?x)) ((!take ?x)))
    (:method (pick-first) (:first (item ?x)) ((!take ?x)))
    (:method (pick-either) first ((item ?x) (big ?x)) ((!take ?x)) second ((item ?x)) ((!take none)))))";

#[test]
fn every_binding_of_a_method_precondition_is_an_alternative() {
    let got = plans(PICK, "(defproblem p pick ((item a) (item b) (item c)) ((pick)))");
    assert_eq!(got, vec!["(!take a)", "(!take b)", "(!take c)"]);
}

#[test]
fn first_keeps_only_the_first_binding() {
    let got = plans(PICK, "(defproblem p pick ((item b) (item a)) ((pick-first)))");
    assert_eq!(got, vec!["(!take b)"]);
}

#[test]
fn method_branches_are_if_then_else() {
    // the first branch is satisfiable: the second is never tried
    let got = plans(PICK, "(defproblem p pick ((item a) (item b) (big b)) ((pick-either)))");
    assert_eq!(got, vec!["(!take b)"]);
    // the first branch fails: the second is used
    let got = plans(PICK, "(defproblem p pick ((item a)) ((pick-either)))");
    assert_eq!(got, vec!["(!take none)"]);
}

#[test]
fn a_failing_later_step_backtracks_into_earlier_bindings() {
    let d = "(defdomain bt (
        (:operator (!choose ?x) () () ((chosen ?x)))
        (:operator (!check ?x) ((good ?x)) () ())
        (:method (go) ((cand ?x)) ((!choose ?x) (!check ?x)))))";
    let got = plans(d, "(defproblem p bt ((cand a) (cand b) (cand c) (good b) (good c)) ((go)))");
    assert_eq!(got, vec!["(!choose b) (!check b)", "(!choose c) (!check c)"]);
}

#[test]
fn several_methods_for_one_task_are_alternatives_in_file_order() {
    let d = "(defdomain alt (
        (:operator (!a) () () ())
        (:operator (!b) () () ())
        (:method (t) () ((!a)))
        (:method (t) () ((!b)))))";
    assert_eq!(plans(d, "(defproblem p alt () ((t) (t)))"), vec!["(!a) (!a)", "(!a) (!b)", "(!b) (!a)", "(!b) (!b)"]);
}

#[test]
fn operator_preconditions_use_their_first_satisfier_and_effects_apply() {
    let d = "(defdomain ops (
        (:operator (!grab ?x) ((free ?x)) ((free ?x)) ((held ?x)))
        (:operator (!report ?x) ((held ?x)) () ())
        (:method (go) () ((!grab ?x) (!report ?x)))))";
    let got = plans(d, "(defproblem p ops ((free a) (free b)) ((go)))");
    assert_eq!(got, vec!["(!grab a) (!report a)"]);
}

#[test]
fn dotted_lists_split_head_and_tail() {
    let d = "(defdomain lists (
        (:operator (!visit ?x) () () ())
        (:method (walk (?h . ?t)) () ((!visit ?h) (walk ?t)))
        (:method (walk nil) () ())))";
    let got = plans(d, "(defproblem p lists () ((walk (a b c))))");
    assert_eq!(got, vec!["(!visit a) (!visit b) (!visit c)"]);
    let got = plans(d, "(defproblem p lists ((route (x . (y)))) ((walk (x y))))");
    assert_eq!(got, vec!["(!visit x) (!visit y)"]);
}

#[test]
fn forall_imply_not_and_or() {
    let d = "(defdomain logic (
        (:operator (!ok ?tag) () () ())
        (:method (check-forall) ((forall (?x) ((item ?x)) ((clean ?x)))) ((!ok forall)))
        (:method (check-imply) ((imply (big ?x) (heavy ?x))) ((!ok imply)))
        (:method (check-not) ((item ?x) (not (clean ?x))) ((!ok ?x)))
        (:method (check-or) ((or (big ?x) (clean ?x))) ((!ok ?x)))))";
    let all_clean = "(defproblem p logic ((item a) (item b) (clean a) (clean b)) ((check-forall)))";
    assert_eq!(plans(d, all_clean), vec!["(!ok forall)"]);
    let one_dirty = "(defproblem p logic ((item a) (item b) (clean a)) ((check-forall)))";
    assert!(plans(d, one_dirty).is_empty());
    assert_eq!(plans(d, "(defproblem p logic ((big a) (heavy a)) ((check-imply)))"), vec!["(!ok imply)"]);
    assert!(plans(d, "(defproblem p logic ((big a)) ((check-imply)))").is_empty());
    assert_eq!(plans(d, "(defproblem p logic ((item a) (item b) (clean a)) ((check-not)))"), vec!["(!ok b)"]);
    assert_eq!(plans(d, "(defproblem p logic ((big a) (clean b)) ((check-or)))"), vec!["(!ok a)", "(!ok b)"]);
}

#[test]
fn call_eval_and_assign_compute_and_compare() {
    let d = "(defdomain arith (
        (:operator (!set ?old ?new) ((count ?old)) ((count ?old)) ((count ?new)))
        (:method (inc) ((count ?c) (assign ?n (call + ?c 1))) ((!set ?c ?n)))
        (:method (upto ?k) ((count ?c) (call < ?c ?k)) ((inc) (upto ?k)) () ())
        (:method (halve) ((count ?c) (eval (>= ?c 4)) (assign ?h (/ ?c 2))) ((!set ?c ?h)))))";
    assert_eq!(plans(d, "(defproblem p arith ((count 1)) ((upto 3)))"), vec!["(!set 1 2) (!set 2 3)"]);
    assert_eq!(plans(d, "(defproblem p arith ((count 6)) ((halve)))"), vec!["(!set 6 3)"]);
    assert!(plans(d, "(defproblem p arith ((count 3)) ((halve)))").is_empty());
}

#[test]
fn axioms_derive_facts_and_recurse() {
    let d = "(defdomain graph (
        (:operator (!go ?a ?b) () () ())
        (:- (reach ?a ?b) ((edge ?a ?b)))
        (:- (reach ?a ?b) ((edge ?a ?c) (reach ?c ?b)))
        (:- (safe ?x) guarded ((guard ?x)) open ((place ?x) (not (bad ?x))))
        (:method (travel ?a) ((reach ?a ?b)) ((!go ?a ?b)))
        (:method (safe-places) ((place ?x) (safe ?x)) ((!go ?x ?x)))
        (:method (any-safe) ((safe ?x)) ((!go ?x ?x)))))";
    let got = plans(d, "(defproblem p graph ((edge a b) (edge b c) (edge c d)) ((travel a)))");
    assert_eq!(got, vec!["(!go a b)", "(!go a c)", "(!go a d)"]);
    let facts = "((place a) (place b) (place c) (bad b) (bad c) (guard c))";
    let got = plans(d, &format!("(defproblem p graph {facts} ((safe-places)))"));
    assert_eq!(got, vec!["(!go a a)", "(!go c c)"]);
    // axiom branches are if-then-else: with ?x unbound the `guarded` branch has a
    // satisfier (c), so the `open` branch (which would give a) is not tried
    let got = plans(d, &format!("(defproblem p graph {facts} ((any-safe)))"));
    assert_eq!(got, vec!["(!go c c)"]);
}

#[test]
fn plan_cost_and_decomposition_tree() {
    let d = "(defdomain costs (
        (:operator (!cheap) () () () 1)
        (:op (!dear ?n) :cost (* ?n 10))
        (:method (job) () ((!cheap) (sub)))
        (:method (sub) named () ((!dear 2)))))";
    let ps = plans_with(d, "(defproblem p costs () ((job)))", &Limits::default());
    assert_eq!(ps.len(), 1);
    assert_eq!(ps[0].cost, 21.0);
    assert_eq!(ps[0].step_costs, vec![1.0, 20.0]);
    let text = ps[0].tree_text();
    assert_eq!(text, "(job)  [branch0]\n  (!cheap)\n  (sub)  [named]\n    (!dear 2)\n");
}

#[test]
fn plan_and_depth_limits() {
    let d = "(defdomain inf (
        (:operator (!tick) () () ())
        (:method (loop) () ((!tick) (loop)))
        (:method (two) () ((!tick)))
        (:method (two) () ((!tick) (!tick)))))";
    let limited = Limits { max_plans: Some(1), ..Limits::default() };
    assert_eq!(plans_with(d, "(defproblem p inf () ((two)))", &limited).len(), 1);
    let dom = Domain::parse(Path::new("d"), d).unwrap();
    let prob = dom.problem(Path::new("p"), "(defproblem p inf () ((loop)))").unwrap();
    let stats = Planner::new(&dom, &prob).run(&Limits { max_depth: 50, max_plans: None }, |_| Flow::Continue).unwrap();
    assert_eq!(stats.plans, 0);
    assert!(stats.depth_cut);
    let counted = Planner::new(&dom, &prob).count(&Limits { max_depth: 50, max_plans: None }).unwrap();
    assert_eq!((counted.plans, counted.depth_cut), (0, true));
}

#[test]
fn plans_are_streamed_and_the_search_can_be_stopped() {
    let dom = Domain::parse(Path::new("d"), PICK).unwrap();
    let prob = dom.problem(Path::new("p"), "(defproblem p pick ((item a) (item b) (item c)) ((pick)))").unwrap();
    let mut planner = Planner::new(&dom, &prob);
    let mut seen = Vec::new();
    let stats = planner
        .run(&Limits::default(), |v| {
            seen.push(v.len());
            if seen.len() == 2 {
                Flow::Stop
            } else {
                Flow::Continue
            }
        })
        .unwrap();
    assert_eq!(seen, vec![1, 1]);
    assert!(stats.stopped);
    // the state is restored after a run: a second run finds the same plans
    assert_eq!(planner.all_plans(&Limits::default()).unwrap().len(), 3);
}

#[test]
fn run_time_errors_are_reported_not_panicked() {
    let d = "(defdomain bad (
        (:operator (!x ?v) () () ())
        (:method (divide) ((assign ?v (/ 1 0))) ((!x ?v)))
        (:method (typed) ((call + a 1)) ((!x 1)))))";
    let dom = Domain::parse(Path::new("d"), d).unwrap();
    for task in ["divide", "typed"] {
        let prob = dom.problem(Path::new("p"), &format!("(defproblem p bad () (({task})))")).unwrap();
        let e = Planner::new(&dom, &prob).first_plan().unwrap_err().to_string();
        assert!(e.contains("line 3") || e.contains("line 4"), "{e}");
    }
}

#[test]
fn bad_input_is_named_with_line_and_column() {
    let e = Domain::parse(Path::new("x.shop"), "(defdomain d (\n (:method (m) () ((!a)))\n").unwrap_err().to_string();
    assert!(e.contains("x.shop") && e.contains("line 1, column 14"), "{e}");
    // as in SHOP3, an undefined operator is a warning when loading and an error when reached
    let d = Domain::parse(Path::new("x.shop"), "(defdomain d (\n  (:method (m) () ((!a)))))").unwrap();
    assert!(d.warnings[0].contains("undefined operator !a") && d.warnings[0].contains("line 2"), "{:?}", d.warnings);
    let p = d.problem(Path::new("p.shop"), "(defproblem p d () ((m)))").unwrap();
    let e = Planner::new(&d, &p).first_plan().unwrap_err().to_string();
    assert!(e.contains("undefined operator !a"), "{e}");
    let e = Domain::parse(Path::new("x.shop"), "(defdomain d ((:operator (!a) () () ())))").unwrap();
    let e = e.problem(Path::new("p.shop"), "(defproblem p d ()\n ((go)))").unwrap_err().to_string();
    assert!(e.contains("p.shop") && e.contains("undefined task go") && e.contains("line 2, column 3"), "{e}");
    let d = Domain::parse(Path::new("x.shop"), "(defdomain d ((:operator (!a) (sort-of) () ())))");
    assert!(d.is_ok());
    let e = Domain::parse(Path::new("x.shop"), "(defdomain d ((:method (m) (enforce (p ?x)) ())))")
        .unwrap_err()
        .to_string();
    assert!(e.contains("enforce") && e.contains("column 29"), "{e}");
    let e = Domain::parse(Path::new("x.shop"), "(defdomain d ((:method (m) ((eval (format t \"hi\"))) ())))")
        .unwrap_err()
        .to_string();
    assert!(e.contains("format") && e.contains("arbitrary Lisp"), "{e}");
}

const ORDER: &str = "(defdomain order (
    (:operator (!a) () () ())
    (:operator (!b) () () ())
    (:operator (!c) () () ())
    (:method (both) () (:unordered (!a) (!b)))
    (:method (seq) () ((:task !a) (:task !b)))))";

#[test]
fn unordered_tasks_are_tried_in_every_order() {
    assert_eq!(plans(ORDER, "(defproblem p order () ((both)))"), vec!["(!a) (!b)", "(!b) (!a)"]);
    let got = plans(ORDER, "(defproblem p order () (:unordered (!a) (!b) (!c)))");
    assert_eq!(
        got,
        vec![
            "(!a) (!b) (!c)",
            "(!a) (!c) (!b)",
            "(!b) (!a) (!c)",
            "(!b) (!c) (!a)",
            "(!c) (!a) (!b)",
            "(!c) (!b) (!a)"
        ]
    );
    // :task marks a task; the list stays ordered
    assert_eq!(plans(ORDER, "(defproblem p order () ((seq)))"), vec!["(!a) (!b)"]);
}

#[test]
fn an_immediate_task_goes_first_and_a_reduction_is_continued_first() {
    let got = plans(ORDER, "(defproblem p order () (:unordered (!a) (:immediate !b)))");
    assert_eq!(got, vec!["(!b) (!a)"]);
    let got = plans(ORDER, "(defproblem p order () (:unordered (:task :immediate !c) (!a)))");
    assert_eq!(got, vec!["(!c) (!a)"]);
    // after (seq) is reduced, its first task (!a) is reduced next; then the
    // older top task (!c) comes before the newly exposed (!b)
    let got = plans(ORDER, "(defproblem p order () (:unordered (seq) (!c)))");
    assert_eq!(got, vec!["(!a) (!c) (!b)", "(!a) (!b) (!c)", "(!c) (!a) (!b)"]);
}

#[test]
fn a_protected_atom_cannot_be_deleted_until_unprotected() {
    let d = "(defdomain prot (
        (:operator (!protect ?g) () ((:protection ?g)) 0)
        (:operator (!unprotect ?g) ((:protection ?g)) () 0)
        (:operator (!move) ((at home)) ((at work)))
        (:method (go) () ((!protect (at home)) (!move)))
        (:method (go-later) () ((!protect (at home)) (!unprotect (at home)) (!move)))
        (:method (twice) () ((!protect (at home)) (!protect (at home)) (!unprotect (at home)) (!move)))))";
    assert!(plans(d, "(defproblem p prot ((at home)) ((go)))").is_empty());
    assert_eq!(plans(d, "(defproblem p prot ((at home)) ((go-later)))").len(), 1);
    // protections are counted
    assert!(plans(d, "(defproblem p prot ((at home)) ((twice)))").is_empty());
    // protecting what does not hold is an error
    let dom = Domain::parse(Path::new("d"), d).unwrap();
    let p = dom.problem(Path::new("p"), "(defproblem p prot () ((go)))").unwrap();
    let e = Planner::new(&dom, &p).first_plan().unwrap_err().to_string();
    assert!(e.contains("protects (at home)"), "{e}");
}

#[test]
fn forall_effects_and_variable_effect_lists() {
    let d = "(defdomain eff (
        (:operator (!clear-all) () ((forall (?x) (on ?x) ((on ?x)))) ((cleared)))
        (:operator (!check-empty) ((cleared) (not (on ?y))) () ())
        (:operator (!!assert ?g) () ?g 0)
        (:op (!!retract ?g) :delete ?g :cost 0)
        (:operator (!has ?x) ((p ?x)) () ())
        (:method (go) () ((!clear-all) (!check-empty)))
        (:method (roundtrip) () ((!!assert ((p a) (p b))) (!has b) (!!retract ((p b))) (!has ?z)))))";
    assert_eq!(plans(d, "(defproblem p eff ((on a) (on b)) ((go)))"), vec!["(!clear-all) (!check-empty)"]);
    assert_eq!(
        plans(d, "(defproblem p eff () ((roundtrip)))"),
        vec!["(!!assert ((p a) (p b))) (!has b) (!!retract ((p b))) (!has a)"]
    );
}

#[test]
fn setof_bagof_sort_by_exists_and_goal_variables() {
    let d = "(defdomain coll (
        (:operator (!got ?x) () () ())
        (:method (kinds) ((setof ?k (item ?x ?k) ?ks)) ((!got ?ks)))
        (:method (all-kinds) ((bagof ?k (item ?x ?k) ?ks)) ((!got ?ks)))
        (:method (none) ((setof ?k (nothing ?k) ?ks)) ((!got ?ks)))
        (:method (heaviest) (:sort-by ?w #'> ((weight ?x ?w))) ((!got ?x)))
        (:method (lightest) (:sort-by ?w ((weight ?x ?w))) ((!got ?x)))
        (:method (any) ((exists (?x) (item ?x ?k))) ((!got yes)))
        (:method (goals ?gs) ((all-true ?gs)) ((!got ok)))
        (:- (all-true nil) ())
        (:- (all-true (?g . ?rest)) (and ?g (all-true ?rest)))))";
    let facts = "((item a red) (item b red) (item c blue) (weight a 1) (weight b 3) (weight c 2))";
    let run = |task: &str| plans(d, &format!("(defproblem p coll {facts} (({task})))"));
    assert_eq!(run("kinds"), vec!["(!got (red blue))"]);
    assert_eq!(run("all-kinds"), vec!["(!got (red red blue))"]);
    assert!(run("none").is_empty(), "setof fails when nothing satisfies");
    assert_eq!(run("heaviest"), vec!["(!got b)", "(!got c)", "(!got a)"]);
    assert_eq!(run("lightest"), vec!["(!got a)", "(!got c)", "(!got b)"]);
    assert_eq!(run("any"), vec!["(!got yes)"]);
    assert_eq!(run("goals ((item a red) (weight c 2))"), vec!["(!got ok)"]);
    assert!(run("goals ((item a blue))").is_empty());
}

#[test]
fn files_read_as_the_lisp_reader_reads_them() {
    // upper case symbols, SHOP1 operators, #'f function references, Lisp numbers
    let d = "(defdomain (Case :redefine-ok t) (
        (:OPERATOR (!Drive ?X ?Y ?Z) ((AT ?X ?Y)) ((at ?x ?z)))
        (:operator (!note ?x) () () () 0.01L0)
        (:method (go ?t ?to) ((at ?t ?from) (call #'< 1 2)) ((!drive ?t ?from ?to) (!NOTE 1/2)))))";
    let dom = Domain::parse(Path::new("d"), d).unwrap();
    let p = dom.problem(Path::new("p"), "(defproblem P CASE ((at TRUCK home)) ((GO truck work)))").unwrap();
    let plan = Planner::new(&dom, &p).first_plan().unwrap().unwrap();
    assert_eq!(steps(&plan), "(!drive truck home work) (!note 0.5)");
    assert!((plan.cost - 1.01).abs() < 1e-9, "{}", plan.cost);
}
