//! What the pair and the wall kernels both read: the particle arrays ([`Bodies`]) and the
//! contact laws of the species pairs ([`Laws`]: k and γ, or k M and γ M under constant
//! restitution), and the slice helpers for arrays that are empty where a model does not store them.

use crate::math::Vec3;
use crate::species::ContactParams;

/// `s` split after `k` elements, or two empty halves of an empty `s` (the friction buffers
/// without friction, the rotational state where it is not stored).
pub(super) fn cut<T>(s: &mut [T], k: usize) -> (&mut [T], &mut [T]) {
    if s.is_empty() { (&mut [], &mut []) } else { s.split_at_mut(k) }
}

/// `s` split after `k` elements, or two empty halves of an empty `s` (as [`cut`], shared).
pub(super) fn head_split<T>(s: &[T], k: usize) -> (&[T], &[T]) {
    if s.is_empty() { (s, s) } else { s.split_at(k) }
}

/// The first `n` elements of `s`, or `s` if it is empty (as [`cut`]).
pub(super) fn head<T>(s: &[T], n: usize) -> &[T] {
    if s.is_empty() { s } else { &s[..n] }
}

/// The per-particle arrays the contact kernels read.
#[derive(Clone, Copy)]
pub(super) struct Bodies<'a> {
    pub(super) pos: &'a [Vec3],
    pub(super) vel: &'a [Vec3],
    pub(super) ang_vel: &'a [Vec3],
    pub(super) radius: &'a [f64],
    pub(super) species: &'a [u32],
    pub(super) mass: &'a [f64],
}

impl<'a> Bodies<'a> {
    /// The arrays of `p` the kernels read, and its forces and torques, which they write.
    pub(super) fn split(p: &'a mut crate::particles::Particles) -> (Self, &'a mut [Vec3], &'a mut [Vec3]) {
        let crate::particles::Particles { pos, vel, ang_vel, radius, species, mass, force, torque, .. } = p;
        (Bodies { pos, vel, ang_vel, radius, species, mass }, force, torque)
    }

    /// Every array cut to the length of `pos`: the compiler then checks an index against one
    /// length for all of them, once.
    #[inline(always)]
    pub(super) fn same_length(self) -> Self {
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

/// The contact laws of the species pairs (table row-major by species).
#[derive(Clone, Copy)]
pub(super) struct Laws<'a> {
    table: &'a [ContactParams],
    ns: usize,
    /// (k, γ) when every contact has them: one law, not of constant restitution (then nothing
    /// is looked up per contact).
    single: Option<(f64, f64)>,
}

impl<'a> Laws<'a> {
    pub(super) fn new(table: &'a [ContactParams], ns: usize) -> Self {
        let single = match table {
            [law] if !law.constant_restitution => Some((law.stiffness, law.dissipation)),
            _ => None,
        };
        Laws { table, ns, single }
    }

    /// The law between species a and b.
    #[inline(always)]
    pub(super) fn get(&self, a: u32, b: usize) -> &'a ContactParams {
        &self.table[self.index(a, b)]
    }

    /// Where the law between species a and b is in the table.
    #[inline(always)]
    pub(super) fn index(&self, a: u32, b: usize) -> usize {
        a as usize * self.ns + b
    }

    /// The law at `index` in the table ([`Laws::index`]).
    #[inline(always)]
    pub(super) fn at(&self, index: usize) -> &'a ContactParams {
        &self.table[index]
    }

    /// Normal stiffness and dissipation between species a and b for a collision of harmonic
    /// mean mass `mass()` ([`ContactParams::effective_normal`]).
    #[inline(always)]
    pub(super) fn normal(&self, a: u32, b: usize, mass: impl FnOnce() -> f64) -> (f64, f64) {
        if let Some(kg) = self.single {
            return kg;
        }
        let law = self.get(a, b);
        if law.constant_restitution { law.effective_normal(mass()) } else { (law.stiffness, law.dissipation) }
    }
}
