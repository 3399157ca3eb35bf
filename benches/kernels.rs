//! Micro-benchmarks of the hot parts: the contact force evaluation (pair kernel, body forces,
//! walls) and the neighbour-list build, on a dense random packing with many contacts.
//! `cargo bench --bench kernels`

use criterion::{Criterion, criterion_group, criterion_main};
use dem::boundary::{MinImage, PeriodicBoundary};
use dem::prelude::*;
use std::hint::black_box;

/// n³ spheres of radius 1 mm jittered on a lattice of spacing 1.9 mm (about 6 contacts each),
/// periodic in x and y, on a floor.
fn packing(n: usize, friction: bool) -> Simulation {
    let mut sim = Simulation::new("bench");
    let s = 1.9e-3;
    let l = n as f64 * s;
    sim.domain_max = vec3(l, l, l + s);
    sim.gravity = vec3(0.0, 0.0, -9.81);
    let kind = if friction { SpeciesKind::LinearViscoelasticSlidingFriction } else { SpeciesKind::LinearViscoelastic };
    let mut sp = Species::new(kind);
    sp.density = 2500.0;
    sp.contact.stiffness = 1000.0;
    sp.contact.dissipation = 3.118e-2;
    if friction {
        sp.contact.sliding_stiffness = 2.0 / 7.0 * 1000.0;
        sp.contact.sliding_friction = 0.5;
        sp.contact.sliding_friction_static = 0.5;
    }
    sim.species.push(sp);
    let mut rng = dem::math::MercuryRng::with_seed(1);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = vec3((i as f64 + 0.5) * s, (j as f64 + 0.5) * s, (k as f64 + 0.55) * s)
                    + vec3(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)) * 0.1e-3;
                let v = vec3(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1));
                sim.add_particle(&ParticleData { position: x, velocity: v, radius: 1e-3, ..Default::default() })
                    .unwrap();
            }
        }
    }
    sim.add_wall(Wall::infinite(vec3(0.0, 0.0, -1.0), Vec3::zeros()).unwrap()).unwrap();
    sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, l).unwrap()).unwrap();
    sim.add_boundary(PeriodicBoundary::new(Vec3::y(), 0.0, l).unwrap()).unwrap();
    sim.time_step = 4.656e-6;
    sim.prepare().unwrap();
    sim
}

fn bench(c: &mut Criterion) {
    for friction in [false, true] {
        let mut sim = packing(30, friction);
        let label = if friction { "friction" } else { "frictionless" };
        let contacts = sim.contact_records().len();
        let mut g = c.benchmark_group(format!("forces/{label}"));
        g.throughput(criterion::Throughput::Elements(sim.contacts.neighbors.pairs.len() as u64));
        g.bench_function(format!("27000 particles, {contacts} contacts: per candidate pair"), |b| {
            b.iter(|| {
                sim.touch_forces();
                sim.compute_forces();
                black_box(sim.particles.force[0])
            })
        });
        g.finish();
    }
    let sim = packing(30, false);
    let mi = MinImage::from_boundaries(&sim.boundaries);
    let mut nl = sim.contacts.neighbors.clone();
    let mut g = c.benchmark_group("neighbour build");
    g.throughput(criterion::Throughput::Elements(sim.particles.len() as u64));
    g.bench_function("27000 particles: per particle", |b| {
        b.iter(|| {
            nl.build(&sim.particles, &sim.boundaries, &mi, false, &[]);
            black_box(nl.pairs.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
