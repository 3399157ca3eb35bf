//! One time step, in MercuryDPM's order (`DPMBase::computeOneTimeStep`):
//!
//! 1. (runner) write outputs of step n: state x_n, v_n and the forces F_n;
//! 2. [`Simulation::integrate_before_forces`]: v += F/m dt/2, x += v dt (and ω, q), walls move,
//!    periodic boundaries wrap particles;
//! 3. (runner) `before_step` callback;
//! 4. [`Simulation::compute_forces`]: contacts and body forces at x_{n+1} with the current
//!    (half-step) velocities;
//! 5. (runner) `after_step` callback, which still sees t_n;
//! 6. [`Simulation::integrate_after_forces`]: v += F/m dt/2; t += dt, n += 1.
//!
//! [`Simulation::prepare`] runs before the first step: it validates the scene, decides the model,
//! and evaluates the forces once (unless they were loaded from a restart).
//!
//! Every force is summed in one order, whatever the thread count, fusion or deferral:
//! F_i = ((m g − b v) + Σ_walls F_iw) + Σ_partners ±F_ij, walls in index order, partners in
//! increasing storage index, those in earlier force blocks last ([`crate::neighbor`]).
//! The passes over memory are fused where nothing observes the state in between: the kick of
//! step 6 may be deferred into the next step 2 (the runner does so when no output needs the
//! full-step velocities; the same two additions happen in the same order), and step 2 may compute
//! the body and wall forces of step 4 in the same pass (when no `before_step` callback can move
//! things in between). Fused or not, the numbers are the same. Likewise the contact records
//! (each pair's force, the wall contacts, the walls' force sums) are kept only for evaluations
//! something reads them after ([`Simulation::compute_forces_with`], [`Records`]); otherwise
//! [`Simulation::record_contacts`] computes them again from the unchanged state when asked
//! (frictionless), or nothing can ask (a frictional evaluation moves its springs on, so the
//! runner says beforehand whether its records may be read).
//!
//! Only what the scene needs is computed ([`crate::simulation::Model`]): the friction kernel
//! only with friction, the rolling and torsion springs only where some species pair has that
//! friction, angular velocities only with friction or spin, orientations only where something
//! reads them, the minimum image only for pairs near a periodic boundary.
//!
//! The passes over memory live in files of their own: `particles.rs` (kinematics and body
//! forces), `walls.rs` (particle-wall contacts), `pairs.rs` (particle-particle contacts; with
//! sliding friction alone, `pairs/lanes.rs`: the contact law of many pairs at once, in vector
//! lanes, with the same bits), with what the two contact kernels share in `shared.rs`.

mod pairs;
mod particles;
mod shared;
mod walls;

use crate::boundary::MinImage;
use crate::contact::History;
use crate::contact::friction::Springs;
use crate::error::Result;
use crate::math::Vec3;
use crate::neighbor::snug;
use crate::simulation::{Model, PairSprings, Simulation};
use particles::Kinematics;
pub use particles::SpeedStats;
use rayon::prelude::*;
use std::collections::HashMap;

/// Scenes with at least this many particles are sorted by cell every [`REORDER_EVERY`] steps.
pub const REORDER_MIN_PARTICLES: usize = 8192;
/// Steps between memory reorders (at absolute step numbers, so a restarted run reorders at the
/// same steps as an uninterrupted one).
pub const REORDER_EVERY: u64 = 1000;
/// Steps that record their contacts after deferred records were asked for (a second evaluation
/// then costs at most 1/256 of the evaluations of a script that asks every step).
pub const DEFER_BACKOFF: u64 = 256;

