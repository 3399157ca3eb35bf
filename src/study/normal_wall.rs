//! Particle-wall normal impact. A particle of radius r = 5 mm moves at v = 0.1 m/s onto a wall;
//! the linear spring-dashpot contact of M = 2m has t_c = 5 ms and e = 0.88:
//!
//!   t_c = π/√(k/m − (γ/2m)²),  e = exp(−γ t_c/(2m)).
//!
//! The free flight is exact for every scheme, so the contact starts at t_in = gap₀/v (gap₀ =
//! (2 + φ) v dt) and ends at t_out, where the exit trajectory crosses the wall distance r:
//! t_out = t − gap/v_out. Measured: e = v_out/v_in, t_c = t_out − t_in.

use super::{Measurement, Outcome, RADIUS, TC, mass, particle, run_impact, simulation, species};
use crate::integrator::Integrator;
use crate::math::Vec3;
use crate::simulation::Simulation;
use crate::species::SpeciesKind;
use crate::walls::Wall;

/// Restitution of the contact.
pub const E: f64 = 0.88;
/// Impact speed (m/s).
pub const SPEED: f64 = 0.1;

/// The scene: the wall is the plane z = 0, the particle above it moving down.
pub fn scene(it: Integrator, steps_per_tc: f64, phase: f64) -> Simulation {
    scene_with(it, steps_per_tc, phase, E)
}

/// The scene with restitution `e` ∈ (0, 1].
pub fn scene_with(it: Integrator, steps_per_tc: f64, phase: f64, e: f64) -> Simulation {
    let dt = TC / steps_per_tc;
    let mut sim = simulation("normal_wall", it, dt);
    let mut s = species(SpeciesKind::LinearViscoelastic);
    s.contact.set_collision_time_and_restitution(TC, e, 2.0 * mass(RADIUS)).expect("valid contact");
    sim.species.push(s);
    let gap = (2.0 + phase) * SPEED * dt;
    sim.add_particle(&particle(Vec3::new(0.0, 0.0, RADIUS + gap), Vec3::new(0.0, 0.0, -SPEED), RADIUS))
        .expect("valid particle");
    sim.add_wall(Wall::infinite(Vec3::new(0.0, 0.0, -1.0), Vec3::zeros()).expect("unit normal")).expect("species 0");
    sim
}

/// Largest stable dt of the contact for `it`.
pub fn dt_limit(it: Integrator) -> f64 {
    let sim = scene(it, 50.0, 0.0);
    let law = sim.species.contact(0, 0);
    crate::advisor::mass_case(&sim, &law, mass(RADIUS), 0.0).dt_limit().0
}

pub fn run(it: Integrator, steps_per_tc: f64, phase: f64) -> Outcome {
    run_with(it, steps_per_tc, phase, E)
}

/// [`run`] with restitution `e`.
pub fn run_with(it: Integrator, steps_per_tc: f64, phase: f64, e_exact: f64) -> Outcome {
    let mut sim = scene_with(it, steps_per_tc, phase, e_exact);
    sim.prepare().expect("valid scene");
    let dt = sim.time_step;
    let t_in = (sim.particles.pos[0].z - RADIUS) / SPEED;
    let max = (4.0 * steps_per_tc) as u64 + 100;
    let (cpu, ended) = run_impact(&mut sim, max, |s| !s.contacts.wall_contacts.is_empty());
    let (z, vz) = (sim.particles.pos[0].z, sim.particles.vel[0].z);
    let (e, tc) = if ended && vz > 0.0 {
        let t = sim.steps as f64 * dt;
        (vz / SPEED, t - (z - RADIUS) / vz - t_in)
    } else {
        (f64::NAN, f64::NAN)
    };
    let exact_tc = TC;
    Outcome {
        measurements: vec![
            Measurement::relative("restitution", e, e_exact),
            Measurement::relative("contact_time", tc, exact_tc),
        ],
        cpu_seconds: cpu,
        steps: sim.steps,
        simulated: sim.steps as f64 * dt,
    }
}
