//! The pair pass: the contact force of every candidate pair P < I at distance d = x_P − x_I
//! (minimum image if periodic), touching where |d| < r_P + r_I with overlap δ = r_P + r_I − |d|:
//! F = f_n d/|d| with f_n = k δ − γ v_n and v_n = (v_P − v_I)·d/|d| ([`normal::force`]), plus
//! the tangential spring of friction ([`friction::apply`]) and the torques of both sides. F is
//! added to P and −F to I, in pair order, force block by force block ([`crate::neighbor`]).

use super::shared::{Bodies, Laws, cut, head_split};
use crate::boundary::MinImage;
use crate::contact::friction::Springs;
use crate::contact::{friction, normal};
use crate::math::Vec3;
use crate::math::wide::widest;
use crate::parallel;
use crate::simulation::Simulation;

mod lanes;

impl Simulation {
    /// Contact forces of all candidate pairs, force block by force block (see
    /// [`crate::neighbor`]): each block computes its own pairs and adds them to its particles,
    /// keeping the force on I of a cross pair in the pair buffer; then each block adds the cross
    /// pairs that reach it. Blocks run in parallel when the scene is large; the sums are the same.
    /// `springs` are the pairs' spring histories (with friction; empty without).
    pub(super) fn pair_pass<H: Springs, const FRICTION: bool, const PERIODIC: bool, const RECORD: bool>(
        &mut self,
        mi: &MinImage,
        springs: &mut [H],
    ) {
        let (n, cached) = (self.particles.len(), self.cached_len());
        let parallel = rayon::current_num_threads() > 1
            && (self.contacts.neighbors.pairs.len() >= self.parallel.min_pairs || n >= self.parallel.min_particles);
        self.contacts.neighbors.ensure_blocks(n);
        let (b, force, torque) = Bodies::split(&mut self.particles);
        let c = &mut self.contacts;
        let nb = &c.neighbors;
        let wrapped = &nb.wrapped[..];
        let ctx = PairCtx {
            b,
            laws: Laws::new(&c.pair_table, c.table_species),
            mi,
            wrapped,
            dt: self.time_step,
            fetch_front: cached >= self.parallel.fetch_front_from,
        };
        let whole = Block {
            first: 0,
            force: &mut *force,
            torque: &mut *torque,
            pairs: &nb.pairs,
            image: &nb.image,
            out: PairOut {
                force: &mut c.pair_force,
                touch: &mut c.pair_touch,
                hist: springs,
                torque: &mut c.pair_torque,
            },
        };
        let blocks = nb.block_pairs.len() - 1;
        // without cross pairs and records, no pair's result is stored
        let store = RECORD || !nb.cross.is_empty();
        // a scene too large for the caches waits on its partners' positions: fetch them ahead
        let ahead = cached >= self.parallel.prefetch_from;
        // compiled for the widest vector instructions of this processor (the same bits)
        let own = |b: Block<H>| {
            widest(
                #[inline(always)]
                || match (store, ahead) {
                    (true, false) => ctx.pairs::<H, FRICTION, PERIODIC, RECORD, true, false>(
                        b.pairs, b.image, b.out, b.force, b.torque, b.first,
                    ),
                    (true, true) => ctx.pairs::<H, FRICTION, PERIODIC, RECORD, true, true>(
                        b.pairs, b.image, b.out, b.force, b.torque, b.first,
                    ),
                    (false, false) => ctx.pairs::<H, FRICTION, PERIODIC, false, false, false>(
                        b.pairs, b.image, b.out, b.force, b.torque, b.first,
                    ),
                    (false, true) => ctx.pairs::<H, FRICTION, PERIODIC, false, false, true>(
                        b.pairs, b.image, b.out, b.force, b.torque, b.first,
                    ),
                },
            )
        };
        whole.for_each(0..blocks, &nb.block_start, &nb.block_pairs, parallel, &own);
        if nb.cross.is_empty() {
            return;
        }
        let (pf, pt, tq) = (&c.pair_force, &c.pair_touch, &c.pair_torque);
        // the cross pairs that reach blocks `range`, whose particles `force` and `torque` hold
        let cross = |range: std::ops::Range<usize>, force: &mut [Vec3], torque: &mut [Vec3]| {
            let first = nb.block_start[range.start] as usize;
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
                let at = (nb.block_start[edge(mid)] - nb.block_start[edge(r.start)]) as usize;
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
struct Block<'a, H> {
    first: usize,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    pairs: &'a [[u32; 2]],
    /// Per pair, whether its separation may need a periodic image
    /// ([`crate::neighbor::NeighborList::image`]).
    image: &'a [bool],
    out: PairOut<'a, H>,
}

impl<'a, H: Send> Block<'a, H> {
    /// Run `f` on blocks `range` (particles from `first`, pairs from `starts`), cut in halves
    /// of about equal numbers of pairs that run side by side (with `parallel`) or one after the
    /// other.
    fn for_each(
        self,
        range: std::ops::Range<usize>,
        first: &[u32],
        starts: &[u32],
        parallel: bool,
        f: &(impl Fn(Block<H>) + Sync),
    ) {
        let split = |b: Block<'a, H>, r: std::ops::Range<usize>| {
            let mid = parallel::halve(starts, r.clone());
            let particles = (first[mid] as usize - b.first).min(b.force.len());
            let (left, right) = b.split(particles, (starts[mid] - starts[r.start]) as usize);
            (mid, left, right)
        };
        parallel::split_reduce(self, range, parallel, &split, &|b, _| f(b), &|(), ()| ());
    }

    /// Split after `particles` particles and `pairs` pairs.
    fn split(self, particles: usize, pairs: usize) -> (Block<'a, H>, Block<'a, H>) {
        let (fa, fb) = self.force.split_at_mut(particles);
        let (ta, tb) = cut(self.torque, particles);
        let (pa, pb) = self.pairs.split_at(pairs);
        let (ia, ib) = head_split(self.image, pairs);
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
                image: ia,
                out: PairOut { force: oa, touch: ua, hist: ha, torque: qa },
            },
            Block {
                first: self.first + particles,
                force: fb,
                torque: tb,
                pairs: pb,
                image: ib,
                out: PairOut { force: ob, touch: ub, hist: hb, torque: qb },
            },
        )
    }
}

