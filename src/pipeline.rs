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
//! something reads them after ([`Simulation::compute_forces_with`]); otherwise
//! [`Simulation::record_contacts`] computes them again from the unchanged state when asked.

use crate::boundary::MinImage;
use crate::contact::{History, friction, normal};
use crate::error::Result;
use crate::math::{Quat, Vec3};
use crate::neighbor::snug;
use crate::parallel;
use crate::simulation::{Model, Simulation, WallContact};
use crate::species::ContactParams;
use crate::walls::{Gap, Wall, WithDistance};
use rayon::prelude::*;
use std::collections::HashMap;

/// Work per parallel task.
const CHUNK: usize = 4096;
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
        if self.time_step_auto {
            self.time_step = crate::advisor::auto_time_step(self)?;
        }
        self.validate()?;
        self.update_masses();
        self.resolve_pair_table();
        self.update_model();
        self.ensure_skin();
        for i in 0..self.particles.len() {
            for b in &self.boundaries {
                b.wrap(&mut self.particles.pos[i]);
            }
        }
        if !self.forces_valid {
            self.compute_forces();
        }
        Ok(())
    }

    /// Default Verlet skin: 0.2 r_max, then adapted (see [`Simulation::adapt_skin`]).
    fn ensure_skin(&mut self) {
        if self.contacts.neighbors.skin == 0.0 {
            let (_, r_max) = self.particles.radius_range();
            self.contacts.neighbors.skin = 0.2 * r_max;
        }
    }

    /// Keep rebuilds 15–100 steps apart by growing or shrinking an automatic skin by 20 %
    /// (within 0.05–1 r_max): a build costs about as much as 20–50 steps' pair checks. The skin
    /// changes only the work, never the results (pairs out of contact add nothing).
    fn adapt_skin(&mut self) {
        let c = &mut self.contacts;
        // the first build (of a run, or of a loaded state) only starts the count
        let Some(last) = c.last_build_step.replace(self.steps) else { return };
        let interval = self.steps.saturating_sub(last);
        if !c.skin_auto || interval == 0 {
            return;
        }
        let (_, r_max) = self.particles.radius_range();
        let skin = &mut c.neighbors.skin;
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
        let friction = (0..ns).any(|a| (0..=a).any(|b| self.species.contact(a, b).has_friction()));
        let spinning = self.particles.ang_vel.iter().any(|w| *w != Vec3::zeros());
        Model {
            friction,
            rotation: self.species.uses_rotation() && (friction || spinning),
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
        if self.particles.len() >= REORDER_MIN_PARTICLES && self.steps > 0 && self.steps.is_multiple_of(REORDER_EVERY) {
            self.sort_by_cell();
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
        let (_, r_max) = self.particles.radius_range();
        let parallel = self.parallel.over_particles(self.particles.len());
        let order = crate::neighbor::cell_order(&self.particles, &self.boundaries, 2.0 * r_max, parallel);
        if order.iter().enumerate().all(|(k, &o)| k == o as usize) {
            return;
        }
        // spring histories by particle ids, for the rebuild after the move
        let c = &mut self.contacts;
        let p = &self.particles;
        for (k, pr) in c.neighbors.pairs.iter().enumerate() {
            if c.pair_touch.get(k).copied().unwrap_or(false) && c.pair_hist.len() > k {
                c.pending_pair_history.insert((p.id[pr[0] as usize], p.id[pr[1] as usize]), c.pair_hist[k]);
            }
        }
        // the list is rebuilt after the move: its memory makes room for the copies
        c.neighbors.release();
        c.pair_force = Vec::new();
        c.pair_touch = Vec::new();
        c.pair_hist = Vec::new();
        c.pair_torque = Vec::new();
        // wall contacts follow their particles: by id across the move, sorted by (particle,
        // wall) again after it
        let lists = [&mut c.wall_contacts, &mut c.prev_wall_contacts];
        for wc in lists.into_iter().flat_map(|l| l.iter_mut()) {
            wc.particle = p.id[wc.particle as usize];
        }
        self.particles.permute(&order, parallel);
        if let Some(g) = &mut self.gear {
            g.permute(&order);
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
            let w = &nb.wrapped;
            nb.wrapped_list.clear();
            nb.wrapped_list.extend((0..w.len() as u32).filter(|&i| w[i as usize]));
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
        self.compute_forces_with(true);
    }

    /// Step 4, recording the contacts (each pair's force and touching flag, the wall contacts)
    /// only with `record`, with friction (the springs are state), with Gear's integrator (its
    /// corrector moves the particles before anything could ask), or within
    /// [`DEFER_BACKOFF`] steps after deferred records were needed; otherwise the records are
    /// deferred: [`Simulation::record_contacts`] computes them from the state if asked before
    /// the next drift. The forces on particles and walls are the same either way.
    pub fn compute_forces_with(&mut self, record: bool) {
        let defer = !record
            && !self.contacts.model.friction
            && self.integrator.split().is_some()
            && self.steps >= self.contacts.defer_from_step;
        self.contacts.records_deferred = defer;
        self.resolve_pair_table();
        let mi = MinImage::from_boundaries(&self.boundaries);
        let np = self.contacts.neighbors.pairs.len();
        let friction = self.contacts.model.friction;
        let buffers_fit = !friction || (self.contacts.pair_hist.len() == np && self.contacts.pair_torque.len() == np);
        let moved = if self.phase.displacement_checked {
            self.phase.moved_far
        } else {
            self.contacts.neighbors.needs_rebuild(&self.particles, &mi)
        };
        self.phase.displacement_checked = false;
        if !buffers_fit || !self.contacts.neighbors.is_valid() || moved {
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
        match (friction, self.contacts.model.periodic, defer) {
            (true, false, _) => self.pair_pass::<true, false, true>(&mi),
            (true, true, _) => self.pair_pass::<true, true, true>(&mi),
            (false, false, false) => self.pair_pass::<false, false, true>(&mi),
            (false, true, false) => self.pair_pass::<false, true, true>(&mi),
            (false, false, true) => self.pair_pass::<false, false, false>(&mi),
            (false, true, true) => self.pair_pass::<false, true, false>(&mi),
        }
        if !defer {
            self.sum_wall_forces();
        }
        self.forces_valid = true;
    }

    /// Forces and torques the particles exert on the walls (about each wall's position), summed
    /// over the contacts in list order, which for each wall is particle order. A wall's running
    /// sum stays in registers while its contacts follow one another.
    fn sum_wall_forces(&mut self) {
        for w in &mut self.walls {
            w.force = Vec3::zeros();
            w.torque = Vec3::zeros();
        }
        let walls = &mut self.walls;
        let mut cur = usize::MAX;
        let (mut f, mut t) = (Vec3::zeros(), Vec3::zeros());
        for wc in &self.contacts.wall_contacts {
            let wi = wc.wall as usize;
            if wi != cur {
                if cur != usize::MAX {
                    (walls[cur].force, walls[cur].torque) = (f, t);
                }
                cur = wi;
                (f, t) = (walls[wi].force, walls[wi].torque);
            }
            f -= wc.force;
            t += (wc.contact_point - walls[wi].position).cross(&(-wc.force)) - wc.contact_torque;
        }
        if cur != usize::MAX {
            (walls[cur].force, walls[cur].torque) = (f, t);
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
            self.pair_pass::<false, true, true>(&mi);
        } else {
            self.pair_pass::<false, false, true>(&mi);
        }
        self.sum_wall_forces();
        self.particles.force = forces;
    }

    fn rebuild_neighbors(&mut self, mi: &MinImage) {
        self.adapt_skin();
        let c = &mut self.contacts;
        let p = &self.particles;
        // carry the spring history of open contacts to the new list, keyed by particle ids
        let mut carried: HashMap<(u32, u32), History> = std::mem::take(&mut c.pending_pair_history);
        if c.model.friction {
            for (k, pr) in c.neighbors.pairs.iter().enumerate() {
                let (a, b) = (pr[0] as usize, pr[1] as usize);
                if c.pair_touch.get(k).copied().unwrap_or(false) && c.pair_hist.len() > k && a < p.len() && b < p.len()
                {
                    carried.insert((p.id[a], p.id[b]), c.pair_hist[k]);
                }
            }
        }
        let parallel = self.parallel.over_particles(p.len());
        c.neighbors.build(p, &self.boundaries, mi, parallel);
        // a particle moves less than its allowance h_i before the next build, so a static wall
        // farther than r + h_i cannot touch it; moving walls are always candidates
        let walls = &self.walls;
        c.neighbors.build_wall_lists(
            p.len(),
            walls.len(),
            |w| walls[w].is_moving(),
            |w, parallel, allow, list| walls[w].near_particles(&p.pos, &p.radius, allow, parallel, list),
        );
        let np = c.neighbors.pairs.len();
        // read only where touching: the old values may stay
        snug(&mut c.pair_force, np);
        c.pair_force.resize(np, Vec3::zeros());
        c.pair_touch.clear();
        snug(&mut c.pair_touch, np);
        c.pair_touch.resize(np, false);
        c.pair_hist.clear();
        c.pair_torque.clear();
        if c.model.friction {
            snug(&mut c.pair_hist, np);
            snug(&mut c.pair_torque, np);
            c.pair_torque.resize(np, [Vec3::zeros(); 2]);
            c.pair_hist.extend(c.neighbors.pairs.iter().map(|pr| {
                let (ia, ib) = (p.id[pr[0] as usize], p.id[pr[1] as usize]);
                match carried.get(&(ia, ib)) {
                    Some(h) => *h,
                    // the same contact seen from the other side: springs point the other way
                    None => carried.get(&(ib, ia)).map_or_else(History::default, |h| History {
                        sliding: -h.sliding,
                        rolling: -h.rolling,
                        torsion: -h.torsion,
                    }),
                }
            }));
        }
    }

    /// The per-particle pass: kinematics of step 2 (if given) and/or the body and wall forces of
    /// step 4, one chunk of particles at a time.
    fn particle_pass(&mut self, kin: Option<Kinematics>, forces: bool) {
        match (self.contacts.model.friction, self.contacts.model.periodic) {
            (false, false) => self.particle_pass_t::<false, false>(kin, forces),
            (false, true) => self.particle_pass_t::<false, true>(kin, forces),
            (true, false) => self.particle_pass_t::<true, false>(kin, forces),
            (true, true) => self.particle_pass_t::<true, true>(kin, forces),
        }
    }

    fn particle_pass_t<const FRICTION: bool, const PERIODIC: bool>(&mut self, kin: Option<Kinematics>, forces: bool) {
        let n = self.particles.len();
        let mi = MinImage::from_boundaries(&self.boundaries);
        let c = &mut self.contacts;
        let mut wrapped = std::mem::take(&mut c.neighbors.wrapped);
        if wrapped.len() != n {
            wrapped = vec![false; n];
        }
        let crate::particles::Particles {
            pos, vel, force, ang_vel, torque, orientation, inv_mass, inv_inertia, ..
        } = &mut self.particles;
        let ctx = ParticleCtx {
            kin,
            forces,
            mi: &mi,
            gravity: self.gravity,
            drag: self.background_drag,
            inv_mass,
            inv_inertia,
        };
        let state = ParticleState { pos, vel, force, ang_vel, torque, orientation, wrapped: &mut wrapped };
        let out = if self.parallel.over_particles(n) {
            // halves of whole chunks, down to single chunks
            parallel::split_reduce(
                state,
                0..n.div_ceil(CHUNK),
                true,
                &|st, r| {
                    let mid = parallel::middle(r.clone());
                    let (a, b) = st.split_at((mid - r.start) * CHUNK);
                    (mid, a, b)
                },
                &|st, c| ctx.run::<FRICTION, PERIODIC>(c * CHUNK, st),
                &PassOut::merge,
            )
        } else {
            ctx.run::<FRICTION, PERIODIC>(0, state)
        };
        c.neighbors.wrapped = wrapped;
        if out.wrapped {
            // the particles moved by a periodic boundary since the build check every wall
            let w = &c.neighbors.wrapped;
            c.neighbors.wrapped_list.clear();
            c.neighbors.wrapped_list.extend((0..n as u32).filter(|&i| w[i as usize]));
        }
        if let Some(k) = ctx.kin {
            self.phase.pending_kick = false;
            self.phase.displacement_checked = true;
            self.phase.moved_far = c.neighbors.check_drift(out.drift2.sqrt() * k.dt, &self.particles, &mi);
            self.phase.speeds = Some(out.speeds);
        }
        self.phase.body_done = forces;
    }

    /// Forces of the walls, added to the body forces wall by wall: each wall's candidate
    /// particles (or every particle for a moving wall), then the particles a periodic boundary
    /// moved since the build, against every wall. With `RECORD` the contacts are recorded,
    /// sorted by (particle, wall), which is where friction finds their springs the next step —
    /// or, without friction and wrapped particles, by (wall, particle), the order they were
    /// found in.
    fn wall_pass<const FRICTION: bool, const RECORD: bool>(&mut self) {
        let c = &mut self.contacts;
        std::mem::swap(&mut c.wall_contacts, &mut c.prev_wall_contacts);
        c.wall_contacts.clear();
        if self.walls.is_empty() {
            return;
        }
        let (b, force, torque) = Bodies::split(&mut self.particles);
        let laws = Laws::new(&c.pair_table, c.table_species);
        let ctx = WallCtx { b, laws, prev: &c.prev_wall_contacts, dt: self.time_step };
        let nb = &c.neighbors;
        let mut sink = WallSink { force, torque, out: &mut c.wall_contacts };
        let n = ctx.b.pos.len();
        let lists_ok = nb.is_valid() && nb.wall_near.len() == self.walls.len() && nb.wrapped.len() == n;
        if !lists_ok {
            for i in 0..n {
                for (wi, wall) in self.walls.iter().enumerate() {
                    let found = wall.gap(&ctx.b.pos[i], ctx.b.radius[i]);
                    ctx.add::<FRICTION, RECORD>(&mut sink, i, On::new(wi, wall), found);
                }
            }
            return;
        }
        // contacts come in runs sorted by (particle, wall): one run per wall (its loop compiled
        // for its shape), then the wrapped particles' run; merged below
        let runs = &mut c.wall_runs;
        runs.clear();
        for (wi, wall) in self.walls.iter().enumerate() {
            let start = sink.out.len();
            let candidates = if nb.wall_all[wi] { None } else { Some(&nb.wall_near[wi][..]) };
            let wrapped = &nb.wrapped;
            let to = On::new(wi, wall);
            wall.with_distance(WallRun::<FRICTION, RECORD> { ctx: &ctx, sink: &mut sink, to, candidates, wrapped });
            runs.push((start, sink.out.len()));
        }
        let start = sink.out.len();
        for &i in &nb.wrapped_list {
            let i = i as usize;
            for (wi, wall) in self.walls.iter().enumerate() {
                let found = wall.gap(&ctx.b.pos[i], ctx.b.radius[i]);
                ctx.add::<FRICTION, RECORD>(&mut sink, i, On::new(wi, wall), found);
            }
        }
        let end = sink.out.len();
        runs.push((start, end));
        // without friction nothing looks a contact up, and each wall's run is already in particle
        // order (its force sum too): the merge is needed only for friction or wrapped particles
        if FRICTION || start < end {
            merge_runs(&mut c.wall_contacts, runs, &mut c.prev_wall_contacts);
        }
    }

    /// Contact forces of all candidate pairs, force block by force block (see
    /// [`crate::neighbor`]): each block computes its own pairs and adds them to its particles,
    /// keeping the force on I of a cross pair in the pair buffer; then each block adds the cross
    /// pairs that reach it. Blocks run in parallel when the scene is large; the sums are the same.
    fn pair_pass<const FRICTION: bool, const PERIODIC: bool, const RECORD: bool>(&mut self, mi: &MinImage) {
        let n = self.particles.len();
        let parallel = rayon::current_num_threads() > 1
            && (self.contacts.neighbors.pairs.len() >= self.parallel.min_pairs || n >= self.parallel.min_particles);
        self.contacts.neighbors.ensure_blocks(n);
        let (b, force, torque) = Bodies::split(&mut self.particles);
        let c = &mut self.contacts;
        let ctx = PairCtx { b, laws: Laws::new(&c.pair_table, c.table_species), mi, dt: self.time_step };
        let nb = &c.neighbors;
        let whole = Block {
            first: 0,
            force: &mut *force,
            torque: &mut *torque,
            pairs: &nb.pairs,
            out: PairOut {
                force: &mut c.pair_force,
                touch: &mut c.pair_touch,
                hist: &mut c.pair_hist,
                torque: &mut c.pair_torque,
            },
        };
        let blocks = nb.block_pairs.len() - 1;
        // without cross pairs and records, no pair's result is stored
        let store = RECORD || !nb.cross.is_empty();
        // a scene too large for the caches waits on its partners' positions: fetch them ahead
        let ahead = n >= self.parallel.prefetch_from;
        let own = |b: Block| match (store, ahead) {
            (true, false) => {
                ctx.pairs::<FRICTION, PERIODIC, RECORD, true, false>(b.pairs, b.out, b.force, b.torque, b.first)
            }
            (true, true) => {
                ctx.pairs::<FRICTION, PERIODIC, RECORD, true, true>(b.pairs, b.out, b.force, b.torque, b.first)
            }
            (false, false) => {
                ctx.pairs::<FRICTION, PERIODIC, false, false, false>(b.pairs, b.out, b.force, b.torque, b.first)
            }
            (false, true) => {
                ctx.pairs::<FRICTION, PERIODIC, false, false, true>(b.pairs, b.out, b.force, b.torque, b.first)
            }
        };
        whole.for_each(0..blocks, nb.block, &nb.block_pairs, parallel, &own);
        if nb.cross.is_empty() {
            return;
        }
        let (pf, pt, tq) = (&c.pair_force, &c.pair_touch, &c.pair_torque);
        // the cross pairs that reach blocks `range`, whose particles `force` and `torque` hold
        let cross = |range: std::ops::Range<usize>, force: &mut [Vec3], torque: &mut [Vec3]| {
            let first = range.start * nb.block;
            let (from, to) = (nb.cross_start[range.start] as usize, nb.cross_start[range.end] as usize);
            for &k in &nb.cross[from..to] {
                let k = k as usize;
                if pt[k] {
                    let i = nb.pairs[k][1] as usize - first;
                    force[i] -= pf[k];
                    if FRICTION {
                        torque[i] += tq[k][1];
                    }
                }
            }
        };
        // a cross pair is one addition: one run of blocks a thread, not a join a block
        let parts = if parallel { rayon::current_num_threads().min(blocks) } else { 1 };
        let edge = |k: usize| k * blocks / parts;
        parallel::split_reduce(
            (force, torque),
            0..parts,
            parallel,
            &|(f, tq), r| {
                let mid = parallel::middle(r.clone());
                let at = (edge(mid) - edge(r.start)) * nb.block;
                let ((fa, fb), (ta, tb)) = (f.split_at_mut(at), cut(tq, at));
                (mid, (fa, ta), (fb, tb))
            },
            &|(f, tq), k| cross(edge(k)..edge(k + 1), f, tq),
            &|(), ()| (),
        );
    }
}

/// One force block's share of the pair pass: its particles' forces and torques (from particle
/// `first` on), its pairs and their buffers.
struct Block<'a> {
    first: usize,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    pairs: &'a [[u32; 2]],
    out: PairOut<'a>,
}

impl<'a> Block<'a> {
    /// Run `f` on blocks `range` (of `size` particles, pairs from `starts`), cut in halves of
    /// about equal numbers of pairs that run side by side (with `parallel`) or one after the
    /// other.
    fn for_each(
        self,
        range: std::ops::Range<usize>,
        size: usize,
        starts: &[u32],
        parallel: bool,
        f: &(impl Fn(Block) + Sync),
    ) {
        let split = |b: Block<'a>, r: std::ops::Range<usize>| {
            let mid = parallel::halve(starts, r.clone());
            let particles = (mid * size - b.first).min(b.force.len());
            let (left, right) = b.split(particles, (starts[mid] - starts[r.start]) as usize);
            (mid, left, right)
        };
        parallel::split_reduce(self, range, parallel, &split, &|b, _| f(b), &|(), ()| ());
    }

    /// Split after `particles` particles and `pairs` pairs.
    fn split(self, particles: usize, pairs: usize) -> (Block<'a>, Block<'a>) {
        let (fa, fb) = self.force.split_at_mut(particles);
        let (ta, tb) = cut(self.torque, particles);
        let (pa, pb) = self.pairs.split_at(pairs);
        let PairOut { force, touch, hist, torque } = self.out;
        let (oa, ob) = force.split_at_mut(pairs);
        let (ua, ub) = touch.split_at_mut(pairs);
        let (ha, hb) = cut(hist, pairs);
        let (qa, qb) = cut(torque, pairs);
        (
            Block {
                first: self.first,
                force: fa,
                torque: ta,
                pairs: pa,
                out: PairOut { force: oa, touch: ua, hist: ha, torque: qa },
            },
            Block {
                first: self.first + particles,
                force: fb,
                torque: tb,
                pairs: pb,
                out: PairOut { force: ob, touch: ub, hist: hb, torque: qb },
            },
        )
    }
}

/// `s` split after `k` elements, or two empty halves of an empty `s` (the friction buffers
/// without friction, the rotational state where it is not stored).
fn cut<T>(s: &mut [T], k: usize) -> (&mut [T], &mut [T]) {
    if s.is_empty() { (&mut [], &mut []) } else { s.split_at_mut(k) }
}

/// The first `n` elements of `s`, or `s` if it is empty (as [`cut`]).
fn head<T>(s: &[T], n: usize) -> &[T] {
    if s.is_empty() { s } else { &s[..n] }
}

/// Sort `list`, made of the sorted runs `runs` ([start, end) each), by (particle, wall): a
/// merge that takes the smallest head each time (O(contacts × runs), no allocation once the
/// scratch `spare` has grown; the runs are few, one per wall). `spare` ends up holding garbage.
fn merge_runs(list: &mut Vec<WallContact>, runs: &mut [(usize, usize)], spare: &mut Vec<WallContact>) {
    let key = |wc: &WallContact| (wc.particle, wc.wall);
    if runs.iter().filter(|(a, b)| b > a).count() <= 1 {
        return;
    }
    spare.clear();
    loop {
        let mut best: Option<usize> = None;
        for (r, &(at, end)) in runs.iter().enumerate() {
            if at < end && best.is_none_or(|b| key(&list[at]) < key(&list[runs[b].0])) {
                best = Some(r);
            }
        }
        let Some(b) = best else { break };
        spare.push(list[runs[b].0]);
        runs[b].0 += 1;
    }
    std::mem::swap(list, spare);
}

/// The per-particle arrays the contact kernels read.
#[derive(Clone, Copy)]
struct Bodies<'a> {
    pos: &'a [Vec3],
    vel: &'a [Vec3],
    ang_vel: &'a [Vec3],
    radius: &'a [f64],
    species: &'a [u32],
    mass: &'a [f64],
}

