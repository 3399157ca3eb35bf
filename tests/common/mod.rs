//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dem::prelude::*;
use dem::script::{Limits, ScriptHost};
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Load a tutorial script (top level run, setup_initial_conditions called) into a simulation.
pub fn load(script: &str, overrides: &[(&str, &str)], out: &Path) -> ScriptHost {
    let ov: Vec<(String, String)> = overrides.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let mut host =
        ScriptHost::load_file(&root().join(script), out, &ov, Limits::default()).unwrap_or_else(|e| panic!("{e}"));
    host.call("setup_initial_conditions").unwrap();
    host
}

/// The simulation of a script, prepared for stepping.
pub fn sim_of(script: &str, overrides: &[(&str, &str)]) -> Simulation {
    let dir = tempfile::tempdir().unwrap();
    let host = load(script, overrides, dir.path());
    let mut sim = host.simulation().borrow().clone();
    sim.prepare().unwrap();
    sim
}

/// Interpolated crossing: speed a free-flying particle has at height h given its state (z, vz)
/// under gravity g (> 0 downwards): v² = vz² + 2 g (z − h).
pub fn speed_at_height(z: f64, vz: f64, g: f64, h: f64) -> f64 {
    (vz * vz + 2.0 * g * (z - h)).sqrt()
}

/// First contact of T3/T4 with the floor: (steps in contact, impact speed, rebound speed),
/// speeds interpolated at the height where contact starts (z = r).
pub fn bounce(sim: &mut Simulation) -> (usize, f64, f64) {
    let r = sim.particles.radius[0];
    let g = -sim.gravity.z;
    let mut last_free = None;
    let mut in_contact = 0usize;
    loop {
        let (z, vz) = (sim.particles.pos[0].z, sim.particles.vel[0].z);
        sim.step();
        let touching = !sim.contacts.wall_contacts.is_empty();
        if touching {
            if in_contact == 0 {
                last_free = Some((z, vz));
            }
            in_contact += 1;
        } else if in_contact > 0 {
            let (z_in, vz_in) = last_free.unwrap();
            let v_in = speed_at_height(z_in, vz_in, g, r);
            let (z_out, vz_out) = (sim.particles.pos[0].z, sim.particles.vel[0].z);
            let v_out = speed_at_height(z_out, vz_out, g, r);
            return (in_contact, v_in, v_out);
        }
        assert!(sim.time < sim.time_max, "no bounce");
    }
}

/// Positions, velocities and angular velocities in id order, as bits.
pub fn state_by_id(s: &Simulation) -> Vec<[u64; 3]> {
    let p = &s.particles;
    p.in_id_order()
        .flat_map(|i| [p.pos[i], p.vel[i], p.angular_velocity_of(i)])
        .map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect()
}

/// `sim` run `steps` steps through the time loop on a pool of `threads` threads, with every pass
/// parallel however small the scene (no outputs, no callbacks).
pub fn run_on_threads(sim: Simulation, threads: usize, steps: u64) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = sim;
        sim.parallel = dem::simulation::Parallelism { min_pairs: 0, min_particles: 0, ..Default::default() };
        let sim = std::cell::RefCell::new(sim);
        let mut ctl = dem::run::RunControl { max_steps: Some(steps), final_write: false, ..Default::default() };
        let mut writer = dem::io::OutputWriter::disabled();
        let summary = dem::run::run(&sim, &mut writer, &mut dem::run::NoHooks, &mut ctl).unwrap();
        assert_eq!(summary.steps, steps);
        sim.into_inner()
    })
}

/// `run()` in the widest vector instructions this processor has, then in the x86-64 baseline
/// (`dem::math::wide::baseline_only`): the two results, to compare bit for bit. On a processor
/// without AVX2 or AVX-512 both runs take the baseline.
pub fn wide_and_baseline<T>(run: impl Fn() -> T) -> (T, T) {
    let wide = run();
    dem::math::wide::baseline_only(true);
    let baseline = run();
    dem::math::wide::baseline_only(false);
    (wide, baseline)
}
