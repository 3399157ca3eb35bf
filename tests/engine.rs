//! Engine properties that no single tutorial shows: contacts across periodic boundaries,
//! history kept through a crossing, and bit-identical results whatever the thread count.

mod common;

use common::state_by_id;
use dem::prelude::*;

fn species(kind: SpeciesKind, mu: f64) -> Species {
    let mut s = Species::new(kind);
    s.density = 2500.0;
    s.contact.stiffness = 1000.0;
    s.contact.dissipation = 0.01;
    if kind != SpeciesKind::LinearViscoelastic {
        s.contact.sliding_stiffness = 2.0 / 7.0 * 1000.0;
        s.contact.sliding_friction = mu;
        s.contact.sliding_friction_static = mu;
    }
    s
}

fn particle(x: Vec3, v: Vec3, r: f64) -> ParticleData {
    ParticleData { position: x, velocity: v, radius: r, ..Default::default() }
}

#[test]
fn only_scenes_that_rotate_store_the_rotational_state() {
    // two particles in contact; `w` spins the second about z; `full` keeps the full model
    let scene = |kind: SpeciesKind, mu: f64, w: f64, full: bool| {
        let mut sim = Simulation::new("spin");
        sim.species.push(species(kind, mu));
        sim.gravity = vec3(0.0, 0.0, -9.81);
        sim.force_full_model = full;
        sim.add_particle(&particle(vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0), 0.005)).unwrap();
        let spun = ParticleData {
            angular_velocity: vec3(0.0, 0.0, w),
            ..particle(vec3(0.0, 0.0, 0.0099), Vec3::zeros(), 0.005)
        };
        sim.add_particle(&spun).unwrap();
        sim.time_step = 1e-5;
        sim.prepare().unwrap();
        for _ in 0..100 {
            sim.step();
        }
        sim
    };
    let plain = scene(SpeciesKind::LinearViscoelastic, 0.0, 0.0, false);
    assert!(!plain.particles.spin_stored() && plain.particles.ang_vel.is_empty());
    assert_eq!(plain.particles.data(1).angular_velocity, Vec3::zeros());
    // the same scene with its rotational state kept (the full model) gives the same bits
    let full = scene(SpeciesKind::LinearViscoelastic, 0.0, 0.0, true);
    assert!(full.particles.spin_stored());
    assert_eq!(bits(&plain.particles.pos), bits(&full.particles.pos));
    assert_eq!(bits(&plain.particles.vel), bits(&full.particles.vel));
    assert!(dem::study::model::same_state(&plain, &full));
    // a spinning particle keeps it: its ω stays (this class does not rotate, as in MercuryDPM),
    // and in a friction class (μ = 0) it turns
    let spinning = scene(SpeciesKind::LinearViscoelastic, 0.0, 2.0, false);
    assert!(spinning.particles.spin_stored() && spinning.particles.ang_vel[1] == vec3(0.0, 0.0, 2.0));
    let turning = scene(SpeciesKind::LinearViscoelasticSlidingFriction, 0.0, 2.0, false);
    assert!(turning.particles.spin_stored() && turning.particles.orientation[1] != dem::math::Quat::IDENTITY);
    let rough = scene(SpeciesKind::LinearViscoelasticSlidingFriction, 0.5, 0.0, false);
    assert!(rough.particles.spin_stored() && rough.particles.torque.len() == 2);
}

