//! T6–T9, T11, T12 against closed forms and the behaviour the tutorials describe.

mod common;
use common::*;
use dem::run::{RunControl, run};

#[test]
fn t6_first_collision_is_hard_sphere_and_they_meet_again_through_the_boundary() {
    let mut sim = sim_of("scripts/tutorial6.rhai", &[]);
    let length = sim.domain_max.x - sim.domain_min.x;
    let mut first: Option<(f64, f64)> = None;
    let mut in_contact = false;
    let mut wrapped = false;
    let mut met_through_boundary = false;
    while sim.time < sim.time_max {
        let x_small = sim.particles.pos[1].x;
        sim.step();
        if sim.particles.pos[1].x < x_small - 0.5 * length {
            wrapped = true;
        }
        let touching = sim.contacts.pair_touch.iter().any(|&t| t);
        if touching && !in_contact && wrapped && first.is_some() {
            // the small particle left through x_max, re-entered at x_min and catches up from behind
            met_through_boundary |=
                sim.particles.pos[1].x < sim.particles.pos[0].x && sim.particles.vel[1].x > sim.particles.vel[0].x;
        }
        if in_contact && !touching && first.is_none() {
            first = Some((sim.particles.vel[0].x, sim.particles.vel[1].x));
        }
        in_contact = touching;
        assert!(
            sim.particles.pos.iter().all(|x| x.x >= sim.domain_min.x && x.x < sim.domain_max.x),
            "particle outside the periodic range"
        );
    }
    let (big, small) = first.expect("a collision");
    assert!(
        (big - 0.2142857).abs() < 1e-3 && (small - 0.7142857).abs() < 1e-3,
        "after the first collision: {big}, {small}"
    );
    assert!(met_through_boundary, "no collision through the periodic boundary");
}

fn stays_in_box_plane_and_conserves_energy(script: &str) {
    let mut sim = sim_of(script, &[]);
    let e0 = sim.energies().total();
    let mut worst: f64 = 0.0;
    while sim.time < sim.time_max {
        sim.step();
        let x = sim.particles.pos[0];
        assert_eq!(x.z, 0.0);
        assert_eq!(sim.particles.vel[0].z, 0.0);
        // the soft tutorial contacts overlap up to v √(m/k) ≈ 0.6 r, never a whole radius
        assert!(x.x > sim.domain_min.x && x.x < sim.domain_max.x, "left the box: {x:?}");
        assert!(x.y > sim.domain_min.y && x.y < sim.domain_max.y, "left the box: {x:?}");
        worst = worst.max(((sim.energies().total() - e0) / e0).abs());
    }
    assert!(worst < 1e-3, "{script}: energy drift {worst}");
}

#[test]
fn t7_particle_stays_in_the_2d_box() {
    stays_in_box_plane_and_conserves_energy("scripts/tutorial7.rhai");
}

#[test]
fn t8_particle_stays_in_the_box_and_out_of_the_obstacle() {
    stays_in_box_plane_and_conserves_energy("scripts/tutorial8.rhai");
    let mut sim = sim_of("scripts/tutorial8.rhai", &[]);
    let mut hits = 0;
    while sim.time < sim.time_max {
        sim.step();
        let x = sim.particles.pos[0];
        let inside = x.x > 0.125 && x.x < 0.375 && x.y > 0.125 && x.y < 0.375;
        assert!(!inside, "entered the obstacle: {x:?}");
        hits += sim.contacts.wall_contacts.iter().filter(|c| c.wall == 4).count();
    }
    assert!(hits > 0, "never touched the obstacle");
}

