//! Quantities computed from the state, in id order so they never depend on memory order:
//! the energies of the `.ene` file and the list of contacts of `.fstat` and `.restart`.

use crate::contact::{History, friction, normal};
use crate::math::Vec3;
use crate::particles::Particles;
use crate::simulation::Simulation;

/// Energies and centre of mass (`.ene` columns 2–8), SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// −g·Σ m x (J).
    pub gravitational: f64,
    /// Σ ½ m v² (J).
    pub kinetic: f64,
    /// Σ ½ I ω² (J), 0 when rotation is off.
    pub rotational: f64,
    /// Σ over contacts of the stored spring energy (J).
    pub elastic: f64,
    /// Σ m x / Σ m (NaN without mass).
    pub center_of_mass: Vec3,
    /// Number of contacts (particle pairs once, plus particle-wall).
    pub contacts: usize,
}

impl Energies {
    /// Total mechanical energy (`DPMBase::getTotalEnergy`).
    pub fn total(&self) -> f64 {
        self.gravitational + self.kinetic + self.rotational + self.elastic
    }
}

/// The other side of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Partner {
    Particle(u32),
    Wall(u32),
}

/// One contact of the last force evaluation, in MercuryDPM's orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactRecord {
    /// Id of P (the lower id for a pair).
    pub p: u32,
    pub partner: Partner,
    pub contact_point: Vec3,
    pub overlap: f64,
    /// Unit normal from I (or the wall) to P.
    pub normal: Vec3,
    /// Total contact force on P (N).
    pub force: Vec3,
    /// f_n = F·n (N, positive = repulsive).
    pub normal_force: f64,
    /// Tangential part F − f_n n.
    pub tangential_force: Vec3,
    /// Contact torque τ_c on P.
    pub torque: Vec3,
    pub history: History,
}

impl Simulation {
    /// The contacts of the last force evaluation, sorted by P id then partner (particles before
    /// walls). Geometry is recomputed from the positions of that evaluation, which are still the
    /// current ones when outputs are written.
    pub fn contact_records(&self) -> Vec<ContactRecord> {
        let p = &self.particles;
        let c = &self.contacts;
        let mut out = Vec::new();
        let mi = crate::boundary::MinImage::from_boundaries(&self.boundaries);
        for (k, pr) in c.neighbors.pairs.iter().enumerate() {
            if !c.pair_touch.get(k).copied().unwrap_or(false) {
                continue;
            }
            let (a, b) = (pr[0] as usize, pr[1] as usize);
            if a >= p.len() || b >= p.len() {
                continue;
            }
            let mut d = p.pos[a] - p.pos[b];
            mi.apply(&mut d);
            let dist = d.norm();
            let n = d * (1.0 / dist); // as the pair kernel computes it
            let overlap = p.radius[a] + p.radius[b] - dist;
            let force = c.pair_force[k];
            let fnm = force.dot(&n);
            let hist = c.pair_hist.get(k).unwrap_or_default();
            let torque = c.pair_torque.get(k).map_or(Vec3::zeros(), |t| {
                // τ_c = τ_P − (c − x_P) × F
                let cp = p.pos[a] - n * (p.radius[a] - 0.5 * overlap);
                t[0] - (cp - p.pos[a]).cross(&force)
            });
            let mut rec = ContactRecord {
                p: p.id[a],
                partner: Partner::Particle(p.id[b]),
                contact_point: p.pos[a] - n * (p.radius[a] - 0.5 * overlap),
                overlap,
                normal: n,
                force,
                normal_force: fnm,
                tangential_force: force - n * fnm,
                torque,
                history: hist,
            };
            if p.id[a] > p.id[b] {
                // present it as MercuryDPM does, from the particle with the lower id
                rec.p = p.id[b];
                rec.partner = Partner::Particle(p.id[a]);
                rec.normal = -rec.normal;
                rec.force = -rec.force;
                rec.tangential_force = -rec.tangential_force;
                let xb = p.pos[a] - d;
                rec.torque =
                    c.pair_torque.get(k).map_or(Vec3::zeros(), |t| t[1] - (xb - rec.contact_point).cross(&force));
                rec.history = History { sliding: -hist.sliding, rolling: -hist.rolling, torsion: -hist.torsion };
            }
            out.push(rec);
        }
        for wc in &c.wall_contacts {
            let i = wc.particle as usize;
            if i >= p.len() {
                continue;
            }
            out.push(ContactRecord {
                p: p.id[i],
                partner: Partner::Wall(wc.wall),
                contact_point: wc.contact_point,
                overlap: wc.overlap,
                normal: wc.normal,
                force: wc.force,
                normal_force: wc.normal_force,
                tangential_force: wc.force - wc.normal * wc.normal_force,
                torque: wc.contact_torque,
                history: wc.history,
            });
        }
        out.sort_by_key(|r| (r.p, r.partner));
        out
    }