impl Simulation {
    /// Validate and get ready to step: masses from species, model choice, periodic wrapping,
    /// and the initial force evaluation if the stored forces are not current.
    /// `time_step = "auto"` is resolved here first (t_c,min/50 from the real masses).
    pub fn prepare(&mut self) -> Result<()> {
        // a rank's part of a scene has its time step from the whole scene
        if self.time_step_auto && !self.is_decomposed() {
            self.time_step = self.auto_time_step()?;
        }
        self.validate()?;
        self.update_masses();
        self.resolve_pair_table();
        self.update_model();
        self.ensure_skin();
        let mut wrapped = false;
        for i in 0..self.particles.len() {
            for b in &self.boundaries {
                wrapped |= b.wrap(&mut self.particles.pos[i]);
            }
        }
        if wrapped {
            // the list's pairs took their periodic images from the old positions
            self.contacts.neighbors.invalidate();
        }
        if !self.forces_valid {
            self.compute_forces();
        }
        Ok(())
    }

    /// Default Verlet skin: 0.2 r_max, then adapted (see [`Simulation::adapt_skin`]).
    fn ensure_skin(&mut self) {
        if self.contacts.neighbors.skin == 0.0 {
            let (_, r_max) = self.radius_range();
            self.contacts.neighbors.skin = 0.2 * r_max;
        }
    }

    /// Keep rebuilds 15–100 steps apart by growing or shrinking an automatic skin by 20 %
    /// (within 0.05–1 r_max): a build costs about as much as 20–50 steps' pair checks. The skin
    /// changes only the work, never the results (pairs out of contact add nothing).
    pub(crate) fn adapt_skin(&mut self) {
        let c = &mut self.contacts;
        // the first build (of a run, or of a loaded state) only starts the count
        let Some(last) = c.last_build_step.replace(self.steps) else { return };
        let interval = self.steps.saturating_sub(last);
        if !self.contacts.skin_auto || interval == 0 {
            return;
        }
        let (_, r_max) = self.radius_range();
        let skin = &mut self.contacts.neighbors.skin;
        if interval < 15 {
            *skin = (*skin * 1.2).min(r_max);
        } else if interval > 100 {
            *skin = (*skin / 1.2).max(0.05 * r_max);
        }
    }

    /// Decide the model and rebuild the neighbour list, candidate walls and per-pair buffers from
    /// the current state now (a loaded state needs them to restore its contacts).
    pub fn rebuild_contacts(&mut self) {
        self.resolve_pair_table();
        self.update_model();
        self.ensure_skin();
        let mi = MinImage::from_boundaries(&self.boundaries);
        self.rebuild_neighbors(&mi);
    }

    /// Switch to the model the scene needs now.
    fn update_model(&mut self) {
        let model = self.decide_model();
        if self.contacts.model.friction && !model.friction {
            // torques are only written by the friction kernels: clear what they left
            self.particles.torque.iter_mut().for_each(|t| *t = Vec3::zeros());
        }
        self.contacts.model = model;
        // the rotational state is stored only where something reads or moves it
        if model.friction || model.rotation {
            self.particles.store_spin();
        } else {
            self.particles.drop_idle_spin();
        }
    }

    /// The cheapest model that is exact for this scene (or the full one when
    /// [`Simulation::force_full_model`] is set).
    pub(crate) fn decide_model(&self) -> Model {
        if self.force_full_model {
            return Model::FULL;
        }
        let ns = self.species.len();
        let laws = || (0..ns).flat_map(|a| (0..=a).map(move |b| (a, b))).map(|(a, b)| self.species.contact(a, b));
        let friction = laws().any(|c| c.has_friction());
        // a rank's own particles (its ghosts may hold an owner's earlier state)
        let ghost = self.ghosts();
        let own_spins = self
            .particles
            .ang_vel
            .iter()
            .enumerate()
            .any(|(i, w)| *w != Vec3::zeros() && !ghost.get(i).copied().unwrap_or(false));
        let spinning = self.any_rank(own_spins);
        let rotation = self.species.uses_rotation() && (friction || spinning);
        Model {
            friction,
            rolling: friction && laws().any(|c| c.has_rolling_or_torsion()),
            rotation,
            orientation: rotation && (self.orientation_observed || self.output.writes_orientations()),
            periodic: !self.boundaries.is_empty(),
        }
    }

