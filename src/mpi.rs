//! `mpirun -np K dem run SCRIPT`: the scene decomposed over K MPI ranks (the `mpi` feature,
//! rsmpi against Open MPI), with the same bits as a serial run.
//!
//! **Bricks.** Space is cut into a grid of d₀ × d₁ × d₂ = K bricks (the factorisation with the
//! least cut area for the scene's box, a cut across gravity weighing [`ALONG_GRAVITY`] times its
//! area: mass falls and flows across such cuts); each axis is cut at quantiles of the work of
//! the particles along it (a particle's passes, its candidate pairs, its contacts), so the bricks
//! carry similar work. From 1000 steps after a cut on, they are cut again at a rebuild where a
//! rank's measured work (its time less its time in messages and collectives) exceeds the mean
//! by 3 % (an hourglass draining, a slower core), the estimates then scaled by each rank's measured
//! seconds per unit; the cut is not reproducible from run to run, the results are. A rank owns the particles
//! in its brick and keeps copies (ghosts) of the other ranks' particles within
//! 2 r_max + (1 + [`GHOST_SLACK`]) skin of it, periodic images included; every particle has the
//! allowance skin/2 ([`crate::neighbor::NeighborList::uniform_allowances`]), so that its owner's
//! displacement check covers every rank's list; a rank checks them beyond a drift v̄ τ all ranks
//! agree on at each build (the midrange of their particles' velocities), so the lists of a
//! chute's ranks last as long as the serial run's. The ghosts that some pair of a rank's list reads
//! take their owners' positions and velocities after every drift (point to point, from the
//! neighbouring bricks, into buffers kept from step to step; where every rank is every other's
//! neighbour, the same messages carry the ranks' rebuild flags), the others before each
//! rebuild; a rank's particle pass skips them (but for short gaps between its own particles)
//! and its neighbour list has no pair of two of them. When the lists must be rebuilt
//! (every rank rebuilds when one must), each rank rebuilds its own from what it holds while its
//! ghosts still hold every particle within reach of its own ([`Decomposition::ghosts_still_cover`]:
//! what moves along a cut or deep inside a brick does not count); otherwise
//! the particles are redistributed: they change owner, with the springs of their contacts and
//! their wall contacts, and the ghosts are chosen again. `DEM_MPI_TRACE=1` makes each rank say
//! how many ranks share its machine, which it did at each rebuild (and the drift its lists age
//! beyond, and how long it waited for the other ranks since the cut), and what moved;
//! `DEM_MPI_RECUT=1` cuts the bricks again at every chance (the first rebuild
//! [`REBALANCE_EVERY`] steps after a cut), however even the ranks' times (for tests: a re-cut
//! then falls on steps known in advance).
//!
//! **The same bits.** Every particle carries its place in the whole scene's storage order (a
//! key: its serial storage index until the first memory reorder, then its (cell, id) key of
//! [`crate::neighbor::cell_order`], computed from the whole scene's box; at a memory reorder
//! each rank sorts what it holds by the new keys, owned and ghosts, where it is). A rank stores its
//! particles in key order and cuts its force blocks where the whole scene's blocks are cut
//! (their first keys found by a bisection over the ranks' counts), so each sum over a
//! particle's contacts is the serial sum, term by term. Outputs are written by rank 0 from the
//! gathered scene ([`Domain::gather`]), in the serial order, by the serial writers.
//!
//! **Before the first rebuild** every rank holds the whole scene (the script ran on every rank
//! alike, or the restart file was read by every rank) and steps all of it; the first force
//! evaluation cuts it into bricks without a message.
//!
//! **Scripts** run on every rank alike: the top level builds the same scene with the same random
//! draws everywhere. A callback (`before_step`, `after_step`) runs on every rank's part, which
//! holds the whole scene's time, walls, boundaries and species; its first access to a particle
//! (or any change through `sim`) gathers the whole scene onto every rank
//! ([`Domain::make_whole`], O(N) messages a rank), and the next force evaluation cuts it into
//! bricks again. A callback that reads only the time and the walls costs no gather.
//!
//! **Not decomposed:** `gear5` (its derivative history does not migrate) is refused.

use crate::boundary::MinImage;
use crate::contact::History;
use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::math::{Quat, Vec3};
use crate::neighbor::{NeighborList, force_block};
use crate::particles::Particles;
use crate::simulation::{PairSprings, Simulation, WallContact};
use mpi::collective::CommunicatorCollectives;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering::Relaxed;

fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

/// Offsets of consecutive runs of `counts`.
fn offsets(counts: &[i32]) -> Vec<i32> {
    counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))).collect()
}

/// Send `out[d]` to rank d; the buffers every rank sent here, by rank (their lengths are
/// exchanged first: a collective over all ranks).
fn exchange(out: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let w = world();
    let k = w.size() as usize;
    let send_counts: Vec<i32> = out.iter().map(|b| b.len() as i32).collect();
    let mut recv_counts = vec![0i32; k];
    w.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
    let flat = out.concat();
    let mut got = vec![0.0f64; recv_counts.iter().map(|&c| c as usize).sum()];
    {
        let (sd, rd) = (offsets(&send_counts), offsets(&recv_counts));
        let send = Partition::new(&flat[..], &send_counts[..], &sd[..]);
        let mut recv = PartitionMut::new(&mut got[..], &recv_counts[..], &rd[..]);
        w.all_to_all_varcount_into(&send, &mut recv);
    }
    let mut at = 0;
    recv_counts
        .iter()
        .map(|&c| {
            let part = got[at..at + c as usize].to_vec();
            at += c as usize;
            part
        })
        .collect()
}

/// Send `out[d]` to each rank d whose buffer is not empty, and receive into each non-empty
/// `got[s]` from rank s (sized by the caller): point to point, so a step's messages go to the
/// neighbouring bricks only (their number, not the number of ranks, sets the cost).
fn exchange_with_neighbours(out: &[Vec<f64>], got: &mut [Vec<f64>]) {
    use mpi::point_to_point::{Destination, Source};
    let w = world();
    mpi::request::scope(|scope| {
        let receives: Vec<_> = got
            .iter_mut()
            .enumerate()
            .filter(|(_, b)| !b.is_empty())
            .map(|(r, b)| w.process_at_rank(r as i32).immediate_receive_into(scope, &mut b[..]))
            .collect();
        let sends: Vec<_> = out
            .iter()
            .enumerate()
            .filter(|(_, b)| !b.is_empty())
            .map(|(r, b)| w.process_at_rank(r as i32).immediate_send(scope, &b[..]))
            .collect();
        for r in receives {
            r.wait();
        }
        for s in sends {
            s.wait();
        }
    });
}

/// `f()`, its time added to `clock` (ns): waiting for other ranks, not this rank's work.
fn waiting<T>(clock: &AtomicU64, f: impl FnOnce() -> T) -> T {
    let t = std::time::Instant::now();
    let out = f();
    clock.fetch_add(t.elapsed().as_nanos() as u64, Relaxed);
    out
}

/// A u64 carried in an f64 message word (its bits).
fn word(x: u64) -> f64 {
    f64::from_bits(x)
}

fn unword(x: f64) -> u64 {
    x.to_bits()
}

/// Words of a particle record: key, id, x, v, ω, q, F, τ, r, species, m, 1/m, 1/I.
const PARTICLE_WORDS: usize = 26;
/// Words of a spring record: id P, id I, sliding, rolling, torsion.
const SPRING_WORDS: usize = 11;
/// Words of a wall contact record.
const WALL_WORDS: usize = 28;

/// Append particle `i`'s record (with its inverse mass and inertia `inv`).
fn put_particle(b: &mut Vec<f64>, p: &Particles, i: usize, key: u64, inv: (f64, f64)) {
    let q = p.orientation_of(i);
    b.extend([word(key), word(p.id[i] as u64)]);
    for v in [p.pos[i], p.vel[i], p.angular_velocity_of(i)] {
        b.extend_from_slice(v.as_slice());
    }
    b.extend([q.q0, q.q1, q.q2, q.q3]);
    for v in [p.force[i], p.torque_of(i)] {
        b.extend_from_slice(v.as_slice());
    }
    b.extend([p.radius[i], word(p.species[i] as u64), p.mass[i], inv.0, inv.1]);
}

fn vec3(w: &[f64]) -> Vec3 {
    Vec3::new(w[0], w[1], w[2])
}

/// A particle record read back: (key, id, words).
struct Record<'a>(&'a [f64]);

impl Record<'_> {
    fn key(&self) -> u64 {
        unword(self.0[0])
    }
    fn pos(&self) -> Vec3 {
        vec3(&self.0[2..5])
    }
}