/// The pairs' forces and torques added to their particles in pair order: F to P, −F to I, and
/// the torques to both (with friction; without, torques are not touched). The pairs come
/// sorted by P, so P's sums are carried in registers from its first pair to its last (the same
/// additions in the same order as through memory, without a store and a reload per pair).
struct Sums {
    /// The particle whose sums are carried, or none yet.
    cur: usize,
    force: Vec3,
    torque: Vec3,
}

impl Sums {
    fn new() -> Self {
        Sums { cur: usize::MAX, force: Vec3::zeros(), torque: Vec3::zeros() }
    }

    /// Add a pair's force `f` on `a` (−f on `b`, where `b` is among `force`'s particles; I >
    /// P, so never the carried one) and its torques `tq` on both.
    #[inline(always)]
    fn add<const FRICTION: bool>(
        &mut self,
        force: &mut [Vec3],
        torque: &mut [Vec3],
        a: usize,
        b: usize,
        f: Vec3,
        tq: [Vec3; 2],
    ) {
        if a != self.cur {
            self.finish::<FRICTION>(force, torque);
            self.cur = a;
            self.force = force[a];
            if FRICTION {
                self.torque = torque[a];
            }
        }
        self.force += f;
        if FRICTION {
            self.torque += tq[0];
        }
        if b < force.len() {
            force[b] -= f;
            if FRICTION {
                torque[b] += tq[1];
            }
        }
    }

    /// Store the carried sums.
    #[inline(always)]
    fn finish<const FRICTION: bool>(&self, force: &mut [Vec3], torque: &mut [Vec3]) {
        if self.cur != usize::MAX {
            force[self.cur] = self.force;
            if FRICTION {
                torque[self.cur] = self.torque;
            }
        }
    }
}

