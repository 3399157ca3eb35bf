//! Oblique impact on a wall with Coulomb friction. A sphere without spin hits the wall with
//! normal speed v_n and tangential speed v_t = v_n tan θ. Elastic normal spring (e = 1, so
//! f_n ≥ 0 throughout), undamped sliding spring k_t = 2/7 k, friction coefficient μ = 0.2.
//!
//! The contact-point velocity obeys ξ'' = −k_t (1/m + r²/I) ξ = −(k/m) ξ: tangential and normal
//! oscillations share ω, so the tangential restitution β = −v_c'/v_c has closed forms in two
//! regimes (Maw, Barber & Fawcett; Walton):
//!
//! * sticking throughout, tan θ ≤ 7/2 μ (k_t|ξ| ≤ μ k δ): β = 1, the tangential contact
//!   velocity is reversed;
//! * sliding throughout, tan θ ≥ 7/2 μ (1 + e) = 7μ: the tangential impulse is μ(1+e) m v_n, the
//!   contact point slows by 7/2 of that: β = 7μ/tan θ − 1.
//!
//! The study runs tan θ = 1/2 · 7/2 μ (β = 1) and tan θ = 2 · 7μ (β = −1/2); β is compared in
//! absolute terms. The lever arm of the contact is r − δ/2, not r: the small v_n = 10⁻⁴ m/s keeps
//! δ/r ≈ 3·10⁻⁵, the floor of the closed form.

use super::{Measurement, Outcome, RADIUS, TC, mass, particle, run_impact, simulation, species};
use crate::integrator::Integrator;
use crate::math::Vec3;
use crate::simulation::Simulation;
use crate::species::SpeciesKind;
use crate::walls::Wall;

/// Friction coefficient.
pub const MU: f64 = 0.2;
/// Normal impact speed (m/s).
pub const NORMAL_SPEED: f64 = 1e-4;

/// tan θ of the two regimes, and β there.
pub fn regimes() -> [(&'static str, f64, f64); 2] {
    let stick = 0.5 * 3.5 * MU;
    let slide = 2.0 * 7.0 * MU;
    [("tangential_restitution_stick", stick, 1.0), ("tangential_restitution_slide", slide, 7.0 * MU / slide - 1.0)]
}

/// The scene at incidence tan θ: the wall is the plane z = 0.
pub fn scene(it: Integrator, steps_per_tc: f64, phase: f64, tan_theta: f64) -> Simulation {
    let dt = TC / steps_per_tc;
    let mut sim = simulation("oblique", it, dt);
    let mut s = species(SpeciesKind::LinearViscoelasticSlidingFriction);
    s.contact.set_collision_time_and_restitution(TC, 1.0, 2.0 * mass(RADIUS)).expect("valid contact");
    s.contact.sliding_stiffness = 2.0 / 7.0 * s.contact.stiffness;
    s.contact.sliding_friction = MU;
    s.contact.sliding_friction_static = MU;
    sim.species.push(s);
    let gap = (2.0 + phase) * NORMAL_SPEED * dt;
    let v = Vec3::new(NORMAL_SPEED * tan_theta, 0.0, -NORMAL_SPEED);
    sim.add_particle(&particle(Vec3::new(0.0, 0.0, RADIUS + gap), v, RADIUS)).expect("valid particle");
    sim.add_wall(Wall::infinite(Vec3::new(0.0, 0.0, -1.0), Vec3::zeros()).expect("unit normal")).expect("species 0");
    sim
}

/// Largest stable dt of the normal and the sliding spring for `it`.
pub fn dt_limit(it: Integrator) -> f64 {
    let sim = scene(it, 50.0, 0.0, 1.0);
    let law = sim.species.contact(0, 0);
    crate::advisor::mass_case(&sim, &law, mass(RADIUS), 0.0).dt_limit().0
}

/// Tangential restitution of one impact.
fn beta(it: Integrator, steps_per_tc: f64, phase: f64, tan_theta: f64) -> (f64, f64, u64, f64) {
    let mut sim = scene(it, steps_per_tc, phase, tan_theta);
    sim.prepare().expect("valid scene");
    let v_in = NORMAL_SPEED * tan_theta;
    let max = (4.0 * steps_per_tc) as u64 + 100;
    let (cpu, ended) = run_impact(&mut sim, max, |s| !s.contacts.wall_contacts.is_empty());
    let p = &sim.particles;
    // contact point below the centre: v_c = v + ω × (−r ẑ)
    let vc = p.vel[0] + p.angular_velocity_of(0).cross(&Vec3::new(0.0, 0.0, -RADIUS));
    let b = if ended && p.vel[0].z > 0.0 { -vc.x / v_in } else { f64::NAN };
    (b, cpu, sim.steps, sim.steps as f64 * sim.time_step)
}

/// |β − 1| of the sticking impact (tan θ = 7/4 μ) at t_c/dt = `steps_per_tc` and onset `phase`.
pub fn stick_error(it: Integrator, steps_per_tc: f64, phase: f64) -> f64 {
    let [(_, tan_theta, exact), _] = regimes();
    (beta(it, steps_per_tc, phase, tan_theta).0 - exact).abs()
}

pub fn run(it: Integrator, steps_per_tc: f64, phase: f64) -> Outcome {
    let mut out = Outcome::default();
    for (name, tan_theta, exact) in regimes() {
        let (b, cpu, steps, t) = beta(it, steps_per_tc, phase, tan_theta);
        out.measurements.push(Measurement::absolute(name, b, exact));
        out.cpu_seconds += cpu;
        out.steps += steps;
        out.simulated += t;
    }
    out
}
