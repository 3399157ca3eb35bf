//! Neighbour search: a Verlet list of candidate pairs built on a cell grid.
//!
//! Each particle has a displacement allowance h_i: skin/2, or in a flow of skewed speeds (a fast
//! stream beside a slow bulk) skin/2 for the fastest particle and less, in proportion to their
//! speeds, for slower ones (`allowances`, below). Pairs closer than (r_i + h_i) + (r_j + h_j) are kept;
//! the list stays valid until some particle has moved more than its h_i since the build (then no
//! pair can have come into contact unseen). With uniform allowances what counts for the pairs is
//! each particle's displacement beyond a drift U common to all, |Δx_i − U|: a chute's flow
//! carries its particles along together, and its list lasts about twice as many steps
//! (chute-64000: 17 builds in 1000 steps instead of 30). U is the midrange of the displacements
//! where they are measured; between measurements it moves at the build's midrange velocity v̄,
//! so the bound on the excess grows by max|v_i − v̄| dt a step. A rank of a decomposed scene sees
//! its own particles only: its U is v̄ τ (τ the time since the build), v̄ agreed by all ranks. A
//! static wall's candidates, which the absolute displacements bring closer, are the particles
//! within r + h + e of it, e 1.5 times the last list's common drift (at most 8 h): they hold
//! while the bound plus |U| stays within h + e. The grid has cells no smaller than the largest
//! interaction distance 2 max(r + h) ≤ 2 r_max + skin, so every such pair lies in the same or an
//! adjacent cell (27 cells in 3D; when all particles share one z the grid is one cell thick and
//! the stencil is the 2D one of 9 cells).
//!
//! Each pair is stored once as (P, I) with P < I (storage indices), and the list is sorted by
//! (P, I). The particles are cut into force blocks of [`force_block`] consecutive indices, the
//! unit of parallel work: block t owns the pairs whose P lies in it and scatters their forces to
//! its own particles; a pair whose I lies in a later block (a cross pair) reaches I in a second
//! pass, block by block. A particle's contact force is therefore the sum over its partners in
//! increasing index, except that partners in earlier blocks come last — an order fixed by the
//! state alone: not by the thread count or by when the list was last rebuilt (pairs out of
//! contact add nothing).

use crate::boundary::{MinImage, PeriodicBoundary};
use crate::math::Vec3;
use crate::parallel;
use crate::particles::Particles;
use rayon::prelude::*;

/// Tasks of the parallel candidate search per thread (tasks are cut by particle count; more
/// than one a thread evens out the cost per particle).
const SEARCH_TASKS_PER_THREAD: usize = 4;

/// Particles (consecutive storage indices) per force block of a large scene: 16 blocks at 10⁶.
/// A pair whose I lies past its P's block takes the second pass (its force stored, then added
/// block by block), so a block should span the pairs' reach in memory: in a scene sorted by
/// cell a layer of cells (~9000 particles at 10⁶). Blocks of 4096 had made most pairs between
/// layers cross pairs; raising the cap to 65536 took 7 % off settle-64000's steps (blocks of
/// 8000 there) and ~45 % off settle-10⁶'s pair pass; a scene of 10⁶ still has a block for each
/// of 16 threads.
pub const FORCE_BLOCK: usize = 65536;

/// Blocks of `block` particles over `n` (at least one block): their first particles, then `n`.
pub fn uniform_blocks(n: usize, block: usize) -> Vec<u32> {
    let blocks = n.div_ceil(block).max(1);
    (0..blocks).map(|t| (t * block) as u32).chain([n as u32]).collect()
}

/// Make `v`'s capacity fit a length `len` to come: at least `len`, grown to `len` + 1/8
/// rather than doubled, and given back (the contents past that cut) when more than a quarter
/// beyond it. The pair buffers grow a little at each build while a scene settles; doubling left
/// them up to twice their length (at 10⁶ particles ~50 bytes a particle).
pub(crate) fn snug<T>(v: &mut Vec<T>, len: usize) {
    let want = len + len / 8;
    if v.capacity() < len {
        v.reserve_exact(want - v.len());
    } else if v.capacity() > want + want / 4 {
        v.truncate(want);
        v.shrink_to(want);
    }
}

/// Empty `v`, keeping room for about as many elements as it held ([`snug`]): a buffer filled
/// afresh at each build.
fn renew<T>(v: &mut Vec<T>) {
    let last = v.len();
    v.clear();
    snug(v, last);
}

/// Particles per force block for `n` particles: [`FORCE_BLOCK`], or an eighth of the scene
/// (rounded up, at least 1024) when that is smaller, so that a small scene has blocks enough to
/// share between two threads by their numbers of pairs.
pub fn force_block(n: usize) -> usize {
    n.div_ceil(8).clamp(1024, FORCE_BLOCK)
}

#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// Candidate pairs (P, I) as storage indices, id(P) < id(I).
    pub pairs: Vec<[u32; 2]>,
    /// Per pair (with a periodic boundary; else empty), whether its separation may need the
    /// minimum image before the next build: it did at the build, or it lies within twice the
    /// skin of half a period on some periodic axis. Elsewhere x_P − x_I is its own nearest image
    /// until a boundary moves P or I ([`NeighborList::wrapped`]): particles move less than
    /// skin/2 between builds.
    pub image: Vec<bool>,
    /// First particle of each force block, and the number of particles last: blocks of
    /// [`force_block`] particles, or those of [`NeighborList::fixed_blocks`].
    pub block_start: Vec<u32>,
    /// Force blocks set from outside (first particle of each, the number of particles last): a
    /// rank of a decomposed scene holds a subset of the particles and cuts it where the whole
    /// scene's blocks are cut, so that its sums run in the whole scene's order.
    pub fixed_blocks: Option<Vec<u32>>,
    /// A rank's list of a decomposed scene: every particle gets the allowance skin/2 (a rank's
    /// copy of another rank's particle must have the allowance its owner checks), and a rank
    /// checks its own particles alone, so the common drift it discounts is the one every rank
    /// agreed on, U = v̄ τ ([`NeighborList::drift_velocity`]), not its own particles' midrange.
    pub uniform_allowances: bool,
    /// `pairs[block_pairs[t]..block_pairs[t + 1]]`: the pairs whose P lies in force block t.
    pub block_pairs: Vec<u32>,
    /// `cross[cross_start[t]..cross_start[t + 1]]`: the pairs whose I lies in block t and P in an
    /// earlier block, increasing.
    pub cross_start: Vec<u32>,
    pub cross: Vec<u32>,
    /// Scratch of the cross-pair index: (I's block, pair).
    cross_found: Vec<(u32, u32)>,
    /// Verlet skin (m): twice the displacement allowance of the fastest particle.
    pub skin: f64,
    /// Each particle's displacement allowance h_i since the build (m), from skin/2 for the
    /// fastest particle down to a floor for slow ones (`allowances`); the pairs are those with
    /// |x_a − x_b| < (r_a + h_a) + (r_b + h_b), and the list stays valid while |Δx_i| ≤ h_i (or,
    /// with uniform allowances, |Δx_i − U| ≤ h_i for one U).
    pub allow: Vec<f64>,
    /// The smallest allowance, and whether every particle has it.
    allow_min: f64,
    uniform: bool,
    /// The velocity v̄ (m/s) a common drift is reckoned by, with uniform allowances: the list
    /// stays valid while every |Δx_i − U| ≤ h for a U that moves by v̄ dt a step, so the drift
    /// bound grows by max|v_i − v̄| dt. Set at the build to the midrange of the velocities; on a
    /// rank 0 until the ranks agree on one ([`NeighborList::drift_velocity`]).
    pub(crate) common_velocity: Vec3,
    /// The common drift U at the last measurement (0 at the build; a rank's stays 0), m, and
    /// the time the positions have drifted since (s): U = `drift_at` + v̄ `drift_time`.
    drift_at: Vec3,
    drift_time: f64,
    /// Whether some static wall's candidates rely on the displacements, and how far beyond the
    /// pairs' allowances they reach (m): a static wall's candidates are the particles within
    /// r_i + h_i + `wall_extra` of it, so the walls' lists hold while every |Δx_i| ≤ h + `wall_extra`,
    /// which |Δx_i − U| ≤ d gives while d + |U| ≤ h + `wall_extra` ([`WALL_DRIFT`]).
    static_walls: bool,
    wall_extra: f64,
    /// Scratch: the static walls' reach beyond the radii, h_i + `wall_extra`.
    wall_reach: Vec<f64>,
    /// A rank's ghosts at the build (empty elsewhere): their owners check their displacements.
    ghosts: Vec<bool>,
    /// Scratch of [`allowances`]: the sampled squared speeds.
    speed_sample: Vec<f64>,
    /// Number of builds so far (diagnostics).
    pub builds: u64,
    /// Per wall, the particles (increasing storage index) that may touch it before the next
    /// build; `wall_all[w]` for a moving wall, which every particle may touch.
    pub wall_near: Vec<Vec<u32>>,
    pub wall_all: Vec<bool>,
    /// Particles moved by a periodic boundary since the build: their distance to a wall may
    /// have jumped, so they check every wall until the next build.
    pub wrapped: Vec<bool>,
    /// The wrapped particles, increasing.
    pub wrapped_list: Vec<u32>,
    /// Positions at the last build, in f32 (12 bytes a particle); their rounding is covered by
    /// [`NeighborList::displacement_limit2`].
    pub(crate) pos_at_build: Vec<[f32; 3]>,
    /// Largest rounding error of `pos_at_build` (m).
    rounding: f64,
    /// An upper bound on every particle's distance from its stored build position (m): the sum
    /// over the steps of the largest drift speed times dt, tightened whenever the distances are
    /// measured ([`NeighborList::check_drift`]).
    drift: f64,
    valid: bool,
    /// The last build ran in parallel, and so do the passes over this list's particles.
    parallel: bool,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    /// The x of `sorted` (rows sorted by x) for the half stencil's windows.
    row_x: Vec<f64>,
    /// Buffers of the candidate search, one per task.
    search: Vec<SearchBuf>,
    /// First row of cells (or cell, with the full stencil) of each search task, and the end.
    task_cells: Vec<usize>,
}