/// The particles of `old` at the slots `keep` (sorted by key; `true`: as a ghost) merged by key
/// with `arrived` (sorted by key): the new storage, its keys, its ghost flags, and per new slot
/// the old slot it came from (`u32::MAX`: it arrived). Ghosts have inverse mass and inertia 0.
fn merge_particles(
    old: &Particles,
    keys: &[u64],
    keep: &[(usize, bool)],
    arrived: &[(Record, bool)],
    id_bound: usize,
) -> (Particles, Vec<u64>, Vec<bool>, Vec<u32>) {
    let n = keep.len() + arrived.len();
    // the rotational state is stored if it was here, or if a particle that arrived has one
    let idle = |w: &[f64]| w[8..11].iter().chain(&w[18..21]).all(|&x| x == 0.0) && w[11..15] == [1.0, 0.0, 0.0, 0.0];
    let spin = old.spin_stored() || arrived.iter().any(|(r, _)| !idle(r.0));
    let bound = arrived.iter().map(|(r, _)| unword(r.0[1]) as usize + 1).max().unwrap_or(0).max(id_bound);
    // the merged order first, as runs (Ok: consecutive old slots from this one, Err: an
    // arrived record), with the ghost flags and the old slots; then one array at a time
    let mut runs: Vec<(Result<u32, u32>, u32)> = Vec::new();
    let mut ghost = Vec::with_capacity(n);
    let mut from_old = Vec::with_capacity(n);
    let (mut a, mut b) = (0, 0);
    while a < keep.len() || b < arrived.len() {
        if b == arrived.len() || (a < keep.len() && keys[keep[a].0] < arrived[b].0.key()) {
            let (i, g) = (keep[a].0 as u32, keep[a].1);
            match runs.last_mut() {
                Some((Ok(first), len)) if *first + *len == i => *len += 1,
                _ => runs.push((Ok(i), 1)),
            }
            ghost.push(g);
            from_old.push(i);
            a += 1;
        } else {
            runs.push((Err(b as u32), 1));
            ghost.push(arrived[b].1);
            from_old.push(u32::MAX);
            b += 1;
        }
    }
    let rec = |b: u32| arrived[b as usize].0.0;
    let (mut p, mut key) = (Particles::default(), Vec::new());
    merged(&mut p.pos, &runs, n, &old.pos, Vec3::zeros(), |b| vec3(&rec(b)[2..5]));
    merged(&mut p.vel, &runs, n, &old.vel, Vec3::zeros(), |b| vec3(&rec(b)[5..8]));
    merged(&mut p.force, &runs, n, &old.force, Vec3::zeros(), |b| vec3(&rec(b)[15..18]));
    merged(&mut p.radius, &runs, n, &old.radius, 0.0, |b| rec(b)[21]);
    merged(&mut p.species, &runs, n, &old.species, 0, |b| unword(rec(b)[22]) as u32);
    merged(&mut p.mass, &runs, n, &old.mass, 0.0, |b| rec(b)[23]);
    if spin {
        // where the old storage has no rotational state, its particles have the idle one
        merged(&mut p.ang_vel, &runs, n, &old.ang_vel, Vec3::zeros(), |b| vec3(&rec(b)[8..11]));
        merged(&mut p.torque, &runs, n, &old.torque, Vec3::zeros(), |b| vec3(&rec(b)[18..21]));
        merged(&mut p.orientation, &runs, n, &old.orientation, Quat::IDENTITY, |b| {
            let w = rec(b);
            Quat { q0: w[11], q1: w[12], q2: w[13], q3: w[14] }
        });
    }
    merged(&mut p.inv_mass, &runs, n, &old.inv_mass, 0.0, |b| rec(b)[24]);
    merged(&mut p.inv_inertia, &runs, n, &old.inv_inertia, 0.0, |b| rec(b)[25]);
    // a ghost's inverses are 0: forces on it move nothing here
    for (slot, _) in ghost.iter().enumerate().filter(|(_, g)| **g) {
        (p.inv_mass[slot], p.inv_inertia[slot]) = (0.0, 0.0);
    }
    merged(&mut p.id, &runs, n, &old.id, 0, |b| unword(rec(b)[1]) as u32);
    p.index_of = vec![u32::MAX; bound.max(old.index_of.len())];
    for (slot, &id) in p.id.iter().enumerate() {
        p.index_of[id as usize] = slot as u32;
    }
    merged(&mut key, &runs, n, keys, 0, |b| unword(rec(b)[0]));
    (p, key, ghost, from_old)
}

/// One array of the merged storage (`n` slots) into the empty `out`: the runs of `old` (or
/// `idle` values where `old` is not stored) and `new(record)` for the records, in the order of
/// `runs`.
fn merged<T: Copy>(
    out: &mut Vec<T>,
    runs: &[(Result<u32, u32>, u32)],
    n: usize,
    old: &[T],
    idle: T,
    new: impl Fn(u32) -> T,
) {
    out.reserve(n);
    for &(s, len) in runs {
        match s {
            Ok(i) => match old.get(i as usize..(i + len) as usize) {
                Some(run) => out.extend_from_slice(run),
                None => out.extend(std::iter::repeat_n(idle, len as usize)),
            },
            Err(b) => out.push(new(b)),
        }
    }
}

fn put_spring(b: &mut Vec<f64>, ids: (u32, u32), h: &History) {
    b.extend([word(ids.0 as u64), word(ids.1 as u64)]);
    for v in [h.sliding, h.rolling, h.torsion] {
        b.extend_from_slice(v.as_slice());
    }
}

fn get_spring(w: &[f64]) -> ((u32, u32), History) {
    let ids = (unword(w[0]) as u32, unword(w[1]) as u32);
    (ids, History { sliding: vec3(&w[2..5]), rolling: vec3(&w[5..8]), torsion: vec3(&w[8..11]) })
}

/// A wall contact with the particle's id in place of its storage index.
fn put_wall(b: &mut Vec<f64>, id: u32, wc: &WallContact) {
    b.extend([word(id as u64), word(wc.wall as u64)]);
    for v in [wc.force, wc.torque, wc.contact_torque, wc.contact_point] {
        b.extend_from_slice(v.as_slice());
    }
    b.push(wc.overlap);
    b.extend_from_slice(wc.normal.as_slice());
    b.push(wc.normal_force);
    for v in [wc.history.sliding, wc.history.rolling, wc.history.torsion] {
        b.extend_from_slice(v.as_slice());
    }
}

fn get_wall(w: &[f64]) -> (u32, WallContact) {
    let id = unword(w[0]) as u32;
    let wc = WallContact {
        particle: id,
        wall: unword(w[1]) as u32,
        force: vec3(&w[2..5]),
        torque: vec3(&w[5..8]),
        contact_torque: vec3(&w[8..11]),
        contact_point: vec3(&w[11..14]),
        overlap: w[14],
        normal: vec3(&w[15..18]),
        normal_force: w[18],
        history: History { sliding: vec3(&w[19..22]), rolling: vec3(&w[22..25]), torsion: vec3(&w[25..28]) },
    };
    (id, wc)
}

/// A message of three sections: particles, springs, wall contacts (each a count, then records).
#[derive(Default)]
struct Message {
    particles: Vec<f64>,
    springs: Vec<f64>,
    walls: Vec<f64>,
}

impl Message {
    fn pack(&self) -> Vec<f64> {
        let mut b = Vec::with_capacity(3 + self.particles.len() + self.springs.len() + self.walls.len());
        for (part, size) in
            [(&self.particles, PARTICLE_WORDS), (&self.springs, SPRING_WORDS), (&self.walls, WALL_WORDS)]
        {
            b.push(word((part.len() / size) as u64));
            b.extend_from_slice(part);
        }
        b
    }

    /// The sections of a packed message.
    fn sections(b: &[f64]) -> [&[f64]; 3] {
        let mut at = 0;
        [PARTICLE_WORDS, SPRING_WORDS, WALL_WORDS].map(|size| {
            if at >= b.len() {
                return &b[0..0];
            }
            let n = unword(b[at]) as usize * size;
            let part = &b[at + 1..at + 1 + n];
            at += 1 + n;
            part
        })
    }
}

/// The grid of bricks: per axis its cuts (d + 1 values: −∞ and +∞ at the ends, or a periodic
/// axis' interval) and, for a periodic axis, that interval.
#[derive(Clone, Debug)]
struct Bricks {
    dims: [usize; 3],
    cuts: [Vec<f64>; 3],
    period: [Option<(f64, f64)>; 3],
}

impl Bricks {
    /// The rank of brick (i, j, k).
    fn rank_of(&self, ix: [usize; 3]) -> usize {
        (ix[0] * self.dims[1] + ix[1]) * self.dims[2] + ix[2]
    }

    /// The brick (i, j, k) of `rank` ([`Bricks::rank_of`] undone).
    fn brick(&self, rank: usize) -> [usize; 3] {
        let [_, d1, d2] = self.dims;
        [rank / (d1 * d2), rank / d2 % d1, rank % d2]
    }

    /// The brick index along axis `a` of coordinate x.
    fn index(&self, a: usize, x: f64) -> usize {
        let c = &self.cuts[a];
        // the last cut at or below x (NaN: the first brick)
        c[1..c.len() - 1].partition_point(|&cut| cut <= x)
    }

    /// The rank owning position x.
    fn owner(&self, x: &Vec3) -> usize {
        self.rank_of([0, 1, 2].map(|a| self.index(a, x[a])))
    }

    /// How far x lies outside the brick of `rank` (m): the largest distance along a cut axis
    /// from x (its nearest periodic image) to the brick's interval; 0 inside.
    fn outside(&self, rank: usize, x: &Vec3) -> f64 {
        let ix = self.brick(rank);
        (0..3).filter(|&a| self.dims[a] > 1).fold(0.0, |e, a| {
            let (lo, hi) = (self.cuts[a][ix[a]], self.cuts[a][ix[a] + 1]);
            let images: [f64; 3] = match self.period[a] {
                Some((l, h)) => [x[a], x[a] - (h - l), x[a] + (h - l)],
                None => [x[a]; 3],
            };
            let gap = images.iter().fold(f64::INFINITY, |g, &y| g.min((lo - y).max(y - hi).max(0.0)));
            e.max(gap)
        })
    }

    /// The interval of the brick of `rank` along each axis, shrunk by `margin` at each face
    /// (everything along an axis not cut).
    fn shrunk(&self, rank: usize, margin: f64) -> [(f64, f64); 3] {
        let ix = self.brick(rank);
        std::array::from_fn(|a| {
            if self.dims[a] == 1 {
                return (f64::NEG_INFINITY, f64::INFINITY);
            }
            (self.cuts[a][ix[a]] + margin, self.cuts[a][ix[a] + 1] - margin)
        })
    }

    /// The rank owning position x; in `out` the other ranks whose brick, widened by `margin`,
    /// holds x or one of its periodic images, increasing.
    fn place(&self, x: &Vec3, margin: f64, out: &mut Vec<usize>) -> usize {
        out.clear();
        let ix = [0, 1, 2].map(|a| self.index(a, x[a]));
        let owner = self.rank_of(ix);
        // most particles are deeper inside their brick than the margin on every axis: no
        // other brick's widened box reaches them (a periodic axis' images lie a period away)
        let inside = (0..3).all(|a| {
            let (c, b) = (&self.cuts[a], ix[a]);
            let wraps = self.period[a].is_some() && self.dims[a] > 1;
            (self.dims[a] == 1 && !wraps) || (x[a] >= c[b] + margin && x[a] < c[b + 1] - margin)
        });
        if !inside {
            self.ghost_ranks(x, margin, owner, out);
        }
        owner
    }