#[test]
fn orientations_are_integrated_only_where_something_reads_them() {
    // a rough pair, one particle spinning: friction turns both; `files` keeps MercuryDPM's
    // default outputs (the .data file writes orientations), `observed` stands for a callback
    let scene = |files: bool, observed: bool| {
        let mut sim = Simulation::new("turn");
        sim.species.push(species(SpeciesKind::LinearViscoelasticSlidingFriction, 0.5));
        sim.gravity = vec3(0.0, 0.0, -9.81);
        if !files {
            sim.output.set_file_type(FileType::NoFile);
        }
        sim.orientation_observed = observed;
        sim.add_particle(&particle(vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0), 0.005)).unwrap();
        let spun = ParticleData {
            angular_velocity: vec3(3.0, 0.0, 2.0),
            ..particle(vec3(0.0, 0.0, 0.0099), Vec3::zeros(), 0.005)
        };
        sim.add_particle(&spun).unwrap();
        sim.time_step = 1e-5;
        sim.prepare().unwrap();
        for _ in 0..200 {
            sim.step();
        }
        sim
    };
    let unread = scene(false, false);
    assert!(unread.contacts.model.rotation && !unread.contacts.model.orientation);
    assert!(
        unread.particles.ang_vel[1] != Vec3::zeros() && unread.particles.orientation[1] == dem::math::Quat::IDENTITY
    );
    let line = dem::advisor::model_report(&unread).line();
    assert!(line.contains("orientations (no output file writes them"), "{line}");
    for read in [scene(true, false), scene(false, true)] {
        assert!(read.contacts.model.orientation);
        assert!(read.particles.orientation[1] != dem::math::Quat::IDENTITY);
        assert!(!dem::advisor::model_report(&read).line().contains("orientations"));
        // nothing else depends on them: the same motion to the bit
        assert_eq!(bits(&unread.particles.pos), bits(&read.particles.pos));
        assert_eq!(bits(&unread.particles.vel), bits(&read.particles.vel));
        assert_eq!(bits(&unread.particles.ang_vel), bits(&read.particles.ang_vel));
    }
}

#[test]
fn contact_across_a_periodic_boundary_acts_on_the_real_particles() {
    let run = |periodic: bool, shift: f64| {
        let mut sim = Simulation::new("p");
        sim.domain_max = vec3(0.5, 0.5, 0.5);
        sim.species.push(species(SpeciesKind::LinearViscoelastic, 0.0));
        let (a, b) = if periodic { (0.004, 0.496) } else { (0.25 + 0.004, 0.25 - 0.004) };
        sim.add_particle(&particle(vec3(a + shift, 0.25, 0.25), vec3(0.01, 0.0, 0.0), 0.005)).unwrap();
        sim.add_particle(&particle(vec3(b + shift, 0.25, 0.25), vec3(-0.01, 0.0, 0.0), 0.005)).unwrap();
        if periodic {
            sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, 0.5).unwrap()).unwrap();
        }
        sim.time_step = 1e-5;
        sim.prepare().unwrap();
        let f0 = sim.particles.force[0];
        for _ in 0..200 {
            sim.step();
        }
        (f0, sim.particles.vel[0], sim.particles.vel[1])
    };
    let (f_per, va, vb) = run(true, 0.0);
    let (f_ref, ra, rb) = run(false, 0.0);
    // overlap 0.002 across x = 0: particle 0 (at x = 0.004) is pushed in +x
    // separating at v_n = 0.02 m/s: f_n = k δ − γ v_n
    assert!(f_per.x > 0.0 && (f_per.x - (1000.0 * 0.002 - 0.01 * 0.02)).abs() < 1e-9, "{f_per:?}");
    assert!((f_per - f_ref).norm() < 1e-12);
    assert!((va - ra).norm() < 1e-12 && (vb - rb).norm() < 1e-12);
    assert!((va + vb).norm() < 1e-15, "momentum");
}

#[test]
fn tangential_history_survives_crossing_the_boundary() {
    // a pair in sliding contact drifts through x = L; the same pair away from the boundary is the reference
    let run = |x0: f64| {
        let mut sim = Simulation::new("h");
        sim.domain_max = vec3(0.2, 0.2, 0.2);
        sim.species.push(species(SpeciesKind::LinearViscoelasticSlidingFriction, 0.5));
        // particle 0 rests on particle 1 (fixed, drifting at v) and slides over it in y
        sim.gravity = vec3(0.0, 0.0, -9.81);
        let v = vec3(0.5, 0.0, 0.0);
        sim.add_particle(&particle(vec3(x0, 0.1, 0.1 + 0.00999), v + vec3(0.0, 0.02, 0.0), 0.005)).unwrap();
        let mut base = particle(vec3(x0, 0.1, 0.1), v, 0.005);
        base.fixed = true;
        sim.add_particle(&base).unwrap();
        sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, 0.2).unwrap()).unwrap();
        sim.time_step = 1e-5;
        sim.prepare().unwrap();
        let mut springs = Vec::new();
        for _ in 0..400 {
            sim.step();
            let r = sim.contact_records();
            springs.push(r.first().map(|c| c.history.sliding));
        }
        springs
    };
    // starting at x = 0.199 the pair crosses x = 0.2 after 2 ms (200 steps)
    let crossing = run(0.199);
    let reference = run(0.1);
    assert!(crossing.iter().all(|s| s.is_some()), "contact lost");
    for (k, (a, b)) in crossing.iter().zip(&reference).enumerate() {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(a.norm() > 0.0);
        assert!((a - b).norm() <= 1e-9 * b.norm(), "step {k}: {a:?} vs {b:?}");
    }
}