/// What one task of the candidate search reuses between builds: the pairs it found; with the
/// full stencil a cell's stencil as runs of the cell-sorted particles and the particles of those
/// runs (index, position, radius + skin); with the half stencil a row being sorted by x.
#[derive(Clone, Debug, Default)]
struct SearchBuf {
    pairs: Vec<[u32; 2]>,
    runs: Vec<(u32, u32)>,
    candidates: Vec<(u32, Vec3, f64)>,
    /// A row's particles with their x while it is sorted.
    by_x: Vec<(f64, u32)>,
}

/// The inputs of the candidate search: particles sorted into the cells of the grid.
struct Search<'a> {
    grid: &'a Grid,
    table: &'a [Vec<[usize; 3]>; 3],
    half: bool,
    /// The particles' allowances and the largest reach max(r_i + h_i).
    allow: &'a [f64],
    q_max: f64,
    cell_start: &'a [u32],
    /// The particles by cell; with the half stencil each row of cells (along x) sorted by x.
    sorted: &'a [u32],
    /// With the half stencil, the x of `sorted` (wrapped into the interval of a periodic x).
    row_x: &'a [f64],
    p: &'a Particles,
    mi: &'a MinImage,
}

impl Search<'_> {
    /// The candidate pairs of the rows of cells `units` (the half stencil) or of the cells
    /// `units` (the full one; flat indices, x fastest) with their stencils, each pair once, into
    /// `buf.pairs` as (min, max).
    fn run(&self, units: std::ops::Range<usize>, buf: &mut SearchBuf) {
        // the distance check is compiled without the minimum image when no axis is periodic
        match (self.half, self.mi.any()) {
            (true, false) => self.run_rows::<false>(units, buf),
            (true, true) => self.run_rows::<true>(units, buf),
            (false, false) => self.run_cells::<false>(units, buf),
            (false, true) => self.run_cells::<true>(units, buf),
        }
    }

    /// The half stencil on rows of cells sorted by x: a particle meets the particles after it
    /// in its own row and those of the four forward rows (dy, dz) = (+1, 0), (−1, +1), (0, +1),
    /// (+1, +1) that lie within its reach (r + h) + q_max along x, a window that slides along
    /// each row as the particle's x grows (and on a periodic x also meets those the boundary
    /// brings within it from the other end of the row).
    fn run_rows<const PERIODIC: bool>(&self, rows: std::ops::Range<usize>, buf: &mut SearchBuf) {
        let pairs = &mut buf.pairs;
        renew(pairs);
        let (g, sorted, xs) = (self.grid, self.sorted, &self.row_x[..self.sorted.len()]);
        // one length for both: one bounds check on an index covers them
        let n = self.p.pos.len();
        let (pos, radius, allow) = (&self.p.pos[..], &self.p.radius[..n], &self.allow[..n]);
        let [nx, ny, _] = g.n;
        // a periodic x is the interval [lo, lo + len); its rows have at least 3 cells, so the
        // windows (at most a cell wide on each side) never meet their own images
        let (lo, len, wraps) = (g.lo[0], g.size[0] * nx as f64, PERIODIC && g.periodic[0]);
        let widen = 1.0 + 1e-9;
        let w_max = 2.0 * self.q_max * widen;
        let row = |y: usize, z: usize| {
            let q = z * ny + y;
            (self.cell_start[q * nx] as usize, self.cell_start[(q + 1) * nx] as usize)
        };
        for r in rows {
            let (y, z) = (r % ny, r / ny);
            let (s, e) = row(y, z);
            if s == e {
                continue;
            }
            // the forward rows (each once: periodic axes have at least 3 cells here) and the
            // start of each one's window
            let mut fwd = [(0, 0); 4];
            let mut m = 0;
            for (oy, oz) in [(2, 1), (0, 2), (1, 2), (2, 2)] {
                let (yy, zz) = (self.table[1][y][oy], self.table[2][z][oz]);
                if yy != usize::MAX && zz != usize::MAX {
                    let (a, b) = row(yy, zz);
                    if a < b {
                        fwd[m] = (a, b);
                        m += 1;
                    }
                }
            }
            let mut from = [0; 4];
            for t in 0..m {
                from[t] = fwd[t].0;
            }
            let mut hits = [[0u32; 2]; HITS];
            let mut found = 0;
            for k in s..e {
                let a = sorted[k];
                let (xi, xa, qa) = (xs[k], pos[a as usize], radius[a as usize] + allow[a as usize]);
                let w = (qa + self.q_max) * widen;
                // inlined into the windows' loops (left to itself, the compiler calls it); a
                // pair found is kept by advancing the count, not by a branch
                let mut check = inlined(
                    #[inline(always)]
                    |b: u32| {
                        let b_at = b as usize;
                        let mut d = xa - pos[b_at];
                        if PERIODIC {
                            self.mi.apply(&mut d);
                        }
                        let reach = qa + (radius[b_at] + allow[b_at]);
                        hits[found] = [a.min(b), a.max(b)];
                        found += usize::from(d.norm_squared() < reach * reach);
                        if found == HITS {
                            pairs.extend_from_slice(&hits);
                            found = 0;
                        }
                    },
                );
                let c = &mut check;
                // the x ranges of the windows and of their periodic images are disjoint (a
                // periodic row is at least three windows long), so no particle is met twice;
                // an image x_b ∓ len within the window lies at the other end of a row
                let (low_end, high_end) = (wraps && xi - w < lo, wraps && xi + w > lo + len);
                window(&sorted[k + 1..e], &xs[k + 1..e], xi + w, false, c);
                if low_end {
                    window(&sorted[s..e], &xs[s..e], xi - w + len, true, c);
                }
                for t in 0..m {
                    let (s1, e1) = fwd[t];
                    while from[t] < e1 && xs[from[t]] < xi - w_max {
                        from[t] += 1;
                    }
                    window(&sorted[from[t]..e1], &xs[from[t]..e1], xi + w, false, c);
                    if low_end {
                        window(&sorted[s1..e1], &xs[s1..e1], xi - w + len, true, c);
                    }
                    if high_end {
                        window(&sorted[s1..e1], &xs[s1..e1], xi + w - len, false, c);
                    }
                }
            }
            pairs.extend_from_slice(&hits[..found]);
        }
    }

    /// The full stencil (a short periodic axis makes −1 and +1 the same cell): every neighbour
    /// cell of each cell, gathered once per cell, each pair kept from the side of its lower index.
    fn run_cells<const PERIODIC: bool>(&self, cells: std::ops::Range<usize>, buf: &mut SearchBuf) {
        let SearchBuf { pairs, runs, candidates, .. } = buf;
        renew(pairs);
        let (grid, p) = (self.grid, self.p);
        for c in cells {
            let (s0, e0) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
            if s0 == e0 {
                continue;
            }
            let (cx, cy, cz) = (c % grid.n[0], (c / grid.n[0]) % grid.n[1], c / (grid.n[0] * grid.n[1]));
            grid.full_runs([cx, cy, cz], self.cell_start, runs);
            candidates.clear();
            for &(s1, e1) in runs.iter() {
                for &b in &self.sorted[s1 as usize..e1 as usize] {
                    candidates.push((b, p.pos[b as usize], p.radius[b as usize] + self.allow[b as usize]));
                }
            }
            for &a in &self.sorted[s0..e0] {
                let (xa, qa) = (p.pos[a as usize], p.radius[a as usize] + self.allow[a as usize]);
                for (b, xb, reach_b) in candidates.iter() {
                    if *b > a {
                        let mut d = xa - xb;
                        if PERIODIC {
                            self.mi.apply(&mut d);
                        }
                        let reach = qa + reach_b;
                        if d.norm_squared() < reach * reach {
                            pairs.push([a, *b]);
                        }
                    }
                }
            }
        }
    }
}

/// The candidate pairs a search task keeps aside before it appends them to its list.
const HITS: usize = 64;

/// `f` itself: lets a closure carry `#[inline(always)]`.
fn inlined<F: FnMut(u32)>(f: F) -> F {
    f
}

/// `check` the particles `ids` (sorted by their x, `xs`) with x below `limit`, in order, or
/// (`back`) those above it, from the end.
#[inline(always)]
fn window(ids: &[u32], xs: &[f64], limit: f64, back: bool, check: &mut impl FnMut(u32)) {
    let run = ids.iter().zip(xs);
    if back {
        for (&b, &x) in run.rev() {
            if x <= limit {
                break;
            }
            check(b);
        }
    } else {
        for (&b, &x) in run {
            if x >= limit {
                break;
            }
            check(b);
        }
    }
}

/// The displacement x − x0 from a stored build position; the minimum image only for particles
/// that were wrapped by a periodic boundary since the build.
#[inline(always)]
pub fn displacement(x: &Vec3, x0: &[f32; 3], wrapped: bool, mi: &MinImage) -> Vec3 {
    let mut d = Vec3::new(x.x - x0[0] as f64, x.y - x0[1] as f64, x.z - x0[2] as f64);
    if wrapped {
        mi.apply(&mut d);
    }
    d
}

/// The displacements of some particles: their box per axis and the largest |Δx|² (NaN if one
/// is; minima and maxima as [`largest`] takes them, the same in any grouping).
#[derive(Clone, Copy)]
struct Spread {
    lo: Vec3,
    hi: Vec3,
    d2max: f64,
}

impl Spread {
    const EMPTY: Spread = Spread {
        lo: Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        hi: Vec3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
        d2max: 0.0,
    };

    fn add(self, d: Vec3) -> Spread {
        Spread::merge(self, Spread { lo: d, hi: d, d2max: d.norm_squared() })
    }

    fn merge(a: Spread, b: Spread) -> Spread {
        let larger = |m: f64, d: f64| if d > m || d.is_nan() { d } else { m };
        Spread { lo: a.lo.inf(&b.lo), hi: a.hi.sup(&b.hi), d2max: larger(a.d2max, b.d2max) }
    }
}

