//! The pair kernel of sliding friction (the springs a [`Vec3`] per contact: chutes, hoppers,
//! drums without rolling friction) in lanes: the contact law of many touching pairs at once.
//! A frictional contact is a long chain of dependent operations (two square roots, six
//! divisions, the Coulomb cap); one pair after another, the processor waits on the chain and on
//! a branch that guesses touching wrong about half the time. Here the candidates go in chunks of
//! [`CHUNK`]:
//!
//! 1. which touch: d = x_P − x_I (nearest image) and |d|² of each, the touching ones listed in
//!    order and the others apart (whose springs are reset), with no branch on it;
//! 2. their inputs gathered into columns ([`Columns`]; the law's six numbers only where the
//!    chunk's pairs have more than one law, [`Columns::hold_one_law`]);
//! 3. the law ([`Touching::frictional`] with [`friction::sliding`], written without branches)
//!    down the columns, a loop the compiler turns into vector instructions: 8 pairs an
//!    instruction with AVX-512, 4 with AVX2 (chosen at run time: the pair pass runs in
//!    [`crate::math::wide::widest`]), 2 otherwise.
//!    Each pair sees the same operations in the same order as alone: the same bits;
//! 4. the forces and torques added in pair order, as [`PairCtx::pairs`] adds them.
//!
//! In a scene beyond the caches, the particles the pairs reach first and the springs are
//! fetched a chunk ahead ([`Front`]).

use super::{PairCtx, PairOut, Touching, prefetch_lines};
use crate::contact::friction::{self, Sliding, Springs};
use crate::math::Vec3;
use crate::pipeline::shared::{Bodies, Laws};

/// Candidate pairs a chunk: its columns (~35 KB) stay in the first-level cache (64 was 5–10 %
/// slower on chute-64000, 256 20–35 %).
const CHUNK: usize = 128;

/// Pairs in the widest vector [`law`] runs in (AVX-512: 8 `f64`), which divides [`CHUNK`].
const LANES: usize = 8;
const _: () = assert!(CHUNK.is_multiple_of(LANES));

/// A vector quantity of a chunk's pairs, a column a component.
struct Col3 {
    x: [f64; CHUNK],
    y: [f64; CHUNK],
    z: [f64; CHUNK],
}

impl Col3 {
    const ZERO: Col3 = Col3 { x: [0.0; CHUNK], y: [0.0; CHUNK], z: [0.0; CHUNK] };

    #[inline(always)]
    fn get(&self, j: usize) -> Vec3 {
        Vec3::new(self.x[j], self.y[j], self.z[j])
    }

    #[inline(always)]
    fn set(&mut self, j: usize, v: Vec3) {
        (self.x[j], self.y[j], self.z[j]) = (v.x, v.y, v.z);
    }
}

/// The inputs of a chunk's touching pairs ([`Touching`], the sliding law, the spring).
struct Columns {
    d: Col3,
    d2: [f64; CHUNK],
    ra: [f64; CHUNK],
    rb: [f64; CHUNK],
    xa: Col3,
    va: Col3,
    vb: Col3,
    wa: Col3,
    wb: Col3,
    kn: [f64; CHUNK],
    gn: [f64; CHUNK],
    mu: [f64; CHUNK],
    mu_static: [f64; CHUNK],
    kt: [f64; CHUNK],
    gt: [f64; CHUNK],
    spring: Col3,
    /// The law (its index in the table) every slot's kn, gn, mu, mu_static, kt and gt hold.
    law: Option<usize>,
}

impl Columns {
    /// If the chunk's pairs have one law, `law` (its index in the table), not of constant
    /// restitution (k and γ then depend on the species alone), put it into every slot's kn, gn,
    /// mu, mu_static, kt and gt where they do not hold it yet, and say so: the gather then
    /// leaves them alone. Else (`None`: several laws) say not: the gather writes each pair's
    /// law over the slots.
    fn hold_one_law(&mut self, laws: &Laws, law: Option<usize>) -> bool {
        let Some(l) = law.filter(|&l| !laws.at(l).constant_restitution) else {
            self.law = None;
            return false;
        };
        if self.law != Some(l) {
            let (law, s) = (laws.at(l), laws.at(l).sliding_law());
            self.kn.fill(law.stiffness);
            self.gn.fill(law.dissipation);
            self.mu.fill(s.friction);
            self.mu_static.fill(s.friction_static);
            self.kt.fill(s.stiffness);
            self.gt.fill(s.dissipation);
            self.law = Some(l);
        }
        true
    }

