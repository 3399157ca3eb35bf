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

/// Whether a rotational state is the one of a particle that never turned: ω = 0, no torque, the
/// identity orientation.
fn idle_spin(angular_velocity: &Vec3, orientation: &Quat, torque: &Vec3) -> bool {
    *angular_velocity == Vec3::zeros() && *torque == Vec3::zeros() && *orientation == Quat::IDENTITY
}

/// The particle arrays. Index `i` is the storage slot; `id[i]` the user-visible number.
///
/// The rotational state (`ang_vel`, `torque`, `orientation`) holds an entry for every particle,
/// or none at all ([`Particles::spin_stored`]): a scene without friction or rotation whose
/// particles all have ω = 0, zero torque and the identity orientation gives those 80 bytes a
/// particle back ([`Particles::drop_idle_spin`]), and reads through
/// [`Particles::angular_velocity_of`] and its siblings then give those values.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u32>,
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    pub force: Vec<Vec3>,
    /// Angular velocity (rad/s); empty when the rotational state is not stored.
    pub ang_vel: Vec<Vec3>,
    /// Torque (N m); empty when the rotational state is not stored.
    pub torque: Vec<Vec3>,
    /// Orientation; empty when the rotational state is not stored.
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
        // the rotational state first: storing it fills in the particles so far
        if !idle_spin(&p.angular_velocity, &p.orientation, &p.torque) {
            self.store_spin();
        }
        if self.spin_stored() {
            self.ang_vel.push(p.angular_velocity);
            self.torque.push(p.torque);
            self.orientation.push(p.orientation);
        }
        self.id.push(id as u32);
        self.index_of.push(id as u32);
        self.pos.push(p.position);
        self.vel.push(p.velocity);
        self.force.push(p.force);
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

    /// Whether `ang_vel`, `torque` and `orientation` hold every particle's entry (else they
    /// are empty: ω = 0, zero torque and the identity orientation for all).
    pub fn spin_stored(&self) -> bool {
        self.ang_vel.len() == self.len()
    }

    /// Store the rotational state (ω = 0, zero torque, identity orientation where it was not).
    pub fn store_spin(&mut self) {
        let n = self.len();
        if self.ang_vel.len() != n {
            self.ang_vel.resize(n, Vec3::zeros());
            self.torque.resize(n, Vec3::zeros());
            self.orientation.resize(n, Quat::IDENTITY);
        }
    }

    /// Give back the rotational state's memory if it holds nothing but ω = 0, zero torque and
    /// the identity orientation; returns whether it is now not stored.
    pub fn drop_idle_spin(&mut self) -> bool {
        if self.ang_vel.is_empty() {
            return true;
        }
        let idle = (0..self.len()).all(|i| idle_spin(&self.ang_vel[i], &self.orientation[i], &self.torque[i]));
        if idle {
            self.ang_vel = Vec::new();
            self.torque = Vec::new();
            self.orientation = Vec::new();
        }
        idle
    }

    /// Angular velocity of storage slot i (rad/s).
    pub fn angular_velocity_of(&self, i: usize) -> Vec3 {
        if self.ang_vel.is_empty() { Vec3::zeros() } else { self.ang_vel[i] }
    }

    /// Torque on storage slot i (N m).
    pub fn torque_of(&self, i: usize) -> Vec3 {
        if self.torque.is_empty() { Vec3::zeros() } else { self.torque[i] }
    }

    /// Orientation of storage slot i.
    pub fn orientation_of(&self, i: usize) -> Quat {
        if self.orientation.is_empty() { Quat::IDENTITY } else { self.orientation[i] }
    }

    /// Set the rotational state of storage slot i, storing it for every particle first if it is
    /// not stored and these values are not the idle ones.
    pub fn set_spin(&mut self, i: usize, angular_velocity: Vec3, orientation: Quat, torque: Vec3) {
        if idle_spin(&angular_velocity, &orientation, &torque) && !self.spin_stored() {
            return;
        }
        self.store_spin();
        self.ang_vel[i] = angular_velocity;
        self.orientation[i] = orientation;
        self.torque[i] = torque;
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
            angular_velocity: self.angular_velocity_of(i),
            orientation: self.orientation_of(i),
            radius: self.radius[i],
            species: self.species[i] as usize,
            fixed: self.is_fixed(i),
            force: self.force[i],
            torque: self.torque_of(i),
        }
    }

    /// Storage indices in id order (the order of every output; a rank of a decomposed scene
    /// holds some ids only).
    pub fn in_id_order(&self) -> impl Iterator<Item = usize> + '_ {
        self.index_of.iter().filter(|&&i| i != u32::MAX).map(|&i| i as usize)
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
            // an array not stored (the rotational state) stays empty
            if v.is_empty() {
                return;
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn spinning(w: f64) -> ParticleData {
        ParticleData { radius: 1.0, angular_velocity: Vec3::new(0.0, 0.0, w), ..Default::default() }
    }

    #[test]
    fn the_rotational_state_is_stored_only_while_it_is_not_idle() {
        let mut p = Particles::default();
        p.push(&spinning(0.0), 1.0, 1.0);
        p.push(&spinning(0.0), 1.0, 1.0);
        assert!(p.spin_stored() && p.ang_vel.len() == 2, "a new set stores it");
        assert!(p.drop_idle_spin() && p.ang_vel.is_empty() && p.torque.is_empty() && p.orientation.is_empty());
        // idle particles and idle values keep it unstored; reads give the idle values
        p.push(&spinning(0.0), 1.0, 1.0);
        p.set_spin(1, Vec3::zeros(), Quat::IDENTITY, Vec3::zeros());
        assert!(!p.spin_stored());
        assert_eq!(
            (p.angular_velocity_of(2), p.torque_of(2), p.orientation_of(2)),
            (Vec3::zeros(), Vec3::zeros(), Quat::IDENTITY)
        );
        assert_eq!(p.data(0), ParticleData { radius: 1.0, ..Default::default() });
        // a spinning particle stores it for all, the others idle
        p.push(&spinning(3.0), 1.0, 1.0);
        assert!(p.spin_stored() && p.ang_vel.len() == 4);
        assert_eq!(p.angular_velocity_of(3), Vec3::new(0.0, 0.0, 3.0));
        assert!((0..3).all(|i| p.angular_velocity_of(i) == Vec3::zeros() && p.orientation_of(i) == Quat::IDENTITY));
        assert!(!p.drop_idle_spin() && p.spin_stored(), "a spinning particle keeps it");
        // reordering carries it, stored or not
        p.permute(&[3, 2, 1, 0], false);
        assert_eq!(p.angular_velocity_of(0), Vec3::new(0.0, 0.0, 3.0));
        p.set_spin(0, Vec3::zeros(), Quat::IDENTITY, Vec3::zeros());
        assert!(p.drop_idle_spin());
        p.permute(&[1, 0, 3, 2], false);
        assert!(!p.spin_stored() && p.len() == 4);
        // set_spin with a torque stores it again
        p.set_spin(2, Vec3::zeros(), Quat::IDENTITY, Vec3::new(1.0, 0.0, 0.0));
        assert!(p.spin_stored());
        assert_eq!((p.torque_of(2), p.torque_of(1)), (Vec3::new(1.0, 0.0, 0.0), Vec3::zeros()));
    }
}