    /// Dense table of contact parameters per species pair (rebuilt when species change).
    fn resolve_pair_table(&mut self) {
        let v = self.species.version();
        if self.contacts.table_version == Some(v) {
            return;
        }
        let ns = self.species.len();
        let mut t = Vec::with_capacity(ns * ns);
        for a in 0..ns {
            for b in 0..ns {
                t.push(self.species.contact(a, b));
            }
        }
        self.contacts.pair_table = t;
        self.contacts.table_species = ns;
        self.contacts.table_version = Some(v);
        self.update_model();
    }

    /// Step 2: update velocities and positions before the force evaluation.
    pub fn integrate_before_forces(&mut self) {
        self.integrate_before_forces_with(false);
    }

    /// Step 2; with `fuse_forces` also the body and wall forces of step 4 in the same pass
    /// (only valid if nothing changes the state before [`Simulation::compute_forces`]).
    pub fn integrate_before_forces_with(&mut self, fuse_forces: bool) {
        self.resolve_pair_table();
        self.phase.speeds = None;
        self.phase.stale_anywhere = None;
        if self.steps > 0 && self.steps.is_multiple_of(REORDER_EVERY) {
            if self.is_decomposed() {
                self.with_domain(|d, s| d.reorder(s));
            } else if self.particles.len() >= REORDER_MIN_PARTICLES {
                self.sort_by_cell();
            }
        }
        let dt = self.time_step;
        for w in &mut self.walls {
            if w.is_moving() {
                w.integrate(dt);
            }
        }
        if self.integrator.split().is_none() {
            // predictor-corrector: the predictor here, the corrector after the forces
            let rotation = self.contacts.model.rotation;
            let parallel = self.parallel.over_particles(self.particles.len());
            self.gear.get_or_insert_with(Default::default).predict(&mut self.particles, dt, rotation, parallel);
            self.wrap_periodic();
            return;
        }
        let kinematics = Kinematics::new(self, true);
        self.particle_pass(Some(kinematics), fuse_forces);
        if self.is_decomposed() {
            let mi = MinImage::from_boundaries(&self.boundaries);
            // with the forces fused nothing changes before the evaluation: whether the lists
            // are stale is known now, and the ghost update may tell the other ranks
            let stale = fuse_forces.then(|| self.lists_stale(&mi));
            let d = self.domain.0.as_mut().expect("decomposed");
            let rotation = self.contacts.model.rotation;
            self.phase.stale_anywhere =
                d.update_ghosts(&mut self.particles, &mut self.contacts.neighbors, &mi, rotation, stale);
        }
    }

    /// Whether this simulation's lists must be rebuilt before the force evaluation: a particle
    /// moved more than half the skin since the build, the list was invalidated, or the per-pair
    /// buffers do not fit the model.
    fn lists_stale(&mut self, mi: &MinImage) -> bool {
        let c = &self.contacts;
        let springs_fit =
            matches!((&c.pair_hist, c.model.rolling), (PairSprings::Sliding(_), false) | (PairSprings::Full(_), true));
        let np = c.neighbors.pairs.len();
        let buffers_fit = !c.model.friction || (springs_fit && c.pair_hist.len() == np && c.pair_torque.len() == np);
        let moved = if self.phase.displacement_checked {
            self.phase.moved_far
        } else {
            self.contacts.neighbors.needs_rebuild(&self.particles, mi)
        };
        self.phase.displacement_checked = false;
        !buffers_fit || !self.contacts.neighbors.is_valid() || moved
    }

    /// Step 6: the velocity update after the force evaluation, then t += dt.
    pub fn integrate_after_forces(&mut self) {
        self.integrate_after_forces_with(false);
    }