    /// Pair `j`'s inputs: its geometry and normal law, its sliding law, its spring.
    #[inline(always)]
    fn get(&self, j: usize) -> (Touching, Sliding, Vec3) {
        let t = Touching {
            d: self.d.get(j),
            d2: self.d2[j],
            ra: self.ra[j],
            rb: self.rb[j],
            xa: self.xa.get(j),
            va: self.va.get(j),
            vb: self.vb.get(j),
            wa: self.wa.get(j),
            wb: self.wb.get(j),
            kn: self.kn[j],
            gn: self.gn[j],
        };
        let law = Sliding {
            friction: self.mu[j],
            friction_static: self.mu_static[j],
            stiffness: self.kt[j],
            dissipation: self.gt[j],
        };
        (t, law, self.spring.get(j))
    }

    fn new() -> Self {
        Columns {
            d: Col3::ZERO,
            d2: [0.0; CHUNK],
            ra: [0.0; CHUNK],
            rb: [0.0; CHUNK],
            xa: Col3::ZERO,
            va: Col3::ZERO,
            vb: Col3::ZERO,
            wa: Col3::ZERO,
            wb: Col3::ZERO,
            kn: [0.0; CHUNK],
            gn: [0.0; CHUNK],
            mu: [0.0; CHUNK],
            mu_static: [0.0; CHUNK],
            kt: [0.0; CHUNK],
            gt: [0.0; CHUNK],
            spring: Col3::ZERO,
            law: None,
        }
    }
}

/// The results of a chunk's touching pairs: the force on P, the torques on P and I, the spring.
struct Results {
    force: Col3,
    torque_p: Col3,
    torque_i: Col3,
    spring: Col3,
}

#[cfg(test)]
impl Columns {
    /// Set pair `j`'s inputs (as [`Columns::get`] returns them).
    #[inline(always)]
    fn set(&mut self, j: usize, t: &Touching, law: &Sliding, spring: Vec3) {
        self.d.set(j, t.d);
        (self.d2[j], self.ra[j], self.rb[j], self.kn[j], self.gn[j]) = (t.d2, t.ra, t.rb, t.kn, t.gn);
        self.xa.set(j, t.xa);
        self.va.set(j, t.va);
        self.vb.set(j, t.vb);
        self.wa.set(j, t.wa);
        self.wb.set(j, t.wb);
        (self.mu[j], self.mu_static[j], self.kt[j], self.gt[j]) =
            (law.friction, law.friction_static, law.stiffness, law.dissipation);
        self.spring.set(j, spring);
    }

    /// Pair `j` alone, in the first slot.
    fn one(&self, j: usize) -> Columns {
        let mut c = Columns::new();
        let (t, law, spring) = self.get(j);
        c.set(0, &t, &law, spring);
        c
    }
}

impl Results {
    fn new() -> Self {
        Results { force: Col3::ZERO, torque_p: Col3::ZERO, torque_i: Col3::ZERO, spring: Col3::ZERO }
    }
}

/// The contact law of the first `n` pairs of `c`.
#[inline(always)]
fn law(c: &Columns, r: &mut Results, n: usize, dt: f64) {
    for j in 0..n.min(CHUNK) {
        let (t, law, mut spring) = c.get(j);
        // no rolling or torsion: the contact torque τ_c is zero, as in `friction::apply`
        let contact = t.frictional();
        let ft = friction::sliding(&law, &mut spring, &contact.kin, contact.f_n.abs(), dt);
        let (f, [tp, ti]) = contact.forces(ft, Vec3::zeros());
        r.force.set(j, f);
        r.torque_p.set(j, tp);
        r.torque_i.set(j, ti);
        r.spring.set(j, spring);
    }
}