    /// The ranks (other than `owner`) whose brick, widened by `margin`, holds x or one of its
    /// periodic images, increasing. Allocates nothing beyond `out` (it runs for every particle
    /// near a face at every rebuild).
    fn ghost_ranks(&self, x: &Vec3, margin: f64, owner: usize, out: &mut Vec<usize>) {
        out.clear();
        // per axis, the bricks near each image: a range each (the same three off a period)
        let near: [[std::ops::Range<usize>; 3]; 3] = std::array::from_fn(|a| {
            let images = match self.period[a] {
                Some((lo, hi)) => [x[a], x[a] - (hi - lo), x[a] + (hi - lo)],
                None => [x[a]; 3],
            };
            let n = if self.period[a].is_some() { 3 } else { 1 };
            std::array::from_fn(|m| if m < n { self.widened(a, images[m], margin) } else { 0..0 })
        });
        for i in near[0].iter().flat_map(|r| r.clone()) {
            for j in near[1].iter().flat_map(|r| r.clone()) {
                for k in near[2].iter().flat_map(|r| r.clone()) {
                    let r = self.rank_of([i, j, k]);
                    if r != owner {
                        out.push(r);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }

    /// The bricks b along axis `a` whose interval widened by `margin` holds y:
    /// c_b − margin ≤ y < c_(b+1) + margin (none for a NaN).
    fn widened(&self, a: usize, y: f64, margin: f64) -> std::ops::Range<usize> {
        let (c, d) = (&self.cuts[a], self.dims[a]);
        // the bricks before `first` end at or below y − margin (all of them for a NaN)
        let first = c[1..=d].partition_point(|&hi| y.partial_cmp(&(hi + margin)) != Some(std::cmp::Ordering::Less));
        let end = c[..d].partition_point(|&lo| y >= lo - margin);
        first..end.max(first)
    }
}

/// At most [`CUT_SAMPLES`] of a rank's `n` particles (coordinate, weight), every k-th, as
/// message words (coordinate, weight × k): a sample stands for the k particles it was drawn
/// from, and ranks of different sizes sample at different strides.
fn cut_sample(particles: impl Iterator<Item = (f64, f64)>, n: usize) -> Vec<f64> {
    let stride = n.div_ceil(CUT_SAMPLES).max(1);
    particles.step_by(stride).flat_map(|(x, w)| [x, w * stride as f64]).collect()
}

/// The d + 1 faces of an axis cut into `d` bricks of equal weight: `outer` at the ends, inside
/// halfway between the two sorted samples (every rank's [`cut_sample`], `all`) where their
/// weight passes t/d of the total.
fn quantile_cuts(all: &[f64], d: usize, outer: (f64, f64)) -> Vec<f64> {
    let mut sample: Vec<[f64; 2]> = all.chunks_exact(2).map(|w| [w[0], w[1]]).collect();
    sample.sort_unstable_by(|x, y| x[0].total_cmp(&y[0]));
    let total: f64 = sample.iter().map(|w| w[1]).sum();
    let mut c = vec![outer.0];
    let (mut at, mut sum) = (0, 0.0);
    for t in 1..d {
        while at < sample.len() && sum + sample[at][1] <= total * t as f64 / d as f64 {
            sum += sample[at][1];
            at += 1;
        }
        // halfway between the samples on either side: a lattice's layers stay whole, and
        // neither brick takes the gap between two of them
        let face = match (at.checked_sub(1).map(|k| sample[k][0]), sample.get(at).map(|w| w[0])) {
            (Some(a), Some(b)) => 0.5 * (a + b),
            (a, b) => b.or(a).unwrap_or(0.0),
        };
        c.push(face);
    }
    c.push(outer.1);
    c
}

/// The factorisation d₀ d₁ d₂ = k with the least cut area in a box of sides `size` (cuts of a
/// periodic axis wrap around: d of them, else d − 1); flat axes (size 0) are not cut. A cut
/// across gravity counts up to [`ALONG_GRAVITY`] times its area: particles fall and flow across
/// it (settling, a chute, a hopper), and the bricks' loads drift apart.
fn brick_dims(k: usize, size: [f64; 3], periodic: [bool; 3], gravity: Vec3) -> [usize; 3] {
    let g = gravity.norm();
    let mut best = ([k, 1, 1], f64::INFINITY);
    for d0 in (1..=k).filter(|d| k.is_multiple_of(*d)) {
        for d1 in (1..=k / d0).filter(|d| (k / d0).is_multiple_of(*d)) {
            let d = [d0, d1, k / d0 / d1];
            let mut area = 0.0;
            for a in 0..3 {
                if d[a] > 1 && size[a] <= 0.0 {
                    area = f64::INFINITY;
                }
                let cuts = if periodic[a] && d[a] > 1 { d[a] } else { d[a] - 1 } as f64;
                let along = if g > 0.0 { 1.0 + (ALONG_GRAVITY - 1.0) * gravity[a].abs() / g } else { 1.0 };
                area +=
                    cuts * along * size[(a + 1) % 3].max(f64::MIN_POSITIVE) * size[(a + 2) % 3].max(f64::MIN_POSITIVE);
            }
            if area < best.1 {
                best = (d, area);
            }
        }
    }
    best.0
}

/// The weight of a cut across gravity against one along it.
const ALONG_GRAVITY: f64 = 4.0;
/// Most coordinates per axis a rank contributes to the cut quantiles.
const CUT_SAMPLES: usize = 1 << 14;
/// The work of a particle's own passes, and of a touching pair, in units of a candidate pair's
/// (estimates: ~20 instructions a candidate, ~150 a frictional contact).
const PARTICLE_WORK: f64 = 2.0;
const CONTACT_WORK: f64 = 6.0;
/// The bricks are cut again when a rank's work exceeds the mean by this factor ...
const REBALANCE: f64 = 1.1;
/// ... or its measured time by this one (a clock is a finer measure than the weights) ...
const REBALANCE_TIMED: f64 = 1.03;
/// ... at most once in this many steps.
const REBALANCE_EVERY: u64 = 1000;

/// max(a, b), NaN from the first NaN on (`f64::max` drops a NaN: a position that is not a
/// number would pass for one that did not move).
fn sticky_max(a: f64, b: f64) -> f64 {
    if b > a || b.is_nan() && !a.is_nan() { b } else { a }
}

/// Print one line of `DEM_MPI_TRACE` to standard error in one write, so that the ranks' lines,
/// merged by `mpirun`, do not cut into each other (`eprintln!` writes piece by piece).
fn trace_line(line: std::fmt::Arguments) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("dem mpi: {line}\n").as_bytes());
}

/// Whether some rank's `work` exceeds the mean by the factor `limit`.
fn uneven(work: &[f64], limit: f64) -> bool {
    let mean = work.iter().sum::<f64>() / work.len() as f64;
    work.iter().any(|&l| l > limit * mean)
}

/// Start MPI if this process was launched by `mpirun` with several ranks: the returned universe
/// ends MPI when dropped. The time loop calls MPI from a thread of rayon's pool, one call at a
/// time (`Serialized`). Call it before any other thread starts.
///
/// Unless the environment sets it, Open MPI's shared-memory transport is told to copy a large
/// message through its shared buffers (`btl_vader_single_copy_mechanism=none`) instead of
/// through the kernel (CMA, `process_vm_readv`): a ghost update is 10–500 KB, and on the
/// machine of BENCHMARKS.md the kernel's copy ran at 5–10 GB/s against 9–27 GB/s
/// (`examples/mpi_pingpong.rs`), ~7 % of settle-64000 on 2 ranks.
/// `OMPI_MCA_btl_vader_single_copy_mechanism=cma` restores it.
pub fn start() -> Option<mpi::environment::Universe> {
    if !Decomposition::launched() {
        return None;
    }
    if std::env::var_os(SINGLE_COPY).is_none() {
        // SAFETY: no other thread runs yet (see above), so none reads the environment meanwhile
        unsafe { std::env::set_var(SINGLE_COPY, "none") };
    }
    let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Serialized)?;
    Some(universe)
}

/// The Open MPI parameter of how its shared-memory transport copies a large message.
const SINGLE_COPY: &str = "OMPI_MCA_btl_vader_single_copy_mechanism";

/// The ghost layer's slack in skins: ghosts are chosen within 2 r_max + (1 + this) skin of a
/// brick, so that the next rebuild or two need not choose them again
/// ([`Decomposition::ghosts_still_cover`]).
const GHOST_SLACK: f64 = 1.5;

/// Ghosts between two runs of owned slots that the particle pass covers, up to this many: a
/// cell that a cut crosses interleaves the two sides' particles, and one run a few slots long
/// costs more than drifting the ghosts between (harmless: their owners' states replace them).
const PASS_GAP: usize = 8;

/// The runs [begin, end) of the slots that are not ghosts (`ghost`), joined where fewer than
/// [`PASS_GAP`] + 1 ghosts lie between two of them.
fn pass_runs(ghost: &[bool]) -> Vec<[u32; 2]> {
    let mut runs: Vec<[u32; 2]> = Vec::new();
    let mut at = 0;
    while let Some(b) = ghost[at..].iter().position(|&g| !g).map(|b| at + b) {
        at = ghost[b..].iter().position(|&g| g).map_or(ghost.len(), |e| b + e);
        match runs.last_mut() {
            Some(last) if b - last[1] as usize <= PASS_GAP => last[1] = at as u32,
            _ => runs.push([b as u32, at as u32]),
        }
    }
    runs
}

/// One rank's side of the decomposition ([`Domain`]).
pub struct Decomposition {
    rank: usize,
    size: usize,
    /// Ranks on this machine ([`Domain::ranks_here`]).
    ranks_here: usize,
    /// Every rank holds the whole scene (before the first force evaluation).
    whole: bool,
    bricks: Option<Bricks>,
    /// Per local slot: a copy of another rank's particle.
    ghost: Vec<bool>,
    /// The runs [begin, end) of slots the particle pass covers ([`Domain::pass_runs`]).
    pass_runs: Vec<[u32; 2]>,
    /// Per local slot: its place in the whole scene's order.
    key: Vec<u64>,
    /// The keys are the storage indices of a whole scene 0..n (before the first reorder).
    dense: bool,
    /// First key of each force block but the first (the whole scene's cuts), while valid.
    block_keys: Option<Vec<u64>>,
    /// Per rank: the owned slots whose ghosts it holds, in key order.
    send: Vec<Vec<u32>>,
    /// Per rank: the ghost slots it owns, in key order.
    recv: Vec<Vec<u32>>,
    /// `send` and `recv` cut to the ghosts some pair reads, updated every step
    /// ([`Decomposition::choose_active_ghosts`]).
    send_active: Vec<Vec<u32>>,
    recv_active: Vec<Vec<u32>>,
    /// Per rank: the words of the last ghost update sent to it, and received from it (x, v,
    /// and ω where integrated, per particle); kept from step to step.
    ghost_out: Vec<Vec<f64>>,
    ghost_in: Vec<Vec<f64>>,
    /// Every rank updates ghosts of every other each step, and every other updates its.
    all_neighbours: bool,
    /// The positions of the local slots when the ghosts were chosen, and the margin they were
    /// chosen within ([`Decomposition::ghosts_still_cover`]).
    since: (Vec<Vec3>, f64),
    /// Particles in the whole scene, and one more than the largest id.
    whole_len: usize,
    id_bound: usize,
    /// Step of the last cut into bricks, and whether it weighed the particles by their pairs or
    /// by the ranks' measured times (one that did neither is checked by the estimate until one does).
    cut_step: u64,
    weighed: bool,
    /// Since the last cut: when it was, and the time spent in messages and collectives (waiting
    /// for other ranks, mostly; every one of them is timed by [`waiting`]).
    clock: std::time::Instant,
    waited_ns: AtomicU64,
    /// `DEM_MPI_TRACE` is set: each redistribution says what moved.
    trace: bool,
    /// `DEM_MPI_RECUT` is set: every timed check re-cuts ([`Decomposition::uneven_times`]).
    recut_always: bool,
}

impl Decomposition {
    /// Whether this process runs under `mpirun` with more than one rank.
    pub fn launched() -> bool {
        crate::domain::launched_by_mpirun()
    }