    /// Step 6; with `defer_kick` the velocity update is left to the next step 2 (or
    /// [`Simulation::sync_velocities`]): velocities stay at the half step meanwhile.
    pub fn integrate_after_forces_with(&mut self, defer_kick: bool) {
        let dt = self.time_step;
        match self.integrator.split() {
            Some((_, _, after)) => {
                self.phase.pending_kick = after != 0.0;
                if !defer_kick {
                    self.sync_velocities();
                }
            }
            None => {
                let rotation = self.contacts.model.rotation;
                let parallel = self.parallel.over_particles(self.particles.len());
                self.gear.get_or_insert_with(Default::default).correct(&mut self.particles, dt, rotation, parallel);
                self.wrap_periodic();
            }
        }
        self.time += dt;
        self.steps += 1;
    }

    /// Sort the particles in memory by cell ([`crate::neighbor::cell_order`], cells 2 r_max), so
    /// the pair and build loops read memory in order. The order sums run in follows storage, so
    /// this happens only at fixed steps and from the state alone; springs are carried by id.
    pub fn sort_by_cell(&mut self) {
        let (_, r_max) = self.radius_range();
        let parallel = self.parallel.over_particles(self.particles.len());
        let order = crate::neighbor::cell_order(&self.particles, &self.boundaries, 2.0 * r_max, parallel);
        if order.iter().enumerate().all(|(k, &o)| k == o as usize) {
            return;
        }
        self.permute_storage(&order, parallel);
    }

    /// Move the particles to the slots `order` gives (slot k takes the particle of slot
    /// `order[k]`), their contacts with them: the springs by particle ids until the neighbour
    /// list, released here, is rebuilt; the wall contacts re-indexed.
    pub(crate) fn permute_storage(&mut self, order: &[u32], parallel: bool) {
        // spring histories by particle ids, for the rebuild after the move
        let c = &mut self.contacts;
        let p = &self.particles;
        for (k, pr) in c.neighbors.pairs.iter().enumerate() {
            if c.pair_touch.get(k).copied().unwrap_or(false)
                && let Some(h) = c.pair_hist.get(k)
            {
                c.pending_pair_history.insert((p.id[pr[0] as usize], p.id[pr[1] as usize]), h);
            }
        }
        // the list is rebuilt after the move: its memory makes room for the copies
        c.neighbors.release();
        c.pair_force = Vec::new();
        c.pair_touch = Vec::new();
        c.pair_hist.release();
        c.pair_torque = Vec::new();
        // wall contacts follow their particles: by id across the move, sorted by (particle,
        // wall) again after it
        let lists = [&mut c.wall_contacts, &mut c.prev_wall_contacts];
        for wc in lists.into_iter().flat_map(|l| l.iter_mut()) {
            wc.particle = p.id[wc.particle as usize];
        }
        self.particles.permute(order, parallel);
        if let Some(g) = &mut self.gear {
            g.permute(order);
        }
        // which particles a periodic boundary moved since the build (the walls check them all)
        let nb = &mut c.neighbors;
        if nb.wrapped.len() == order.len() {
            nb.wrapped = order.iter().map(|&o| nb.wrapped[o as usize]).collect();
            nb.refresh_wrapped_list();
        }
        let index_of = &self.particles.index_of;
        for list in [&mut c.wall_contacts, &mut c.prev_wall_contacts] {
            for wc in list.iter_mut() {
                wc.particle = index_of[wc.particle as usize];
            }
            list.sort_unstable_by_key(|wc| (wc.particle, wc.wall));
        }
    }

    /// Periodic boundaries shift the particles that left the box (the Gear scheme; velocity
    /// Verlet and Euler wrap in their drift pass).
    fn wrap_periodic(&mut self) {
        if self.boundaries.is_empty() {
            return;
        }
        let mi = MinImage::from_boundaries(&self.boundaries);
        let nb = &mut self.contacts.neighbors;
        let mut newly = false;
        for (i, x) in self.particles.pos.iter_mut().enumerate() {
            if mi.wrap(x)
                && let Some(w) = nb.wrapped.get_mut(i)
                && !*w
            {
                *w = true;
                newly = true;
            }
        }
        if newly {
            nb.refresh_wrapped_list();
        }
    }

