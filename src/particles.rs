//! Particles stored as a structure of arrays (`ParticleHandler` in MercuryDPM).
//!
//! Every particle has a stable `id` (its insertion number, as MercuryDPM numbers particles); the
//! storage index may differ once particles are reordered in memory for cache locality, so
//! everything the user sees (outputs, scripts, restart files) is in id order.

use crate::math::{Quat, Vec3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// One particle's state, used to add particles and to read and write them.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleData {
    pub position: Vec3,
    pub velocity: Vec3,
    pub angular_velocity: Vec3,
    pub orientation: Quat,
    pub radius: f64,
    pub species: usize,
    /// Fixed particles (inverse mass 0) are not moved by forces; they drift with their velocity.
    pub fixed: bool,
    pub force: Vec3,
    pub torque: Vec3,
}

impl Default for ParticleData {
    fn default() -> Self {
        ParticleData {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
            orientation: Quat::IDENTITY,
            radius: 0.0,
            species: 0,
            fixed: false,
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
        }
    }
}

/// Mass of a sphere (dims = 3: ρ 4/3 π r³) or a disc (dims = 2: ρ π r²), kg (kg/m for discs).
pub fn mass_of(density: f64, radius: f64, particle_dimensions: u8) -> f64 {
    if particle_dimensions == 3 { density * 4.0 / 3.0 * PI * radius.powi(3) } else { density * PI * radius * radius }
}

/// Moment of inertia of a sphere (2/5 m r²) or a disc (1/2 m r²).
pub fn inertia_of(mass: f64, radius: f64, particle_dimensions: u8) -> f64 {
    if particle_dimensions == 3 { 0.4 * mass * radius * radius } else { 0.5 * mass * radius * radius }
}

/// The particle arrays. Index `i` is the storage slot; `id[i]` the user-visible number.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u32>,
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub ang_vel: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    pub orientation: Vec<Quat>,
    pub radius: Vec<f64>,
    pub species: Vec<u32>,
    pub mass: Vec<f64>,
    /// 1/m, or 0 for fixed particles.
    pub inv_mass: Vec<f64>,
    /// 1/I, or 0 for fixed particles.
    pub inv_inertia: Vec<f64>,
    /// Storage index of each id.
    pub index_of: Vec<u32>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Append a particle with mass m (computed by the caller from its species); returns its id.
    pub fn push(&mut self, p: &ParticleData, mass: f64, inertia: f64) -> usize {
        let id = self.len();
        self.id.push(id as u32);
        self.index_of.push(id as u32);
        self.pos.push(p.position);
        self.vel.push(p.velocity);
        self.force.push(p.force);
        self.ang_vel.push(p.angular_velocity);
        self.torque.push(p.torque);
        self.orientation.push(p.orientation);
        self.radius.push(p.radius);
        self.species.push(p.species as u32);
        self.mass.push(mass);
        self.inv_mass.push(0.0);
        self.inv_inertia.push(0.0);
        self.set_mass(id, mass, inertia, p.fixed);
        id
    }

    /// Set mass and inertia of storage slot i (0 inverse values when fixed).
    pub fn set_mass(&mut self, i: usize, mass: f64, inertia: f64, fixed: bool) {
        self.mass[i] = mass;
        self.inv_mass[i] = if fixed || mass <= 0.0 { 0.0 } else { 1.0 / mass };
        self.inv_inertia[i] = if fixed || inertia <= 0.0 { 0.0 } else { 1.0 / inertia };
    }

    pub fn is_fixed(&self, i: usize) -> bool {
        self.inv_mass[i] == 0.0
    }

    /// Storage index of a particle id.
    pub fn index(&self, id: usize) -> Option<usize> {
        self.index_of.get(id).map(|&i| i as usize)
    }

    /// The state of storage slot i.
    pub fn data(&self, i: usize) -> ParticleData {
        ParticleData {
            position: self.pos[i],
            velocity: self.vel[i],
            angular_velocity: self.ang_vel[i],
            orientation: self.orientation[i],
            radius: self.radius[i],
            species: self.species[i] as usize,
            fixed: self.is_fixed(i),
            force: self.force[i],
            torque: self.torque[i],
        }
    }

    /// Storage indices in id order (the order of every output).
    pub fn in_id_order(&self) -> impl Iterator<Item = usize> + '_ {
        self.index_of.iter().map(|&i| i as usize)
    }

    /// Largest and smallest radius (0, 0 when empty).
    pub fn radius_range(&self) -> (f64, f64) {
        if self.radius.is_empty() {
            return (0.0, 0.0);
        }
        let mut lo = f64::INFINITY;
        let mut hi = 0.0f64;
        for &r in &self.radius {
            lo = lo.min(r);
            hi = hi.max(r);
        }
        (lo, hi)
    }

    /// Reorder storage by `order` (new slot k holds old slot `order[k]`); ids are kept. Each
    /// array is gathered on rayon's threads with `parallel`.
    pub fn permute(&mut self, order: &[u32], parallel: bool) {
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32], parallel: bool) {
            let old = std::mem::take(v);
            if parallel {
                v.par_extend(order.par_iter().map(|&o| old[o as usize]));
            } else {
                v.extend(order.iter().map(|&o| old[o as usize]));
            }
        }
        apply(&mut self.id, order, parallel);
        apply(&mut self.pos, order, parallel);
        apply(&mut self.vel, order, parallel);
        apply(&mut self.force, order, parallel);
        apply(&mut self.ang_vel, order, parallel);
        apply(&mut self.torque, order, parallel);
        apply(&mut self.orientation, order, parallel);
        apply(&mut self.radius, order, parallel);
        apply(&mut self.species, order, parallel);
        apply(&mut self.mass, order, parallel);
        apply(&mut self.inv_mass, order, parallel);
        apply(&mut self.inv_inertia, order, parallel);
        for (slot, &id) in self.id.iter().enumerate() {
            self.index_of[id as usize] = slot as u32;
        }
    }

    /// Give the particles in storage order the ids `ids` (a restart file in storage order).
    pub fn set_ids(&mut self, ids: &[u32]) -> Result<(), String> {
        let n = self.len();
        if ids.len() != n {
            return Err(format!("{} ids for {n} particles", ids.len()));
        }
        let mut index_of = vec![u32::MAX; n];
        for (slot, &id) in ids.iter().enumerate() {
            match index_of.get_mut(id as usize) {
                Some(s) if *s == u32::MAX => *s = slot as u32,
                Some(_) => return Err(format!("particle id {id} occurs twice")),
                None => return Err(format!("particle ids must be 0..{n}, got {id}")),
            }
        }
        self.id = ids.to_vec();
        self.index_of = index_of;
        Ok(())
    }

    pub fn clear(&mut self) {
        *self = Particles::default();
    }
}
