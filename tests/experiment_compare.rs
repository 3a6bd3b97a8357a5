//! `robel experiment compare`: every variant drives the same planned
//! navigations (start pose, heading, goal, simulator seed) for a seed, from
//! a fresh robot at the planned start.

use std::path::Path;

use robel::actor::Catalogue;
use robel::control::ControlConfig;
use robel::experiment::compare::{run_variant, CompareSetup, Variant};
use robel::experiment::navigations::{plan, PlanStream};
use robel::sim::World;
use robel::supervisor::load_modalities;

#[test]
fn every_variant_drives_the_same_navigations_from_the_planned_starts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let world = World::load(&root.join("config/worlds/open_hall.toml")).unwrap();
    let setup = CompareSetup {
        catalogue: Catalogue::load_dir(&root.join("sm_functions")).unwrap(),
        modalities: load_modalities(&root.join("modalities/handwritten"), &["M1".into(), "M2".into()]).unwrap(),
        control: ControlConfig::default(),
        navigations: 2,
        recoveries: 2,
        automaton: None,
        out: None,
    };
    let planned = plan(&world, 7, PlanStream::Test, 2);
    let variants = [Variant::Single("M1".into()), Variant::Random, Variant::Empty, Variant::Learned(1)];
    for v in &variants {
        let run = run_variant(&setup, &world, 7, v).unwrap();
        let tests: Vec<_> = run.tests().collect();
        assert_eq!(tests.len(), 2, "{v:?}");
        for (o, p) in tests.iter().zip(&planned) {
            assert_eq!((o.start, o.goal), (p.start, p.goal), "{v:?}: navigation {}", o.index);
            assert_eq!(o.true_start, [p.start[0], p.start[1]], "{v:?}: the robot starts where planned");
        }
        assert_eq!(run.outcomes.len(), if *v == Variant::Learned(1) { 3 } else { 2 });
        // the open hall is easy: every variant gets there, so the pairs are comparable
        assert!(tests.iter().all(|o| o.reached), "{v:?}: {tests:?}");
    }
    // a navigation depends on its plan only: driven again on a fresh robot,
    // the same modality gives the same trajectory
    let again = run_variant(&setup, &world, 7, &variants[0]).unwrap();
    let first = run_variant(&setup, &world, 7, &variants[0]).unwrap();
    assert_eq!(again.outcomes, first.outcomes, "a navigation depends on its plan only");
}