/// A memory order with particles sorted by cell (cells of size `cell` over the particles'
/// bounding box, z slowest, x fastest) and by id within a cell: neighbours in space become
/// neighbours in memory. A function of the positions, radii and ids only.
pub fn cell_order(p: &Particles, boundaries: &[PeriodicBoundary], cell: f64, parallel: bool) -> Vec<u32> {
    let order_key = cell_key(bounds(p), p.len(), boundaries, cell);
    let key = |i: usize| order_key(&p.pos[i], p.id[i]);
    let slot = |k: u64| p.index_of[(k & 0xffff_ffff) as usize];
    if parallel {
        let mut keys: Vec<u64> = (0..p.len()).into_par_iter().map(key).collect();
        keys.par_sort_unstable();
        keys.into_par_iter().map(slot).collect()
    } else {
        let mut keys: Vec<u64> = (0..p.len()).map(key).collect();
        keys.sort_unstable();
        keys.into_iter().map(slot).collect()
    }
}

/// The sort key of [`cell_order`] in a scene of `n` particles in the box `bounds` (cells of at
/// least `cell`): (cell, id) in one u64. The grid has at most 4 n + 64 < 2³² cells for any n a
/// u32 id can count, and ids are unique, so no two keys tie (and any sort gives one order).
pub fn cell_key(
    bounds: ([f64; 3], [f64; 3]),
    n: usize,
    boundaries: &[PeriodicBoundary],
    cell: f64,
) -> impl Fn(&Vec3, u32) -> u64 + Sync {
    let grid = Grid::new(bounds, n, boundaries, cell);
    move |x, id| ((grid.cell(x) as u64) << 32) | id as u64
}

/// The largest f(i) over 0..n, or NaN if any is (the same in any order), on rayon's threads
/// with `parallel`.
fn largest(n: usize, parallel: bool, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let larger = |m: f64, d: f64| if d > m || d.is_nan() { d } else { m };
    parallel::ranges(n, PASS_CHUNK, parallel, &|r| r.map(&f).fold(0.0, larger), &larger)
}

/// Particles per task of a build's passes over the particles.
const PASS_CHUNK: usize = 4096;

/// A static wall's candidates reach this many times the common drift of the last list beyond
/// the pairs' allowance (a settling scene falls onto its floor together: its list then lasts
/// as long as the particles' relative motion allows) ...
const WALL_DRIFT: f64 = 1.5;
/// ... and at most this many allowances beyond it.
const WALL_EXTRA_MAX: f64 = 8.0;

/// What a build reads off the particles in one pass: the largest |x|∞ (for the rounding of the
/// stored positions), the largest |v|² and radius, and the bounding box; maxima and minima as
/// `f64::max` and `min` take them (NaN left out), so the same in any grouping.
#[derive(Clone, Copy)]
struct Scan {
    amax: f64,
    v2max: f64,
    r_max: f64,
    lo: [f64; 3],
    hi: [f64; 3],
    /// The box of the velocities.
    v_lo: Vec3,
    v_hi: Vec3,
}

impl Scan {
    const EMPTY: Scan = Scan {
        amax: 0.0,
        v2max: 0.0,
        r_max: 0.0,
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
        v_lo: Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        v_hi: Vec3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    };

    /// The box widened to hold x.
    fn widen(&mut self, x: &Vec3) {
        for k in 0..3 {
            self.lo[k] = self.lo[k].min(x[k]);
            self.hi[k] = self.hi[k].max(x[k]);
        }
    }

    /// A particle at x with velocity v and radius r.
    fn add(&mut self, x: &Vec3, v: &Vec3, r: f64) {
        self.amax = self.amax.max(x.amax());
        self.v2max = self.v2max.max(v.norm_squared());
        self.r_max = self.r_max.max(r);
        self.widen(x);
        self.v_lo = self.v_lo.inf(v);
        self.v_hi = self.v_hi.sup(v);
    }

    fn merge(a: Scan, b: Scan) -> Scan {
        Scan {
            amax: a.amax.max(b.amax),
            v2max: a.v2max.max(b.v2max),
            r_max: a.r_max.max(b.r_max),
            lo: std::array::from_fn(|k| a.lo[k].min(b.lo[k])),
            hi: std::array::from_fn(|k| a.hi[k].max(b.hi[k])),
            v_lo: a.v_lo.inf(&b.v_lo),
            v_hi: a.v_hi.sup(&b.v_hi),
        }
    }
}

/// The midrange of a box of velocities (m/s), 0 where it is not finite (no particles, or a
/// speed beyond f64): a common drift velocity that halves the largest departure from it.
pub(crate) fn midrange(lo: Vec3, hi: Vec3) -> Vec3 {
    let m = (lo + hi) * 0.5;
    if m.iter().all(|c| c.is_finite()) { m } else { Vec3::zeros() }
}

/// The particles' bounding box (lo, hi).
/// The box of the particles' positions (NaN left out).
pub fn bounds(p: &Particles) -> ([f64; 3], [f64; 3]) {
    let mut scan = Scan::EMPTY;
    p.pos.iter().for_each(|x| scan.widen(x));
    (scan.lo, scan.hi)
}

/// The cell grid of one build.
struct Grid {
    lo: [f64; 3],
    size: [f64; 3],
    n: [usize; 3],
    periodic: [bool; 3],
}

impl Grid {
    /// The grid over the box `(lo, hi)` of `n` particles (periodic axes: their intervals), of
    /// cells no smaller than `cell`, and at most 4 n + 64 of them.
    fn new((mut lo, mut hi): ([f64; 3], [f64; 3]), n: usize, boundaries: &[PeriodicBoundary], cell: f64) -> Grid {
        let mut periodic = [false; 3];
        for b in boundaries {
            periodic[b.axis] = true;
            lo[b.axis] = b.lo;
            hi[b.axis] = b.hi;
        }
        let max_cells = 4 * n + 64;
        let mut cell = cell;
        loop {
            let mut n = [1usize; 3];
            let mut size = [cell; 3];
            for k in 0..3 {
                let extent = hi[k] - lo[k];
                if periodic[k] {
                    n[k] = ((extent / cell).floor() as usize).max(1);
                    size[k] = extent / n[k] as f64;
                } else {
                    n[k] = ((extent / cell).floor() as usize).saturating_add(1).max(1);
                }
            }
            let total = n[0].saturating_mul(n[1]).saturating_mul(n[2]);
            if total <= max_cells || !cell.is_finite() {
                return Grid { lo, size, n, periodic };
            }
            cell *= 2.0;
        }
    }

    #[inline]
    fn coord(&self, x: &Vec3, k: usize) -> usize {
        // offsets are non-negative (lo is the minimum, or the periodic interval's start), so
        // truncation is floor; `as` saturates and maps NaN to 0
        let c = ((x[k] - self.lo[k]) / self.size[k]) as isize;
        let n = self.n[k] as isize;
        if self.periodic[k] { c.rem_euclid(n) as usize } else { c.clamp(0, n - 1) as usize }
    }

    fn cell(&self, x: &Vec3) -> usize {
        (self.coord(x, 2) * self.n[1] + self.coord(x, 1)) * self.n[0] + self.coord(x, 0)
    }

    /// The half stencil (own cell plus 13 forward neighbours) visits every pair once only if no
    /// periodic axis has fewer than 3 cells (otherwise −1 and +1 can be the same cell).
    fn half_stencil_ok(&self) -> bool {
        (0..3).all(|k| !self.periodic[k] || self.n[k] >= 3)
    }

    /// Per axis and coordinate, the neighbouring coordinates at offsets −1, 0, +1 (wrapped on
    /// periodic axes, `usize::MAX` outside the grid).
    fn neighbour_table(&self) -> [Vec<[usize; 3]>; 3] {
        std::array::from_fn(|k| {
            let n = self.n[k];
            (0..n)
                .map(|c| {
                    std::array::from_fn(|o| {
                        let v = c as isize + o as isize - 1;
                        if self.periodic[k] {
                            v.rem_euclid(n as isize) as usize
                        } else if v < 0 || v >= n as isize {
                            usize::MAX
                        } else {
                            v as usize
                        }
                    })
                })
                .collect()
        })
    }

    /// All neighbours of cell c and itself (each cell once, also where a short periodic axis
    /// makes −1 and +1 the same cell), as runs of the cell-sorted particles.
    fn full_runs(&self, c: [usize; 3], cell_start: &[u32], out: &mut Vec<(u32, u32)>) {
        out.clear();
        let (ys, ny) = self.around(c[1], 1);
        let (zs, nz) = self.around(c[2], 2);
        let (xs, nx) = self.around(c[0], 0);
        let mut xs = xs;
        xs[..nx].sort_unstable();
        for &z in &zs[..nz] {
            for &y in &ys[..ny] {
                self.push_runs((z * self.n[1] + y) * self.n[0], &xs[..nx], cell_start, out);
            }
        }
    }

    /// The cells `row + x` for the increasing distinct x of `xs`, merged into runs of
    /// consecutive cells; empty runs are left out.
    fn push_runs(&self, row: usize, xs: &[usize], cell_start: &[u32], out: &mut Vec<(u32, u32)>) {
        let mut k = 0;
        while k < xs.len() {
            let mut j = k;
            while j + 1 < xs.len() && xs[j + 1] == xs[j] + 1 {
                j += 1;
            }
            let (s, e) = (cell_start[row + xs[k]], cell_start[row + xs[j] + 1]);
            if s < e {
                out.push((s, e));
            }
            k = j + 1;
        }
    }

    /// Neighbouring coordinates along axis k (deduplicated when a periodic axis has < 3 cells).
    fn around(&self, c: usize, k: usize) -> ([usize; 3], usize) {
        let n = self.n[k];
        let mut out = [0usize; 3];
        let mut m = 0;
        for off in [-1isize, 0, 1] {
            let v = c as isize + off;
            let v = if self.periodic[k] {
                v.rem_euclid(n as isize) as usize
            } else if v < 0 || v >= n as isize {
                continue;
            } else {
                v as usize
            };
            if !out[..m].contains(&v) {
                out[m] = v;
                m += 1;
            }
        }
        (out, m)
    }
}

impl NeighborList {
    pub fn new(skin: f64) -> Self {
        NeighborList { skin, ..Default::default() }
    }

    /// Index the pairs by force blocks unless the index is current for `n` particles.
    pub fn ensure_blocks(&mut self, n: usize) {
        let starts = self.block_starts(n);
        let blocks = starts.len() - 1;
        let current = self.block_start == starts
            && self.block_pairs.len() == blocks + 1
            && self.block_pairs[blocks] as usize == self.pairs.len();
        if !current {
            self.index_blocks(starts);
        }
    }