/// The per-pair results of a force evaluation (hist and torque are empty without friction).
struct PairOut<'a, H> {
    force: &'a mut [Vec3],
    touch: &'a mut [bool],
    hist: &'a mut [H],
    torque: &'a mut [[Vec3; 2]],
}

/// How many pairs ahead the pair kernel prefetches the position and radius of I from
/// [`crate::simulation::Parallelism::prefetch_from`] particles on (16 to 64 gave the same at
/// 10⁶ particles; 8 was too close).
const PREFETCH_AHEAD: usize = 32;

/// Ask for the cache line holding `x` without waiting for it.
#[inline(always)]
fn prefetch<T>(x: &T) {
    prefetch_at((x as *const T).cast());
}

/// Ask for every cache line of `s` (lines of 64 bytes) without waiting for them.
#[inline(always)]
fn prefetch_lines<T>(s: &[T]) {
    let p = s.as_ptr().cast::<u8>();
    // from the start of the first byte's line, a line at a time
    let mut at = p.wrapping_sub(p as usize % 64);
    let end = p.wrapping_add(std::mem::size_of_val(s));
    while at < end {
        prefetch_at(at);
        at = at.wrapping_add(64);
    }
}

/// Ask for the cache line holding the byte at `p`.
#[inline(always)]
fn prefetch_at(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that reads nothing into the program and cannot fault, at
    // any address; SSE, which it needs, is part of every x86-64 CPU.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Read-only inputs of the pair kernel.
#[derive(Clone, Copy)]
struct PairCtx<'a> {
    b: Bodies<'a>,
    laws: Laws<'a>,
    mi: &'a MinImage,
    /// Per particle, moved by a periodic boundary since the build: its pairs may need an image.
    wrapped: &'a [bool],
    dt: f64,
    /// With sliding friction alone, fetch the particles the pairs reach first, and the springs,
    /// a chunk ahead ([`crate::simulation::Parallelism::fetch_front_from`]).
    fetch_front: bool,
}