impl<'a> Bodies<'a> {
    /// The arrays of `p` the kernels read, and its forces and torques, which they write.
    fn split(p: &'a mut crate::particles::Particles) -> (Self, &'a mut [Vec3], &'a mut [Vec3]) {
        let crate::particles::Particles { pos, vel, ang_vel, radius, species, mass, force, torque, .. } = p;
        (Bodies { pos, vel, ang_vel, radius, species, mass }, force, torque)
    }

    /// Every array cut to the length of `pos`: the compiler then checks an index against one
    /// length for all of them, once.
    #[inline(always)]
    fn same_length(self) -> Self {
        let n = self.pos.len();
        Bodies {
            pos: self.pos,
            vel: &self.vel[..n],
            ang_vel: head(self.ang_vel, n),
            radius: &self.radius[..n],
            species: &self.species[..n],
            mass: &self.mass[..n],
        }
    }
}

/// Store a torque sum (only with friction; without, torques are not touched).
#[inline(always)]
fn tp_store<const FRICTION: bool>(torque: &mut [Vec3], i: usize, t: Vec3) {
    if FRICTION {
        torque[i] = t;
    }
}

/// The per-pair results of a force evaluation (hist and torque are empty without friction).
struct PairOut<'a> {
    force: &'a mut [Vec3],
    touch: &'a mut [bool],
    hist: &'a mut [History],
    torque: &'a mut [[Vec3; 2]],
}