    /// The force blocks of `n` particles: [`NeighborList::fixed_blocks`] where they cover
    /// them, else blocks of [`force_block`]`(n)`.
    fn block_starts(&self, n: usize) -> Vec<u32> {
        match &self.fixed_blocks {
            Some(f) if f.last().is_some_and(|&e| e as usize == n) => f.clone(),
            _ => uniform_blocks(n, force_block(n)),
        }
    }

    /// Heap bytes held for the candidate pairs: the list, its cross-pair index (and its
    /// scratch) and the search's buffers (capacities).
    pub fn pair_bytes(&self) -> usize {
        let pairs = |v: &Vec<[u32; 2]>| v.capacity() * std::mem::size_of::<[u32; 2]>();
        pairs(&self.pairs)
            + self.image.capacity()
            + self.cross.capacity() * 4
            + self.cross_found.capacity() * std::mem::size_of::<(u32, u32)>()
            + self.search.iter().map(|b| pairs(&b.pairs)).sum::<usize>()
    }

    /// Force a rebuild at the next check (particles added, radii changed, state loaded).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Invalidate and give back the memory of the pairs and the per-particle buffers (before the
    /// particles are reordered, which needs room for a copy of one array; the next build
    /// allocates them again).
    pub fn release(&mut self) {
        self.invalidate();
        self.pairs = Vec::new();
        self.image = Vec::new();
        self.cross = Vec::new();
        self.cross_found = Vec::new();
        self.pos_at_build = Vec::new();
        self.allow = Vec::new();
        self.cell_of = Vec::new();
        self.sorted = Vec::new();
        self.row_x = Vec::new();
        self.search = Vec::new();
    }

    /// [`NeighborList::wrapped_list`] from the flags, after some were set.
    pub fn refresh_wrapped_list(&mut self) {
        let w = &self.wrapped;
        self.wrapped_list.clear();
        self.wrapped_list.extend((0..w.len() as u32).filter(|&i| w[i as usize]));
    }

    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// The velocity the particle pass measures the drift speeds against for
    /// [`NeighborList::check_drift`]: v̄ where a common drift is discounted (uniform
    /// allowances), else 0.
    pub fn drift_velocity(&self) -> Vec3 {
        if self.uniform { self.common_velocity } else { Vec3::zeros() }
    }

    /// The common drift U now (m).
    fn drift_now(&self) -> Vec3 {
        self.drift_at + self.drift_velocity() * self.drift_time
    }

    /// True if the list must be rebuilt: invalidated, or a particle moved more than its allowance
    /// (beyond the particles' common drift, with uniform allowances), or farther than a static
    /// wall's candidates allow.
    pub fn needs_rebuild(&self, p: &Particles, mi: &MinImage) -> bool {
        // a NaN position counts as moved
        let (d2, u) = self.max_displacement2(p, mi);
        !(d2 <= self.displacement_limit2() && self.walls_hold(d2.sqrt(), &u))
    }

    /// The largest squared displacement since the build beyond a common drift U, measured (∞
    /// for an invalid list), and that U.
    fn max_displacement2(&self, p: &Particles, mi: &MinImage) -> (f64, Vec3) {
        let zero = Vec3::zeros();
        if !self.valid || self.pos_at_build.len() != p.len() {
            return (f64::INFINITY, zero);
        }
        let wrapped = |i: usize| self.wrapped.get(i).copied().unwrap_or(true);
        let disp = |i: usize| displacement(&p.pos[i], &self.pos_at_build[i], wrapped(i), mi);
        let n = p.len();
        if self.uniform {
            // a drift common to every particle moves no pair closer: the list stays valid
            // while |Δx_i − U| ≤ h for one U
            if self.uniform_allowances {
                // a rank: the U of every rank, over its own particles (a ghost's position may
                // be stale: only the ghosts some pair reads are kept up to date)
                let u = self.drift_now();
                let ghost = |i: usize| self.ghosts.get(i).copied().unwrap_or(false);
                let d2 = largest(n, self.parallel, |i| if ghost(i) { 0.0 } else { (disp(i) - u).norm_squared() });
                return (d2, u);
            }
            // U halfway between the smallest and the largest displacement on each axis (in a
            // chute's flow about half the largest), or 0 (the displacements themselves) where
            // that is less
            let leaf = |r: std::ops::Range<usize>| r.fold(Spread::EMPTY, |s, i| s.add(disp(i)));
            let spread = parallel::ranges(n, PASS_CHUNK, self.parallel, &leaf, &Spread::merge);
            let u = (spread.lo + spread.hi) * 0.5;
            let shifted = largest(n, self.parallel, |i| (disp(i) - u).norm_squared());
            return if shifted < spread.d2max { (shifted, u) } else { (spread.d2max, zero) };
        }
        // each particle's displacement beyond the smallest allowance's share of its own,
        // |Δx_i| − (h_i − h_min): the list is stale once one exceeds h_min, and a drift of s per
        // particle raises the largest by at most s
        let (allow, h_min) = (&self.allow[..n], self.allow_min);
        let e = largest(n, self.parallel, |i| disp(i).norm() - (allow[i] - h_min));
        (e * e, zero)
    }

    /// Whether the static walls' candidates still hold every particle that may touch them when
    /// every |Δx_i − U| ≤ d: |Δx_i| ≤ d + |U| (false for a NaN).
    fn walls_hold(&self, d: f64, u: &Vec3) -> bool {
        !self.static_walls || d + u.norm() <= self.allow_min + self.wall_extra - 2.0 * self.rounding
    }

    /// After a drift of `dt` (s) at velocities within `speed` (m/s) of
    /// [`NeighborList::drift_velocity`]: true if the list must be rebuilt. The bound grows by
    /// `speed dt` each call (plus a relative 10⁻⁹ for rounding); only when it passes the
    /// smallest allowance h_min are the displacements measured (as excesses, see
    /// `max_displacement2`), and then the measurement (if still within h_min) becomes the new
    /// bound. The answer is the same as measuring every step; most steps cost one addition
    /// instead of a pass over the positions.
    pub fn check_drift(&mut self, speed: f64, dt: f64, p: &Particles, mi: &MinImage) -> bool {
        self.drift_time += dt;
        self.drift += speed * dt * (1.0 + 1e-9);
        let limit2 = self.displacement_limit2();
        if self.drift * self.drift <= limit2 && self.walls_hold(self.drift, &self.drift_now()) {
            return false;
        }
        let (d2, u) = self.max_displacement2(p, mi);
        let d = d2.sqrt() * (1.0 + 1e-9);
        if d2 <= limit2 && self.walls_hold(d, &u) {
            // from here U moves on at v̄ (a rank's U is the ranks' v̄ τ throughout)
            self.drift = d;
            if !self.uniform_allowances {
                (self.drift_at, self.drift_time) = (u, 0.0);
            }
            false
        } else {
            true
        }
    }

    /// The squared displacement (of the particles with the smallest allowance) beyond which the
    /// list is stale: (h_min − rounding of the stored build positions)².
    pub fn displacement_limit2(&self) -> f64 {
        let h = (self.allow_min - 2.0 * self.rounding).max(0.0);
        h * h
    }

    /// Rebuild the list from the current positions (the candidate search on rayon's threads
    /// with `parallel`; the list is the same), without the pairs of two particles flagged in
    /// `apart` (a rank's ghosts: no force between two of them is read there; empty: none).
    pub fn build(
        &mut self,
        p: &Particles,
        boundaries: &[PeriodicBoundary],
        mi: &MinImage,
        parallel: bool,
        apart: &[bool],
    ) {
        let n = p.len();
        self.pairs.clear();
        self.image.clear();
        self.builds += 1;
        self.valid = true;
        self.parallel = parallel;
        self.drift = 0.0;
        // the common drift of the last list sets how far the static walls' next ones reach
        let drifted = self.drift_now().norm();
        (self.drift_at, self.drift_time) = (Vec3::zeros(), 0.0);
        self.ghosts.clear();
        self.ghosts.extend_from_slice(apart);
        // one pass: the positions stored for the displacement check, and what the grid and the
        // allowances need
        let to_f32 = |x: &Vec3| [x.x as f32, x.y as f32, x.z as f32];
        self.pos_at_build.clear();
        self.pos_at_build.resize(n, [0.0; 3]);
        let scan = parallel::chunks(
            &mut self.pos_at_build,
            PASS_CHUNK,
            parallel,
            &|first, part| {
                let mut scan = Scan::EMPTY;
                for (i, stored) in (first..).zip(part) {
                    *stored = to_f32(&p.pos[i]);
                    scan.add(&p.pos[i], &p.vel[i], p.radius[i]);
                }
                scan
            },
            &Scan::merge,
        );
        self.rounding = scan.amax * f32::EPSILON as f64;
        // a rank's drift velocity waits for the ranks to agree on one
        self.common_velocity = if self.uniform_allowances { Vec3::zeros() } else { midrange(scan.v_lo, scan.v_hi) };
        let (allow_min, q_max) = allowances(
            &mut self.allow,
            &mut self.speed_sample,
            p,
            0.5 * self.skin,
            &scan,
            parallel,
            self.uniform_allowances,
        );
        self.allow_min = allow_min;
        self.uniform = self.allow_min == 0.5 * self.skin;
        self.wall_extra = if self.uniform && drifted.is_finite() {
            (WALL_DRIFT * drifted).min(WALL_EXTRA_MAX * allow_min)
        } else {
            0.0
        };
        if n < 2 {
            return;
        }
        let grid = Grid::new((scan.lo, scan.hi), n, boundaries, 2.0 * q_max);
        let ncell = grid.n[0] * grid.n[1] * grid.n[2];

        // counting sort of particles into cells
        self.cell_of.clear();
        self.cell_of.resize(n, 0);
        let cells = |first: usize, part: &mut [u32]| {
            for (i, c) in (first..).zip(part) {
                *c = grid.cell(&p.pos[i]) as u32;
            }
        };
        parallel::chunks(&mut self.cell_of, PASS_CHUNK, parallel, &cells, &|(), ()| ());
        self.sorted.clear();
        self.sorted.resize(n, 0);
        let parts = if parallel { rayon::current_num_threads() } else { 1 };
        let cell_of = &self.cell_of;
        let by_cell = || cell_of.iter().enumerate().map(|(i, &c)| (c as usize, i as u32));
        counting_sort(&mut self.cell_start, ncell, &by_cell, &mut self.sorted, parts, None);

        // every pair once, from the half stencil on rows of cells sorted by x (all neighbours
        // when a short periodic axis makes −1 and +1 the same cell), in tasks of about equal
        // numbers of particles over runs of rows (or of cells) ...
        let half = grid.half_stencil_ok();
        let row_cells = if half { grid.n[0] } else { 1 };
        let units = ncell / row_cells;
        let tasks = if parallel { SEARCH_TASKS_PER_THREAD * rayon::current_num_threads() } else { 1 };
        let starts = &self.cell_start;
        self.task_cells.clear();
        // the first row (or cell) from which the task's share of the particles starts
        let first = |k: usize| starts.partition_point(|&s| (s as usize) < k * n / tasks).div_ceil(row_cells);
        self.task_cells.extend((0..tasks).map(first));
        self.task_cells.push(units);
        let bounds = &self.task_cells;
        self.search.resize_with(tasks, SearchBuf::default);
        if half {
            let bufs = &mut self.search;
            sort_rows(&mut self.sorted, &mut self.row_x, starts, bounds, row_cells, &grid, p, bufs, parallel);
        }
        let table = grid.neighbour_table();
        let search = Search {
            grid: &grid,
            table: &table,
            half,
            allow: &self.allow,
            q_max,
            cell_start: starts,
            sorted: &self.sorted,
            row_x: &self.row_x,
            p,
            mi,
        };
        let run = |k: usize, buf: &mut [SearchBuf]| {
            search.run(bounds[k]..bounds[k + 1], &mut buf[0]);
            if !apart.is_empty() {
                buf[0].pairs.retain(|pr| !(apart[pr[0] as usize] && apart[pr[1] as usize]));
            }
        };
        parallel::chunks(&mut self.search[..tasks], 1, parallel, &run, &|(), ()| ());
        // ... then ordered by (P, I): a counting sort by P, then each P's partners sorted
        let found = &self.search[..tasks];
        let total = found.iter().map(|b| b.pairs.len()).sum();
        snug(&mut self.pairs, total);
        self.pairs.resize(total, [0, 0]);
        let by_p = || found.iter().flat_map(|b| &b.pairs).map(|pr| (pr[0] as usize, *pr));
        let by_partner: fn(&mut [[u32; 2]]) = |run| run.sort_unstable_by_key(|pr| pr[1]);
        counting_sort(&mut self.cell_start, n, &by_p, &mut self.pairs, parts, Some(by_partner));
        self.index_blocks(self.block_starts(n));
        self.mark_images(p, mi);
    }