    /// Energies and centre of mass of the current state (sums over non-fixed particles, in id
    /// order: the same bits whatever the memory order).
    pub fn energies(&self) -> Energies {
        self.energies_in(true)
    }

    /// [`Simulation::energies`] summed in memory order: no sorting of the contacts, the same
    /// bits for a state in the same memory order (what the blow-up check compares). On a rank
    /// of a decomposed scene: each rank's own particles and contacts, summed over the ranks
    /// (collective; no centre of mass).
    pub fn energies_unordered(&self) -> Energies {
        let e = self.energies_in(false);
        if !self.is_decomposed() {
            return e;
        }
        Energies {
            gravitational: self.sum_over_ranks(e.gravitational),
            kinetic: self.sum_over_ranks(e.kinetic),
            rotational: self.sum_over_ranks(e.rotational),
            elastic: self.sum_over_ranks(e.elastic),
            center_of_mass: Vec3::repeat(f64::NAN),
            contacts: self.sum_over_ranks(e.contacts as f64) as usize,
        }
    }

    fn energies_in(&self, by_id: bool) -> Energies {
        let p = &self.particles;
        let rotation = self.contacts.model.rotation;
        let (mx, m_total, kin, rot) = if by_id {
            body_sums(p, rotation, p.in_id_order())
        } else {
            body_sums(p, rotation, (0..p.len()).filter(|&i| !self.is_ghost(i)))
        };
        // the energy stored in a contact of species sp and other
        let stored = |sp: usize, other: usize, overlap: f64, history: &History| {
            let law = self.species.contact(sp, other);
            let e = if overlap > 0.0 { normal::elastic_energy(law.stiffness, overlap) } else { 0.0 };
            e + friction::elastic_energy(&law, history)
        };
        let mut elastic = 0.0;
        let contacts = if by_id {
            let records = self.contact_records();
            for r in &records {
                let sp = p.species[p.index_of[r.p as usize] as usize] as usize;
                let other = match r.partner {
                    Partner::Particle(id) => p.species[p.index_of[id as usize] as usize] as usize,
                    Partner::Wall(w) => self.walls[w as usize].species,
                };
                elastic += stored(sp, other, r.overlap, &r.history);
            }
            records.len()
        } else {
            // the geometry as `contact_records` recomputes it, without building the records
            let c = &self.contacts;
            let mi = crate::boundary::MinImage::from_boundaries(&self.boundaries);
            let mut n = 0;
            for (k, pr) in c.neighbors.pairs.iter().enumerate() {
                let (a, b) = (pr[0] as usize, pr[1] as usize);
                // a pair between ranks is the rank's of P
                if !c.pair_touch.get(k).copied().unwrap_or(false) || a >= p.len() || b >= p.len() || self.is_ghost(a) {
                    continue;
                }
                let mut d = p.pos[a] - p.pos[b];
                mi.apply(&mut d);
                let overlap = p.radius[a] + p.radius[b] - d.norm();
                let history = c.pair_hist.get(k).unwrap_or_default();
                elastic += stored(p.species[a] as usize, p.species[b] as usize, overlap, &history);
                n += 1;
            }
            for wc in c
                .wall_contacts
                .iter()
                .filter(|wc| (wc.particle as usize) < p.len() && !self.is_ghost(wc.particle as usize))
            {
                let (sp, other) = (p.species[wc.particle as usize] as usize, self.walls[wc.wall as usize].species);
                elastic += stored(sp, other, wc.overlap, &wc.history);
                n += 1;
            }
            n
        };
        Energies {
            gravitational: -self.gravity.dot(&mx),
            kinetic: kin,
            rotational: rot,
            elastic,
            center_of_mass: mx / m_total,
            contacts,
        }
    }
}

/// Σ m x, Σ m, Σ ½ m v² and Σ ½ I ω² (with `rotation`) over the non-fixed particles of `order`.
fn body_sums(p: &Particles, rotation: bool, order: impl Iterator<Item = usize>) -> (Vec3, f64, f64, f64) {
    let (mut mx, mut m_total, mut kin, mut rot) = (Vec3::zeros(), 0.0, 0.0, 0.0);
    for i in order {
        if p.is_fixed(i) {
            continue;
        }
        let m = p.mass[i];
        m_total += m;
        mx += p.pos[i] * m;
        kin += 0.5 * m * p.vel[i].norm_squared();
        if rotation && p.inv_inertia[i] > 0.0 {
            rot += 0.5 * p.angular_velocity_of(i).norm_squared() / p.inv_inertia[i];
        }
    }
    (mx, m_total, kin, rot)
}