    /// Make `sim` (the whole scene, the same on every rank) this rank's part of it; the cut into
    /// bricks follows at its first force evaluation.
    pub fn attach(sim: &mut Simulation) -> Result<()> {
        if sim.integrator.split().is_none() {
            return Err(Error::invalid(
                "integrator",
                format!(
                    "{} cannot run on several MPI ranks (its derivative history does not move with the particles); use velocity_verlet",
                    sim.integrator.as_str()
                ),
            ));
        }
        if sim.time_step_auto {
            sim.time_step = sim.auto_time_step()?;
            sim.time_step_auto = false;
        }
        sim.refresh_masses();
        let w = world();
        let n = sim.particles.len();
        let d = Decomposition {
            rank: w.rank() as usize,
            size: w.size() as usize,
            ranks_here: w.split_shared(w.rank()).size() as usize,
            whole: true,
            bricks: None,
            ghost: vec![false; n],
            pass_runs: vec![[0, n as u32]],
            key: (0..n as u64).collect(),
            dense: true,
            block_keys: None,
            send: Vec::new(),
            recv: Vec::new(),
            send_active: Vec::new(),
            recv_active: Vec::new(),
            ghost_out: Vec::new(),
            ghost_in: Vec::new(),
            all_neighbours: false,
            since: (Vec::new(), 0.0),
            whole_len: n,
            id_bound: sim.particles.index_of.len(),
            cut_step: 0,
            weighed: false,
            clock: std::time::Instant::now(),
            waited_ns: AtomicU64::new(0),
            trace: std::env::var_os("DEM_MPI_TRACE").is_some(),
            recut_always: std::env::var_os("DEM_MPI_RECUT").is_some(),
        };
        if d.trace {
            trace_line(format_args!("rank {} of {}, {} on this machine", d.rank, d.size, d.ranks_here));
        }
        sim.domain.0 = Some(Box::new(d));
        Ok(())
    }

    /// Stop every rank with `code` (after this rank's error was printed).
    pub fn abort(code: i32) -> ! {
        world().abort(code)
    }

    /// Whether this rank writes the files.
    pub fn writes() -> bool {
        world().rank() == 0
    }

    /// Σ of each entry over the ranks (each rank's own values while every rank holds the whole
    /// scene).
    fn sum_counts(&self, local: &[u64]) -> Vec<u64> {
        if self.whole {
            return local.to_vec();
        }
        let mut out = vec![0u64; local.len()];
        self.waiting(|| world().all_reduce_into(local, &mut out[..], mpi::collective::SystemOperation::sum()));
        out
    }

    /// Min and max of each entry of (lo, hi) over the ranks.
    fn box_over_ranks(&self, lo: [f64; 3], hi: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        if self.whole {
            return (lo, hi);
        }
        let mut out = [0.0; 6];
        let neg = [-lo[0], -lo[1], -lo[2], hi[0], hi[1], hi[2]];
        self.waiting(|| world().all_reduce_into(&neg[..], &mut out[..], mpi::collective::SystemOperation::max()));
        ([-out[0], -out[1], -out[2]], [out[3], out[4], out[5]])
    }

    /// The box of the ranks' own entries of `x` (positions or velocities; NaN left out): min and
    /// max of each component over every rank (one collective).
    fn owned_box_over_ranks(&self, x: &[Vec3]) -> ([f64; 3], [f64; 3]) {
        let (lo, hi) = self.owned().fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), i| {
            (std::array::from_fn(|a| lo[a].min(x[i][a])), std::array::from_fn(|a| hi[a].max(x[i][a])))
        });
        self.box_over_ranks(lo, hi)
    }

    /// The largest of each entry over the ranks, NaN where some rank's is (one collective).
    fn maxima<const K: usize>(&self, x: [f64; K]) -> [f64; K] {
        if self.whole {
            return x;
        }
        // each entry with a NaN count beside it: MPI's max skips no NaN the same way everywhere
        let mine: Vec<f64> =
            x.iter().flat_map(|&v| if v.is_nan() { [f64::NEG_INFINITY, 1.0] } else { [v, 0.0] }).collect();
        let mut out = vec![0.0; 2 * K];
        self.waiting(|| world().all_reduce_into(&mine[..], &mut out[..], mpi::collective::SystemOperation::max()));
        std::array::from_fn(|k| if out[2 * k + 1] > 0.0 { f64::NAN } else { out[2 * k] })
    }

    /// The slots this rank owns.
    fn owned(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.ghost.len()).filter(|&i| !self.ghost[i])
    }

    /// Whether the ghosts chosen at the last redistribution still hold every particle within
    /// reach (2 r_max + skin) of this rank's (collective). They were chosen as the particles
    /// with an image in a brick widened by a margin M along every axis, and a particle owned
    /// here was inside this brick then. Two tests, the second only where the first fails:
    ///
    /// - a particle that is not a ghost here was then farther than M from every particle owned
    ///   here along some cut axis (an axis the bricks do not cut excludes nothing), and is now
    ///   farther than M − 2 d, d the largest displacement along a cut axis over the ranks'
    ///   particles since: covered while reach + 2 d ≤ M;
    /// - with e the farthest any rank's own particle now lies outside its brick, a pair within
    ///   reach has one particle within reach + e of the other's rank's brick: covered while
    ///   every such particle is a ghost there (its ranks at the widening reach + e now are
    ///   among those at M then, which holds without a look where it moved less than
    ///   M − reach − e along every cut axis). Particles that settle or flow along a cut, or
    ///   deep inside a brick, then cost no redistribution however far they move.
    ///
    /// Every particle then stays with its rank, a little outside its brick.
    fn ghosts_still_cover(&self, sim: &Simulation) -> bool {
        let p = &sim.particles;
        let (pos0, margin) = (&self.since.0, self.since.1);
        let Some(bricks) = self.bricks.as_ref().filter(|_| !self.whole && self.block_keys.is_some()) else {
            // not cut yet
            return false;
        };
        if pos0.len() != p.len() {
            // slots that are not those the ghosts were chosen for
            return false;
        }
        let mi = MinImage::from_boundaries(&sim.boundaries);
        let me = self.rank;
        let cut: Vec<usize> = (0..3).filter(|&a| bricks.dims[a] > 1).collect();
        // one pass, one collective: d (along the cut axes) and e (most particles lie inside
        // their brick: e needs no images for them)
        let own = bricks.shrunk(me, 0.0);
        // particle i's largest displacement along a cut axis since the ghosts were chosen
        let moved_along_cut = |i: usize| {
            let mut d = p.pos[i] - pos0[i];
            mi.apply(&mut d);
            cut.iter().fold(0.0f64, |m, &a| sticky_max(m, d[a].abs()))
        };
        let (moved, out) = self.owned().fold((0.0f64, 0.0f64), |(m, e), i| {
            let x = &p.pos[i];
            let m = sticky_max(m, moved_along_cut(i));
            let inside = cut.iter().all(|&a| x[a] >= own[a].0 && x[a] < own[a].1);
            (m, if inside { e } else { sticky_max(e, bricks.outside(me, x)) })
        });
        let [moved, out] = self.maxima([moved, out]);
        if !(moved.is_finite() && out.is_finite()) {
            // some position is not a number: not covered
            return false;
        }
        let reach = (2.0 * sim.radius_range().1 + sim.contacts.neighbors.skin) * (1.0 + 1e-9);
        if reach + 2.0 * moved <= margin {
            return true;
        }
        let wide = reach + out * (1.0 + 1e-9);
        // a particle this deep inside this rank's brick is within `wide` of no other
        let deep = bricks.shrunk(me, wide);
        let (mut now, mut then) = (Vec::new(), Vec::new());
        let uncovered = self.owned().any(|i| {
            let x = &p.pos[i];
            if cut.iter().all(|&a| x[a] >= deep[a].0 && x[a] < deep[a].1) {
                return false;
            }
            // a brick within `wide` of x now was within `wide` + d of its position then (d its
            // largest displacement along a cut axis): a ghost there while that is within M
            if (wide + moved_along_cut(i)) * (1.0 + 1e-9) <= margin {
                return false;
            }
            let owner = bricks.place(x, wide, &mut now);
            now.push(owner);
            now.retain(|&r| r != me);
            if now.is_empty() {
                return false;
            }
            bricks.place(&pos0[i], margin, &mut then);
            now.iter().any(|r| !then.contains(r))
        });
        !self.any(uncovered)
    }

    /// Take `ghost` as the ghost flags of the slots, and find the runs of the particle pass.
    fn set_ghosts(&mut self, ghost: Vec<bool>) {
        self.pass_runs = pass_runs(&ghost);
        self.ghost = ghost;
    }

    /// Cut the box into bricks by the owned particles' coordinates.
    fn cut(&self, sim: &Simulation, weight: &[f64]) -> Bricks {
        let p = &sim.particles;
        let mut period = [None; 3];
        for b in &sim.boundaries {
            period[b.axis] = Some((b.lo, b.hi));
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for i in self.owned() {
            for a in 0..3 {
                lo[a] = lo[a].min(p.pos[i][a]);
                hi[a] = hi[a].max(p.pos[i][a]);
            }
        }
        let (lo, hi) = self.box_over_ranks(lo, hi);
        let size = [0, 1, 2].map(|a| period[a].map_or((hi[a] - lo[a]).max(0.0), |(l, h)| h - l));
        let dims = brick_dims(self.size, size, period.map(|q| q.is_some()), sim.gravity);
        let owned: Vec<usize> = self.owned().collect();
        let cuts = [0, 1, 2].map(|a| {
            if dims[a] == 1 {
                return vec![f64::NEG_INFINITY, f64::INFINITY];
            }
            let mine = cut_sample(owned.iter().map(|&i| (p.pos[i][a], weight[i])), owned.len());
            let all = if self.whole { mine } else { self.gather_all(&mine) };
            // the outer faces: a periodic axis' interval (its images lie beyond), else open
            quantile_cuts(&all, dims[a], period[a].unwrap_or((f64::NEG_INFINITY, f64::INFINITY)))
        });
        Bricks { dims, cuts, period }
    }

    /// `f()`, its time counted as waiting for other ranks (not as this rank's work).
    fn waiting<T>(&self, f: impl FnOnce() -> T) -> T {
        waiting(&self.waited_ns, f)
    }

    /// Every rank's `mine`, concatenated in rank order, on every rank.
    fn gather_all(&self, mine: &[f64]) -> Vec<f64> {
        let out: Vec<Vec<f64>> = (0..self.size).map(|_| mine.to_vec()).collect();
        self.waiting(|| exchange(&out)).concat()
    }

    /// The first slot of each of this rank's force blocks (and the end): where the whole
    /// scene's blocks, which start at [`Self::find_block_keys`], cut its keys.
    fn block_starts(&self) -> Vec<u32> {
        let keys = &self.key;
        let mut starts = vec![0u32];
        starts.extend(self.block_keys.iter().flatten().map(|&k| keys.partition_point(|&x| x < k) as u32));
        starts.push(keys.len() as u32);
        starts
    }

    /// The first keys of the whole scene's force blocks after the first.
    fn find_block_keys(&self) -> Vec<u64> {
        let n = self.whole_len;
        let block = force_block(n);
        let targets: Vec<u64> = (1..n.div_ceil(block).max(1)).map(|t| (t * block) as u64).collect();
        if self.dense || targets.is_empty() {
            return targets;
        }
        // the key of global index t: the least k with more than t keys ≤ k, by bisection
        let mut mine: Vec<u64> = self.owned().map(|i| self.key[i]).collect();
        mine.sort_unstable();
        let (mut lo, mut hi) = (vec![0u64; targets.len()], vec![u64::MAX; targets.len()]);
        while lo.iter().zip(&hi).any(|(l, h)| l < h) {
            let mid: Vec<u64> = lo.iter().zip(&hi).map(|(&l, &h)| l + (h - l) / 2).collect();
            let count: Vec<u64> = mid.iter().map(|&m| mine.partition_point(|&k| k <= m) as u64).collect();
            let total = self.sum_counts(&count);
            for t in 0..targets.len() {
                if lo[t] < hi[t] {
                    if total[t] > targets[t] {
                        hi[t] = mid[t];
                    } else {
                        lo[t] = mid[t] + 1;
                    }
                }
            }
        }
        lo
    }
}