#[test]
fn t9_slides_rolls_and_stays() {
    let mut sim = sim_of("scripts/tutorial9.rhai", &[]);
    let g = 9.81 * 20f64.to_radians().sin();
    let x0: Vec<f64> = sim.particles.pos.iter().map(|x| x.x).collect();
    while sim.time < sim.time_max {
        sim.step();
        let t = sim.time;
        // frictionless contact: sliding exactly with a = g sin 20°
        let exact = x0[0] + g * t * t / 2.0;
        assert!((sim.particles.pos[0].x - exact).abs() < 1e-12, "t = {t}: {} vs {exact}", sim.particles.pos[0].x);
    }
    let t = sim.time;
    let roll = 5.0 / 7.0 * g;
    let v1 = sim.particles.vel[1].x;
    assert!((v1 - roll * t).abs() < 0.01 * roll * t, "rolling speed {v1} vs {}", roll * t);
    let d1 = sim.particles.pos[1].x - x0[1];
    assert!((d1 - roll * t * t / 2.0).abs() < 0.01 * roll * t * t / 2.0, "rolling distance {d1}");
    assert!(sim.particles.ang_vel[1].y > 0.0, "particle 1 must spin forward");
    assert!((sim.particles.pos[2].x - x0[2]).abs() < 1e-3, "particle 2 moved {}", sim.particles.pos[2].x - x0[2]);
}

#[test]
fn t11_flows_through_the_neck_after_the_wall_moves() {
    let dir = tempfile::tempdir().unwrap();
    let mut host = load("scripts/tutorial11.rhai", &[], dir.path());
    let sim = host.simulation().clone();
    let neck = 0.3;
    let below = |s: &dem::prelude::Simulation| s.particles.pos.iter().filter(|x| x.z < neck).count();
    let mut writer = dem::io::OutputWriter::disabled();
    let mut counts = Vec::new();
    for t in [0.85, 1.0, 1.5, 2.5, 4.0, 5.0] {
        let mut ctl = RunControl { until: Some(t), final_write: false, ..Default::default() };
        run(&sim, &mut writer, &mut host.hooks(), &mut ctl).unwrap();
        counts.push(below(&sim.borrow()));
    }
    let n = sim.borrow().particles.len();
    assert_eq!(n, 612, "the ring loop of the seed makes 612 particles");
    assert_eq!(counts[0], 0, "nothing passes the closed neck: {counts:?}");
    assert!(counts[1] < counts[2] && counts[2] < counts[3], "count below the neck must rise: {counts:?}");
    // the flow stops once the top has emptied: the last second's rate is a small fraction of the
    // peak rate (a straggler may still roll off the cone)
    let peak = (counts[3] - counts[2]) as f64 / 1.0;
    let last = (counts[5] - counts[4]) as f64 / 1.0;
    assert!(last < 0.02 * peak, "the flow must stop: {counts:?}");
    assert!(counts[5] > n / 2, "most particles end below the neck: {counts:?}");
    // the flat wall was moved to z_min at t = 0.9 s
    assert_eq!(sim.borrow().walls[2].position.z, 0.0);
}

#[test]
fn t11_ends_in_the_bits_of_the_baseline_instructions() {
    // frictionless pairs and the particle pass in AVX-512 or AVX2 where the processor has them
    // (dem::math::wide), then in the baseline: without FMA every path computes the same roundings
    let (wide, baseline) = wide_and_baseline(|| {
        let dir = tempfile::tempdir().unwrap();
        let mut host = load("scripts/tutorial11.rhai", &[], dir.path());
        let sim = host.simulation().clone();
        let mut ctl = RunControl { until: Some(1.5), final_write: false, ..Default::default() };
        run(&sim, &mut dem::io::OutputWriter::disabled(), &mut host.hooks(), &mut ctl).unwrap();
        let s = sim.borrow();
        (s.steps, state_by_id(&s))
    });
    assert!(wide.0 > 10_000, "{} steps", wide.0);
    assert!(wide == baseline, "positions, velocities or angular velocities differ");
}