impl PairCtx<'_> {
    /// Contact forces of a run of pairs, added in pair order to the particles that `force` and
    /// `torque` hold from particle `first` on: F on P, −F on I where I is among them. A pair's
    /// force and touching flag (and torques, with friction) go into `out` with `RECORD`, or
    /// where I is not among them (a cross pair, possible with `CROSS`); with friction the
    /// touching flags always, and the springs in place; the sums as [`Sums`] adds them. Sliding
    /// friction alone goes to [`PairCtx::sliding_pairs`], the same in lanes (which fetches
    /// ahead in its own way, with [`PairCtx::fetch_front`]). With `AHEAD` the
    /// position and radius of the I of the pair [`PREFETCH_AHEAD`] places on are fetched into
    /// the cache meanwhile: every candidate reads both, most do not touch and read nothing else.
    #[inline(always)]
    fn pairs<
        H: Springs,
        const FRICTION: bool,
        const PERIODIC: bool,
        const RECORD: bool,
        const CROSS: bool,
        const AHEAD: bool,
    >(
        &self,
        pairs: &[[u32; 2]],
        image: &[bool],
        out: PairOut<H>,
        force: &mut [Vec3],
        torque: &mut [Vec3],
        first: usize,
    ) {
        // sliding friction alone: in lanes
        let out = if FRICTION {
            match H::sliding_only(out.hist) {
                Ok(hist) => {
                    let out = PairOut { force: out.force, touch: out.touch, hist, torque: out.torque };
                    return self.sliding_pairs::<PERIODIC, RECORD, CROSS>(pairs, image, out, force, torque, first);
                }
                Err(hist) => PairOut { hist, ..out },
            }
        } else {
            out
        };
        // the per-particle arrays cut to one length and the per-pair outputs to the number of
        // pairs: one bounds check on an index then covers all the arrays it reads
        let ctx = PairCtx { b: self.b.same_length(), ..*self };
        let m = pairs.len();
        // no images to take where a forced full model meets a scene without periodic boundaries
        let periodic = PERIODIC && !image.is_empty();
        let image = if periodic { &image[..m] } else { image };
        let (touch, pair_force) = (&mut out.touch[..m], &mut out.force[..m]);
        let (hist_out, torque_out) =
            if FRICTION { (&mut out.hist[..m], &mut out.torque[..m]) } else { (out.hist, out.torque) };
        let mut sums = Sums::new();
        for (k, pr) in pairs.iter().enumerate() {
            if AHEAD && let Some(next) = pairs.get(k + PREFETCH_AHEAD) {
                prefetch(&ctx.b.pos[next[1] as usize]);
                prefetch(&ctx.b.radius[next[1] as usize]);
            }
            let (a, b) = (pr[0] as usize, pr[1] as usize);
            // b > a ≥ first; I beyond this run's particles: a cross pair, added by I's block
            let (a_at, b_at) = (a - first, b - first);
            let keep = RECORD || (CROSS && b_at >= force.len());
            // the springs are updated in place; without friction there are none
            let mut none = H::default();
            let hist = if FRICTION { &mut hist_out[k] } else { &mut none };
            // the minimum image only where it may change d: a pair across a periodic boundary
            // at the build, or one of a particle that a boundary moved since
            let image = periodic && (image[k] || ctx.wrapped[a] || ctx.wrapped[b]);
            let Some((f, tq)) = ctx.pair::<H, FRICTION>(a, b, image, hist) else {
                // with friction the touching flags are state: a rebuild carries springs by them
                if keep || FRICTION {
                    touch[k] = false;
                }
                // an open contact loses its springs; most candidates never had any: no store
                if FRICTION && !hist.is_unset() {
                    *hist = H::default();
                }
                continue;
            };
            if keep || FRICTION {
                touch[k] = true;
            }
            if keep {
                pair_force[k] = f;
                if FRICTION {
                    torque_out[k] = tq;
                }
            }
            sums.add::<FRICTION>(force, torque, a_at, b_at, f, tq);
        }
        sums.finish::<FRICTION>(force, torque);
    }

    /// d = x_P − x_I (the nearest image if `image`), |d|², and whether P = a and I = b touch:
    /// |d| < r_P + r_I and d ≠ 0.
    #[inline(always)]
    fn separation(&self, a: usize, b: usize, image: bool) -> (Vec3, f64, bool) {
        let mut d = self.b.pos[a] - self.b.pos[b];
        if image {
            self.mi.apply(&mut d);
        }
        let rs = self.b.radius[a] + self.b.radius[b];
        let d2 = d.norm_squared();
        (d, d2, !(d2 >= rs * rs || d2 == 0.0))
    }

    /// What the force of the touching pair P = a, I = b at separation d (|d|² = `d2`) depends on.
    #[inline(always)]
    fn touching(&self, a: usize, b: usize, d: Vec3, d2: f64) -> Touching {
        let (kn, gn) = self.normal_law(a, b);
        Touching {
            d,
            d2,
            ra: self.b.radius[a],
            rb: self.b.radius[b],
            xa: self.b.pos[a],
            va: self.b.vel[a],
            vb: self.b.vel[b],
            wa: self.b.ang_vel[a],
            wb: self.b.ang_vel[b],
            kn,
            gn,
        }
    }

    /// Normal stiffness and dissipation (k, γ) between particles a and b.
    #[inline(always)]
    fn normal_law(&self, a: usize, b: usize) -> (f64, f64) {
        self.laws.normal(self.b.species[a], self.b.species[b] as usize, || {
            let (ma, mb) = (self.b.mass[a], self.b.mass[b]);
            2.0 * ma * mb / (ma + mb)
        })
    }

    /// Contact force on P (= a) and torques on P and I of one pair, or `None` if not touching.
    #[inline(always)]
    /// d = x_P − x_I, reduced to the nearest image if `image`.
    fn pair<H: Springs, const FRICTION: bool>(
        &self,
        a: usize,
        b: usize,
        image: bool,
        hist: &mut H,
    ) -> Option<(Vec3, [Vec3; 2])> {
        let (d, d2, touching) = self.separation(a, b, image);
        if !touching {
            return None;
        }
        if !FRICTION {
            let (kn, gn) = self.normal_law(a, b);
            let rs = self.b.radius[a] + self.b.radius[b];
            // 1/|d| = |d| · 1/|d|²: the square root and the division run side by side
            let (dist, inv_d2) = (d2.sqrt(), 1.0 / d2);
            let inv_dist = dist * inv_d2;
            let overlap = rs - dist;
            // v_n = (v_a − v_b)·d/|d| and F = f_n n = d (f_n/|d|): the dot product with d waits
            // for no square root, and after it only multiplications do
            let vn = (self.b.vel[a] - self.b.vel[b]).dot(&d) * inv_dist;
            return Some((d * (normal::force(kn, gn, overlap, vn) * inv_dist), [Vec3::zeros(); 2]));
        }
        let law = self.laws.get(self.b.species[a], self.b.species[b] as usize);
        let c = self.touching(a, b, d, d2).frictional();
        let (ft, tau_c) = friction::apply(law, hist, &c.kin, c.f_n.abs(), self.dt);
        Some(c.forces(ft, tau_c))
    }
}