    /// [`NeighborList::image`] of the pairs just found.
    fn mark_images(&mut self, p: &Particles, mi: &MinImage) {
        self.image.clear();
        if !mi.any() {
            return;
        }
        snug(&mut self.image, self.pairs.len());
        let margin = 2.0 * self.skin;
        self.image.extend(self.pairs.iter().map(|pr| {
            let d = p.pos[pr[0] as usize] - p.pos[pr[1] as usize];
            mi.near_half_period(&d, margin)
        }));
    }

    /// Build the candidate particles of every wall: every particle for a wall with
    /// `moving(w)`, else those `fill(w, parallel, reach, list)` puts into the empty `list`, in
    /// increasing order (the particles that may reach wall w within `reach`, their allowances
    /// and the walls' extra reach for a common drift; `parallel` as the last build).
    pub fn build_wall_lists(
        &mut self,
        n: usize,
        walls: usize,
        moving: impl Fn(usize) -> bool,
        fill: impl Fn(usize, bool, &[f64], &mut Vec<u32>),
    ) {
        self.wrapped.clear();
        self.wrapped.resize(n, false);
        self.wrapped_list.clear();
        self.wall_near.resize_with(walls, Vec::new);
        self.wall_all.clear();
        self.static_walls = false;
        for w in 0..walls {
            let all = moving(w);
            self.wall_all.push(all);
            let list = &mut self.wall_near[w];
            list.clear();
            if !all {
                if !self.static_walls {
                    // the first static wall: the reach every static wall's candidates are chosen by
                    self.static_walls = true;
                    self.wall_reach.clear();
                    self.wall_reach.extend(self.allow.iter().take(n).map(|h| h + self.wall_extra));
                }
                fill(w, self.parallel, &self.wall_reach, list);
            }
        }
    }

    /// Index the sorted pairs by the force blocks that start at `starts` (the number of
    /// particles last): each block's own pairs (by P) and its cross pairs (by I, P in an
    /// earlier block), a counting sort in pair order.
    pub(crate) fn index_blocks(&mut self, starts: Vec<u32>) {
        let blocks = starts.len() - 1;
        self.block_start = starts;
        let starts = &self.block_start;
        // the pairs are sorted by P: each block's own pairs are a run, found by bisection
        let pairs = &self.pairs;
        self.block_pairs.clear();
        self.block_pairs.extend(starts.iter().map(|&s| pairs.partition_point(|pr| pr[0] < s) as u32));
        self.cross.clear();
        if blocks == 1 {
            // one block: every pair is its own
            self.cross_start.clear();
            self.cross_start.extend([0, 0]);
            return;
        }
        // the cross pairs (I past the end of P's block), found block by block without a
        // division per pair, then sorted by I's block
        let mut found = std::mem::take(&mut self.cross_found);
        renew(&mut found);
        // the block of particle I: the last that starts at or before it
        let block_of = |i: u32| (starts.partition_point(|&s| s <= i) - 1) as u32;
        for t in 0..blocks {
            let end = starts[t + 1];
            let own = self.block_pairs[t] as usize..self.block_pairs[t + 1] as usize;
            found.extend(own.filter(|&k| pairs[k][1] >= end).map(|k| (block_of(pairs[k][1]), k as u32)));
        }
        snug(&mut self.cross, found.len());
        self.cross.resize(found.len(), 0);
        counting_sort(
            &mut self.cross_start,
            blocks,
            &|| found.iter().map(|&(t, k)| (t as usize, k)),
            &mut self.cross,
            1,
            None,
        );
        self.cross_found = found;
    }
}

/// Fraction of the fastest particle's allowance below which no particle's goes.
const ALLOW_FLOOR: f64 = 0.1;

/// Allowances follow the speeds only when the median speed is below this fraction of the
/// largest (an hourglass or silo draining: a fast stream beside a slow bulk). Where most
/// particles move alike (settle-N falling, 0.6–0.8 v_max), a slow particle's narrow allowance is
/// soon used up by a collision, and the extra rebuilds made settle-64000 20 % slower.
const SKEWED_SPEEDS: f64 = 0.125;

/// At most this many particles (every k-th) estimate the median speed.
const MEDIAN_SAMPLES: usize = 1024;

/// Each particle's displacement allowance for a list built now (m). In a flow whose speeds are
/// skewed ([`SKEWED_SPEEDS`]), h_max for the fastest particle and in proportion to its speed
/// for the others, h_i = h_max clamp(|v_i| / v_max, [`ALLOW_FLOOR`], 1), so that each is
/// expected to use up its allowance in about the same time and a slow particle gets a narrow
/// shell of candidates (T11: 2400–2670 candidates a step while it drains, 1400–1700 with them,
/// and 2–6 % off its time); otherwise, and at rest, h_max for every particle. A particle of
/// non-finite speed gets the floor (its position fails the next check anyway). With `uniform`,
/// h_max for every particle always.
#[allow(clippy::too_many_arguments)]
fn allowances(
    allow: &mut Vec<f64>,
    sample: &mut Vec<f64>,
    p: &Particles,
    h_max: f64,
    scan: &Scan,
    parallel: bool,
    uniform: bool,
) -> (f64, f64) {
    allow.clear();
    let v2max = scan.v2max;
    let stride = p.len().div_ceil(MEDIAN_SAMPLES).max(1);
    sample.clear();
    if !uniform {
        sample.extend(p.vel.iter().step_by(stride).map(|v| v.norm_squared()));
    }
    let skewed = !sample.is_empty() && v2max.is_finite() && {
        let mid = sample.len() / 2;
        let (_, median2, _) = sample.select_nth_unstable_by(mid, f64::total_cmp);
        *median2 < SKEWED_SPEEDS * SKEWED_SPEEDS * v2max
    };
    if !skewed {
        allow.resize(p.len(), h_max);
        // max(r_i + h) is r_max + h: rounding keeps the order
        return (h_max, scan.r_max + h_max);
    }
    let inv = 1.0 / v2max.sqrt();
    let share = |r: f64| if r.is_nan() { ALLOW_FLOOR } else { r.clamp(ALLOW_FLOOR, 1.0) };
    allow.resize(p.len(), 0.0);
    // each allowance, and the smallest and the largest r + h
    parallel::chunks(
        allow,
        PASS_CHUNK,
        parallel,
        &|first, part| {
            let (mut lo, mut q) = (h_max, 0.0f64);
            for (i, h) in (first..).zip(part) {
                *h = h_max * share(p.vel[i].norm() * inv);
                lo = lo.min(*h);
                q = q.max(p.radius[i] + *h);
            }
            (lo, q)
        },
        &|a, b| (a.0.min(b.0), a.1.max(b.1)),
    )
}

