use dem::script::{Limits, ScriptHost};
fn main() {
    let sets = vec![("n".to_string(), "40".to_string())];
    let h = ScriptHost::load_file(
        std::path::Path::new("examples/settle.rhai"),
        std::path::Path::new("/tmp/o"),
        &sets,
        Limits::default(),
    )
    .unwrap();
    let mut s = h.simulation().borrow().clone();
    s.prepare().unwrap();
    for _ in 0..2000 {
        s.step();
    }
    let mi = dem::boundary::MinImage::from_boundaries(&s.boundaries);
    let mut nl = s.contacts.neighbors.clone();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        for _ in 0..20 {
            nl.build(&s.particles, &s.boundaries, &mi, false, &[]);
        }
        println!("build: {:.2} ms, {} pairs", t.elapsed().as_secs_f64() * 1e3 / 20.0, nl.pairs.len());
    }
}
