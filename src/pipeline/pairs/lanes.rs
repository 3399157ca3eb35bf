//! The pair kernel of sliding friction (the springs a [`Vec3`] per contact: chutes, hoppers,
//! drums without rolling friction) in lanes: the contact law of many touching pairs at once.
//! A frictional contact is a long chain of dependent operations (a square root, three
//! divisions, the Coulomb cap); one pair after another, the processor waits on the chain and on
//! a branch that guesses touching wrong half the time. Here the candidates go in chunks of
//! [`CHUNK`]:
//!
//! 1. which touch: d = x_P − x_I (nearest image) and |d|² of each, the touching ones listed in
//!    order and the others apart (whose springs are reset), with no branch on it;
//! 2. their inputs gathered into columns ([`Columns`]);
//! 3. the law ([`Touching::frictional`] with [`friction::sliding`], written without branches)
//!    down the columns, a loop the compiler turns into vector instructions: 8 pairs an
//!    instruction with AVX-512, 4 with AVX2 (chosen at run time, [`law_fn`]), 2 otherwise.
//!    Each pair sees the same operations in the same order as alone: the same bits;
//! 4. the forces and torques added in pair order ([`Sums`]), as [`PairCtx::pairs`] does.

use super::{PREFETCH_AHEAD, PairCtx, PairOut, Sums, Touching, prefetch};
use crate::contact::friction::{self, Sliding, Springs};
use crate::math::Vec3;

/// Candidate pairs a chunk: its columns (~17 KB) stay in the first-level cache.
const CHUNK: usize = 64;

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
}

/// The results of a chunk's touching pairs: the force on P, the torques on P and I, the spring.
struct Results {
    force: Col3,
    torque_p: Col3,
    torque_i: Col3,
    spring: Col3,
}

/// The contact law of the first `n` pairs of `c`.
#[inline(always)]
fn law(c: &Columns, r: &mut Results, n: usize, dt: f64) {
    for j in 0..n.min(CHUNK) {
        let t = Touching {
            d: c.d.get(j),
            d2: c.d2[j],
            ra: c.ra[j],
            rb: c.rb[j],
            xa: c.xa.get(j),
            va: c.va.get(j),
            vb: c.vb.get(j),
            wa: c.wa.get(j),
            wb: c.wb.get(j),
            kn: c.kn[j],
            gn: c.gn[j],
        };
        let law =
            Sliding { friction: c.mu[j], friction_static: c.mu_static[j], stiffness: c.kt[j], dissipation: c.gt[j] };
        let mut spring = c.spring.get(j);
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

/// [`law`] in 512-bit vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn law_avx512(c: &Columns, r: &mut Results, n: usize, dt: f64) {
    law(c, r, n, dt);
}

/// [`law`] in 256-bit vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn law_avx2(c: &Columns, r: &mut Results, n: usize, dt: f64) {
    law(c, r, n, dt);
}

/// The widest [`law`] this processor runs (the bits are the same in all).
fn law_fn() -> fn(&Columns, &mut Results, usize, f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F, the one feature law_avx512 enables
            return |c, r, n, dt| unsafe { law_avx512(c, r, n, dt) };
        }
        if is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, the one feature law_avx2 enables
            return |c, r, n, dt| unsafe { law_avx2(c, r, n, dt) };
        }
    }
    law
}

impl PairCtx<'_> {
    /// [`PairCtx::pairs`] with sliding friction (springs `out.hist` a [`Vec3`] a pair), chunk by
    /// chunk in lanes: the same results, the same bits.
    #[inline]
    pub(super) fn sliding_pairs<const PERIODIC: bool, const RECORD: bool, const CROSS: bool, const AHEAD: bool>(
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
        let law = law_fn();
        let mut c = Columns {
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
        };
        let mut r = Results { force: Col3::ZERO, torque_p: Col3::ZERO, torque_i: Col3::ZERO, spring: Col3::ZERO };
        // the chunk's touching pairs, in order, and the others
        let (mut list, mut apart) = ([0u32; CHUNK], [0u32; CHUNK]);
        let mut sums = Sums::new();
        for start in (0..m).step_by(CHUNK) {
            // 1. which touch: every candidate writes its slot, only a touching one keeps it
            let (mut n, mut n_apart) = (0, 0);
            for k in start..(start + CHUNK).min(m) {
                if AHEAD && let Some(next) = pairs.get(k + PREFETCH_AHEAD) {
                    prefetch(&b.pos[next[1] as usize]);
                    prefetch(&b.radius[next[1] as usize]);
                }
                let (pa, pb) = (pairs[k][0] as usize, pairs[k][1] as usize);
                let mut d = b.pos[pa] - b.pos[pb];
                if periodic && (image[k] || ctx.wrapped[pa] || ctx.wrapped[pb]) {
                    ctx.mi.apply(&mut d);
                }
                let rs = b.radius[pa] + b.radius[pb];
                let d2 = d.norm_squared();
                let touching = !(d2 >= rs * rs || d2 == 0.0);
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
            // 2. the inputs of the touching pairs, gathered
            for j in 0..n {
                let k = list[j] as usize;
                let (pa, pb) = (pairs[k][0] as usize, pairs[k][1] as usize);
                (c.ra[j], c.rb[j]) = (b.radius[pa], b.radius[pb]);
                c.xa.set(j, b.pos[pa]);
                c.va.set(j, b.vel[pa]);
                c.vb.set(j, b.vel[pb]);
                c.wa.set(j, b.ang_vel[pa]);
                c.wb.set(j, b.ang_vel[pb]);
                (c.kn[j], c.gn[j]) = ctx.normal_law(pa, pb);
                let s = ctx.laws.get(b.species[pa], b.species[pb] as usize).sliding_law();
                (c.mu[j], c.mu_static[j], c.kt[j], c.gt[j]) =
                    (s.friction, s.friction_static, s.stiffness, s.dissipation);
                c.spring.set(j, hist[k]);
            }
            // 3. the law, in lanes
            law(&c, &mut r, n, ctx.dt);
            // 4. the sums, in pair order
            for j in 0..n {
                let k = list[j] as usize;
                let f = r.force.get(j);
                let tq = [r.torque_p.get(j), r.torque_i.get(j)];
                hist[k] = r.spring.get(j);
                let (pa, pb) = (pairs[k][0] as usize - first, pairs[k][1] as usize - first);
                // I beyond this run's particles: a cross pair, added by I's block
                if RECORD || (CROSS && pb >= force.len()) {
                    pair_force[k] = f;
                    torque_out[k] = tq;
                }
                sums.add::<true>(force, torque, pa, pb, f, tq);
            }
        }
        sums.finish::<true>(force, torque);
    }
}