/// Sort each row of `rows`-cell rows of the cell-sorted particles `sorted` (rows start at
/// `cell_start[row × row_cells]`) by x, ties by index, and put the sorted x (on a periodic x
/// wrapped into its interval) into `row_x`; task t sorts the rows `bounds[t]..bounds[t + 1]`
/// with the scratch of `bufs[t]`, in parallel with `parallel`.
#[allow(clippy::too_many_arguments)]
fn sort_rows(
    sorted: &mut [u32],
    row_x: &mut Vec<f64>,
    cell_start: &[u32],
    bounds: &[usize],
    row_cells: usize,
    grid: &Grid,
    p: &Particles,
    bufs: &mut [SearchBuf],
    parallel: bool,
) {
    let (lo, len) = (grid.lo[0], grid.size[0] * grid.n[0] as f64);
    let key = |i: u32| {
        let x = p.pos[i as usize].x;
        if grid.periodic[0] { lo + (x - lo).rem_euclid(len) } else { x }
    };
    row_x.clear();
    row_x.resize(sorted.len(), 0.0);
    let row_start = |r: usize| cell_start[r * row_cells] as usize;
    // one task's rows: its slices of `sorted` and `row_x` start at particle `first`
    let task = |rows: std::ops::Range<usize>, first: usize, ids: &mut [u32], xs: &mut [f64], buf: &mut SearchBuf| {
        let by_x = &mut buf.by_x;
        for r in rows {
            let (s, e) = (row_start(r) - first, row_start(r + 1) - first);
            by_x.clear();
            by_x.extend(ids[s..e].iter().map(|&i| (key(i), i)));
            by_x.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (k, &(x, i)) in by_x.iter().enumerate() {
                (xs[s + k], ids[s + k]) = (x, i);
            }
        }
    };
    let tasks = bounds.len() - 1;
    if !parallel {
        task(bounds[0]..bounds[tasks], 0, sorted, row_x, &mut bufs[0]);
        return;
    }
    let mut parts = Vec::with_capacity(tasks);
    let (mut ids, mut xs) = (sorted, &mut row_x[..]);
    for (t, buf) in bufs[..tasks].iter_mut().enumerate() {
        let size = row_start(bounds[t + 1]) - row_start(bounds[t]);
        let (a, rest) = ids.split_at_mut(size);
        let (b, rest_x) = xs.split_at_mut(size);
        parts.push((t, a, b, buf));
        (ids, xs) = (rest, rest_x);
    }
    let run = |_, part: &mut [(usize, &mut [u32], &mut [f64], &mut SearchBuf)]| {
        let (t, a, b, buf) = &mut part[0];
        task(bounds[*t]..bounds[*t + 1], row_start(bounds[*t]), a, b, buf);
    };
    parallel::chunks(&mut parts, 1, true, &run, &|(), ()| ());
}