/// The front of a run of pairs in memory. The pairs come sorted by P, and a P's partners I lie
/// up to a layer of cells on in the cell order ([`crate::neighbor::cell_order`]): the
/// particles the run reaches for the first time are those past the largest I so far, a front
/// that moves through memory ahead of P and at its pace. Every other particle a pair reads was
/// read a moment before (as the I of an earlier pair), and the springs are read in order, once.
/// A scene whose particles are far beyond a core's cache waits on the front and on the springs;
/// fetched a chunk ahead, they come while the chunk before computes (from
/// [`crate::simulation::Parallelism::fetch_front_from`] particles on: in a scene that fits in
/// the caches the fetches only cost). The scalar kernels do without: settle-64000's pair pass
/// (frictionless, dilute: most particles of the front touch nothing) was a third slower with
/// it, that of chute-64000 with rolling friction 0–3 %.
struct Front {
    /// The particles before this one are fetched, or were read (and are in the cache).
    to: usize,
}

impl Front {
    /// Ask for the cache lines the pairs `next` read first: the particle arrays' entries of
    /// the particles past the front, up to their largest I (the forces and torques held from
    /// particle `first` on), and the pairs' `springs`.
    #[inline(always)]
    fn fetch(
        &mut self,
        next: &[[u32; 2]],
        springs: &[Vec3],
        b: &Bodies,
        force: &[Vec3],
        torque: &[Vec3],
        first: usize,
    ) {
        prefetch_lines(springs);
        let Some(hi) = next.iter().map(|p| p[1] as usize + 1).max() else { return };
        if hi <= self.to {
            return;
        }
        let lo = self.to.max(next[0][0] as usize);
        self.to = hi;
        for s in [b.pos, b.vel, b.ang_vel] {
            prefetch_lines(s.get(lo..hi).unwrap_or_default());
        }
        prefetch_lines(b.radius.get(lo..hi).unwrap_or_default());
        prefetch_lines(b.species.get(lo..hi).unwrap_or_default());
        let (lo, hi) = (lo.saturating_sub(first), hi.saturating_sub(first));
        for s in [force, torque] {
            prefetch_lines(s.get(lo..hi.min(s.len())).unwrap_or_default());
        }
    }
}

