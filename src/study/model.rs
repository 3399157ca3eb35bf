//! The scene-minimal model against the full one: the same scene stepped twice, once with the
//! model [`Simulation::prepare`] decides and once with [`Simulation::force_full_model`]
//! (friction kernel with tangential history, rotation, periodic images). Where the extra terms
//! are exactly zero — frictionless contacts whose normals lie along coordinate axes, so every
//! torque r × F is an exact zero — both give identical numbers, and the difference in time is
//! what the minimal model saves. (For oblique frictionless contacts the full model's torques are
//! rounding noise, ~10⁻¹⁹ N m, so the two agree to rounding but not bit for bit.)
//!
//! `dem bench` reports [`compare`] for its scenes; `dem study` runs it on [`lattice`].

use super::{DENSITY, RADIUS, particle};
use crate::error::Result;
use crate::math::Vec3;
use crate::simulation::{Model, Simulation};
use crate::species::{Species, SpeciesKind};
use crate::walls::Wall;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Timings of the minimal and the full model on one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelTiming {
    pub particles: usize,
    pub steps: u64,
    /// The model the scene needs.
    pub minimal: Model,
    pub minimal_seconds: f64,
    pub full_seconds: f64,
    /// Positions, velocities, angular velocities and forces equal after the run.
    pub identical: bool,
    /// max |x_minimal − x_full| over the particles after the run (m).
    pub max_position_difference: f64,
}

impl ModelTiming {
    /// full time / minimal time.
    pub fn speedup(&self) -> f64 {
        self.full_seconds / self.minimal_seconds
    }
}

/// Whether two simulations hold the same state (==, so −0 equals 0).
pub fn same_state(a: &Simulation, b: &Simulation) -> bool {
    let (p, q) = (&a.particles, &b.particles);
    // one may store the rotational state and the other not
    let spins_equal = || (0..p.len()).all(|i| p.angular_velocity_of(i) == q.angular_velocity_of(i));
    p.pos == q.pos && p.vel == q.vel && spins_equal() && p.force == q.force && a.time == b.time
}

/// Step copies of `sim` `steps` times with the minimal and with the full model; time both.
pub fn compare(sim: &Simulation, steps: u64) -> Result<ModelTiming> {
    let run = |full: bool| -> Result<(Simulation, f64)> {
        let mut s = sim.clone();
        s.force_full_model = full;
        s.prepare()?;
        let t = Instant::now();
        for _ in 0..steps {
            s.step();
        }
        Ok((s, t.elapsed().as_secs_f64()))
    };
    let (a, ta) = run(false)?;
    let (b, tb) = run(true)?;
    Ok(ModelTiming {
        particles: sim.particles.len(),
        steps,
        minimal: a.contacts.model,
        minimal_seconds: ta,
        full_seconds: tb,
        identical: same_state(&a, &b),
        max_position_difference: a
            .particles
            .pos
            .iter()
            .zip(&b.particles.pos)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max),
    })
}

/// n × n × n frictionless particles (r = 5 mm) stacked in a simple cubic lattice on a floor
/// under gravity, each layer pressed into the one below by 1 % of r: every contact normal is a
/// coordinate axis.
pub fn lattice(n: usize) -> Simulation {
    let mut sim = Simulation::new("lattice");
    sim.gravity = Vec3::new(0.0, 0.0, -9.81);
    let mut s = Species::new(SpeciesKind::LinearViscoelastic);
    s.density = DENSITY;
    s.contact.stiffness = 1000.0;
    s.contact.dissipation = 0.01;
    sim.species.push(s);
    let d = 2.0 * RADIUS * 0.99;
    let side = n as f64 * 2.0 * RADIUS;
    sim.domain_max = Vec3::new(side, side, side);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = Vec3::new(
                    RADIUS + i as f64 * 2.0 * RADIUS,
                    RADIUS + j as f64 * 2.0 * RADIUS,
                    RADIUS * 0.99 + k as f64 * d,
                );
                sim.add_particle(&particle(x, Vec3::zeros(), RADIUS)).expect("valid particle");
            }
        }
    }
    sim.add_wall(Wall::infinite(Vec3::new(0.0, 0.0, -1.0), Vec3::zeros()).expect("unit normal")).expect("species 0");
    sim.time_step = 1e-5;
    sim
}

pub fn write(out: &Path, m: &ModelTiming) -> std::result::Result<PathBuf, String> {
    let header = [
        "particles",
        "steps",
        "minimal_model",
        "minimal_s",
        "full_s",
        "speedup",
        "identical",
        "max_position_difference_m",
    ];
    let row = vec![
        m.particles.to_string(),
        m.steps.to_string(),
        m.minimal.to_string(),
        format!("{:.6}", m.minimal_seconds),
        format!("{:.6}", m.full_seconds),
        format!("{:.3}", m.speedup()),
        m.identical.to_string(),
        format!("{:e}", m.max_position_difference),
    ];
    super::write_csv(out, "model.csv", &header, [row])
}