impl Domain for Decomposition {
    fn size(&self) -> usize {
        self.size
    }

    fn rank(&self) -> usize {
        self.rank
    }

    fn whole_len(&self) -> usize {
        self.whole_len
    }

    fn ranks_here(&self) -> usize {
        self.ranks_here
    }

    fn ghosts(&self) -> &[bool] {
        &self.ghost
    }

    fn pass_runs(&self) -> &[[u32; 2]] {
        &self.pass_runs
    }

    fn wants_redistribute(&self) -> bool {
        self.whole
    }

    fn any(&self, b: bool) -> bool {
        if self.whole {
            return b;
        }
        let mut out = 0u8;
        self.waiting(|| world().all_reduce_into(&(b as u8), &mut out, mpi::collective::SystemOperation::max()));
        out != 0
    }

    fn max(&self, x: f64) -> f64 {
        self.maxima([x])[0]
    }

    fn sum(&self, x: f64) -> f64 {
        if self.whole {
            return x;
        }
        let mut all = vec![0.0; self.size];
        self.waiting(|| world().all_gather_into(&x, &mut all[..]));
        all.iter().sum()
    }

    fn update_ghosts(
        &mut self,
        p: &mut Particles,
        nb: &mut NeighborList,
        mi: &MinImage,
        rotation: bool,
        stale: Option<bool>,
    ) -> Option<bool> {
        if self.whole {
            return None;
        }
        self.update_ghost_states(p, nb, mi, rotation, stale, false)
    }

    fn reorder(&mut self, sim: &mut Simulation) {
        if self.whole {
            // every rank holds the scene in its serial order: sort it as the serial run does
            if sim.particles.len() >= crate::pipeline::REORDER_MIN_PARTICLES {
                sim.sort_by_cell();
            }
            return;
        }
        if self.whole_len < crate::pipeline::REORDER_MIN_PARTICLES {
            return;
        }
        let p = &sim.particles;
        let (lo, hi) = self.owned_box_over_ranks(&p.pos);
        let (_, r_max) = sim.radius_range();
        // every particle held here takes its new key, a ghost from its owner's state (so every
        // ghost is brought up to date first), and its place in the new key order here: the
        // owners and the ghosts stay where they are
        let mi = MinImage::from_boundaries(&sim.boundaries);
        let rotation = sim.contacts.model.rotation;
        self.update_ghost_states(&mut sim.particles, &mut sim.contacts.neighbors, &mi, rotation, None, true);
        let p = &sim.particles;
        {
            let key = crate::neighbor::cell_key((lo, hi), self.whole_len, &sim.boundaries, 2.0 * r_max);
            for (i, k) in self.key.iter_mut().enumerate() {
                *k = key(&p.pos[i], p.id[i]);
            }
        }
        let mut order: Vec<u32> = (0..p.len() as u32).collect();
        order.sort_unstable_by_key(|&i| self.key[i as usize]);
        let parallel = sim.parallel.over_particles(p.len());
        sim.permute_storage(&order, parallel);
        let mut new_of_old = vec![0u32; order.len()];
        for (j, &i) in order.iter().enumerate() {
            new_of_old[i as usize] = j as u32;
        }
        // the keys (each particle's own: no two are the same) in the order they sorted
        self.key.sort_unstable();
        self.set_ghosts(order.iter().map(|&i| self.ghost[i as usize]).collect());
        if self.since.0.len() == order.len() {
            self.since.0 = order.iter().map(|&i| self.since.0[i as usize]).collect();
        }
        // who updates whose ghosts, in the new key order on both sides
        for lists in [&mut self.send, &mut self.recv, &mut self.send_active, &mut self.recv_active] {
            for slots in lists.iter_mut() {
                slots.iter_mut().for_each(|i| *i = new_of_old[*i as usize]);
                slots.sort_unstable();
            }
        }
        self.dense = false;
        self.block_keys = Some(self.find_block_keys());
        sim.contacts.neighbors.fixed_blocks = Some(self.block_starts());
        // the lists are rebuilt, from what is here where the ghosts still cover
        sim.contacts.neighbors.invalidate();
        if self.trace {
            trace_line(format_args!("step {} rank {}: reordered in place", sim.steps, self.rank));
        }
    }

    fn redistribute(&mut self, sim: &mut Simulation) {
        let t0 = std::time::Instant::now();
        // the skin of the lists to come
        sim.adapt_skin();
        // uneven times cut the bricks again, which redistributes
        let recut = self.uneven_times(sim);
        let how = if !recut && self.ghosts_still_cover(sim) {
            // nothing moves between the ranks: the lists are rebuilt from what is here, every
            // ghost first brought up to date
            let mi = MinImage::from_boundaries(&sim.boundaries);
            let rotation = sim.contacts.model.rotation;
            self.update_ghost_states(&mut sim.particles, &mut sim.contacts.neighbors, &mi, rotation, None, true);
            sim.rebuild_lists(&mi, &self.ghost);
            "rebuilt the lists"
        } else {
            self.redistribute_inner(sim, recut);
            "redistributed"
        };
        self.agree_drift_velocity(sim);
        self.choose_active_ghosts(sim);
        if self.trace {
            let v = sim.contacts.neighbors.drift_velocity();
            // the waits say which rank is the slower one, and by how much
            trace_line(format_args!(
                "step {} rank {}: {how} in {:.3} ms, lists age beyond a drift of ({:.4}, {:.4}, {:.4}) m/s; \
                 waited for other ranks {:.3} s of the {:.3} s since the bricks were cut",
                sim.steps,
                self.rank,
                t0.elapsed().as_secs_f64() * 1e3,
                v.x,
                v.y,
                v.z,
                self.waited_ns.load(Relaxed) as f64 * 1e-9,
                self.clock.elapsed().as_secs_f64()
            ));
        }
    }

    fn gather(&mut self, sim: &Simulation) -> Option<Simulation> {
        if self.whole {
            return (self.rank == 0).then(|| sim.clone());
        }
        self.assemble(sim, false)
    }

    fn make_whole(&mut self, sim: &mut Simulation) {
        if self.whole {
            return;
        }
        let mut whole = self.assemble(sim, true).expect("every rank assembles the scene");
        whole.radius_whole = None;
        *sim = whole;
        let n = sim.particles.len();
        self.whole = true;
        self.set_ghosts(vec![false; n]);
        self.key = (0..n as u64).collect();
        self.dense = true;
        self.block_keys = None;
    }
}

impl Decomposition {
    /// [`Domain::update_ghosts`] for the ghosts some pair of this rank's list reads (or for
    /// all of them, with `all`).
    fn update_ghost_states(
        &mut self,
        p: &mut Particles,
        nb: &mut NeighborList,
        mi: &MinImage,
        rotation: bool,
        stale: Option<bool>,
        all: bool,
    ) -> Option<bool> {
        let (send, recv) = if all { (&self.send, &self.recv) } else { (&self.send_active, &self.recv_active) };
        // a message to every other rank: the first word of each carries `stale`
        let flag = stale.filter(|_| self.all_neighbours);
        // ω travels where it is integrated (the model is the same on every rank)
        let spin = rotation;
        let words = if spin { 9 } else { 6 };
        if spin {
            p.store_spin();
        }
        // the buffers live from step to step: a step allocates nothing
        let (out, got) = (&mut self.ghost_out, &mut self.ghost_in);
        out.resize_with(self.size, Vec::new);
        got.resize_with(self.size, Vec::new);
        let head = flag.is_some() as usize;
        for (b, slots) in out.iter_mut().zip(send) {
            b.clear();
            if let Some(f) = flag
                && !slots.is_empty()
            {
                b.push(f as u8 as f64);
            }
            for &i in slots {
                let i = i as usize;
                b.extend_from_slice(p.pos[i].as_slice());
                b.extend_from_slice(p.vel[i].as_slice());
                if spin {
                    b.extend_from_slice(p.ang_vel[i].as_slice());
                }
            }
        }
        for (b, slots) in got.iter_mut().zip(recv) {
            b.resize(if slots.is_empty() { 0 } else { head + slots.len() * words }, 0.0);
        }
        waiting(&self.waited_ns, || exchange_with_neighbours(out, got));
        let mut newly = false;
        let mut any = flag;
        for (slots, b) in recv.iter().zip(got.iter()) {
            if let (Some(a), Some(&w)) = (any.as_mut(), b.first()) {
                *a |= w != 0.0;
            }
            let b = b.get(head..).unwrap_or_default();
            for (&i, w) in slots.iter().zip(b.chunks_exact(words)) {
                let i = i as usize;
                let x = vec3(&w[0..3]);
                // its owner's periodic boundary moved it by a period: as if wrapped here (its
                // pairs take the minimum image, its displacement is measured through it)
                if mi.any()
                    && mi.near_half_period(&(x - p.pos[i]), 0.0)
                    && let Some(f) = nb.wrapped.get_mut(i)
                    && !*f
                {
                    *f = true;
                    newly = true;
                }
                p.pos[i] = x;
                p.vel[i] = vec3(&w[3..6]);
                if spin {
                    p.ang_vel[i] = vec3(&w[6..9]);
                }
            }
        }
        if newly {
            nb.refresh_wrapped_list();
        }
        any
    }