/// The contact laws of the species pairs (table row-major by species).
#[derive(Clone, Copy)]
struct Laws<'a> {
    table: &'a [ContactParams],
    ns: usize,
    /// (k, γ) when every contact has them: one law, not of constant restitution (then nothing
    /// is looked up per contact).
    single: Option<(f64, f64)>,
}

impl<'a> Laws<'a> {
    fn new(table: &'a [ContactParams], ns: usize) -> Self {
        let single = match table {
            [law] if !law.constant_restitution => Some((law.stiffness, law.dissipation)),
            _ => None,
        };
        Laws { table, ns, single }
    }

    /// The law between species a and b.
    #[inline(always)]
    fn get(&self, a: u32, b: usize) -> &'a ContactParams {
        &self.table[a as usize * self.ns + b]
    }

    /// Normal stiffness and dissipation between species a and b for a collision of harmonic
    /// mean mass `mass()` ([`ContactParams::effective_normal`]).
    #[inline(always)]
    fn normal(&self, a: u32, b: usize, mass: impl FnOnce() -> f64) -> (f64, f64) {
        if let Some(kg) = self.single {
            return kg;
        }
        let law = self.get(a, b);
        if law.constant_restitution { law.effective_normal(mass()) } else { (law.stiffness, law.dissipation) }
    }
}