/// A few thousand particles settling on a floor in a periodic box (enough for the parallel path),
/// with friction (rolling too) or without.
fn settle_scene(friction: bool) -> Simulation {
    settle_scene_with(friction, friction)
}

/// [`settle_scene`], with sliding friction alone where `friction` and not `rolling`.
fn settle_scene_with(friction: bool, rolling: bool) -> Simulation {
    if !friction {
        let mut s = species(SpeciesKind::LinearViscoelastic, 0.0);
        s.contact.dissipation = 3.118e-2;
        return settle_lattice(17, s, 7, 0.1);
    }
    let mut s = species(SpeciesKind::LinearViscoelasticFriction, 0.3);
    s.contact.stiffness = 1000.0;
    s.contact.dissipation = 3.118e-2;
    if rolling {
        s.contact.rolling_stiffness = 400.0;
        s.contact.rolling_friction = 0.1;
        s.contact.rolling_friction_static = 0.1;
    }
    settle_lattice(17, s, 7, 0.1) // 4913 particles: five force blocks
}

fn run_with_threads(threads: usize, steps: usize, friction: bool) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = settle_scene(friction);
        // parallel passes even for this small scene
        sim.parallel = dem::simulation::Parallelism { min_pairs: 0, min_particles: 0, ..Default::default() };
        sim.prepare().unwrap();
        for _ in 0..steps {
            sim.step();
        }
        sim
    })
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter().map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]).collect()
}

#[test]
fn results_are_bit_identical_at_one_and_two_threads() {
    for friction in [true, false] {
        let a = run_with_threads(1, 6000, friction);
        let b = run_with_threads(2, 6000, friction);
        assert!(a.contact_records().len() > 100, "the scene must have contacts, got {}", a.contact_records().len());
        assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos), "friction {friction}");
        assert_eq!(bits(&a.particles.vel), bits(&b.particles.vel));
        assert_eq!(bits(&a.particles.ang_vel), bits(&b.particles.ang_vel));
        assert_eq!(bits(&a.particles.force), bits(&b.particles.force));
    }
}

#[test]
fn the_run_loop_gives_the_same_bits_on_one_and_two_threads() {
    // the run loop keeps the second thread awake in scenes of parallel size (here all): the
    // run must end, with the numbers of one thread
    let run = |threads: usize| common::run_on_threads(settle_scene(true), threads, 1500);
    let (a, b) = (run(1), run(2));
    assert!(a.contact_records().len() > 100, "the scene must have contacts, got {}", a.contact_records().len());
    assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos));
    assert_eq!(bits(&a.particles.vel), bits(&b.particles.vel));
    assert_eq!(bits(&a.particles.ang_vel), bits(&b.particles.ang_vel));
    assert_eq!(bits(&a.particles.force), bits(&b.particles.force));
}

#[test]
fn the_memory_reorder_is_the_same_on_one_and_two_threads() {
    // 4913 particles after 300 steps, reordered by hand (a run reorders from 8192 particles);
    // with min_particles 0 the reorder runs on rayon's threads in a pool of two
    let mut sim = settle_scene(true);
    sim.parallel = dem::simulation::Parallelism { min_pairs: 0, min_particles: 0, ..Default::default() };
    sim.prepare().unwrap();
    for _ in 0..300 {
        sim.step();
    }
    let reorder = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut s = sim.clone();
        pool.install(|| s.sort_by_cell());
        s
    };
    let (a, b) = (reorder(1), reorder(2));
    assert_ne!(a.particles.id, sim.particles.id, "the reorder must move particles");
    assert_eq!(a.particles.id, b.particles.id);
    assert_eq!(a.particles.index_of, b.particles.index_of);
    assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos));
    assert_eq!(bits(&a.particles.vel), bits(&b.particles.vel));
    assert_eq!(bits(&a.particles.ang_vel), bits(&b.particles.ang_vel));
    // every particle keeps its own state under its id
    for (slot, &id) in a.particles.id.iter().enumerate() {
        let old = sim.particles.index_of[id as usize] as usize;
        assert_eq!(a.particles.pos[slot], sim.particles.pos[old]);
        assert_eq!(a.particles.vel[slot], sim.particles.vel[old]);
        assert_eq!(a.particles.radius[slot], sim.particles.radius[old]);
        assert_eq!(a.particles.inv_mass[slot], sim.particles.inv_mass[old]);
    }
}