    /// The lists' common drift velocity v̄ after a build, the same on every rank (collective):
    /// the midrange of the ranks' own particles' velocities. Every rank then checks
    /// |Δx_i − v̄ τ| for its own particles, so the pairs across ranks, too, have closed in by
    /// at most twice the allowance.
    fn agree_drift_velocity(&self, sim: &mut Simulation) {
        let (lo, hi) = self.owned_box_over_ranks(&sim.particles.vel);
        sim.contacts.neighbors.common_velocity = crate::neighbor::midrange(Vec3::from(lo), Vec3::from(hi));
    }

    /// The ghosts to update each step: those in some pair of this rank's new list (the others
    /// are out of every owned particle's reach until the next rebuild, which brings them up to
    /// date first). Each rank tells the owners which of their ghosts it reads (collective).
    fn choose_active_ghosts(&mut self, sim: &Simulation) {
        let mut read = vec![false; sim.particles.len()];
        for pr in &sim.contacts.neighbors.pairs {
            for &i in pr {
                read[i as usize] = true;
            }
        }
        // per owner, the places in its list (both sides' lists are in key order) that are read
        let wanted: Vec<Vec<f64>> = self
            .recv
            .iter()
            .map(|slots| {
                let places = slots.iter().enumerate().filter(|&(_, &i)| read[i as usize]);
                places.map(|(k, _)| word(k as u64)).collect()
            })
            .collect();
        self.recv_active =
            self.recv.iter().map(|slots| slots.iter().copied().filter(|&i| read[i as usize]).collect()).collect();
        let asked = self.waiting(|| exchange(&wanted));
        self.send_active = self
            .send
            .iter()
            .zip(&asked)
            .map(|(slots, places)| places.iter().map(|&k| slots[unword(k) as usize]).collect())
            .collect();
        // whether each rank updates ghosts of every other (then a ghost update can carry the
        // ranks' flags: no collective needed)
        let me = self.rank;
        let others = |lists: &[Vec<u32>]| lists.iter().enumerate().all(|(r, l)| r == me || !l.is_empty());
        let mine = others(&self.send_active) && others(&self.recv_active);
        self.all_neighbours = !self.any(!mine);
    }

    /// Whether the bricks were cut long enough ago ([`REBALANCE_EVERY`] steps) for the ranks'
    /// measured times to say how to cut them again (the same on every rank).
    fn timed(&self, sim: &Simulation) -> bool {
        !self.whole && self.bricks.is_some() && sim.steps >= self.cut_step + REBALANCE_EVERY
    }

    /// This rank's seconds of work since the last cut: its time less its waiting for others.
    fn busy(&self) -> f64 {
        self.clock.elapsed().as_secs_f64() - self.waited_ns.load(Relaxed) as f64 * 1e-9
    }

    /// Whether the ranks' measured times ask for a new cut (collective where [`Self::timed`]):
    /// some rank's exceeds the mean by [`REBALANCE_TIMED`] (or always, where some rank has
    /// `DEM_MPI_RECUT`: the ranks decide alike from the same gathered words).
    fn uneven_times(&self, sim: &Simulation) -> bool {
        if !self.timed(sim) {
            return false;
        }
        let all = self.gather_all(&[self.busy(), f64::from(u8::from(self.recut_always))]);
        let busy: Vec<f64> = all.iter().step_by(2).copied().collect();
        all.iter().skip(1).step_by(2).any(|&f| f != 0.0) || uneven(&busy, REBALANCE_TIMED)
    }

    /// [`Domain::redistribute`], the bricks cut again by the measured times with `recut`.
    fn redistribute_inner(&mut self, sim: &mut Simulation, recut: bool) {
        let me = self.rank;

        let n = sim.particles.len();
        if self.whole {
            // the scene held whole is in its serial storage order, whatever was added to it
            self.set_ghosts(vec![false; n]);
            self.key = (0..n as u64).collect();
            self.dense = true;
            self.block_keys = None;
        }
        let p = &sim.particles;
        // the whole scene's radii, count and ids
        let (mut r_lo, mut r_hi) = (f64::INFINITY, 0.0f64);
        let mut count = 0u64;
        for i in self.owned() {
            r_lo = r_lo.min(p.radius[i]);
            r_hi = r_hi.max(p.radius[i]);
            count += 1;
        }
        let (lo, hi) = self.box_over_ranks([r_lo, 0.0, 0.0], [r_hi, 0.0, 0.0]);
        sim.radius_whole = Some(if count == 0 && lo[0].is_infinite() { (0.0, 0.0) } else { (lo[0], hi[0]) });
        self.whole_len = self.sum_counts(&[count])[0] as usize;
        // the ghost layer the lists need, and a slack for the next rebuilds
        let skin = sim.contacts.neighbors.skin;
        let margin = (2.0 * sim.radius_range().1 + skin) * (1.0 + 1e-9) + GHOST_SLACK * skin;
        // the work of a particle: its pass, and its share of the candidate pairs' pass (a
        // touching pair costs more: its force, with friction its springs and torques)
        let mut weight = vec![PARTICLE_WORK; n];
        let c = &sim.contacts;
        for (k, pr) in c.neighbors.pairs.iter().enumerate() {
            let work = if c.pair_touch.get(k).copied().unwrap_or(false) { CONTACT_WORK } else { 1.0 };
            for i in pr {
                if let Some(w) = weight.get_mut(*i as usize) {
                    *w += 0.5 * work;
                }
            }
        }
        // each rank's work: its particles' weights (the first cut had no pairs to weigh by) or,
        // once it has stepped its brick for a while, the seconds it computed since the cut
        let load: f64 = self.owned().map(|i| weight[i]).sum();
        let timed = self.timed(sim);
        let rebalance = match &self.bricks {
            None => true,
            Some(_) => recut || (!self.weighed && uneven(&self.gather_all(&[load]), REBALANCE)),
        };
        if rebalance {
            if timed && load > 0.0 {
                // a particle's share of its rank's measured time: the weights say which of a
                // rank's particles cost more, the clock what a rank's weight costs
                let scale = self.busy() / load;
                weight.iter_mut().for_each(|w| *w *= scale);
            }
            self.bricks = Some(self.cut(sim, &weight));
            if self.trace && self.rank == 0 {
                let how = if timed { "by the ranks' measured time" } else { "by the work estimate" };
                let cuts = self.bricks.as_ref().map(|b| b.cuts.clone());
                trace_line(format_args!("step {}: bricks cut {how}: {cuts:?}", sim.steps));
            }
            self.clock = std::time::Instant::now();
            self.waited_ns.store(0, Relaxed);
            // every rank decides alike; a cut by the measured times is not checked again by
            // the estimate, even where the pairs were let go (a memory reorder in this step)
            let paired = self.any(!sim.contacts.neighbors.pairs.is_empty());
            self.weighed = timed || paired;
            self.cut_step = sim.steps;
        }
        let bricks = self.bricks.clone().expect("cut above");
        let p = &sim.particles;
        let c = &sim.contacts;

        // what stays here (slot, as ghost) and what goes where
        let mut keep: Vec<(usize, bool)> = Vec::new();
        let mut out: Vec<Message> = (0..self.size).map(|_| Message::default()).collect();
        let mut owner_of = vec![usize::MAX; n];
        let mut targets = Vec::new();
        // per rank, the slots staying here whose ghosts it will hold
        let mut send_old: Vec<Vec<u32>> = vec![Vec::new(); self.size];
        for i in self.owned() {
            let o = bricks.place(&p.pos[i], margin, &mut targets);
            owner_of[i] = o;
            let inv = (p.inv_mass[i], p.inv_inertia[i]);
            if o == me {
                keep.push((i, false));
                for &s in &targets {
                    send_old[s].push(i as u32);
                }
            } else if !self.whole {
                put_particle(&mut out[o].particles, p, i, self.key[i], inv);
            }
            for &s in &targets {
                if s == me {
                    keep.push((i, true));
                } else if !self.whole {
                    put_particle(&mut out[s].particles, p, i, self.key[i], inv);
                }
            }
        }
        // the springs of the touching pairs: kept here by ids, and sent with a particle that
        // changes owner
        let mut springs: Vec<(u32, u32, History)> = Vec::new();
        if c.model.friction {
            let touching = (c.neighbors.pairs.iter().enumerate())
                .filter(|&(k, _)| c.pair_touch.get(k).copied().unwrap_or(false))
                .filter_map(|(k, pr)| Some((pr[0] as usize, pr[1] as usize, c.pair_hist.get(k)?)));
            // and those kept by ids across a memory reorder of this step (the list follows it)
            let by_ids = c.pending_pair_history.iter().filter_map(|(&(ia, ib), h)| {
                let (a, b) = (*p.index_of.get(ia as usize)?, *p.index_of.get(ib as usize)?);
                (a != u32::MAX && b != u32::MAX).then_some((a as usize, b as usize, *h))
            });
            for (a, b, h) in touching.chain(by_ids) {
                if a >= n || b >= n {
                    continue;
                }
                let (oa, ob) = (owner_of[a], owner_of[b]);
                if oa == usize::MAX && ob == usize::MAX {
                    // between two ghosts: not this rank's to know
                    continue;
                }
                let ids = (p.id[a], p.id[b]);
                springs.push((ids.0, ids.1, h));
                if !self.whole {
                    for o in [oa, ob] {
                        if o != usize::MAX && o != me {
                            put_spring(&mut out[o].springs, ids, &h);
                        }
                    }
                }
            }
        }
        let mut walls: Vec<(u32, WallContact)> = Vec::new();
        for wc in &c.wall_contacts {
            let i = wc.particle as usize;
            if i >= n || owner_of[i] == usize::MAX {
                continue;
            }
            if owner_of[i] == me {
                walls.push((p.id[i], *wc));
            } else if !self.whole {
                put_wall(&mut out[owner_of[i]].walls, p.id[i], wc);
            }
        }
        let packed: Vec<Vec<f64>> = if self.whole { Vec::new() } else { out.iter().map(Message::pack).collect() };
        let got = if self.whole { Vec::new() } else { self.waiting(|| exchange(&packed)) };

        // the new local set, in key order: what stays (already in key order) merged with what
        // arrived
        let mut records: Vec<(Record, bool)> = Vec::new();
        for b in &got {
            let [parts, spring_part, wall_part] = Message::sections(b);
            for w in parts.chunks_exact(PARTICLE_WORDS) {
                let r = Record(w);
                let ghost = bricks.owner(&r.pos()) != me;
                records.push((r, ghost));
            }
            for w in spring_part.chunks_exact(SPRING_WORDS) {
                let ((a, b), h) = get_spring(w);
                springs.push((a, b, h));
            }
            walls.extend(wall_part.chunks_exact(WALL_WORDS).map(get_wall));
        }
        if self.trace {
            let arrived = got.iter().map(|b| Message::sections(b)[0].len() / PARTICLE_WORDS).sum::<usize>();
            let owned_before = self.owned().count();
            trace_line(format_args!(
                "step {} rank {me}: owned {owned_before} -> {}, arrived {arrived} (owned and ghosts), kept {}",
                sim.steps,
                keep.iter().filter(|(_, g)| !g).count() + records.iter().filter(|(_, g)| !g).count(),
                keep.len()
            ));
        }
        records.sort_unstable_by_key(|(r, _)| r.key());
        // what stays is in storage order, which is key order (a sort of a sorted run is one
        // pass)
        keep.sort_by_key(|&(i, _)| self.key[i]);
        let (q, key, ghost, from_old) = merge_particles(p, &self.key, &keep, &records, self.id_bound);
        self.key = key;
        self.set_ghosts(ghost);
        drop(records);

        // who updates whose ghosts, in key order on both sides: what stayed sends where it did
        // above, what arrived to stay is placed now
        let mut new_of_old = vec![u32::MAX; n];
        for (j, &i) in from_old.iter().enumerate() {
            if i != u32::MAX && !self.ghost[j] {
                new_of_old[i as usize] = j as u32;
            }
        }
        self.send = send_old.iter().map(|slots| slots.iter().map(|&i| new_of_old[i as usize]).collect()).collect();
        self.recv = vec![Vec::new(); self.size];
        for (i, (&g, &old)) in self.ghost.iter().zip(&from_old).enumerate() {
            if g {
                self.recv[bricks.owner(&q.pos[i])].push(i as u32);
            } else if old == u32::MAX {
                bricks.place(&q.pos[i], margin, &mut targets);
                for &s in &targets {
                    self.send[s].push(i as u32);
                }
            }
        }
        for slots in &mut self.send {
            slots.sort_unstable();
        }
        self.whole = false;
        if self.block_keys.is_none() {
            self.block_keys = Some(self.find_block_keys());
        }
        let starts = self.block_starts();

        // the contact state follows the particles: springs by ids, wall contacts re-indexed
        let c = &mut sim.contacts;
        for (id, wc) in &mut walls {
            wc.particle = q.index_of[*id as usize];
        }
        let mut wall_contacts: Vec<WallContact> = walls.into_iter().map(|(_, wc)| wc).collect();
        wall_contacts.sort_unstable_by_key(|wc| (wc.particle, wc.wall));
        c.wall_contacts = wall_contacts;
        c.prev_wall_contacts.clear();
        // the list's buffers stay for the next build (a fresh allocation is a page fault a page)
        c.neighbors.invalidate();
        c.forget_pair_records();
        c.neighbors.fixed_blocks = Some(starts);
        c.neighbors.uniform_allowances = true;
        // the springs by the new storage indices, P < I (a pair whose order flipped in a memory
        // reorder is seen from the other side: its springs point the other way), sorted
        let mut carried: Vec<([u32; 2], History)> = springs
            .into_iter()
            .filter_map(|(a, b, h)| {
                let (ia, ib) = (*q.index_of.get(a as usize)?, *q.index_of.get(b as usize)?);
                if ia == u32::MAX || ib == u32::MAX {
                    return None;
                }
                Some(if ia < ib {
                    ([ia, ib], h)
                } else {
                    ([ib, ia], History { sliding: -h.sliding, rolling: -h.rolling, torsion: -h.torsion })
                })
            })
            .collect();
        carried.sort_unstable_by_key(|e| e.0);
        carried.dedup_by_key(|e| e.0);
        self.since = (q.pos.clone(), margin);
        sim.particles = q;
        let mi = MinImage::from_boundaries(&sim.boundaries);
        sim.rebuild_lists_carrying(&mi, carried, &self.ghost);
    }

