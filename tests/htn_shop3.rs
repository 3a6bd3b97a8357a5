//! SHOP3's own example domains and problems (tests/fixtures/shop3), read
//! unchanged: every plan found is replayed by an independent validator
//! (tests/plan_validator) and must reach the problem's goals.

mod common;
mod plan_validator;

use std::path::{Path, PathBuf};

use plan_validator::{State, Validator, T};
use robel::htn::{with_stack, Domain, Limits, Plan, Planner};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/shop3").join(name)
}

/// The first plan of problem `name` of `problem_file`, replayed: its steps
/// and the final state; `None` if the planner finds no plan.
fn plan_and_replay(domain_file: &str, problem_file: &str, name: Option<&str>) -> Option<(Vec<T>, State)> {
    let (dpath, ppath) = (fixture(domain_file), fixture(problem_file));
    let domain = Domain::load(&dpath).unwrap();
    let problem = domain.load_problem_named(&ppath, name).unwrap();
    let plan = with_stack(256 << 20, || Planner::new(&domain, &problem).first_plan().unwrap())?;
    let steps = steps_of(&plan);
    let (facts, _) = plan_validator::problem(&ppath, name);
    let end = Validator::load(&dpath).replay(facts, &steps).unwrap_or_else(|e| panic!("{problem_file}: {e}"));
    Some((steps, end))
}

fn steps_of(plan: &Plan) -> Vec<T> {
    plan.steps
        .iter()
        .map(|a| {
            let mut v = vec![T::S(a.pred.clone())];
            v.extend(a.args.iter().map(T::from_term));
            T::L(v)
        })
        .collect()
}

/// The goals of an `(achieve-goals (goal ...))` task list.
fn achieve_goals(problem_file: &str) -> Vec<T> {
    let (_, tasks) = plan_validator::problem(&fixture(problem_file), None);
    let T::L(ts) = tasks else { panic!() };
    let T::L(task) = &ts[0] else { panic!() };
    let T::L(goals) = &task[1] else { panic!() };
    goals.clone()
}

fn assert_hold(goals: &[T], state: &State, what: &str) {
    for g in goals {
        assert!(state.contains(g), "{what}: goal {g} does not hold at the end");
    }
}

#[test]
fn blocks_world_100_blocks() {
    let (steps, end) = plan_and_replay("blocks-block2.lisp", "blocks-problem100.lisp", None).expect("a plan");
    assert!(steps.len() > 100);
    assert_hold(&achieve_goals("blocks-problem100.lisp"), &end, "blocks");
}

#[test]
fn depots() {
    for p in ["depots-pfile01.lisp", "depots-pfile02.lisp"] {
        let (_, end) = plan_and_replay("depots-depots.lisp", p, None).expect("a plan");
        assert_hold(&achieve_goals(p), &end, p);
    }
}

/// The tasks of the first `(:unordered (:task name args..) ..)` of a task list, as atoms.
fn unordered_tasks(problem_file: &str, name: Option<&str>) -> Vec<T> {
    let (_, tasks) = plan_validator::problem(&fixture(problem_file), name);
    fn find(t: &T) -> Option<Vec<T>> {
        let T::L(ts) = t else { return None };
        if ts.first() == Some(&T::S(":unordered".into())) {
            return Some(ts.clone());
        }
        ts.iter().find_map(find)
    }
    let group = find(&tasks).expect("an :unordered task list");
    group[1..]
        .iter()
        .map(|t| match t {
            T::L(v) => T::L(v[1..].to_vec()),
            _ => panic!(),
        })
        .collect()
}

#[test]
fn logistics_unordered_deliveries_with_protections() {
    let file = "logistic-log_ran_problems_15.lisp";
    let names = Domain::problem_names(&fixture(file), &std::fs::read_to_string(fixture(file)).unwrap()).unwrap();
    assert_eq!(names, ["log-ran-15-1", "log-ran-15-2", "log-ran-15-3"]);
    for n in &names {
        let (_, end) = plan_and_replay("logistic-logistic.lisp", file, Some(n)).expect("a plan");
        // the tasks are the goals: (obj-at package loc)
        assert_hold(&unordered_tasks(file, Some(n)), &end, n);
    }
}