    /// The speeds measured by the last drift pass of this step, if it ran.
    pub fn speed_stats(&self) -> Option<SpeedStats> {
        self.phase.speeds
    }

    /// Apply a deferred kick, so velocities are full-step values again.
    pub fn sync_velocities(&mut self) {
        if !self.phase.pending_kick {
            return;
        }
        // the last evaluation's contacts, before its velocities change
        self.record_contacts();
        let h = self.integrator.split().map_or(0.0, |(_, _, after)| after) * self.time_step;
        let rotation = self.contacts.model.rotation;
        let p = &mut self.particles;
        let kick = |v: &mut Vec3, f: &Vec3, im: f64| *v += f * (im * h);
        if self.parallel.over_particles(p.len()) {
            p.vel
                .par_iter_mut()
                .zip(p.force.par_iter())
                .zip(p.inv_mass.par_iter())
                .for_each(|((v, f), &im)| kick(v, f, im));
        } else {
            for i in 0..p.len() {
                kick(&mut p.vel[i], &p.force[i], p.inv_mass[i]);
            }
        }
        if rotation {
            for i in 0..p.len() {
                kick(&mut p.ang_vel[i], &p.torque[i], p.inv_inertia[i]);
            }
        }
        self.phase.pending_kick = false;
    }

    /// One complete step without callbacks or outputs.
    pub fn step(&mut self) {
        self.integrate_before_forces_with(true);
        self.compute_forces();
        self.integrate_after_forces();
    }

    /// Step 4: all contact forces and body forces at the current positions and velocities.
    pub fn compute_forces(&mut self) {
        self.compute_forces_with(Records::Read);
    }

    /// Step 4, recording the contacts (each pair's force and torques, touching flags, the wall
    /// contacts) as `records` says they are read. Frictionless, records that may not be read
    /// are deferred unless Gear's integrator runs (its corrector moves the particles before
    /// anything could ask) or deferred records were needed within [`DEFER_BACKOFF`] steps:
    /// [`Simulation::record_contacts`] computes them from the state if asked before the next
    /// drift. With friction an evaluation cannot be repeated (it moves the springs on): it
    /// records unless the records are [`Records::Unread`], and keeps the springs, the touching
    /// flags and the wall contacts (state) always. The forces on particles and walls are the
    /// same either way.
    pub fn compute_forces_with(&mut self, records: Records) {
        let record = records == Records::Read;
        let defer = !record
            && !self.contacts.model.friction
            && self.integrator.split().is_some()
            && self.steps >= self.contacts.defer_from_step;
        self.contacts.records_deferred = defer;
        self.resolve_pair_table();
        let mi = MinImage::from_boundaries(&self.boundaries);
        let friction = self.contacts.model.friction;
        // the ranks' answer may have come with the ghost update of this step
        let stale_anywhere = self.phase.stale_anywhere.take();
        if self.is_decomposed() {
            // every rank rebuilds when one must: particles move between them then
            let any = match stale_anywhere {
                Some(any) => any,
                None => {
                    let stale = self.lists_stale(&mi);
                    self.any_rank(stale)
                }
            };
            if self.domain.0.as_ref().is_some_and(|d| d.wants_redistribute()) || any {
                self.with_domain(|d, s| d.redistribute(s));
            }
        } else if self.lists_stale(&mi) {
            self.rebuild_neighbors(&mi);
        }
        // body forces, unless step 2 computed them; then the walls (after the rebuild, so their
        // candidate lists are current) and the pairs
        if !self.phase.body_done {
            self.particle_pass(None, true);
        }
        self.phase.body_done = false;
        match (friction, defer) {
            (true, _) => self.wall_pass::<true, true>(),
            (false, false) => self.wall_pass::<false, true>(),
            (false, true) => self.wall_pass::<false, false>(),
        }
        let periodic = self.contacts.model.periodic;
        if friction {
            // the pair pass updates the springs in place, as kept: sliding alone or all three
            let mut springs = std::mem::take(&mut self.contacts.pair_hist);
            let record = records != Records::Unread;
            match &mut springs {
                PairSprings::Sliding(h) => self.friction_pair_pass(&mi, periodic, record, h),
                PairSprings::Full(h) => self.friction_pair_pass(&mi, periodic, record, h),
            }
            self.contacts.pair_hist = springs;
        } else {
            match (periodic, defer) {
                (false, false) => self.pair_pass::<Vec3, false, false, true>(&mi, &mut []),
                (true, false) => self.pair_pass::<Vec3, false, true, true>(&mi, &mut []),
                (false, true) => self.pair_pass::<Vec3, false, false, false>(&mi, &mut []),
                (true, true) => self.pair_pass::<Vec3, false, true, false>(&mi, &mut []),
            }
        }
        if !defer {
            self.sum_wall_forces();
        }
        self.forces_valid = true;
    }

