use robel::synth::{builtin_domain, layered, Synthesizer};
use robel::htn::{Planner, Limits, Flow};
#[test]
fn sizes() {
    let d = builtin_domain().unwrap();
    for (l, w, p, n) in [(3, 5, 2, 2), (2, 4, 3, 2)] {
        let (c, t) = layered::layered(layered::Layered { layers: l, width: w, producers: p, needs: n });
        let s = Synthesizer::new(&d, &c, &t).unwrap();
        let mut pl = Planner::new(&d, s.problem());
        let mut len = 0;
        let t0 = std::time::Instant::now();
        let st = pl.run(&Limits::default(), |v| { len = v.len(); Flow::Continue }).unwrap();
        eprintln!("{l} {w} {p} {n}: {} fns {:?} per plan {} len {len} {:?}", c.functions.len(), st, st.reductions as f64 / st.plans as f64, t0.elapsed());
    }
}