impl PairCtx<'_> {
    /// [`PairCtx::pairs`] with sliding friction (springs `out.hist` a [`Vec3`] a pair), chunk by
    /// chunk in lanes: the same results, the same bits.
    #[inline(always)]
    pub(super) fn sliding_pairs<const PERIODIC: bool, const RECORD: bool, const CROSS: bool>(
        &self,
        pairs: &[[u32; 2]],
        image: &[bool],
        out: PairOut<Vec3>,
        force: &mut [Vec3],
        torque: &mut [Vec3],
        first: usize,
    ) {
        let ctx = PairCtx { b: self.b.same_length(), ..*self };
        let b = ctx.b;
        let m = pairs.len();
        let periodic = PERIODIC && !image.is_empty();
        let image = if periodic { &image[..m] } else { image };
        let (touch, pair_force) = (&mut out.touch[..m], &mut out.force[..m]);
        let (hist, torque_out) = (&mut out.hist[..m], &mut out.torque[..m]);
        let mut c = Columns::new();
        let mut r = Results::new();
        // the chunk's touching pairs, in order, and the others
        let (mut list, mut apart) = ([0u32; CHUNK], [0u32; CHUNK]);
        let mut front = Front { to: 0 };
        for start in (0..m).step_by(CHUNK) {
            if ctx.fetch_front {
                let next = (start + CHUNK).min(m)..(start + 2 * CHUNK).min(m);
                front.fetch(&pairs[next.clone()], &hist[next], &b, force, torque, first);
                // the pairs, touching flags and image flags a chunk further on: the hardware's
                // own fetching of these streams lags (1-3 % off the pair pass at chute-64000)
                let after = (start + 2 * CHUNK).min(m)..(start + 3 * CHUNK).min(m);
                prefetch_lines(&pairs[after.clone()]);
                prefetch_lines(&touch[after.clone()]);
                prefetch_lines(image.get(after).unwrap_or_default());
            }
            // 1. which touch: every candidate writes its slot, only a touching one keeps it
            let (mut n, mut n_apart) = (0, 0);
            for k in start..(start + CHUNK).min(m) {
                let (pa, pb) = (pairs[k][0] as usize, pairs[k][1] as usize);
                // the minimum image only where it may change d (as in `PairCtx::pairs`)
                let image = periodic && (image[k] || ctx.wrapped[pa] || ctx.wrapped[pb]);
                let (d, d2, touching) = ctx.separation(pa, pb, image);
                // the touching flags are state: a rebuild carries springs by them
                touch[k] = touching;
                list[n] = k as u32;
                c.d.set(n, d);
                c.d2[n] = d2;
                n += usize::from(touching);
                apart[n_apart] = k as u32;
                n_apart += usize::from(!touching);
            }
            // an open contact loses its spring; most candidates never had one: no store
            for &k in &apart[..n_apart] {
                if !hist[k as usize].is_unset() {
                    hist[k as usize] = Vec3::zeros();
                }
            }
            // 2. the inputs of the touching pairs, gathered, and whether they share one law
            let law_of = |k: u32| {
                let [pa, pb] = pairs[k as usize];
                ctx.laws.index(b.species[pa as usize], b.species[pb as usize] as usize)
            };
            let first_law = list[..n].first().map_or(0, |&k| law_of(k));
            let mut one_law = true;
            for (j, &k) in list[..n].iter().enumerate() {
                one_law &= law_of(k) == first_law;
                let k = k as usize;
                let (pa, pb) = (pairs[k][0] as usize, pairs[k][1] as usize);
                (c.ra[j], c.rb[j]) = (b.radius[pa], b.radius[pb]);
                c.xa.set(j, b.pos[pa]);
                c.va.set(j, b.vel[pa]);
                c.vb.set(j, b.vel[pb]);
                c.wa.set(j, b.ang_vel[pa]);
                c.wb.set(j, b.ang_vel[pb]);
                c.spring.set(j, hist[k]);
            }
            // their laws: held in the columns once where they share one (a chunk's pairs mostly
            // share one species pair), else gathered too
            if n > 0 && !c.hold_one_law(&ctx.laws, one_law.then_some(first_law)) {
                for (j, &k) in list[..n].iter().enumerate() {
                    let [pa, pb] = pairs[k as usize].map(|i| i as usize);
                    (c.kn[j], c.gn[j]) = ctx.normal_law(pa, pb);
                    let s = ctx.laws.get(b.species[pa], b.species[pb] as usize).sliding_law();
                    (c.mu[j], c.mu_static[j], c.kt[j], c.gt[j]) =
                        (s.friction, s.friction_static, s.stiffness, s.dissipation);
                }
            }
            // 3. the law, in lanes, over whole vectors: the lanes past the chunk's pairs compute
            // on what earlier chunks left in them (nothing reads their results), and no pair
            // waits in a loop of one pair at a time for the remainder (4-8 % off the pair pass)
            law(&c, &mut r, n.next_multiple_of(LANES), ctx.dt);
            // 4. the sums, in pair order, through memory: the same additions in the same order
            // as `Sums` carrying P's in registers, without its branch on a new P (4-5 % off the
            // pair pass; the scalar kernel's sums through memory gained nothing on settle-64000)
            for (j, &k) in list[..n].iter().enumerate() {
                let k = k as usize;
                let f = r.force.get(j);
                let tq = [r.torque_p.get(j), r.torque_i.get(j)];
                hist[k] = r.spring.get(j);
                let (pa, pb) = (pairs[k][0] as usize - first, pairs[k][1] as usize - first);
                // I beyond this run's particles: a cross pair, added by I's block
                if RECORD || (CROSS && pb >= force.len()) {
                    pair_force[k] = f;
                    torque_out[k] = tq;
                }
                force[pa] += f;
                torque[pa] += tq[0];
                if pb < force.len() {
                    force[pb] -= f;
                    torque[pb] += tq[1];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Columns of random touching pairs: overlaps from 0 to 2 % of a diameter, springs of
    /// ~1 N against a cap μ f_n of 0 to 20 N (the first pairs slip, the last stick), and every
    /// 5th pair without normal dissipation, 7th without a tangential spring, 11th without
    /// friction.
    fn random_columns(seed: u64) -> Columns {
        let mut rng = crate::math::rng::MercuryRng::with_seed(seed);
        let mut u = |a: f64, b: f64| rng.uniform(a, b);
        let mut v3 = |s: f64| Vec3::new(u(-s, s), u(-s, s), u(-s, s));
        let mut c = Columns::new();
        for j in 0..CHUNK {
            let (ra, rb) = (0.005 * (1.0 + 0.1 * (j % 3) as f64), 0.005);
            let d = v3(1.0).normalize() * ((ra + rb) * (1.0 - 0.02 * (j as f64 + 0.5) / CHUNK as f64));
            let t = Touching {
                d,
                d2: d.norm_squared(),
                ra,
                rb,
                xa: v3(0.1),
                va: v3(0.5),
                vb: v3(0.5),
                wa: v3(50.0),
                wb: v3(50.0),
                kn: 2e5,
                gn: if j % 5 == 0 { 0.0 } else { 0.3 },
            };
            let law = Sliding {
                friction: if j % 11 == 0 { 0.0 } else { 0.5 },
                friction_static: 0.5,
                stiffness: if j % 7 == 0 { 0.0 } else { 5e4 },
                dissipation: 0.1,
            };
            c.set(j, &t, &law, v3(2e-5));
        }
        c
    }

    #[test]
    fn one_law_is_held_only_where_every_pair_has_it() {
        use crate::species::{ContactParams, SpeciesKind};
        // two species: 0-0 and 1-1 of their own, the mixed pairs of constant restitution
        let law = |k: f64, constant_restitution: bool| ContactParams {
            stiffness: k,
            dissipation: 0.1 * k,
            sliding_friction: 0.5,
            sliding_stiffness: 0.4 * k,
            constant_restitution,
            ..ContactParams::new(SpeciesKind::LinearViscoelasticSlidingFriction)
        };
        let table = [law(1.0, false), law(2.0, true), law(2.0, true), law(3.0, false)];
        let laws = Laws::new(&table, 2);
        let mut c = Columns::new();
        assert!(c.hold_one_law(&laws, Some(laws.index(1, 1))));
        assert!(c.kn == [3.0; CHUNK] && c.kt == [table[3].sliding_stiffness; CHUNK] && c.mu == [0.5; CHUNK]);
        // several laws, or one of constant restitution (k and γ then depend on the masses)
        assert!(!c.hold_one_law(&laws, None) && c.law.is_none());
        assert!(!c.hold_one_law(&laws, Some(laws.index(0, 1))) && c.law.is_none());
        assert!(c.hold_one_law(&laws, Some(laws.index(0, 0))) && c.kn == [1.0; CHUNK] && c.gn == [0.1; CHUNK]);
        // the same law again: the columns stay as they are
        c.kn[0] = -1.0;
        assert!(c.hold_one_law(&laws, Some(0)) && c.kn[0] == -1.0);
    }

    #[test]
    fn the_law_in_lanes_gives_the_bits_of_one_pair_at_a_time() {
        let dt = 1e-5;
        for (seed, n) in [(1, CHUNK), (2, 37), (3, 1)] {
            let c = random_columns(seed);
            let mut lanes = Results::new();
            crate::math::wide::widest(
                #[inline(always)]
                || law(&c, &mut lanes, n, dt),
            );
            for j in 0..n {
                // one pair at a time: black_box keeps the compiler from doing several at once
                let mut one = Results::new();
                law(std::hint::black_box(&c.one(j)), &mut one, std::hint::black_box(1), dt);
                let a = [lanes.force.get(j), lanes.torque_p.get(j), lanes.torque_i.get(j), lanes.spring.get(j)];
                let b = [one.force.get(0), one.torque_p.get(0), one.torque_i.get(0), one.spring.get(0)];
                assert_eq!(a.map(|v| v.map(f64::to_bits)), b.map(|v| v.map(f64::to_bits)), "pair {j} of {n}");
            }
        }
    }
}