#[test]
fn prefetching_changes_no_result() {
    // the kernels that prefetch (the positions of pairs ahead from 200000 particles, with
    // sliding friction the front and the springs from 40000) against those that do not, with
    // and without friction, with the cross pairs of five force blocks
    for (friction, rolling) in [(true, true), (true, false), (false, false)] {
        let run = |from: usize| {
            let mut sim = settle_scene_with(friction, rolling);
            sim.parallel.prefetch_from = from;
            sim.parallel.fetch_front_from = from;
            sim.prepare().unwrap();
            for _ in 0..1500 {
                sim.step();
            }
            sim
        };
        let (a, b) = (run(0), run(usize::MAX));
        assert!(a.contact_records().len() > 100, "the scene must have contacts, got {}", a.contact_records().len());
        assert!(!a.contacts.neighbors.cross.is_empty(), "the scene must have cross pairs");
        assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos), "friction {friction}, rolling {rolling}");
        assert_eq!(bits(&a.particles.ang_vel), bits(&b.particles.ang_vel));
        assert_eq!(bits(&a.particles.force), bits(&b.particles.force));
    }
}

#[test]
fn results_do_not_depend_on_the_verlet_skin() {
    for friction in [true, false] {
        let run = |skin: f64| {
            let mut sim = settle_scene(friction);
            sim.contacts.neighbors.skin = skin;
            sim.prepare().unwrap();
            for _ in 0..1500 {
                sim.step();
            }
            sim
        };
        let a = run(1e-4);
        let b = run(5e-4);
        assert!(a.contacts.neighbors.builds != b.contacts.neighbors.builds);
        assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos), "friction {friction}");
        assert_eq!(bits(&a.particles.ang_vel), bits(&b.particles.ang_vel));
    }
}

/// A lattice falling from rest with a few particles shot through it: a skewed flow, whose
/// particles get displacement allowances in proportion to their speeds. The contacts, and so
/// every number, are those of a tiny uniform skin rebuilt far more often.
#[test]
fn results_do_not_depend_on_the_allowances_of_a_skewed_flow() {
    for kind in [SpeciesKind::LinearViscoelastic, SpeciesKind::LinearViscoelasticFriction] {
        let run = |skin: f64| {
            let mut sim = settle_lattice(10, species(kind, 0.3), 3, 0.0);
            for i in 0..8 {
                sim.particles.vel[i * 123 + 40] = vec3(0.3, -0.2, 0.8 - 0.2 * i as f64);
            }
            sim.contacts.neighbors.skin = skin;
            sim.contacts.skin_auto = false;
            sim.prepare().unwrap();
            let (mut skewed, mut contacts) = (0, 0);
            for step in 0..3000 {
                sim.step();
                let nb = &sim.contacts.neighbors;
                skewed += nb.allow.iter().any(|&h| h < 0.5 * nb.skin) as usize;
                if step % 10 == 0 {
                    contacts += sim.contact_records().len();
                }
            }
            (sim, skewed, contacts)
        };
        let ((a, skewed, contacts), (b, ..)) = (run(6e-4), run(2e-5));
        assert!(skewed > 1000, "the allowances must follow the speeds: {skewed} of 3000 steps");
        assert!(b.contacts.neighbors.builds > 3 * a.contacts.neighbors.builds);
        assert!(contacts > 50, "the shots must hit: {contacts} contacts in 300 samples");
        assert_eq!(state_by_id(&a), state_by_id(&b), "{kind:?}");
    }
}