#[test]
fn t12_prism_turns_five_radians_and_drags_the_particle() {
    let mut sim = sim_of("scripts/tutorial12.rhai", &[]);
    let mut speeds = vec![sim.particles.vel[0].norm()];
    let mut prism_contacts = 0;
    while sim.time < 5.0 {
        sim.step();
        if sim.contacts.wall_contacts.iter().any(|c| c.wall == 4) {
            prism_contacts += 1;
        } else if prism_contacts > 0 {
            let v = sim.particles.vel[0].norm();
            if (v - speeds.last().unwrap()).abs() > 1e-6 {
                speeds.push(v);
            }
        }
    }
    // rotation about z by ω t = 5 rad (yaw wraps to 5 − 2π)
    let q = sim.walls[4].orientation;
    let angle = 2.0 * q.q3.atan2(q.q0);
    let expected = sim.time * 1.0;
    let diff = (angle - expected).rem_euclid(2.0 * std::f64::consts::PI);
    assert!(diff.min(2.0 * std::f64::consts::PI - diff) < 1e-6, "prism angle {angle} vs {expected}");
    assert!(q.q1.abs() < 1e-12 && q.q2.abs() < 1e-12);
    assert!(prism_contacts > 0, "the particle never touched the prism");
    assert!(speeds.len() > 1, "the moving prism must change the particle's speed: {speeds:?}");
}

#[test]
fn t10_loads_its_files_and_matches_mercurydpm_to_all_printed_digits() {
    let dir = tempfile::tempdir().unwrap();
    let mut host = load("scripts/tutorial10.rhai", &[], dir.path());
    let sim = host.simulation().clone();
    {
        let s = sim.borrow();
        // the loaded state is what the texts say
        assert_eq!(s.name, "Tutorial10");
        assert_eq!((s.time_step, s.time_max), (1e-3, 10.0));
        assert_eq!(s.gravity, dem::prelude::vec3(0.0, 0.0, -1.0));
        assert_eq!(s.domain_max, dem::prelude::vec3(2.0, 2.0, 2.0));
        let sp = s.species.get(0).unwrap();
        assert_eq!((sp.density, sp.contact.stiffness, sp.contact.dissipation), (1.9098593, 2000.0, 10.0));
        assert_eq!(s.walls.len(), 1);
        assert!(
            (s.walls[0].contact(&dem::prelude::vec3(1.0, 1.0, 0.3), 0.5).unwrap().1
                - dem::prelude::vec3(0.0, 0.0, -1.0))
            .norm()
                < 1e-15
        );
        assert_eq!(s.particles.len(), 1);
        assert_eq!(s.particles.pos[0], dem::prelude::vec3(1.0, 1.0, 1.5));
        assert_eq!(s.particles.radius[0], 0.5);
        assert_eq!(s.output.data.save_count, 10);
        assert!(s.output.ene.file_type.is_on() && !s.output.fstat.file_type.is_on());
    }
    let mut writer = dem::io::OutputWriter::new(dir.path());
    run(&sim, &mut writer, &mut host.hooks(), &mut RunControl::default()).unwrap();
    let s = sim.borrow();
    // static overlap m g / k with m = 1.9098593 · 4/3 π 0.5³ = 1 kg, g = 1, k = 2000
    let m = s.particles.mass[0];
    assert!((m - 1.0).abs() < 1e-7);
    let overlap = 0.5 - s.particles.pos[0].z;
    // settled up to a residual oscillation of 2e-8 m (kinetic energy 2e-12 J left at t = 10)
    assert!((overlap - m * 1.0 / 2000.0).abs() < 1e-4 * 5e-4, "overlap {overlap}");
    // MercuryDPM's .ene for this run (shared/reference/mercurydpm-conventions.md §1.2)
    let ene = std::fs::read_to_string(dir.path().join("Tutorial10.ene")).unwrap();
    let lines: Vec<&str> = ene.lines().collect();
    let first: Vec<&str> = lines[1].split_whitespace().collect();
    let last: Vec<&str> = lines.last().unwrap().split_whitespace().collect();
    assert_eq!(first, ["0", "1.499999987", "0", "0", "0", "1", "1", "1.5"]);
    assert_eq!(last, ["10.001", "0.4994999775", "1.811292663e-12", "0", "0.0002500180593", "1", "1", "0.4994999819"]);
}
