//! The script surface at scale: a Rhai loop that sets a property of each of 10⁶ particles,
//! by index (`sim.particles[i].fixed = true`) and by iteration (`for p in sim.particles`).
//! Every access is O(1), so both are linear in the number of particles.
//! `cargo bench --bench script` (about a minute)

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use dem::prelude::*;
use dem::script::{Limits, ScriptHost};
use std::time::Duration;

/// 100³ particles on a cubic lattice, every other one of species 1.
fn scene() -> Simulation {
    let mut sim = Simulation::new("bench");
    for _ in 0..2 {
        let mut s = Species::new(SpeciesKind::LinearViscoelastic);
        s.density = 2500.0;
        s.contact.stiffness = 1000.0;
        sim.species.push(s);
    }
    let n = 100;
    for k in 0..n * n * n {
        let (i, j, l) = (k % n, k / n % n, k / (n * n));
        let position = vec3(i as f64, j as f64, l as f64) * 0.01;
        sim.add_particle(&ParticleData { position, radius: 0.004, species: k % 2, ..Default::default() }).unwrap();
    }
    sim
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let unlimited = Limits { max_operations: 0, ..Limits::default() };
    let mut host = ScriptHost::load_source("bench.rhai", "", dir.path(), &[], unlimited).unwrap();
    host.simulation().replace(scene());
    let mut g = c.benchmark_group("script: 10^6 particles");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(12));
    for (label, code) in [
        ("index: sim.particles[i].fixed = true", "for i in 0..sim.num_particles { sim.particles[i].fixed = true; }"),
        ("iterator: p.fixed = true", "for p in sim.particles { p.fixed = true; }"),
        (
            "index, one species: if sim.particles[i].species == 1 { ... }",
            "for i in 0..sim.num_particles { if sim.particles[i].species == 1 { sim.particles[i].fixed = true; } }",
        ),
        (
            "iterator, one species: if p.species == 1 { ... }",
            "for p in sim.particles { if p.species == 1 { p.fixed = true; } }",
        ),
    ] {
        g.bench_function(label, |b| b.iter(|| host.eval_line("bench", code).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