/// What the force of a touching pair P, I depends on, gathered: d = x_P − x_I (nearest image)
/// and |d|², the radii, P's position, both velocities and angular velocities, and the normal
/// law's k and γ.
#[derive(Clone, Copy)]
struct Touching {
    d: Vec3,
    d2: f64,
    ra: f64,
    rb: f64,
    xa: Vec3,
    va: Vec3,
    vb: Vec3,
    wa: Vec3,
    wb: Vec3,
    kn: f64,
    gn: f64,
}

impl Touching {
    /// The kinematics of the contact, with friction: at the contact point c = x_P − n (r_P −
    /// δ/2), the relative velocity v_rel = v_P + ω_P × (c − x_P) − v_I − ω_I × (c − x_I) gives
    /// v_n = v_rel·n and f_n = k δ − γ v_n.
    #[inline(always)]
    fn frictional(&self) -> Contact {
        let Touching { d, d2, ra, rb, xa, va, vb, wa, wb, kn, gn } = *self;
        let rs = ra + rb;
        // 1/|d| = |d| · 1/|d|²: the square root and the division run side by side
        let (dist, inv_d2) = (d2.sqrt(), 1.0 / d2);
        let inv_dist = dist * inv_d2;
        let overlap = rs - dist;
        let n = d * inv_dist;
        let xb = xa - d; // image of b next to a
        let cp = xa - n * (ra - 0.5 * overlap);
        let v_rel = va + wa.cross(&(cp - xa)) - vb - wb.cross(&(cp - xb));
        // as without friction, so that the normal force is the same where friction adds nothing
        let vn = v_rel.dot(&d) * inv_dist;
        let kin = friction::Kinematics {
            normal: n,
            v_rel,
            v_n: vn,
            w_rel: wa - wb,
            v_centres: va - vb,
            distance: dist,
            r_eff: ra * rb / rs,
        };
        Contact { kin, f_n: normal::force(kn, gn, overlap, vn), d, inv_dist, xa, xb, cp }
    }
}

/// A touching pair's contact ([`Touching::frictional`]), waiting for its tangential force.
struct Contact {
    kin: friction::Kinematics,
    /// Normal force f_n (N, positive = repulsive).
    f_n: f64,
    d: Vec3,
    inv_dist: f64,
    xa: Vec3,
    xb: Vec3,
    cp: Vec3,
}

impl Contact {
    /// With the tangential force F_t and the contact torque τ_c on P: the force F = f_n n + F_t
    /// on P (−F on I) and the torques τ_c + (c − x_P) × F on P and −τ_c + (x_I − c) × F on I.
    #[inline(always)]
    fn forces(&self, ft: Vec3, tau_c: Vec3) -> (Vec3, [Vec3; 2]) {
        let Contact { d, inv_dist, xa, xb, cp, .. } = self;
        let f = d * (self.f_n * inv_dist) + ft;
        (f, [tau_c + (cp - xa).cross(&f), -tau_c + (xb - cp).cross(&f)])
    }
}