/// How many pairs ahead the pair kernel prefetches the position and radius of I from
/// [`crate::simulation::Parallelism::prefetch_from`] particles on (16 to 64 gave the same at
/// 10⁶ particles; 8 was too close).
const PREFETCH_AHEAD: usize = 32;

/// Ask for the cache line holding `x` without waiting for it.
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that reads nothing into the program and cannot fault (here
    // for the address of a live reference); SSE, which it needs, is part of every x86-64 CPU.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((x as *const T).cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Read-only inputs of the pair kernel.
#[derive(Clone, Copy)]
struct PairCtx<'a> {
    b: Bodies<'a>,
    laws: Laws<'a>,
    mi: &'a MinImage,
    dt: f64,
}

impl PairCtx<'_> {
    /// Contact forces of a run of pairs, added in pair order to the particles that `force` and
    /// `torque` hold from particle `first` on: F on P, −F on I where I is among them. A pair's
    /// force and touching flag go into `out` with `RECORD`, or where I is not among them (a
    /// cross pair, possible with `CROSS`). The pairs are sorted by P, so P's sum is carried in
    /// registers from its first pair to its last (the same additions in the same order as
    /// through memory, without a store and a reload per pair). With `AHEAD` the position and
    /// radius of the I of the pair [`PREFETCH_AHEAD`] places on are fetched into the cache
    /// meanwhile: every candidate reads both, most do not touch and read nothing else.
    #[inline]
    fn pairs<const FRICTION: bool, const PERIODIC: bool, const RECORD: bool, const CROSS: bool, const AHEAD: bool>(
        &self,
        pairs: &[[u32; 2]],
        out: PairOut,
        force: &mut [Vec3],
        torque: &mut [Vec3],
        first: usize,
    ) {
        // the per-particle arrays cut to one length and the per-pair outputs to the number of
        // pairs: one bounds check on an index then covers all the arrays it reads
        let ctx = PairCtx { b: self.b.same_length(), ..*self };
        let m = pairs.len();
        let (touch, pair_force) = (&mut out.touch[..m], &mut out.force[..m]);
        let (hist_out, torque_out) =
            if FRICTION { (&mut out.hist[..m], &mut out.torque[..m]) } else { (out.hist, out.torque) };
        // the particle whose sums are in (fp, tp), or none yet
        let mut cur = usize::MAX;
        let (mut fp, mut tp) = (Vec3::zeros(), Vec3::zeros());
        for (k, pr) in pairs.iter().enumerate() {
            if AHEAD && let Some(next) = pairs.get(k + PREFETCH_AHEAD) {
                prefetch(&ctx.b.pos[next[1] as usize]);
                prefetch(&ctx.b.radius[next[1] as usize]);
            }
            let (a, b) = (pr[0] as usize, pr[1] as usize);
            let mut hist = if FRICTION { hist_out[k] } else { History::default() };
            // b > a ≥ first; I beyond this run's particles: a cross pair, added by I's block
            let (a_at, b_at) = (a - first, b - first);
            let keep = RECORD || (CROSS && b_at >= force.len());
            let Some((f, tq)) = ctx.pair::<FRICTION, PERIODIC>(a, b, &mut hist) else {
                if keep {
                    touch[k] = false;
                }
                if FRICTION {
                    hist_out[k] = History::default();
                }
                continue;
            };
            if keep {
                touch[k] = true;
                pair_force[k] = f;
            }
            if FRICTION {
                hist_out[k] = hist;
                torque_out[k] = tq;
            }
            let (a, b) = (a_at, b_at);
            if a != cur {
                if cur != usize::MAX {
                    force[cur] = fp;
                    tp_store::<FRICTION>(torque, cur, tp);
                }
                cur = a;
                fp = force[a];
                if FRICTION {
                    tp = torque[a];
                }
            }
            fp += f;
            if FRICTION {
                tp += tq[0];
            }
            // I > P: never the particle in registers
            if b < force.len() {
                force[b] -= f;
                if FRICTION {
                    torque[b] += tq[1];
                }
            }
        }
        if cur != usize::MAX {
            force[cur] = fp;
            tp_store::<FRICTION>(torque, cur, tp);
        }
    }

    /// Contact force on P (= a) and torques on P and I of one pair, or `None` if not touching.
    #[inline(always)]
    fn pair<const FRICTION: bool, const PERIODIC: bool>(
        &self,
        a: usize,
        b: usize,
        hist: &mut History,
    ) -> Option<(Vec3, [Vec3; 2])> {
        let mut d = self.b.pos[a] - self.b.pos[b];
        if PERIODIC {
            self.mi.apply(&mut d);
        }
        let (ra, rb) = (self.b.radius[a], self.b.radius[b]);
        let rs = ra + rb;
        let d2 = d.norm_squared();
        if d2 >= rs * rs || d2 == 0.0 {
            return None;
        }
        // 1/|d| = |d| · 1/|d|²: the square root and the division run side by side
        let (dist, inv_d2) = (d2.sqrt(), 1.0 / d2);
        let inv_dist = dist * inv_d2;
        let overlap = rs - dist;
        let (sa, sb) = (self.b.species[a], self.b.species[b] as usize);
        let (kn, gn) = self.laws.normal(sa, sb, || {
            let (ma, mb) = (self.b.mass[a], self.b.mass[b]);
            2.0 * ma * mb / (ma + mb)
        });
        if !FRICTION {
            // v_n = (v_a − v_b)·d/|d| and F = f_n n = d (f_n/|d|): the dot product with d waits
            // for no square root, and after it only multiplications do
            let vn = (self.b.vel[a] - self.b.vel[b]).dot(&d) * inv_dist;
            return Some((d * (normal::force(kn, gn, overlap, vn) * inv_dist), [Vec3::zeros(); 2]));
        }
        let n = d * inv_dist;
        let xa = self.b.pos[a];
        let xb = xa - d; // image of b next to a
        let cp = xa - n * (ra - 0.5 * overlap);
        let (wa, wb) = (self.b.ang_vel[a], self.b.ang_vel[b]);
        let v_rel = self.b.vel[a] + wa.cross(&(cp - xa)) - self.b.vel[b] - wb.cross(&(cp - xb));
        // as without friction, so that the normal force is the same where friction adds nothing
        let vn = v_rel.dot(&d) * inv_dist;
        let fnm = normal::force(kn, gn, overlap, vn);
        let kin = friction::Kinematics {
            normal: n,
            v_rel,
            v_n: vn,
            w_rel: wa - wb,
            v_centres: self.b.vel[a] - self.b.vel[b],
            distance: dist,
            r_eff: ra * rb / rs,
        };
        let (ft, tau_c) = friction::apply(self.laws.get(sa, sb), hist, &kin, fnm.abs(), self.dt);
        let f = d * (fnm * inv_dist) + ft;
        Some((f, [tau_c + (cp - xa).cross(&f), -tau_c + (xb - cp).cross(&f)]))
    }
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
}