#[test]
fn um_translog_plans_as_shop3_does() {
    for p in ["umt2-pfile1.lisp", "umt2-pfile2.lisp"] {
        let (steps, end) = plan_and_replay("umt2-umt2.lisp", p, None).expect("a plan");
        let delivered: Vec<T> = unordered_tasks(p, None);
        assert_hold(&delivered, &end, p);
        assert_eq!(steps.last().unwrap().to_string(), "(!clean-domain)");
    }
    // SHOP3's own tests expect no plan for pfile3
    assert!(plan_and_replay("umt2-umt2.lisp", "umt2-pfile3.lisp", None).is_none());
}

#[test]
fn the_plan_command_picks_a_problem_by_name_and_warns_of_undefined_operators() {
    let d = fixture("logistic-logistic.lisp");
    let p = fixture("logistic-log_ran_problems_15.lisp");
    let (code, out, _) =
        common::robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap(), "--problem", "LOG-RAN-15-2"]);
    assert_eq!(code, 0);
    assert!(out.contains("(!load-truck") && out.contains("1 plan(s)"), "{out}");
    let (code, _, err) = common::robel(&["htn", "plan", d.to_str().unwrap(), p.to_str().unwrap(), "--problem", "nope"]);
    assert_eq!(code, 2);
    assert!(err.contains("log-ran-15-1, log-ran-15-2, log-ran-15-3"), "{err}");
    let (_, _, err) = common::robel(&[
        "htn",
        "plan",
        fixture("umt2-umt2.lisp").to_str().unwrap(),
        fixture("umt2-pfile1.lisp").to_str().unwrap(),
    ]);
    assert!(err.contains("warning") && err.contains("!!do-nothing"), "{err}");
}

#[test]
fn all_plans_of_a_small_problem_are_valid() {
    // every plan of the first logistics problem, up to a limit, replays
    let domain = Domain::load(&fixture("logistic-logistic.lisp")).unwrap();
    let file = fixture("logistic-log_ran_problems_15.lisp");
    let problem = domain.load_problem(&file).unwrap();
    let plans = with_stack(256 << 20, || {
        Planner::new(&domain, &problem).all_plans(&Limits { max_plans: Some(20), ..Limits::default() }).unwrap()
    });
    assert_eq!(plans.len(), 20);
    let v = Validator::load(&fixture("logistic-logistic.lisp"));
    for plan in &plans {
        let (facts, _) = plan_validator::problem(&file, None);
        v.replay(facts, &steps_of(plan)).unwrap();
    }
}

/// Each initial fact `(goal-pred args..)` of the problem, as the atom
/// `(achieved-pred args..)` the plan must make true.
fn goal_facts(problem_file: &str, goal: &str, achieved: &str) -> Vec<T> {
    let (facts, _) = plan_validator::problem(&fixture(problem_file), None);
    facts
        .into_iter()
        .filter_map(|f| match f {
            T::L(mut v) if v.first() == Some(&T::S(goal.into())) => {
                v[0] = T::S(achieved.into());
                Some(T::L(v))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn rovers_pddl_actions() {
    for p in ["rovers-p01.lisp", "rovers-p02.lisp", "rovers-p03.lisp"] {
        let (_, end) = plan_and_replay("rovers-domain.lisp", p, None).expect("a plan");
        for (goal, achieved) in [
            ("communicate_soil_data", "communicated_soil_data"),
            ("communicate_rock_data", "communicated_rock_data"),
            ("communicate_image_data", "communicated_image_data"),
        ] {
            assert_hold(&goal_facts(p, goal, achieved), &end, p);
        }
    }
}

#[test]
fn satellite_pddl_actions_with_conditional_effects() {
    for p in ["satellite-p01.lisp", "satellite-p02.lisp", "satellite-p03.lisp"] {
        let (_, end) = plan_and_replay("satellite-adlsat-pure.lisp", p, None).expect("a plan");
        assert_hold(&goal_facts(p, "goal-have-image", "have_image"), &end, p);
        assert_hold(&goal_facts(p, "goal-pointing", "pointing"), &end, p);
    }
}
