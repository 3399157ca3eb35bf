//! The collision times of a scene at its real masses, and `sim.time_step = "auto"`:
//! dt = t_c,min/50.
//!
//! Every species pair, species–fixed-particle pair and species–wall pair is a contact type,
//! taken at the smallest and at the largest free-particle masses of its species with
//! MercuryDPM's mass convention M = 2 m₁m₂/(m₁+m₂) (M = 2m against a wall or a fixed particle,
//! [`collision_mass`]); its t_c = π/√(k/(M/2) − (γ/M)²) is the smallest over the M in between
//! ([`ContactParams::min_collision_time`]). The advisor (`crate::advisor`) reports the same
//! contact types with the stability limits of the integrator.

use crate::error::{Error, Result};
use crate::simulation::Simulation;
use crate::species::{ContactParams, collision_mass};

/// What a particle species touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partner {
    /// A free particle of this species.
    Species(usize),
    /// A wall of this species.
    Wall(usize),
    /// A fixed particle of this species (behaves as a wall: M = 2m).
    Fixed(usize),
}

/// A contact type of a scene: particle species `a` against `partner`, with its law and masses.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    pub a: usize,
    pub partner: Partner,
    pub law: ContactParams,
    /// The particle masses (m₁, m₂) at the smallest and at the largest masses of the species
    /// (m₂ = 0 against a wall or a fixed particle).
    pub smallest: (f64, f64),
    pub largest: (f64, f64),
    /// Smallest collision time over the mass range (t_c is not monotonic in M when damped).
    pub tc_min: Option<f64>,
    /// Why t_c is missing (overdamped), if it is.
    pub problem: Option<String>,
}

impl Collision {
    /// "species 0 – species 1", "species 0 – wall (species 2)", "species 0 – fixed species 1".
    pub fn label(&self) -> String {
        match self.partner {
            Partner::Species(b) => format!("species {} – species {b}", self.a),
            Partner::Wall(s) => format!("species {} – wall (species {s})", self.a),
            Partner::Fixed(b) => format!("species {} – fixed particles (species {b})", self.a),
        }
    }
}

/// Minimum and maximum free-particle mass of a species.
#[derive(Clone, Copy, Debug)]
struct MassRange {
    min: f64,
    max: f64,
}

/// The smallest collision time of `collisions` and the index of its contact type (the first
/// one where several are equal).
pub fn tc_min<'a>(collisions: impl IntoIterator<Item = &'a Collision>) -> Option<(f64, usize)> {
    let mut tc_min: Option<(f64, usize)> = None;
    for (i, c) in collisions.into_iter().enumerate() {
        if let Some(t) = c.tc_min
            && tc_min.is_none_or(|(b, _)| t < b)
        {
            tc_min = Some((t, i));
        }
    }
    tc_min
}

impl Simulation {
    /// Per species: the range of its free particles, and whether it has fixed particles.
    fn species_masses(&self) -> (Vec<Option<MassRange>>, Vec<bool>) {
        let ns = self.species.len();
        let mut ranges: Vec<Option<MassRange>> = vec![None; ns];
        let mut fixed = vec![false; ns];
        let p = &self.particles;
        for i in 0..p.len() {
            let s = p.species[i] as usize;
            if s >= ns {
                continue;
            }
            if p.is_fixed(i) {
                fixed[s] = true;
                continue;
            }
            let (m, _) = self.mass_and_inertia(s, p.radius[i]);
            if !(m > 0.0 && m.is_finite()) {
                continue; // no density yet: validate() reports it
            }
            let e = ranges[s].get_or_insert(MassRange { min: m, max: m });
            e.min = e.min.min(m);
            e.max = e.max.max(m);
        }
        (ranges, fixed)
    }

    /// Every contact type of the scene: for each species with free particles, the species pairs
    /// (b ≥ a), the fixed particles' species and the walls' species (in the order of the walls).
    pub fn collisions(&self) -> Vec<Collision> {
        let (ranges, fixed) = self.species_masses();
        let ns = self.species.len();
        let mut out = Vec::new();
        let mut push = |a: usize, partner: Partner, law: ContactParams, ra: MassRange, rb: Option<MassRange>| {
            let (smallest, largest) = match rb {
                Some(rb) => ((ra.min, rb.min), (ra.max, rb.max)),
                None => ((ra.min, 0.0), (ra.max, 0.0)),
            };
            let (lo, hi) = (collision_mass(smallest.0, smallest.1), collision_mass(largest.0, largest.1));
            let (tc_min, problem) = law.min_collision_time(lo, hi);
            out.push(Collision { a, partner, law, smallest, largest, tc_min, problem });
        };
        for a in 0..ns {
            let Some(ra) = ranges[a] else { continue };
            for (b, rb) in ranges.iter().enumerate().skip(a) {
                if let Some(rb) = rb {
                    push(a, Partner::Species(b), self.species.contact(a, b), ra, Some(*rb));
                }
            }
            for (b, &f) in fixed.iter().enumerate() {
                if f {
                    push(a, Partner::Fixed(b), self.species.contact(a, b), ra, None);
                }
            }
            let mut wall_species: Vec<usize> = Vec::new();
            for w in &self.walls {
                if w.species < ns && !wall_species.contains(&w.species) {
                    wall_species.push(w.species);
                }
            }
            for ws in wall_species {
                push(a, Partner::Wall(ws), self.species.contact(a, ws), ra, None);
            }
        }
        out
    }

    /// `sim.time_step = "auto"`: t_c,min/50 over every contact type at the real masses (walls
    /// with M = 2m); with `sim.accuracy` set, the dt that accuracy chooses
    /// ([`crate::study::accuracy::choose`]). Errors when there are no particles or a contact is
    /// overdamped.
    pub fn auto_time_step(&self) -> Result<f64> {
        if let Some(target) = self.accuracy {
            return crate::study::accuracy::choose(self, target).map(|c| c.dt);
        }
        let collisions = self.collisions();
        if collisions.is_empty() {
            return Err(Error::invalid(
                "time_step",
                "\"auto\" needs particles (with a species of positive density): the collision time follows from their masses; set a number instead",
            ));
        }
        if let Some(c) = collisions.iter().find(|c| c.problem.is_some()) {
            return Err(Error::invalid(
                "time_step",
                format!(
                    "\"auto\" cannot compute the collision time of {}: {}; set a number instead",
                    c.label(),
                    c.problem.as_deref().unwrap_or_default()
                ),
            ));
        }
        let (t, _) = tc_min(&collisions)
            .ok_or_else(|| Error::invalid("time_step", "\"auto\": no collision time could be computed"))?;
        Ok(t / 50.0)
    }
}