/// Step 2 fused with the body forces of step 4 gives the numbers of the separate passes, with
/// friction and without, on one thread and on two, rebuilds included.
#[test]
fn fused_steps_equal_the_separate_passes() {
    for (friction, threads) in [(false, 1), (false, 2), (true, 1), (true, 2)] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (fused, separate) = pool.install(|| {
            let run = |fused: bool| {
                let mut sim = settle_scene(friction);
                sim.parallel = dem::simulation::Parallelism { min_pairs: 0, min_particles: 0, ..Default::default() };
                sim.prepare().unwrap();
                for _ in 0..1500 {
                    if fused {
                        sim.step();
                    } else {
                        sim.integrate_before_forces();
                        sim.compute_forces();
                        sim.integrate_after_forces();
                    }
                }
                sim
            };
            (run(true), run(false))
        });
        assert!(fused.contacts.neighbors.builds > 5, "rebuilds must happen");
        assert!(fused.contact_records().len() > 100);
        assert_eq!(bits(&fused.particles.pos), bits(&separate.particles.pos), "friction {friction}, {threads} threads");
        assert_eq!(bits(&fused.particles.force), bits(&separate.particles.force));
        let wall = |s: &Simulation| [s.walls[0].force.x.to_bits(), s.walls[0].force.z.to_bits()];
        assert_eq!(wall(&fused), wall(&separate));
    }
}

#[test]
fn a_particle_wrapped_by_a_periodic_boundary_misses_no_wall_contact() {
    // a wall tilted about y is not periodic: a particle moved from x ≈ 0 to x ≈ L by the boundary
    // is suddenly nearer to it by L sin θ, although it moved only a little
    let mut sim = Simulation::new("tilt");
    sim.domain_max = vec3(0.1, 0.1, 0.1);
    sim.species.push(species(SpeciesKind::LinearViscoelastic, 0.0));
    let theta: f64 = 0.03;
    // the floor z = 0.02 + x tan θ rises with x
    let normal = vec3(theta.sin(), 0.0, -theta.cos());
    sim.add_wall(Wall::infinite(normal, vec3(0.0, 0.0, 0.02)).unwrap()).unwrap();
    sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, 0.1).unwrap()).unwrap();
    // 2 mm above contact (beyond r + skin) at x = 0.002, moving in −x
    let x0 = vec3(0.002, 0.05, 0.0);
    let gap = normal.dot(&(vec3(0.0, 0.0, 0.02) - x0));
    let start = x0 + normal * (gap - 0.005 - 0.002);
    sim.add_particle(&particle(start, vec3(-0.2, 0.0, 0.0), 0.005)).unwrap();
    sim.time_step = 1e-5;
    sim.prepare().unwrap();
    let mut touched = 0;
    for _ in 0..5_000 {
        sim.step();
        let geometric = sim.walls[0].contact(&sim.particles.pos[0], 0.005).is_some();
        let found = sim.contacts.wall_contacts.iter().any(|c| c.wall == 0);
        assert_eq!(geometric, found, "wall contact missed at t = {}", sim.time);
        touched += found as usize;
    }
    assert!(touched > 0, "the wrapped particle must reach the wall");
}

/// The settle scene with n³ particles (n = 21: 9261, enough to be sorted by cell).
fn settle_n(n: usize) -> Simulation {
    let mut s = species(SpeciesKind::LinearViscoelasticSlidingFriction, 0.3);
    s.contact.dissipation = 3.118e-2;
    settle_lattice(n, s, 3, 0.3)
}

/// n³ spheres of 1 mm on a cubic lattice of 2.5 mm over a floor, periodic in x and y, of one
/// species, with velocity components uniform in [−v, v] from the generator seeded with `seed`.
fn settle_lattice(n: usize, species: Species, seed: u64, v: f64) -> Simulation {
    let mut sim = Simulation::new("settle");
    let spacing = 2.5e-3;
    let l = n as f64 * spacing;
    sim.domain_max = vec3(l, l, 10.0 * l);
    sim.gravity = vec3(0.0, 0.0, -9.81);
    sim.species.push(species);
    let mut rng = dem::math::MercuryRng::with_seed(seed);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = vec3((i as f64 + 0.5) * spacing, (j as f64 + 0.5) * spacing, (k as f64 + 1.0) * spacing);
                let u = vec3(rng.uniform(-v, v), rng.uniform(-v, v), rng.uniform(-v, v));
                sim.add_particle(&particle(x, u, 1e-3)).unwrap();
            }
        }
    }
    sim.add_wall(Wall::infinite(vec3(0.0, 0.0, -1.0), Vec3::zeros()).unwrap()).unwrap();
    sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, l).unwrap()).unwrap();
    sim.add_boundary(PeriodicBoundary::new(Vec3::y(), 0.0, l).unwrap()).unwrap();
    sim.time_step = 4.656e-6;
    sim
}