/// Largest squared speed after the drift, and the sum of squared speeds (not finite as soon as
/// one velocity is not): the blow-up check looks for the particle only when one of them is bad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedStats {
    pub max2: f64,
    pub sum2: f64,
}

impl SpeedStats {
    /// Combine the statistics of two runs of particles.
    fn merge(self, o: SpeedStats) -> SpeedStats {
        SpeedStats { max2: self.max2.max(o.max2), sum2: self.sum2 + o.sum2 }
    }
}

/// The kinematic update of step 2 for one scheme (and the deferred kick, if any).
#[derive(Clone, Copy)]
struct Kinematics {
    /// Deferred kick of the previous step: F/m times this.
    pending: f64,
    /// Kick before the drift: F/m times this.
    before: f64,
    /// Explicit Euler drifts with the old velocity.
    explicit: bool,
    rotation: bool,
    dt: f64,
}

impl Kinematics {
    /// No motion (a force-only pass).
    const NONE: Kinematics = Kinematics { pending: 0.0, before: 0.0, explicit: false, rotation: false, dt: 0.0 };

    fn new(sim: &Simulation, drift: bool) -> Self {
        let dt = sim.time_step;
        let (frac, explicit, after) = sim.integrator.split().unwrap_or((0.0, false, 0.0));
        let pending = if sim.phase.pending_kick { after * dt } else { 0.0 };
        Kinematics {
            pending,
            before: if drift { frac * dt } else { 0.0 },
            explicit,
            rotation: sim.contacts.model.rotation,
            dt,
        }
    }
}