    /// The frictional pair pass, recording each pair's force and torques with `record`.
    fn friction_pair_pass<H: Springs>(&mut self, mi: &MinImage, periodic: bool, record: bool, springs: &mut [H]) {
        match (periodic, record) {
            (true, true) => self.pair_pass::<H, true, true, true>(mi, springs),
            (true, false) => self.pair_pass::<H, true, true, false>(mi, springs),
            (false, true) => self.pair_pass::<H, true, false, true>(mi, springs),
            (false, false) => self.pair_pass::<H, true, false, false>(mi, springs),
        }
    }

    /// Compute the contact records of the last evaluation if it deferred them: the wall and
    /// pair passes run again, recording, on the same state (the forces they add go to scratch;
    /// the particles keep theirs). Exact as long as nothing has moved since the evaluation: the
    /// run loop calls it before a kick, a Gear correction or a script's change of the state.
    /// Evaluations record for the next [`DEFER_BACKOFF`] steps.
    pub fn record_contacts(&mut self) {
        if !std::mem::take(&mut self.contacts.records_deferred) {
            return;
        }
        self.contacts.defer_from_step = self.steps + DEFER_BACKOFF;
        let mi = MinImage::from_boundaries(&self.boundaries);
        let scratch = vec![Vec3::zeros(); self.particles.len()];
        let forces = std::mem::replace(&mut self.particles.force, scratch);
        self.wall_pass::<false, true>();
        if self.contacts.model.periodic {
            self.pair_pass::<Vec3, false, true, true>(&mi, &mut []);
        } else {
            self.pair_pass::<Vec3, false, false, true>(&mi, &mut []);
        }
        self.sum_wall_forces();
        self.particles.force = forces;
    }

    fn rebuild_neighbors(&mut self, mi: &MinImage) {
        self.adapt_skin();
        self.rebuild_lists(mi, &[]);
    }

    /// [`Simulation::rebuild_neighbors`] with the skin as it is; no pair of two particles
    /// flagged in `apart`.
    pub(crate) fn rebuild_lists(&mut self, mi: &MinImage, apart: &[bool]) {
        let c = &self.contacts;
        let n = self.particles.len();
        // carry the springs of open contacts to the new list: from the old list by storage
        // indices (both lists are sorted by (P, I), and indices stay put between builds: a
        // merge, no hashing), and by particle ids from `pending_pair_history` (a restart file, a
        // memory reorder)
        let mut carried: Vec<([u32; 2], History)> = Vec::new();
        if c.model.friction {
            for (k, pr) in c.neighbors.pairs.iter().enumerate() {
                if c.pair_touch.get(k).copied().unwrap_or(false)
                    && (pr[1] as usize) < n
                    && let Some(h) = c.pair_hist.get(k)
                {
                    carried.push((*pr, h));
                }
            }
        }
        self.rebuild_lists_carrying(mi, carried, apart);
    }