    /// The whole scene from every rank's own particles and contacts, on rank 0 (or on every
    /// rank with `all`): in the serial storage order, with the contacts of the last evaluation
    /// as the serial evaluation left them (the touching pairs only) and the walls' force sums.
    /// Its neighbour list is no list to step with: the next evaluation rebuilds it.
    fn assemble(&mut self, sim: &Simulation, all: bool) -> Option<Simulation> {
        let p = &sim.particles;
        let c = &sim.contacts;
        let mut m = Message::default();
        for i in self.owned() {
            put_particle(&mut m.particles, p, i, self.key[i], (p.inv_mass[i], p.inv_inertia[i]));
        }
        // the touching pairs whose P is here: ids, force on P, torques, springs
        let friction = c.model.friction;
        let mut pairs: Vec<f64> = Vec::new();
        for (k, pr) in c.neighbors.pairs.iter().enumerate() {
            let (a, b) = (pr[0] as usize, pr[1] as usize);
            if self.ghost[a] || !c.pair_touch.get(k).copied().unwrap_or(false) {
                continue;
            }
            put_spring(&mut pairs, (p.id[a], p.id[b]), &c.pair_hist.get(k).unwrap_or_default());
            pairs.extend_from_slice(c.pair_force[k].as_slice());
            let t = if friction { c.pair_torque[k] } else { [Vec3::zeros(); 2] };
            pairs.extend(t[0].iter().chain(t[1].iter()));
        }
        for wc in &c.wall_contacts {
            let i = wc.particle as usize;
            if !self.ghost[i] {
                put_wall(&mut m.walls, p.id[i], wc);
            }
        }
        let mut packed = m.pack();
        packed.extend(pairs);
        let mut out = vec![Vec::new(); self.size];
        if all {
            out.fill(packed);
        } else {
            out[0] = packed;
        }
        let got = self.waiting(|| exchange(&out));
        if self.rank != 0 && !all {
            return None;
        }
        // the whole scene in the serial order, its contacts as the serial evaluation left them
        let mut records: Vec<Record> = Vec::new();
        let mut springs: Vec<(u32, u32, History, Vec3, [Vec3; 2])> = Vec::new();
        let mut walls: Vec<(u32, WallContact)> = Vec::new();
        for b in &got {
            let [parts, _, wall_part] = Message::sections(b);
            records.extend(parts.chunks_exact(PARTICLE_WORDS).map(Record));
            walls.extend(wall_part.chunks_exact(WALL_WORDS).map(get_wall));
            let used = 3 + parts.len() + wall_part.len();
            for w in b[used..].chunks_exact(SPRING_WORDS + 9) {
                let ((ia, ib), h) = get_spring(w);
                let f = vec3(&w[SPRING_WORDS..SPRING_WORDS + 3]);
                let t = [vec3(&w[SPRING_WORDS + 3..SPRING_WORDS + 6]), vec3(&w[SPRING_WORDS + 6..SPRING_WORDS + 9])];
                springs.push((ia, ib, h, f, t));
            }
        }
        records.sort_unstable_by_key(Record::key);
        let arrived: Vec<(Record, bool)> = records.into_iter().map(|r| (r, false)).collect();
        let (q, ..) = merge_particles(p, &[], &[], &arrived, self.id_bound);
        let mut whole = sim.clone();
        whole.domain = Default::default();
        whole.radius_whole = None;
        let wc = &mut whole.contacts;
        wc.neighbors = Default::default();
        wc.neighbors.skin = c.neighbors.skin;
        let index = |id: u32| q.index_of[id as usize];
        let mut list: Vec<([u32; 2], History, Vec3, [Vec3; 2])> =
            springs.into_iter().map(|(ia, ib, h, f, t)| ([index(ia), index(ib)], h, f, t)).collect();
        list.sort_unstable_by_key(|e| e.0);
        wc.neighbors.pairs = list.iter().map(|e| e.0).collect();
        wc.pair_touch = vec![true; list.len()];
        wc.pair_force = list.iter().map(|e| e.2).collect();
        wc.pair_torque = if friction { list.iter().map(|e| e.3).collect() } else { Vec::new() };
        wc.pair_hist = if friction {
            let mut h = PairSprings::default();
            h.refill(c.model.rolling, list.len(), |k| list[k].1);
            h
        } else {
            PairSprings::default()
        };
        let mut wall_contacts: Vec<WallContact> = walls
            .into_iter()
            .map(|(id, mut w)| {
                w.particle = index(id);
                w
            })
            .collect();
        wall_contacts.sort_unstable_by_key(|w| (w.particle, w.wall));
        wc.wall_contacts = wall_contacts;
        wc.prev_wall_contacts.clear();
        wc.pending_pair_history.clear();
        wc.records_deferred = false;
        whole.particles = q;
        whole.sum_wall_forces();
        Some(whole)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ParticleData;

    /// Two ranks of 40000 and 20000 particles of equal weight, side by side along x, sample at
    /// strides 3 and 2: the cut between two bricks must fall where the 30000th particle lies,
    /// as if every particle had been counted (samples of weight 1 put it at the 35000th).
    #[test]
    fn ranks_that_sample_at_different_strides_are_weighed_alike() {
        let a: Vec<(f64, f64)> = (0..40000).map(|i| (i as f64 / 40000.0, 1.0)).collect();
        let b: Vec<(f64, f64)> = (0..20000).map(|i| (1.0 + i as f64 / 20000.0, 1.0)).collect();
        let mut all = cut_sample(a.iter().copied(), a.len());
        all.extend(cut_sample(b.iter().copied(), b.len()));
        assert!(all.len() / 2 < 30000, "the ranks sample their particles, not count them");
        let c = quantile_cuts(&all, 2, (f64::NEG_INFINITY, f64::INFINITY));
        assert_eq!(c.len(), 3);
        assert!((c[1] - 0.75).abs() < 1e-3, "cut at {}", c[1]);
        // weights count too: the second rank's particles weighing 3 move the cut into it
        let heavy: Vec<(f64, f64)> = b.iter().map(|&(x, _)| (x, 3.0)).collect();
        let mut all = cut_sample(a.iter().copied(), a.len());
        all.extend(cut_sample(heavy.iter().copied(), heavy.len()));
        let c = quantile_cuts(&all, 2, (0.0, 2.0));
        assert_eq!((c[0], c[2]), (0.0, 2.0));
        assert!((c[1] - (1.0 + 1.0 / 6.0)).abs() < 1e-3, "cut at {}", c[1]);
    }

    /// Particles in layers at y = 0.5, 1.5, …, 9.5 (a lattice, as a scene starts): two bricks
    /// of five layers each, cut in the gap at 5, not on the sixth layer (a brick taking the gap
    /// gains particles as the lattice loosens).
    #[test]
    fn a_cut_falls_between_two_layers() {
        let layers: Vec<(f64, f64)> = (0..1000).map(|i| ((i % 10) as f64 + 0.5, 1.0)).collect();
        let c = quantile_cuts(&cut_sample(layers.iter().copied(), layers.len()), 2, (0.0, 10.0));
        assert_eq!(c, [0.0, 5.0, 10.0]);
    }

    fn particles(n: usize, x0: f64) -> Particles {
        let mut p = Particles::default();
        for i in 0..n {
            let d = ParticleData { position: Vec3::new(x0 + i as f64, 0.0, 0.0), radius: 0.5, ..Default::default() };
            p.push(&d, 2.0, 3.0);
        }
        p
    }

    /// What stays and what arrived interleave by key; a ghost gets inverse mass and inertia 0;
    /// each slot says where it came from, and `index_of` finds every id.
    #[test]
    fn a_merge_interleaves_by_key_and_zeroes_the_ghosts_inverses() {
        let old = particles(4, 0.0);
        let keys = [10, 20, 30, 40];
        // slots 0 and 2 stay (2 as a ghost); two records arrive, keys 15 (owned) and 35 (ghost)
        let sent = particles(6, 100.0);
        let mut words = Vec::new();
        for (i, key) in [(4, 15), (5, 35)] {
            put_particle(&mut words, &sent, i, key, (sent.inv_mass[i], sent.inv_inertia[i]));
        }
        let arrived: Vec<(Record, bool)> =
            words.chunks_exact(PARTICLE_WORDS).zip([false, true]).map(|(w, g)| (Record(w), g)).collect();
        let (q, key, ghost, from_old) = merge_particles(&old, &keys, &[(0, false), (2, true)], &arrived, 6);
        assert_eq!(key, [10, 15, 30, 35]);
        assert_eq!(ghost, [false, false, true, true]);
        assert_eq!(from_old, [0, u32::MAX, 2, u32::MAX]);
        assert_eq!(q.id, [0, 4, 2, 5]);
        assert_eq!(q.pos.iter().map(|x| x.x).collect::<Vec<_>>(), [0.0, 104.0, 2.0, 105.0]);
        assert_eq!(q.inv_mass, [0.5, 0.5, 0.0, 0.0]);
        assert_eq!(q.inv_inertia[..2], [1.0 / 3.0; 2]);
        assert_eq!(q.inv_inertia[2..], [0.0; 2]);
        for (slot, &id) in q.id.iter().enumerate() {
            assert_eq!(q.index_of[id as usize], slot as u32);
        }
        assert_eq!(q.index_of[1], u32::MAX);
    }

    /// The particle pass covers every owned slot and no ghost outside a short gap.
    #[test]
    fn pass_runs_join_owned_runs_across_short_gaps_of_ghosts_only() {
        let flags = |pattern: &str| pattern.chars().map(|c| c == 'g').collect::<Vec<bool>>();
        assert_eq!(pass_runs(&flags("")), Vec::<[u32; 2]>::new());
        assert_eq!(pass_runs(&flags("gggg")), Vec::<[u32; 2]>::new());
        assert_eq!(pass_runs(&flags("oooo")), [[0, 4]]);
        // a cell a cut crosses: owned and ghost slots interleaved, one run
        assert_eq!(pass_runs(&flags("ggogoggo")), [[2, 8]]);
        // a slab of ghosts longer than the gap stays out
        let slab = format!("oo{}oo", "g".repeat(PASS_GAP + 1));
        assert_eq!(pass_runs(&flags(&slab)), [[0, 2], [PASS_GAP as u32 + 3, PASS_GAP as u32 + 5]]);
        let gap = format!("oo{}oog", "g".repeat(PASS_GAP));
        assert_eq!(pass_runs(&flags(&gap)), [[0, PASS_GAP as u32 + 4]]);
    }

    /// Bricks across a periodic x of [0, 10) cut at 5, y not cut, z cut at `z_cuts`.
    fn periodic_x_cut_at_5(z_cuts: &[f64]) -> Bricks {
        let open = |inner: &[f64]| [&[f64::NEG_INFINITY][..], inner, &[f64::INFINITY]].concat();
        Bricks {
            dims: [2, 1, z_cuts.len() + 1],
            cuts: [vec![0.0, 5.0, 10.0], open(&[]), open(z_cuts)],
            period: [Some((0.0, 10.0)), None, None],
        }
    }

    /// Two bricks across a periodic x of [0, 10) cut at 5: a particle near either face of its
    /// brick (the cut, or the periodic end) is a ghost of the other rank; one in the middle is
    /// nobody's.
    #[test]
    fn ghosts_go_to_the_bricks_whose_faces_they_are_near_periodic_images_included() {
        let b = periodic_x_cut_at_5(&[]);
        let mut out = Vec::new();
        for (x, owner, ghost_of) in
            [(2.5, 0, None), (4.5, 0, Some(1)), (0.5, 0, Some(1)), (9.5, 1, Some(0)), (5.2, 1, Some(0))]
        {
            let p = Vec3::new(x, 0.0, 0.0);
            assert_eq!(b.owner(&p), owner, "x = {x}");
            assert_eq!(b.place(&p, 1.0, &mut out), owner, "x = {x}");
            assert_eq!(out, ghost_of.into_iter().collect::<Vec<_>>(), "x = {x}");
            // the full search agrees with the shortcut for the particles inside
            b.ghost_ranks(&p, 1.0, owner, &mut out);
            assert_eq!(out, ghost_of.into_iter().collect::<Vec<_>>(), "x = {x}");
        }
    }

    /// A position inside a brick shrunk by a margin (the shortcut of
    /// [`Decomposition::ghosts_still_cover`]) lies within that margin of no other brick, and
    /// the shrunk brick is no smaller than it must be (here, where every face of a brick is
    /// another's, outside it some other brick is near). The near ranks are those a brick by
    /// brick search finds.
    #[test]
    fn deep_inside_a_shrunk_brick_no_other_brick_is_near() {
        let b = periodic_x_cut_at_5(&[3.0]);
        let mut out = Vec::new();
        let (mut deep, mut near) = (0, 0);
        // 3: wider than half a brick along x, so that the images' ranges overlap
        for margin in [0.8, 3.0] {
            for i in 0..40 {
                for k in -10..50 {
                    let x = Vec3::new(i as f64 * 0.25 + 0.1, 7.0, k as f64 * 0.25 + 0.1);
                    let rank = b.owner(&x);
                    let s = b.shrunk(rank, margin);
                    assert_eq!(s[1], (f64::NEG_INFINITY, f64::INFINITY), "y is not cut");
                    b.ghost_ranks(&x, margin, rank, &mut out);
                    // every rank whose brick, widened, holds an image of x along each axis
                    let naive: Vec<usize> = (0..4)
                        .filter(|&r| r != rank)
                        .filter(|&r| {
                            let ix = b.brick(r);
                            (0..3).all(|a| {
                                let (lo, hi) = (b.cuts[a][ix[a]] - margin, b.cuts[a][ix[a] + 1] + margin);
                                let l = b.period[a].map_or(0.0, |(l, h)| h - l);
                                [x[a], x[a] - l, x[a] + l].iter().any(|&y| y >= lo && y < hi)
                            })
                        })
                        .collect();
                    assert_eq!(out, naive, "{x:?}");
                    let inside = [0, 2].iter().all(|&a| x[a] >= s[a].0 && x[a] < s[a].1);
                    // every face here is another brick's: outside the shrunk brick, one is near
                    assert_eq!(inside, out.is_empty(), "{x:?} of rank {rank}, near {out:?}");
                    if inside { deep += 1 } else { near += 1 }
                }
            }
        }
        assert!(deep > 100 && near > 100, "{deep} deep, {near} near");
        // a NaN sticks in the maximum, wherever it comes
        assert!(sticky_max(sticky_max(0.0, f64::NAN), 2.0).is_nan());
        assert!(sticky_max(f64::NAN, 2.0).is_nan());
        assert_eq!(sticky_max(sticky_max(0.0, 2.0), 1.0), 2.0);
    }

    /// How far a particle lies outside a brick: along the cut axes only (a particle far up an
    /// axis that is not cut is inside), through the nearest periodic image.
    #[test]
    fn outside_a_brick_counts_the_cut_axes_and_the_nearest_image() {
        let b = periodic_x_cut_at_5(&[3.0]);
        // ranks: (x brick, z brick) → 2 x + z
        for (rank, x, want) in [
            (0, Vec3::new(2.0, 1e6, -7.0), 0.0),
            (0, Vec3::new(5.5, 0.0, 2.0), 0.5),
            // x = 9 is 1 below the brick [0, 5) through the image at −1
            (0, Vec3::new(9.0, 0.0, 2.0), 1.0),
            (0, Vec3::new(1.0, 0.0, 4.5), 1.5),
            (1, Vec3::new(1.0, 0.0, 2.0), 1.0),
            (3, Vec3::new(9.75, -1e6, 3.0), 0.0),
            (3, Vec3::new(0.5, 0.0, 1.0), 2.0),
        ] {
            assert_eq!(b.outside(rank, &x), want, "rank {rank} x {x:?}");
            assert_eq!(b.outside(b.owner(&x), &x), 0.0);
        }
    }
}