/// The per-particle arrays one chunk of the particle pass writes.
struct ParticleState<'a> {
    pos: &'a mut [Vec3],
    vel: &'a mut [Vec3],
    force: &'a mut [Vec3],
    ang_vel: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    orientation: &'a mut [Quat],
    wrapped: &'a mut [bool],
}

impl<'a> ParticleState<'a> {
    /// Split after `k` particles (the torque and orientation arrays too).
    fn split_at(self, k: usize) -> (ParticleState<'a>, ParticleState<'a>) {
        let ParticleState { pos, vel, force, ang_vel, torque, orientation, wrapped } = self;
        let (a, b) = pos.split_at_mut(k);
        let (va, vb) = vel.split_at_mut(k);
        let (fa, fb) = force.split_at_mut(k);
        let (wa, wb) = cut(ang_vel, k);
        let (ta, tb) = cut(torque, k);
        let (qa, qb) = cut(orientation, k);
        let (ra, rb) = wrapped.split_at_mut(k);
        (
            ParticleState { pos: a, vel: va, force: fa, ang_vel: wa, torque: ta, orientation: qa, wrapped: ra },
            ParticleState { pos: b, vel: vb, force: fb, ang_vel: wb, torque: tb, orientation: qb, wrapped: rb },
        )
    }
}