/// A stable counting sort of the items `items()` yields, (bucket, item), into `out` (as long as
/// there are items): `starts` becomes the bucket starts (`buckets + 1` entries, the last the
/// total), and `each(run)` is called on every bucket's run of items if given. The buckets are
/// cut into `parts` ranges that run side by side: each part reads every item and places those
/// of its buckets, so the order is the same for any number of parts.
fn counting_sort<T: Copy + Send + Sync, I: Iterator<Item = (usize, T)>>(
    starts: &mut Vec<u32>,
    buckets: usize,
    items: &(impl Fn() -> I + Sync),
    out: &mut [T],
    parts: usize,
    each: Option<fn(&mut [T])>,
) {
    starts.clear();
    starts.resize(buckets + 1, 0);
    let parts = parts.clamp(1, buckets.max(1));
    let edge = |k: usize| k * buckets / parts;
    // each part counts the items of its buckets, bucket b's into starts[b + 1]
    let count = |s: &mut [u32], k: usize| {
        let lo = edge(k);
        for (b, _) in items() {
            if let Some(c) = s.get_mut(b.wrapping_sub(lo)) {
                *c += 1;
            }
        }
    };
    parallel::split_reduce(
        &mut starts[1..],
        0..parts,
        parts > 1,
        &|s, r| {
            let mid = parallel::middle(r.clone());
            let (a, b) = s.split_at_mut(edge(mid) - edge(r.start));
            (mid, a, b)
        },
        &count,
        &|(), ()| (),
    );
    for b in 0..buckets {
        starts[b + 1] += starts[b];
    }
    // each part places its items at its buckets' cursors (starts[b], which end at bucket b's end)
    let place = |(s, out): (&mut [u32], &mut [T]), k: usize| {
        let (lo, base) = (edge(k), s.first().map_or(0, |&c| c as usize));
        for (b, item) in items() {
            if let Some(c) = s.get_mut(b.wrapping_sub(lo)) {
                out[*c as usize - base] = item;
                *c += 1;
            }
        }
        if let Some(each) = each {
            let mut at = 0;
            for &end in s.iter() {
                each(&mut out[at..end as usize - base]);
                at = end as usize - base;
            }
        }
    };
    parallel::split_reduce(
        (&mut starts[..buckets], out),
        0..parts,
        parts > 1,
        &|(s, out), r| {
            let mid = parallel::middle(r.clone());
            let (a, b) = s.split_at_mut(edge(mid) - edge(r.start));
            // a part's items start at its first bucket's cursor
            let at = b[0] as usize - a[0] as usize;
            let (oa, ob) = out.split_at_mut(at);
            (mid, (a, oa), (b, ob))
        },
        &place,
        &|(), ()| (),
    );
    // starts[b] is bucket b's end now: shift to the starts (the last stays the total)
    starts.copy_within(0..buckets, 1);
    starts[0] = 0;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ParticleData;

    fn lattice(n: usize, spacing: f64, r: f64) -> Particles {
        let mut p = Particles::default();
        let mut state = 12345u64;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    let jitter = ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.3 * spacing;
                    let d = ParticleData {
                        position: Vec3::new(
                            i as f64 * spacing + jitter,
                            j as f64 * spacing,
                            k as f64 * spacing - jitter,
                        ),
                        radius: r,
                        ..Default::default()
                    };
                    p.push(&d, 1.0, 1.0);
                }
            }
        }
        p
    }

    /// Every pair (a < c) closer than `reach`, by trying them all.
    fn brute_force(p: &Particles, mi: &MinImage, reach: f64) -> Vec<[u32; 2]> {
        let mut want = Vec::new();
        for a in 0..p.len() {
            for c in a + 1..p.len() {
                let mut d = p.pos[a] - p.pos[c];
                mi.apply(&mut d);
                if d.norm() < reach {
                    want.push([a as u32, c as u32]);
                }
            }
        }
        want
    }

    /// `n` particles at uniformly random places in [−0.5, 6.5)³ (radius 0.55): pairs in every
    /// direction of the stencil.
    fn cloud(n: usize) -> Particles {
        let mut p = Particles::default();
        let mut state = 99u64;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 7.0 - 0.5
        };
        for _ in 0..n {
            let position = Vec3::new(uniform(), uniform(), uniform());
            p.push(&ParticleData { position, radius: 0.55, ..Default::default() }, 1.0, 1.0);
        }
        p
    }

    /// 300 particles along one row of cells, 0.05 apart (each within reach of ~48 others): a
    /// search task keeps its pairs aside [`HITS`] at a time, and every one reaches the list.
    #[test]
    fn a_crowded_row_keeps_every_pair() {
        let mut p = Particles::default();
        for i in 0..300 {
            let position = Vec3::new(i as f64 * 0.05, 0.01 * (i % 3) as f64, -0.01 * (i % 5) as f64);
            p.push(&ParticleData { position, radius: 0.55, ..Default::default() }, 1.0, 1.0);
        }
        let mi = MinImage::default();
        let mut nl = NeighborList::new(0.1);
        nl.build(&p, &[], &mi, false, &[]);
        let want = brute_force(&p, &mi, 1.2);
        assert!(want.len() > 20 * HITS);
        assert_eq!(nl.pairs, want);
    }

    /// A rank's ghosts (`apart`) meet the particles it owns, never each other.
    #[test]
    fn particles_kept_apart_have_no_pairs_among_themselves() {
        let p = cloud(800);
        let apart: Vec<bool> = (0..p.len()).map(|i| p.pos[i].x < 2.0).collect();
        let mi = MinImage::default();
        let mut nl = NeighborList::new(0.05);
        nl.build(&p, &[], &mi, false, &apart);
        let want: Vec<[u32; 2]> = brute_force(&p, &mi, 1.15)
            .into_iter()
            .filter(|pr| !(apart[pr[0] as usize] && apart[pr[1] as usize]))
            .collect();
        assert!(want.iter().any(|pr| apart[pr[0] as usize] || apart[pr[1] as usize]));
        assert!(want.len() < brute_force(&p, &mi, 1.15).len());
        assert_eq!(nl.pairs, want);
    }

    /// Radii from 0.15 to 0.55: each pair's reach r_a + r_b + skin is its own, the search's
    /// window along x is the largest a particle can have.
    #[test]
    fn polydisperse_pairs_are_those_within_their_reach() {
        let mut p = cloud(800);
        for (i, r) in p.radius.iter_mut().enumerate() {
            *r = 0.15 + 0.4 * ((i * 7919) % 101) as f64 / 100.0;
        }
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let skin = 0.05;
        let axes = |k: usize| -> Vec<PeriodicBoundary> {
            [Vec3::x(), Vec3::y(), Vec3::z()][..k]
                .iter()
                .map(|&a| PeriodicBoundary::new(a, -0.5, 6.5).unwrap())
                .collect()
        };
        for (k, parallel) in [(0, false), (1, false), (3, false), (0, true), (1, true), (3, true)] {
            let b = axes(k);
            let mi = MinImage::from_boundaries(&b);
            let mut nl = NeighborList::new(skin);
            two.install(|| nl.build(&p, &b, &mi, parallel, &[]));
            let mut want = Vec::new();
            for a in 0..p.len() {
                for c in a + 1..p.len() {
                    let mut d = p.pos[a] - p.pos[c];
                    mi.apply(&mut d);
                    if d.norm() < p.radius[a] + p.radius[c] + skin {
                        want.push([a as u32, c as u32]);
                    }
                }
            }
            assert!(want.len() > 500, "{} pairs", want.len());
            assert_eq!(nl.pairs, want, "{k} periodic axes, parallel={parallel}");
        }
    }

    #[test]
    fn force_blocks_grow_with_the_scene() {
        assert_eq!((force_block(1), force_block(8000), force_block(1 << 20)), (1024, 1024, FORCE_BLOCK));
        // an eighth of a mid-size scene: up to 32768 particles the blocks are those of the
        // former cap of 4096
        assert_eq!((force_block(32768), force_block(64000), FORCE_BLOCK), (4096, 8000, 65536));
    }

    #[test]
    fn the_counting_sort_is_stable_and_the_same_in_any_number_of_parts() {
        // (bucket, item) with repeated buckets, empty buckets and items out of order
        let mut state = 7u64;
        let items: Vec<(usize, [u32; 2])> = (0..5000)
            .map(|k| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 33) as usize % 300, [k, (state >> 40) as u32 % 50])
            })
            .collect();
        let mut want = items.clone();
        want.sort_by_key(|&(b, it)| (b, it[1]));
        let want: Vec<[u32; 2]> = want.into_iter().map(|(_, it)| it).collect();
        let by_second: fn(&mut [[u32; 2]]) = |run| run.sort_by_key(|it| it[1]);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        for (buckets, parts) in [(300, 1), (300, 2), (300, 3), (300, 7), (1000, 3)] {
            let (mut starts, mut out) = (Vec::new(), vec![[0, 0]; items.len()]);
            pool.install(|| {
                counting_sort(&mut starts, buckets, &|| items.iter().copied(), &mut out, parts, Some(by_second))
            });
            assert_eq!(out, want, "{parts} parts");
            assert_eq!(starts.len(), buckets + 1);
            for b in 0..buckets {
                let n = items.iter().filter(|it| it.0 == b).count();
                assert_eq!((starts[b + 1] - starts[b]) as usize, n, "bucket {b}, {parts} parts");
            }
        }
        // no items, no buckets
        let mut starts = Vec::new();
        counting_sort(&mut starts, 0, &|| std::iter::empty::<(usize, u32)>(), &mut [], 2, None);
        assert_eq!(starts, [0]);
    }

    #[test]
    fn finds_exactly_the_brute_force_pairs() {
        let p = cloud(600);
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let x = || PeriodicBoundary::new(Vec3::x(), -0.5, 6.5).unwrap();
        let all = || {
            vec![
                x(),
                PeriodicBoundary::new(Vec3::y(), -0.5, 6.5).unwrap(),
                PeriodicBoundary::new(Vec3::z(), -0.5, 6.5).unwrap(),
            ]
        };
        // a periodic axis of 2 cells (two layers of the lattice in 2.5 m): −1 and +1 are the
        // same cell, the full stencil is used
        let short = || vec![PeriodicBoundary::new(Vec3::y(), -0.5, 2.0).unwrap()];
        let mut thin = Particles::default();
        for i in (0..p.len()).filter(|&i| p.pos[i].y < 2.0) {
            thin.push(&ParticleData { position: p.pos[i], radius: 0.55, ..Default::default() }, 1.0, 1.0);
        }
        assert_eq!(Grid::new(bounds(&thin), thin.len(), &short(), 1.2).n[1], 2);
        for (name, p, b) in
            [("none", &p, vec![]), ("x", &p, vec![x()]), ("xyz", &p, all()), ("short y", &thin, short())]
        {
            for parallel in [false, true] {
                let mi = MinImage::from_boundaries(&b);
                let mut nl = NeighborList::new(0.1);
                two.install(|| nl.build(p, &b, &mi, parallel, &[]));
                assert!(nl.pairs.windows(2).all(|w| w[0] < w[1]), "pairs sorted by (P, I)");
                assert_eq!(nl.pairs, brute_force(p, &mi, 1.2), "periodic {name}, parallel={parallel}");
            }
        }
        for (periodic, parallel) in [(false, false), (true, false), (false, true), (true, true)] {
            let b = if periodic { vec![x()] } else { vec![] };
            let mi = MinImage::from_boundaries(&b);
            let mut nl = NeighborList::new(0.1);
            two.install(|| nl.build(&p, &b, &mi, parallel, &[]));
            let want = brute_force(&p, &mi, 1.2);
            // wall candidates: what `fill` gives (see also `Wall::near_particles`)
            let near = |i: usize, w: usize| p.pos[i][w] < 2.0;
            let fill = |w: usize, _: bool, _: &[f64], list: &mut Vec<u32>| {
                list.extend((0..p.len() as u32).filter(|&i| near(i as usize, w)))
            };
            // a third wall moves: every particle is its candidate, and no list is filled for it
            two.install(|| nl.build_wall_lists(p.len(), 3, |w| w == 2, fill));
            assert_eq!(nl.wall_all, [false, false, true]);
            assert!(nl.wall_near[2].is_empty());
            for w in 0..2 {
                let expect: Vec<u32> = (0..p.len() as u32).filter(|&i| near(i as usize, w)).collect();
                assert!(!expect.is_empty());
                assert_eq!(nl.wall_near[w], expect, "wall {w} parallel={parallel}");
            }
            // blocks of 50 particles: each block's pairs are those with P in it, its cross
            // pairs exactly those with I in it and P before it, in pair order
            nl.index_blocks(uniform_blocks(p.len(), 50));
            let blocks = p.len().div_ceil(50);
            assert_eq!(nl.block_pairs.len(), blocks + 1);
            for t in 0..blocks {
                let own = &want[nl.block_pairs[t] as usize..nl.block_pairs[t + 1] as usize];
                assert!(own.iter().all(|pr| pr[0] as usize / 50 == t));
                let cross: Vec<usize> = nl.cross[nl.cross_start[t] as usize..nl.cross_start[t + 1] as usize]
                    .iter()
                    .map(|&k| k as usize)
                    .collect();
                let expect: Vec<usize> = (0..want.len())
                    .filter(|&k| want[k][1] as usize / 50 == t && want[k][0] as usize / 50 != t)
                    .collect();
                assert!(!expect.is_empty() || t == 0);
                assert_eq!(cross, expect, "block {t}");
            }
        }
    }

    /// With all particles at one z the grid is one cell thick (the stencil is the 2D one: its
    /// rows at z ± 1 fall outside), and the list is still every pair once; with fewer than two
    /// particles the build stops before the grid.
    #[test]
    fn flat_scenes_use_a_one_cell_thick_grid_and_single_particles_no_grid() {
        let mut flat = Particles::default();
        for i in 0..6 {
            for j in 0..6 {
                let d =
                    ParticleData { position: Vec3::new(i as f64, j as f64, 0.5), radius: 0.55, ..Default::default() };
                flat.push(&d, 1.0, 1.0);
            }
        }
        assert_eq!(Grid::new(bounds(&flat), flat.len(), &[], 1.2).n[2], 1);
        let mut nl = NeighborList::new(0.1);
        nl.build(&flat, &[], &MinImage::default(), false, &[]);
        assert_eq!(nl.pairs, brute_force(&flat, &MinImage::default(), 1.2));
        let mut one = Particles::default();
        one.push(&ParticleData { radius: 0.4, ..Default::default() }, 1.0, 1.0);
        let mut nl = NeighborList::new(0.1);
        nl.build(&one, &[], &MinImage::default(), false, &[]);
        assert!(nl.pairs.is_empty() && nl.cell_of.is_empty() && nl.cell_start.is_empty());
    }

    /// A static floor at z = −1 (normal −z): its candidates are the particles within r + reach.
    fn floor_fill(p: &Particles) -> impl Fn(usize, bool, &[f64], &mut Vec<u32>) + '_ {
        |_, _, reach, list| {
            list.extend(
                (0..p.len() as u32).filter(|&i| p.pos[i as usize].z + 1.0 < p.radius[i as usize] + reach[i as usize]),
            )
        }
    }

    #[test]
    fn a_drift_common_to_all_particles_ages_the_list_only_where_no_static_wall_relies_on_it() {
        let mut p = lattice(5, 1.0, 0.5);
        let mi = MinImage::default();
        let mut nl = NeighborList::new(0.2);
        nl.build(&p, &[], &mi, false, &[]);
        nl.build_wall_lists(p.len(), 0, |_| false, floor_fill(&p));
        let start = p.pos.clone();
        // a chute's flow: every particle carried 0.5 along x (h = 0.1), the layers sheared by
        // up to ~0.17 (each particle within 0.09 of the midrange of the displacements)
        let carry = |p: &mut Particles, shear: f64| {
            for (x, x0) in p.pos.iter_mut().zip(&start) {
                *x = x0 + Vec3::new(0.5 + shear * x0.z, 0.0, 0.0);
            }
        };
        carry(&mut p, 0.04);
        assert!(!nl.needs_rebuild(&p, &mi), "only the pairs: the relative displacements count");
        let mut touching = 0;
        for a in 0..p.len() {
            for c in a + 1..p.len() {
                if (p.pos[a] - p.pos[c]).norm() < p.radius[a] + p.radius[c] {
                    assert!(nl.pairs.contains(&[a as u32, c as u32]), "pair {a}-{c} missed");
                    touching += 1;
                }
            }
        }
        assert!(touching > 20, "{touching} touching pairs");
        // sheared by ~0.26: some particle is more than h from any common drift
        carry(&mut p, 0.06);
        assert!(nl.needs_rebuild(&p, &mi));
        // a static wall's candidates were chosen within r + h: the displacements count
        carry(&mut p, 0.04);
        nl.build_wall_lists(p.len(), 1, |_| false, floor_fill(&p));
        assert!(nl.needs_rebuild(&p, &mi), "a static wall's list: the displacements count");
    }

    /// Particles falling together at 1 m/s onto a static floor, each swinging at up to 0.05 m/s
    /// about the fall: the first list lasts until the fall passes its allowance (the floor's
    /// candidates were chosen within it); each next build lets the floor's candidates reach
    /// further by the last list's common drift, so the lists come to last several times as long.
    /// No particle ever touches the floor unlisted, and no pair in contact is missed.
    #[test]
    fn a_static_walls_reach_grows_with_the_common_drift_of_a_settling_scene() {
        let mut p = lattice(4, 1.0, 0.45);
        let mi = MinImage::default();
        let flow = |i: usize, t: f64| Vec3::new(0.0, 0.05 * (30.0 * t + 0.7 * i as f64).sin(), -1.0);
        for i in 0..p.len() {
            p.vel[i] = flow(i, 0.0);
        }
        let mut nl = NeighborList::new(0.2);
        let build = |nl: &mut NeighborList, p: &Particles| {
            nl.build(p, &[], &mi, false, &[]);
            nl.build_wall_lists(p.len(), 1, |_| false, floor_fill(p));
        };
        build(&mut nl, &p);
        let (dt, mut built_at, mut lives, mut floor_touches) = (1e-3, 0, vec![], 0);
        for step in 1..=3000 {
            let mut rel: f64 = 0.0;
            for i in 0..p.len() {
                p.vel[i] = flow(i, step as f64 * dt);
                p.pos[i] += p.vel[i] * dt;
                rel = rel.max((p.vel[i] - nl.drift_velocity()).norm());
            }
            if nl.check_drift(rel, dt, &p, &mi) {
                build(&mut nl, &p);
                lives.push(step - built_at);
                built_at = step;
                continue;
            }
            for i in 0..p.len() {
                if p.pos[i].z + 1.0 < p.radius[i] {
                    assert!(nl.wall_near[0].contains(&(i as u32)), "step {step}: {i} touches the floor unlisted");
                    floor_touches += 1;
                }
                for c in i + 1..p.len() {
                    if (p.pos[i] - p.pos[c]).norm() < p.radius[i] + p.radius[c] {
                        assert!(nl.pairs.contains(&[i as u32, c as u32]), "step {step}: pair {i}-{c} missed");
                    }
                }
            }
        }
        assert!(floor_touches > 1000, "{floor_touches} particle-steps on the floor");
        // h = 0.1 against a fall of 1 m/s: the first list lasts ~100 steps
        assert!((80..=100).contains(&lives[0]), "{lives:?}");
        let last = lives[lives.len() - 3..].iter().min().unwrap();
        assert!(*last >= 4 * lives[0], "{lives:?}");
    }

    /// A flow that carries every particle at 2 m/s along x, sheared (0.03 z m/s) and each
    /// particle swinging at up to 0.3 m/s about it: the list ages by the displacements beyond
    /// the common drift, through the bound that grows by max|v_i − v̄| dt and the measurements
    /// it asks for. Serially v̄ is the build's midrange of the velocities; on a rank it is 0
    /// until the ranks agree on one, U is v̄ τ, and the rank checks its own particles only (its
    /// ghosts here keep stale positions, as those no pair reads do). While the list stands, no
    /// two checked particles have closed in by more than twice the allowance, and every pair
    /// in contact is a candidate; the absolute displacements would rebuild every 40 steps, the
    /// bound alone every 300.
    #[test]
    fn a_common_drift_velocity_ages_the_list_by_the_flow_beyond_it() {
        for rank in [false, true] {
            let mut p = lattice(5, 1.0, 0.5);
            let mi = MinImage::default();
            let ghost: Vec<bool> = (0..p.len()).map(|i| rank && i % 4 == 0).collect();
            let flow = |i: usize, x: &Vec3, t: f64| {
                Vec3::new(2.0 + 0.03 * x.z + 0.3 * (20.0 * t + 0.7 * i as f64).sin(), 0.0, 0.0)
            };
            for i in 0..p.len() {
                p.vel[i] = flow(i, &p.pos[i], 0.0);
            }
            let mut nl = NeighborList::new(0.2);
            nl.uniform_allowances = rank;
            let build = |nl: &mut NeighborList, p: &Particles| {
                nl.build(p, &[], &mi, false, if rank { &ghost } else { &[] });
                if rank {
                    assert_eq!(nl.drift_velocity(), Vec3::zeros(), "a rank's v̄ waits for the ranks");
                    let own = (0..p.len()).filter(|&i| !ghost[i]);
                    let lo = own.clone().fold(Vec3::repeat(f64::INFINITY), |m, i| m.inf(&p.vel[i]));
                    let hi = own.fold(Vec3::repeat(f64::NEG_INFINITY), |m, i| m.sup(&p.vel[i]));
                    nl.common_velocity = midrange(lo, hi);
                }
                assert!((nl.drift_velocity().x - 2.06).abs() < 0.3, "v̄ {}", nl.drift_velocity());
            };
            build(&mut nl, &p);
            let mut start = p.pos.clone();
            let (dt, mut rebuilds, mut measured, mut touching) = (1e-3, 0, 0, 0);
            for step in 1..=3000 {
                let v_bar = nl.drift_velocity();
                let mut rel: f64 = 0.0;
                for i in (0..p.len()).filter(|&i| !ghost[i]) {
                    p.vel[i] = flow(i, &p.pos[i], step as f64 * dt);
                    p.pos[i] += p.vel[i] * dt;
                    rel = rel.max((p.vel[i] - v_bar).norm());
                }
                let before = nl.drift;
                if nl.check_drift(rel, dt, &p, &mi) {
                    build(&mut nl, &p);
                    start.clone_from(&p.pos);
                    rebuilds += 1;
                    continue;
                }
                measured += (nl.drift < before) as usize;
                let own: Vec<usize> = (0..p.len()).filter(|&i| !ghost[i]).collect();
                for (k, &a) in own.iter().enumerate() {
                    for &c in &own[k + 1..] {
                        let closed = ((p.pos[a] - start[a]) - (p.pos[c] - start[c])).norm();
                        assert!(closed <= nl.skin * (1.0 + 1e-6), "step {step}: {a}-{c} closed in by {closed}");
                        if (p.pos[a] - p.pos[c]).norm() < p.radius[a] + p.radius[c] {
                            assert!(nl.pairs.contains(&[a as u32, c as u32]), "step {step}: pair {a}-{c} missed");
                            touching += 1;
                        }
                    }
                }
            }
            assert!((1..=4).contains(&rebuilds), "rank {rank}: {rebuilds} rebuilds in 3000 steps");
            assert!(measured >= 5, "rank {rank}: the bound was tightened {measured} times");
            assert!(touching > 1000, "{touching} pair-steps in contact");
        }
    }

    /// The drift bound answers as a measurement would: no rebuild while every particle is
    /// within its allowance of its build position moved by the common drift the list tracks
    /// (none for skewed allowances), a rebuild once one is not (one fast particle
    /// among slow ones, speeds changing from step to step). Built at rest the allowances are all
    /// skin/2; built from the speeds, they follow them while particle 3 is fast (a skewed flow),
    /// and the list still holds every pair in contact.
    #[test]
    fn the_drift_bound_never_misses_a_particle_that_moved_far() {
        for from_speeds in [false, true] {
            let mut p = lattice(5, 1.0, 0.45);
            let mi = MinImage::default();
            let mut nl = NeighborList::new(0.2);
            nl.build(&p, &[], &mi, false, &[]);
            let mut start = p.pos.clone();
            let dt = 1e-3;
            let mut state = 7u64;
            let mut rand = || {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let dirs: Vec<Vec3> =
                (0..p.len()).map(|_| Vec3::new(rand() - 0.5, rand() - 0.5, rand() - 0.5).normalize()).collect();
            let (mut rebuilds, mut measured, mut skewed, mut touching) = (0, 0, 0, 0);
            for step in 0..4000 {
                // each particle keeps its direction; most crawl, particle 3 is fast in bursts
                let mut vmax: f64 = 0.0;
                let v_bar = nl.drift_velocity();
                for (i, ((x, v), dir)) in p.pos.iter_mut().zip(&mut p.vel).zip(&dirs).enumerate() {
                    let speed = if i == 3 && step % 300 < 100 { 2.0 } else { 0.05 * rand() };
                    *x += dir * speed * dt;
                    if from_speeds {
                        *v = dir * speed;
                    }
                    vmax = vmax.max((dir * speed - v_bar).norm());
                }
                let before = nl.drift;
                let rebuild = nl.check_drift(vmax, dt, &p, &mi);
                if nl.drift < before {
                    measured += 1;
                }
                if rebuild {
                    assert!(nl.needs_rebuild(&p, &mi), "step {step}: rebuild only when a particle moved far");
                    nl.build(&p, &[], &mi, false, &[]);
                    start.clone_from(&p.pos);
                    rebuilds += 1;
                    skewed += !nl.uniform as usize;
                    assert_eq!(nl.uniform, nl.allow.iter().all(|&h| h == 0.5 * nl.skin));
                    if !nl.uniform {
                        assert_eq!(nl.allow[3], 0.5 * nl.skin, "the fastest particle has the whole allowance");
                        assert!(nl.allow.iter().all(|&h| h >= ALLOW_FLOOR * 0.5 * nl.skin));
                    }
                    let q = |i: usize| p.radius[i] + nl.allow[i];
                    let within = |a: usize, c: usize| (p.pos[a] - p.pos[c]).norm() < q(a) + q(c);
                    let want: Vec<[u32; 2]> = (0..p.len())
                        .flat_map(|a| {
                            (a + 1..p.len()).filter(move |&c| within(a, c)).map(move |c| [a as u32, c as u32])
                        })
                        .collect();
                    assert_eq!(nl.pairs, want, "step {step}: the pairs within their reach");
                } else {
                    // beyond the common drift U the list tracks (0 for skewed allowances)
                    let u = nl.drift_now();
                    let moved: Vec<f64> = p.pos.iter().zip(&start).map(|(x, x0)| (x - x0 - u).norm()).collect();
                    for (i, (d, h)) in moved.iter().zip(&nl.allow).enumerate() {
                        assert!(d <= h, "step {step}: particle {i} moved {d} > its allowance {h} unnoticed");
                    }
                    let far = moved.iter().zip(&nl.allow).map(|(d, h)| d - (h - nl.allow_min)).fold(0.0, f64::max);
                    // the bound is on the distance from the stored f32 positions, which are within
                    // `rounding` of the true ones
                    assert!(nl.drift + nl.rounding >= far, "step {step}: bound {} < excess {far}", nl.drift);
                    // every pair in contact is a candidate
                    for a in 0..p.len() {
                        for c in a + 1..p.len() {
                            if (p.pos[a] - p.pos[c]).norm() < p.radius[a] + p.radius[c] {
                                assert!(nl.pairs.contains(&[a as u32, c as u32]), "step {step}: pair {a}-{c} missed");
                                touching += 1;
                            }
                        }
                    }
                }
            }
            assert!(rebuilds >= 10, "{rebuilds} rebuilds");
            assert!(measured >= 5, "the bound was tightened by measurements {measured} times");
            assert_eq!(skewed > 0, from_speeds, "{skewed} of {rebuilds} builds followed the speeds");
            assert!(touching > 100, "particle 3 must meet others: {touching} pair-steps in contact");
        }
    }
}
