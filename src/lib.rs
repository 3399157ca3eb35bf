//! # dem — a discrete element method engine for granular matter
//!
//! The compiled core of dem: particles, species and contact laws, walls, periodic boundaries,
//! neighbour search and the time loop, with MercuryDPM's conventions (see `shared/reference`).
//! Layers, bottom to top: [`math`] and the physics ([`species`], [`contact`], [`walls`],
//! [`boundary`]); the stepping pipeline ([`simulation`], [`timestep`], [`pipeline`], [`neighbor`]),
//! with the [`advisor`] above it (it reports on a simulation; nothing below depends on it); file
//! formats ([`io`]); a scene decomposed over MPI ranks ([`domain`], and `mpi` with that
//! feature); then the Rhai bindings ([`script`]) and the command line. The engine never depends
//! on Rhai, so it can be embedded from Rust:
//!
//! ```
//! use dem::prelude::*;
//! let mut sim = Simulation::new("drop");
//! sim.gravity = vec3(0.0, 0.0, -9.81);
//! let mut s = Species::new(SpeciesKind::LinearViscoelastic);
//! s.density = 2500.0;
//! s.contact.stiffness = 258.5;
//! sim.species.push(s);
//! sim.add_particle(&ParticleData { position: vec3(0.5, 0.5, 1.0), radius: 0.005, ..Default::default() }).unwrap();
//! sim.time_step = 1e-4;
//! sim.prepare().unwrap();
//! for _ in 0..100 { sim.step(); }
//! assert!((sim.particles.pos[0].z - (1.0 - 0.5 * 9.81 * sim.time * sim.time)).abs() < 1e-9);
//! ```

pub mod advisor;
pub mod boundary;
pub mod cli;
pub mod contact;
pub mod domain;
pub mod error;
pub mod files;
pub mod integrator;
pub mod io;
pub mod math;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod neighbor;
pub mod observables;
pub mod parallel;
pub mod particles;
pub mod pipeline;
pub mod run;
pub mod script;
pub mod simulation;
pub mod species;
pub mod study;
pub mod tc_table;
pub mod timestep;
pub mod walls;

/// The types most programs need.
pub mod prelude {
    pub use crate::boundary::PeriodicBoundary;
    pub use crate::error::{Error, Result};
    pub use crate::files::{FileSettings, FileType, OutputSettings};
    pub use crate::integrator::Integrator;
    pub use crate::math::{Quat, Vec3, vec3};
    pub use crate::particles::ParticleData;
    pub use crate::simulation::Simulation;
    pub use crate::species::{ContactParams, Species, SpeciesKind};
    pub use crate::walls::{Axisymmetric, Polytope, Wall};
}