/// Read-only inputs of the particle pass.
struct ParticleCtx<'a> {
    kin: Option<Kinematics>,
    /// Compute the body forces (step 4, first part).
    forces: bool,
    mi: &'a MinImage,
    gravity: Vec3,
    drag: f64,
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
}

/// What a run of the particle pass found.
#[derive(Clone, Copy, Debug, Default)]
struct PassOut {
    /// Largest squared drift velocity (the one x += v dt used), m²/s².
    drift2: f64,
    /// Some particle was moved by a periodic boundary (first time since the build).
    wrapped: bool,
    speeds: SpeedStats,
}

impl PassOut {
    fn merge(a: PassOut, b: PassOut) -> PassOut {
        PassOut { drift2: a.drift2.max(b.drift2), wrapped: a.wrapped || b.wrapped, speeds: a.speeds.merge(b.speeds) }
    }
}

impl ParticleCtx<'_> {
    fn run<const FRICTION: bool, const PERIODIC: bool>(&self, start: usize, st: ParticleState) -> PassOut {
        // the loop is compiled for each combination, so nothing is re-tested per particle
        match (self.kin, self.forces) {
            (Some(k), true) => self.run_kin::<FRICTION, PERIODIC, true>(k, start, st),
            (Some(k), false) => self.run_kin::<FRICTION, PERIODIC, false>(k, start, st),
            (None, true) => self.run_t::<FRICTION, PERIODIC, false, true, false, false>(start, st),
            (None, false) => PassOut::default(),
        }
    }

    /// The kinematic variants: explicit Euler or not, rotation or not.
    #[inline(always)]
    fn run_kin<const FRICTION: bool, const PERIODIC: bool, const FORCES: bool>(
        &self,
        k: Kinematics,
        start: usize,
        st: ParticleState,
    ) -> PassOut {
        match (k.explicit, k.rotation) {
            (false, false) => self.run_t::<FRICTION, PERIODIC, true, FORCES, false, false>(start, st),
            (false, true) => self.run_t::<FRICTION, PERIODIC, true, FORCES, false, true>(start, st),
            (true, false) => self.run_t::<FRICTION, PERIODIC, true, FORCES, true, false>(start, st),
            (true, true) => self.run_t::<FRICTION, PERIODIC, true, FORCES, true, true>(start, st),
        }
    }

    /// Particles start.. of one chunk: kinematics of step 2 (`KIN`; explicit Euler with
    /// `EXPLICIT`, angular too with `ROTATION`) and the body forces m g − b v (`FORCES`; torques
    /// start at zero).
    #[inline(always)]
    fn run_t<
        const FRICTION: bool,
        const PERIODIC: bool,
        const KIN: bool,
        const FORCES: bool,
        const EXPLICIT: bool,
        const ROTATION: bool,
    >(
        &self,
        start: usize,
        st: ParticleState,
    ) -> PassOut {
        let ParticleState { pos, vel, force, ang_vel, torque, orientation, wrapped } = st;
        let n = pos.len();
        // equal lengths up front: the indexing below needs no further checks
        assert!(vel.len() == n && force.len() == n && wrapped.len() == n);
        // friction and rotation imply a stored rotational state
        assert!(!(FRICTION || ROTATION) || (ang_vel.len() == n && torque.len() == n && orientation.len() == n));
        let inv_mass = &self.inv_mass[start..start + n];
        let inv_inertia = &self.inv_inertia[start..start + n];
        let Kinematics { pending, before, dt, .. } = self.kin.unwrap_or(Kinematics::NONE);
        let mut out = PassOut::default();
        let (mut max2, mut sum2, mut drift2) = (0.0f64, 0.0f64, 0.0f64);
        for o in 0..n {
            let im = inv_mass[o];
            let mut v = vel[o];
            if KIN {
                let f = force[o];
                // work on copies in registers, store once
                let mut x = pos[o];
                if pending != 0.0 {
                    v += f * (im * pending);
                }
                if EXPLICIT {
                    x += v * dt;
                    drift2 = max_nan_blind(drift2, v.norm_squared());
                    v += f * (im * before);
                } else {
                    v += f * (im * before);
                    x += v * dt;
                }
                if ROTATION {
                    let (w, t) = (&mut ang_vel[o], &torque[o]);
                    let ii = inv_inertia[o];
                    if pending != 0.0 {
                        *w += t * (ii * pending);
                    }
                    let w0 = *w;
                    *w += t * (ii * before);
                    orientation[o].update_angular_displacement(if EXPLICIT { w0 } else { *w } * dt);
                }
                if PERIODIC && self.mi.wrap(&mut x) && !wrapped[o] {
                    wrapped[o] = true;
                    out.wrapped = true;
                }
                pos[o] = x;
                vel[o] = v;
                let v2 = v.norm_squared();
                max2 = max_nan_blind(max2, v2);
                // a NaN or ∞ anywhere makes the sum non-finite
                sum2 += v2;
            }
            if FORCES {
                let mut f = Vec3::zeros();
                if im != 0.0 {
                    // m = 1/invMass, as MercuryDPM's getMass(): no mass array to stream through
                    f = self.gravity * (1.0 / im);
                    if self.drag != 0.0 {
                        f -= v * self.drag;
                    }
                }
                force[o] = f;
                if FRICTION {
                    torque[o] = Vec3::zeros();
                }
            }
        }
        out.speeds = SpeedStats { max2, sum2 };
        // velocity Verlet and symplectic Euler drift with the new velocity
        out.drift2 = if EXPLICIT { drift2 } else { max2 };
        if !sum2.is_finite() {
            // a NaN speed is blind to the maxima: let the drift bound fail, so the displacements
            // are measured (where a NaN counts as moved)
            out.drift2 = f64::INFINITY;
        }
        out
    }
}

