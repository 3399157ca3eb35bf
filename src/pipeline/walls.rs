//! The wall pass: the contact of each particle with each wall it may touch, across the wall's
//! gap (distance d < r, normal n out of the wall, overlap δ = r − d, contact point
//! x − n (r − δ/2)): f_n = k δ − γ v_n with v_n = (v − v_wall(c))·n and M = 2m
//! ([`normal::force`]), plus friction ([`friction::apply`]) with the spring found in the last
//! step's contacts. The contacts are recorded sorted by (particle, wall), and the walls' force
//! and torque sums are the reactions, summed in that order.

use super::shared::{Bodies, Laws, cut};
use crate::contact::{friction, normal};
use crate::math::Vec3;
use crate::simulation::{Simulation, WallContact};
use crate::walls::{Gap, Wall, WithDistance};

impl Simulation {
    /// Forces of the walls, added to the body forces wall by wall: each wall's candidate
    /// particles (or every particle for a moving wall), then the particles a periodic boundary
    /// moved since the build, against every wall. With `RECORD` the contacts are recorded,
    /// sorted by (particle, wall), which is where friction finds their springs the next step —
    /// or, without friction and wrapped particles, by (wall, particle), the order they were
    /// found in.
    pub(super) fn wall_pass<const FRICTION: bool, const RECORD: bool>(&mut self) {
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

    /// Forces and torques the particles exert on the walls (about each wall's position), summed
    /// over the contacts in list order, which for each wall is particle order. A wall's running
    /// sum stays in registers while its contacts follow one another.
    pub(crate) fn sum_wall_forces(&mut self) {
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
