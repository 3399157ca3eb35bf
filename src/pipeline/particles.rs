//! The per-particle pass, one chunk of particles at a time: the kinematics of step 2
//! (v += F/m h_before after a deferred kick v += F/m h_pending, x += v dt, explicit Euler
//! drifting with the old v; ω and q likewise; periodic wrapping) and the body forces of step 4,
//! F = m g − b v (torques start at zero), with the speed statistics of the blow-up check and the
//! largest drift for the neighbour list's displacement bound.

use super::shared::cut;
use crate::boundary::MinImage;
use crate::math::wide::widest;
use crate::math::{Quat, Vec3};
use crate::parallel;
use crate::simulation::Simulation;

/// Work per parallel task.
const CHUNK: usize = 4096;

impl Simulation {
    /// The per-particle pass: kinematics of step 2 (if given) and/or the body and wall forces of
    /// step 4, one chunk of particles at a time.
    pub(super) fn particle_pass(&mut self, kin: Option<Kinematics>, forces: bool) {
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
        // a rank holding the whole scene (what a script added to it included) owns all of it
        let owned = self.domain.0.as_ref().filter(|d| !d.wants_redistribute()).map(|d| d.pass_runs());
        let ctx = ParticleCtx {
            owned,
            kin,
            forces,
            mi: &mi,
            gravity: self.gravity,
            drag: self.background_drag,
            inv_mass,
            inv_inertia,
            drift_velocity: c.neighbors.drift_velocity(),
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
            c.neighbors.refresh_wrapped_list();
        }
        if let Some(k) = ctx.kin {
            self.phase.pending_kick = false;
            self.phase.displacement_checked = true;
            self.phase.moved_far = c.neighbors.check_drift(out.drift2.sqrt(), k.dt, &self.particles, &mi);
            self.phase.speeds = Some(out.speeds);
        }
        self.phase.body_done = forces;
    }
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
pub(super) struct Kinematics {
    /// Deferred kick of the previous step: F/m times this.
    pending: f64,
    /// Kick before the drift: F/m times this.
    before: f64,
    /// Explicit Euler drifts with the old velocity.
    explicit: bool,
    rotation: bool,
    /// Orientations are integrated too ([`crate::simulation::Model::orientation`]).
    orientation: bool,
    dt: f64,
}

impl Kinematics {
    /// No motion (a force-only pass).
    const NONE: Kinematics =
        Kinematics { pending: 0.0, before: 0.0, explicit: false, rotation: false, orientation: false, dt: 0.0 };

    pub(super) fn new(sim: &Simulation, drift: bool) -> Self {
        let dt = sim.time_step;
        let (frac, explicit, after) = sim.integrator.split().unwrap_or((0.0, false, 0.0));
        let pending = if sim.phase.pending_kick { after * dt } else { 0.0 };
        Kinematics {
            pending,
            before: if drift { frac * dt } else { 0.0 },
            explicit,
            rotation: sim.contacts.model.rotation,
            orientation: sim.contacts.model.orientation,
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
    /// The velocity the drift speeds are measured against
    /// ([`crate::neighbor::NeighborList::drift_velocity`]), m/s.
    drift_velocity: Vec3,
    /// The runs [begin, end) of the particles to pass over (None: all): a rank's own
    /// ([`crate::domain::Domain::pass_runs`]); the others are ghosts, copies of other ranks'
    /// particles: their owners move them, and the forces on them are scratch.
    owned: Option<&'a [[u32; 2]]>,
}

/// What a run of the particle pass found.
#[derive(Clone, Copy, Debug, Default)]
struct PassOut {
    /// Largest squared drift velocity (the one x += v dt used) relative to the neighbour
    /// list's drift velocity v̄, |v − v̄|², m²/s².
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
    /// The particles start.. of `st` in the runs to pass over.
    fn run<const FRICTION: bool, const PERIODIC: bool>(&self, start: usize, st: ParticleState) -> PassOut {
        let Some(runs) = self.owned else {
            return self.run_all::<FRICTION, PERIODIC>(start, st);
        };
        // the runs of owned particles between the ghosts (which lie in runs: a slab of cells),
        // cut to this chunk, one at a time
        let end = start + st.pos.len();
        let (mut out, mut rest, mut at) = (PassOut::default(), st, start);
        for r in &runs[runs.partition_point(|r| r[1] as usize <= start)..] {
            let (b, e) = ((r[0] as usize).max(start), (r[1] as usize).min(end));
            if b >= end {
                break;
            }
            let (_, tail) = rest.split_at(b - at);
            let (run, tail) = tail.split_at(e - b);
            out = PassOut::merge(out, self.run_all::<FRICTION, PERIODIC>(b, run));
            (rest, at) = (tail, e);
        }
        out
    }

    /// [`ParticleCtx::run`] on every particle of `st`, compiled for the widest vector
    /// instructions of this processor (the same bits; 3-5 % off the pass).
    fn run_all<const FRICTION: bool, const PERIODIC: bool>(&self, start: usize, st: ParticleState) -> PassOut {
        // the loop is compiled for each combination, so nothing is re-tested per particle
        widest(
            #[inline(always)]
            || match (self.kin, self.forces) {
                (Some(k), true) => self.run_kin::<FRICTION, PERIODIC, true>(k, start, st),
                (Some(k), false) => self.run_kin::<FRICTION, PERIODIC, false>(k, start, st),
                (None, true) => self.run_t::<FRICTION, PERIODIC, false, true, false, false>(start, st),
                (None, false) => PassOut::default(),
            },
        )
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
        let Kinematics { pending, before, dt, orientation: orient, .. } = self.kin.unwrap_or(Kinematics::NONE);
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
                    drift2 = max_nan_blind(drift2, (v - self.drift_velocity).norm_squared());
                    v += f * (im * before);
                } else {
                    v += f * (im * before);
                    x += v * dt;
                    drift2 = max_nan_blind(drift2, (v - self.drift_velocity).norm_squared());
                }
                if ROTATION {
                    let (w, t) = (&mut ang_vel[o], &torque[o]);
                    let ii = inv_inertia[o];
                    if pending != 0.0 {
                        *w += t * (ii * pending);
                    }
                    let w0 = *w;
                    *w += t * (ii * before);
                    if orient {
                        orientation[o].update_angular_displacement(if EXPLICIT { w0 } else { *w } * dt);
                    }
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
        out.drift2 = drift2;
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