/// max(a, b) as one `maxsd`: a NaN b leaves a (f64::max's NaN handling is a chain of several
/// instructions, and the maxima run through every iteration of the particle pass).
#[inline(always)]
fn max_nan_blind(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Read-only inputs of a particle-wall contact.
#[derive(Clone, Copy)]
struct WallCtx<'a> {
    b: Bodies<'a>,
    laws: Laws<'a>,
    prev: &'a [WallContact],
    dt: f64,
}

/// Where the wall pass puts what it finds: the particles' forces and torques, and the contacts.
struct WallSink<'a> {
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    out: &'a mut Vec<WallContact>,
}

/// One wall's candidates (every particle if `None`) against its distance function, skipping the
/// particles a periodic boundary moved (they are checked against every wall afterwards).
struct WallRun<'a, 'b, const FRICTION: bool, const RECORD: bool> {
    ctx: &'a WallCtx<'a>,
    sink: &'a mut WallSink<'b>,
    to: On<'a>,
    candidates: Option<&'a [u32]>,
    wrapped: &'a [bool],
}

impl<const FRICTION: bool, const RECORD: bool> WithDistance for WallRun<'_, '_, FRICTION, RECORD> {
    type Out = ();
    #[inline]
    fn run(self, distance: impl Fn(&Vec3, f64) -> Option<Gap> + Sync) {
        let WallRun { ctx, sink, to, candidates, wrapped } = self;
        // the per-particle arrays cut to one length: one bounds check on i covers them all
        let ctx = &WallCtx { b: ctx.b.same_length(), ..*ctx };
        let n = ctx.b.pos.len();
        let (wrapped, force, torque) = (&wrapped[..n], &mut sink.force[..n], cut(sink.torque, n).0);
        let sink = &mut WallSink { force, torque, out: sink.out };
        // a plain loop for each kind of candidate set: a closure per candidate was not inlined
        match candidates {
            Some(list) => {
                for &i in list {
                    let i = i as usize;
                    if !wrapped[i] {
                        ctx.add::<FRICTION, RECORD>(sink, i, to, distance(&ctx.b.pos[i], ctx.b.radius[i]));
                    }
                }
            }
            None => {
                // one flag a particle (checked by the caller)
                for (i, &moved) in wrapped.iter().enumerate() {
                    if !moved {
                        ctx.add::<FRICTION, RECORD>(sink, i, to, distance(&ctx.b.pos[i], ctx.b.radius[i]));
                    }
                }
            }
        }
    }
}

/// The wall of a contact: its index, the wall, and whether it moves.
#[derive(Clone, Copy)]
struct On<'a> {
    wi: usize,
    wall: &'a Wall,
    moving: bool,
}

impl<'a> On<'a> {
    fn new(wi: usize, wall: &'a Wall) -> Self {
        On { wi, wall, moving: wall.is_moving() }
    }
}

impl WallCtx<'_> {
    /// The contact of particle i with wall `to`, if `found` (distance, normal into the wall):
    /// its force and torque added to the particle, and the contact recorded with `RECORD`.
    #[inline(always)]
    fn add<const FRICTION: bool, const RECORD: bool>(&self, sink: &mut WallSink, i: usize, to: On, found: Option<Gap>) {
        let Some(found) = found else { return };
        let w = if FRICTION { self.b.ang_vel[i] } else { Vec3::zeros() };
        let mut unrecorded;
        let wc = if RECORD {
            // filled in place: a record built aside and moved in is copied through the stack
            sink.out.push(WallContact::EMPTY);
            sink.out.last_mut().expect("pushed above")
        } else {
            unrecorded = WallContact::EMPTY;
            &mut unrecorded
        };
        self.contact::<FRICTION>(wc, i, to, found, w);
        sink.force[i] += wc.force;
        if FRICTION {
            sink.torque[i] += wc.torque;
        }
    }

    /// The contact of particle i (angular velocity w) with wall `to` across `gap` (distance d,
    /// normal n_w = m s into the wall). Without friction ω × (c − x) is normal to n and cannot
    /// change f_n, so w is not used.
    #[inline(always)]
    fn contact<const FRICTION: bool>(
        &self,
        wc: &mut WallContact,
        i: usize,
        On { wi, wall, moving }: On,
        gap: Gap,
        w: Vec3,
    ) {
        let (x, v) = (self.b.pos[i], self.b.vel[i]);
        let r = self.b.radius[i];
        let n = -gap.normal();
        let overlap = r - gap.distance;
        let (kn, gn) = self.laws.normal(self.b.species[i], wall.species, || 2.0 * self.b.mass[i]);
        let cp = x - n * (r - 0.5 * overlap);
        let v = if FRICTION { v + w.cross(&(cp - x)) } else { v };
        // a wall at rest has no material velocity to subtract
        let v_rel = if moving { v - wall.velocity_at(&cp) } else { v };
        // v_n = v_rel·n = −(v_rel·m) s and F = f_n n = m (−f_n s): as for a pair, the products
        // with m do not wait for s (the same numbers where s = 1)
        let vn = -v_rel.dot(&gap.along) * gap.scale;
        let fnm = normal::force(kn, gn, overlap, vn);
        wc.particle = i as u32;
        wc.wall = wi as u32;
        wc.force = gap.along * (-fnm * gap.scale);
        wc.contact_point = cp;
        wc.overlap = overlap;
        wc.normal = n;
        wc.normal_force = fnm;
        if FRICTION {
            let key = (i as u32, wi as u32);
            if let Ok(j) = self.prev.binary_search_by_key(&key, |c| (c.particle, c.wall)) {
                wc.history = self.prev[j].history;
            }
            let kin = friction::Kinematics {
                normal: n,
                v_rel,
                v_n: vn,
                w_rel: w - wall.angular_velocity,
                v_centres: Vec3::zeros(),
                distance: 0.0,
                r_eff: r,
            };
            let law = self.laws.get(self.b.species[i], wall.species);
            let (ft, tau_c) = friction::apply(law, &mut wc.history, &kin, fnm.abs(), self.dt);
            wc.force += ft;
            wc.contact_torque = tau_c;
            wc.torque = tau_c + (cp - x).cross(&wc.force);
        }
    }
}