#[test]
fn sorting_by_cell_keeps_restarts_and_threads_bit_identical() {
    use dem::io::restart;
    let n = 21;
    assert!(n * n * n >= dem::pipeline::REORDER_MIN_PARTICLES);
    let mut straight = settle_n(n);
    straight.prepare().unwrap();
    for _ in 0..2300 {
        straight.step();
    }
    // the memory order changed at steps 1000 and 2000
    assert!(straight.particles.id.iter().enumerate().any(|(k, &id)| k != id as usize), "no reorder happened");
    let mut first = settle_n(n);
    first.prepare().unwrap();
    for _ in 0..1500 {
        first.step();
    }
    let mut second = restart::from_str(&restart::to_string(&first), "mid.restart").unwrap();
    second.prepare().unwrap();
    assert!(state_by_id(&first) == state_by_id(&second), "state right after loading differs");
    for k in 0..800 {
        first.step();
        second.step();
        assert!(state_by_id(&first) == state_by_id(&second), "diverged {k} steps after loading (step {})", first.steps);
    }
    assert!(state_by_id(&straight) == state_by_id(&second), "restart across a reorder differs");
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| {
        let mut s = settle_n(n);
        s.parallel = dem::simulation::Parallelism { min_pairs: 0, min_particles: 0, ..Default::default() };
        s.prepare().unwrap();
        for _ in 0..2300 {
            s.step();
        }
        s
    });
    assert!(state_by_id(&straight) == state_by_id(&two), "two threads differ");
    assert!(straight.contact_records().iter().any(|r| r.history.sliding != Vec3::zeros()), "springs must be active");
}

/// The open contacts' springs by particle ids: pairs (lower id, higher id; the spring as seen
/// from the lower) and wall contacts (id, −1 − wall).
fn springs_by_id(s: &Simulation) -> Vec<((u32, i64), [u64; 3])> {
    let (p, c) = (&s.particles, &s.contacts);
    let bits = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
    let pair = |pr: &[u32; 2], h: &dem::contact::History| {
        let (a, b) = (p.id[pr[0] as usize], p.id[pr[1] as usize]);
        if a < b { ((a, b as i64), bits(h.sliding)) } else { ((b, a as i64), bits(-h.sliding)) }
    };
    let mut out: Vec<_> = c
        .neighbors
        .pairs
        .iter()
        .enumerate()
        .filter_map(|(k, pr)| Some((pr, c.pair_hist.get(k)?)))
        .filter(|(_, h)| h.sliding != Vec3::zeros())
        .map(|(pr, h)| pair(pr, &h))
        .chain(
            c.wall_contacts
                .iter()
                .map(|wc| ((p.id[wc.particle as usize], -1 - wc.wall as i64), bits(wc.history.sliding))),
        )
        .collect();
    out.sort();
    out
}

#[test]
fn sorting_by_cell_carries_every_spring() {
    let mut s = settle_n(21);
    s.prepare().unwrap();
    for _ in 0..999 {
        s.step();
    }
    let before = springs_by_id(&s);
    assert!(before.iter().any(|(k, _)| k.1 < 0) && before.iter().any(|(k, _)| k.1 >= 0), "pair and wall springs");
    s.sort_by_cell();
    assert!(s.particles.id.iter().enumerate().any(|(k, &id)| k != id as usize), "no reorder happened");
    s.rebuild_contacts();
    assert_eq!(springs_by_id(&s), before);
}