    /// Rebuild the lists, the springs of the new list's pairs taken from `carried` (pairs of
    /// storage indices P < I, sorted) and from `pending_pair_history` (by ids); no pair of two
    /// particles flagged in `apart` ([`crate::neighbor::NeighborList::build`]).
    pub(crate) fn rebuild_lists_carrying(&mut self, mi: &MinImage, carried: Vec<([u32; 2], History)>, apart: &[bool]) {
        let c = &mut self.contacts;
        let p = &self.particles;
        let pending: HashMap<(u32, u32), History> = std::mem::take(&mut c.pending_pair_history);
        let parallel = self.parallel.over_particles(p.len());
        c.neighbors.build(p, &self.boundaries, mi, parallel, apart);
        // a particle moves less than its reach before the next build, so a static wall farther
        // than r + reach cannot touch it; moving walls are always candidates
        let walls = &self.walls;
        c.neighbors.build_wall_lists(
            p.len(),
            walls.len(),
            |w| walls[w].is_moving(),
            |w, parallel, reach, list| walls[w].near_particles(&p.pos, &p.radius, reach, parallel, list),
        );
        let np = c.neighbors.pairs.len();
        // read only where touching: the old values may stay
        snug(&mut c.pair_force, np);
        c.pair_force.resize(np, Vec3::zeros());
        c.pair_touch.clear();
        snug(&mut c.pair_touch, np);
        c.pair_touch.resize(np, false);
        c.pair_torque.clear();
        if c.model.friction {
            snug(&mut c.pair_torque, np);
            c.pair_torque.resize(np, [Vec3::zeros(); 2]);
            let pairs = &c.neighbors.pairs;
            let mut at = 0;
            c.pair_hist.refill(c.model.rolling, np, |k| {
                let pr = pairs[k];
                while at < carried.len() && carried[at].0 < pr {
                    at += 1;
                }
                if at < carried.len() && carried[at].0 == pr {
                    return carried[at].1;
                }
                if pending.is_empty() {
                    return History::default();
                }
                let (ia, ib) = (p.id[pr[0] as usize], p.id[pr[1] as usize]);
                match pending.get(&(ia, ib)) {
                    Some(h) => *h,
                    // the same contact seen from the other side: springs point the other way
                    None => pending.get(&(ib, ia)).map_or_else(History::default, |h| History {
                        sliding: -h.sliding,
                        rolling: -h.rolling,
                        torsion: -h.torsion,
                    }),
                }
            });
        } else {
            c.pair_hist.release();
        }
    }
}

/// Who reads the contact records of a force evaluation ([`Simulation::compute_forces_with`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Records {
    /// Something reads them after the evaluation (an output, the energy check, a `before_step`
    /// callback after the next drift): recorded.
    Read,
    /// Something may ask for them (an `after_step` callback, the end of a run): frictionless
    /// evaluations defer them, frictional ones record them.
    Maybe,
    /// Nothing reads them before the next evaluation.
    Unread,
}

/// Where the time loop is inside a step (see the module documentation on fusion).
#[derive(Clone, Copy, Debug, Default)]
pub struct Phase {
    /// The kick of step 6 was deferred: velocities are half-step values.
    pub(crate) pending_kick: bool,
    /// Step 2 already computed the body and wall forces of this step.
    pub(crate) body_done: bool,
    /// Step 2 checked the displacements since the last neighbour build ...
    pub(crate) displacement_checked: bool,
    /// ... and some particle moved more than skin/2.
    pub(crate) moved_far: bool,
    /// The velocities step 2 produced, for the blow-up check (None if step 2 did not run).
    pub(crate) speeds: Option<SpeedStats>,
    /// Whether some rank's lists are stale, if its ghost update said so.
    pub(crate) stale_anywhere: Option<bool>,
}