#[test]
fn candidate_wall_lists_miss_no_contact() {
    // particles flying around a plane, a prism and a funnel: at every step, every particle-wall
    // contact the geometry gives must be in the force loop's contact list
    let mut sim = Simulation::new("walls");
    sim.domain_max = vec3(0.1, 0.1, 0.1);
    let mut s = species(SpeciesKind::LinearViscoelastic, 0.0);
    s.contact.stiffness = 100.0;
    sim.species.push(s);
    sim.add_wall(Wall::infinite(vec3(0.0, 0.0, -1.0), Vec3::zeros()).unwrap()).unwrap();
    let mut prism = Wall::intersection(
        Polytope::create_prism(&[
            vec3(0.01, -0.01, 0.0),
            vec3(-0.01, -0.01, 0.0),
            vec3(-0.01, 0.01, 0.0),
            vec3(0.01, 0.01, 0.0),
        ])
        .unwrap(),
    );
    prism.position = vec3(0.05, 0.05, 0.0);
    sim.add_wall(prism).unwrap();
    let funnel = Axisymmetric {
        profile: Polytope::create_open_prism(&[vec3(0.05, 0.0, 0.1), vec3(0.03, 0.0, 0.05), vec3(0.05, 0.0, 0.0)])
            .unwrap(),
        ..Default::default()
    };
    let mut w = Wall::axisymmetric(funnel);
    w.position = vec3(0.05, 0.05, 0.0);
    sim.add_wall(w).unwrap();
    let mut rng = dem::math::MercuryRng::with_seed(9);
    for _ in 0..400 {
        let x = vec3(rng.uniform(0.01, 0.09), rng.uniform(0.01, 0.09), rng.uniform(0.002, 0.09));
        let v = vec3(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        sim.add_particle(&particle(x, v, rng.uniform(0.001, 0.003))).unwrap();
    }
    sim.time_step = 2e-5;
    sim.prepare().unwrap();
    let mut found_total = 0;
    for _ in 0..3000 {
        sim.step();
        let p = &sim.particles;
        for i in 0..p.len() {
            for (wi, wall) in sim.walls.iter().enumerate() {
                let geometric = wall.contact(&p.pos[i], p.radius[i]).is_some();
                let found =
                    sim.contacts.wall_contacts.iter().any(|c| c.particle as usize == i && c.wall as usize == wi);
                assert_eq!(geometric, found, "particle {i}, wall {wi} at step {}", sim.steps);
                found_total += found as usize;
            }
        }
    }
    assert!(found_total > 1000 && sim.contacts.neighbors.builds > 10, "the test must exercise contacts and rebuilds");
}

/// An evaluation that defers its contact records computes the same forces, and
/// `record_contacts` then gives the contacts and wall forces of one that records: with cross
/// pairs between force blocks (settle-17), and in one block, where no pair stores its force.
#[test]
fn deferred_contact_records_equal_the_recorded_ones() {
    let single = settle_lattice(8, species(SpeciesKind::LinearViscoelastic, 0.0), 5, 0.1);
    for (mut sim, steps) in [(settle_scene(false), 6000), (single, 20000)] {
        sim.prepare().unwrap();
        for _ in 0..steps {
            sim.step();
        }
        let (mut a, mut b) = (sim.clone(), sim);
        for s in [&mut a, &mut b] {
            s.integrate_before_forces();
        }
        a.compute_forces_with(dem::pipeline::Records::Unread);
        b.compute_forces_with(dem::pipeline::Records::Read);
        assert!(a.contacts.wall_contacts.is_empty(), "the evaluation must defer its records");
        assert_eq!(bits(&a.particles.force), bits(&b.particles.force));
        a.record_contacts();
        assert_eq!(bits(&a.particles.force), bits(&b.particles.force), "recording must not add forces");
        let (ra, rb) = (a.contact_records(), b.contact_records());
        let on_floor = ra.iter().filter(|r| matches!(r.partner, dem::observables::Partner::Wall(_))).count();
        assert!(on_floor > 10 && ra.len() > on_floor + 10, "{on_floor} of {} contacts with the floor", ra.len());
        assert_eq!(ra, rb);
        let wall = |s: &Simulation| bits(&[s.walls[0].force, s.walls[0].torque]);
        assert_eq!(wall(&a), wall(&b));
        // the blow-up check's energies, summed in memory order, are the output's to rounding
        let (by_id, unordered) = (b.energies(), b.energies_unordered());
        assert_eq!(by_id.contacts, unordered.contacts);
        assert_eq!(by_id.contacts, rb.len());
        for (x, y) in
            [(by_id.elastic, unordered.elastic), (by_id.kinetic, unordered.kinetic), (by_id.total(), unordered.total())]
        {
            assert!((x - y).abs() <= 1e-12 * x.abs(), "{x} vs {y}");
        }
        assert!(by_id.elastic > 0.0);
        assert!(a.walls[0].force.z < 0.0, "the particles push the floor down, got {:?}", a.walls[0].force);
    }
}
