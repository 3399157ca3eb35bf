//! Neighbour search: a Verlet list of candidate pairs built on a cell grid.
//!
//! The grid has cells no smaller than the largest interaction distance 2 r_max + skin, so every
//! pair closer than that lies in the same or an adjacent cell (27 cells in 3D; when all particles
//! share one z the grid is one cell thick and the stencil is the 2D one of 9 cells). Pairs closer
//! than r_i + r_j + skin are kept; the list stays valid until some particle has moved more than
//! skin/2 since the build (then no pair can have come into contact unseen).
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
use crate::particles::Particles;
use rayon::prelude::*;

/// Tasks of the parallel candidate search per thread (tasks are cut by particle count; more
/// than one a thread evens out the cost per particle).
const SEARCH_TASKS_PER_THREAD: usize = 4;

/// Particles (consecutive storage indices) per force block of a large scene.
pub const FORCE_BLOCK: usize = 4096;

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
    /// Particles per force block of the index below.
    pub block: usize,
    /// `pairs[block_pairs[t]..block_pairs[t + 1]]`: the pairs whose P lies in force block t.
    pub block_pairs: Vec<u32>,
    /// `cross[cross_start[t]..cross_start[t + 1]]`: the pairs whose I lies in block t and P in an
    /// earlier block, increasing.
    pub cross_start: Vec<u32>,
    pub cross: Vec<u32>,
    /// Verlet skin (m).
    pub skin: f64,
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
    /// Buffers of the candidate search, one per task.
    search: Vec<SearchBuf>,
    /// First cell of each search task, and the end.
    task_cells: Vec<usize>,
}

/// What one task of the candidate search reuses between builds: the pairs it found, its
/// stencil as runs of the cell-sorted particles, and the particles of those runs (index,
/// position, radius + skin).
#[derive(Clone, Debug, Default)]
struct SearchBuf {
    pairs: Vec<[u32; 2]>,
    runs: Vec<(u32, u32)>,
    candidates: Vec<(u32, Vec3, f64)>,
}

/// The inputs of the candidate search: particles sorted into the cells of the grid.
struct Search<'a> {
    grid: &'a Grid,
    table: &'a [Vec<[usize; 3]>; 3],
    half: bool,
    skin: f64,
    cell_start: &'a [u32],
    sorted: &'a [u32],
    p: &'a Particles,
    mi: &'a MinImage,
}

impl Search<'_> {
    /// The candidate pairs of the cells `cells` (flat indices, x fastest) with the cells of their
    /// stencils, each pair once, into `buf.pairs` as (min, max).
    fn run(&self, cells: std::ops::Range<usize>, buf: &mut SearchBuf) {
        // the distance check is compiled without the minimum image when no axis is periodic
        if self.mi.any() { self.run_t::<true>(cells, buf) } else { self.run_t::<false>(cells, buf) }
    }

    fn run_t<const PERIODIC: bool>(&self, cells: std::ops::Range<usize>, buf: &mut SearchBuf) {
        let SearchBuf { pairs, runs, candidates } = buf;
        pairs.clear();
        let (grid, p, half) = (self.grid, self.p, self.half);
        for c in cells {
            let (s0, e0) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
            if s0 == e0 {
                continue;
            }
            let (cx, cy, cz) = (c % grid.n[0], (c / grid.n[0]) % grid.n[1], c / (grid.n[0] * grid.n[1]));
            // the stencil as runs of the cell-sorted particles: cells next to each other along x
            // are next to each other there; with the half stencil the own cell is paired with
            // itself below, the runs are its forward neighbours
            if half {
                grid.forward_runs(self.table, [cx, cy, cz], self.cell_start, runs);
            } else {
                grid.full_runs([cx, cy, cz], self.cell_start, runs);
            }
            // the candidates of this cell's stencil, gathered once
            candidates.clear();
            for &(s1, e1) in runs.iter() {
                for &b in &self.sorted[s1 as usize..e1 as usize] {
                    candidates.push((b, p.pos[b as usize], p.radius[b as usize] + self.skin));
                }
            }
            let own = &self.sorted[s0..e0];
            for (k, &a) in own.iter().enumerate() {
                let (xa, ra) = (p.pos[a as usize], p.radius[a as usize]);
                let mut check = |b: u32, xb: &Vec3, reach_b: f64| {
                    let mut d = xa - xb;
                    if PERIODIC {
                        self.mi.apply(&mut d);
                    }
                    let reach = ra + reach_b;
                    if d.norm_squared() < reach * reach {
                        pairs.push(if a < b { [a, b] } else { [b, a] });
                    }
                };
                if half {
                    // within the own cell, each pair once
                    for &b in &own[k + 1..] {
                        check(b, &p.pos[b as usize], p.radius[b as usize] + self.skin);
                    }
                    for (b, xb, reach_b) in candidates.iter() {
                        check(*b, xb, *reach_b);
                    }
                } else {
                    // the full stencil sees each pair from both sides: keep one
                    for (b, xb, reach_b) in candidates.iter() {
                        if *b > a {
                            check(*b, xb, *reach_b);
                        }
                    }
                }
            }
        }
    }
}

/// Squared distance between x and a stored build position; the minimum image only for particles
/// that were wrapped by a periodic boundary since the build.
#[inline(always)]
pub fn displacement2(x: &Vec3, x0: &[f32; 3], wrapped: bool, mi: &MinImage) -> f64 {
    let mut d = Vec3::new(x.x - x0[0] as f64, x.y - x0[1] as f64, x.z - x0[2] as f64);
    if wrapped {
        mi.apply(&mut d);
    }
    d.norm_squared()
}

/// Where to cut the blocks `range` (two or more; pairs from `starts`) so that both sides hold
/// about half the pairs, each side at least one block. Only who computes a block depends on it,
/// never a result.
pub(crate) fn halve(starts: &[u32], range: std::ops::Range<usize>) -> usize {
    let (lo, hi) = (range.start + 1, range.end - 1);
    let half = (starts[range.start] as i64 + starts[range.end] as i64) / 2;
    let off = |k: usize| (starts[k] as i64 - half).abs();
    // the first cut with at least half the pairs before it, or the one before if that is closer
    let k = (lo + starts[lo..=hi].partition_point(|&s| (s as i64) < half)).min(hi);
    if k > lo && off(k - 1) < off(k) { k - 1 } else { k }
}

/// A memory order with particles sorted by cell (cells of size `cell` over the particles'
/// bounding box, z slowest, x fastest) and by id within a cell: neighbours in space become
/// neighbours in memory. A function of the positions, radii and ids only.
pub fn cell_order(p: &Particles, boundaries: &[PeriodicBoundary], cell: f64) -> Vec<u32> {
    let grid = Grid::new(p, boundaries, cell);
    // one u64 per particle, (cell, id): the grid has at most 4 n + 64 < 2³² cells for any n a
    // u32 id can count, and ids are unique, so no two keys tie
    let mut keys: Vec<u64> = (0..p.len()).map(|i| ((grid.cell(&p.pos[i]) as u64) << 32) | p.id[i] as u64).collect();
    keys.sort_unstable();
    keys.into_iter().map(|k| p.index_of[(k & 0xffff_ffff) as usize]).collect()
}

/// The cell grid of one build.
struct Grid {
    lo: [f64; 3],
    size: [f64; 3],
    n: [usize; 3],
    periodic: [bool; 3],
}

impl Grid {
    fn new(p: &Particles, boundaries: &[PeriodicBoundary], cell: f64) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for x in &p.pos {
            for k in 0..3 {
                lo[k] = lo[k].min(x[k]);
                hi[k] = hi[k].max(x[k]);
            }
        }
        let mut periodic = [false; 3];
        for b in boundaries {
            periodic[b.axis] = true;
            lo[b.axis] = b.lo;
            hi[b.axis] = b.hi;
        }
        let max_cells = 4 * p.len() + 64;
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

    /// The 13 forward neighbours of cell c (dz > 0, or dz = 0 and dy > 0, or dz = dy = 0 and
    /// dx > 0) as runs [start, end) of the cell-sorted particles (`cell_start`), from the
    /// neighbour table; valid when [`Grid::half_stencil_ok`]. A row of cells along x is one run,
    /// or two where a periodic x wraps.
    fn forward_runs(&self, table: &[Vec<[usize; 3]>; 3], c: [usize; 3], cell_start: &[u32], out: &mut Vec<(u32, u32)>) {
        out.clear();
        // the x cells of a row as inclusive runs: cx − 1..cx + 1 (clipped, or split where x
        // wraps: periodic axes have at least 3 cells here), and cx + 1 alone
        let [l, cx, r] = table[0][c[0]];
        let mut row = [(0, 0); 2];
        let m = match (l, r) {
            (usize::MAX, usize::MAX) => {
                row[0] = (cx, cx);
                1
            }
            (usize::MAX, r) => {
                row[0] = (cx, r);
                1
            }
            (l, usize::MAX) => {
                row[0] = (l, cx);
                1
            }
            (l, r) if l > cx => {
                row = [(cx, r), (l, l)];
                2
            }
            (l, r) if r < cx => {
                row = [(l, cx), (r, r)];
                2
            }
            (l, r) => {
                row[0] = (l, r);
                1
            }
        };
        // the row (dy, dz) at table offsets (oy, oz) (0: −1, 1: 0, 2: +1), cells `xs` of it
        let mut push_row = |oy: usize, oz: usize, xs: &[(usize, usize)]| {
            let (y, z) = (table[1][c[1]][oy], table[2][c[2]][oz]);
            if y == usize::MAX || z == usize::MAX {
                return;
            }
            let base = (z * self.n[1] + y) * self.n[0];
            for &(x0, x1) in xs {
                let (s, e) = (cell_start[base + x0], cell_start[base + x1 + 1]);
                if s < e {
                    out.push((s, e));
                }
            }
        };
        if r != usize::MAX {
            push_row(1, 1, &[(r, r)]);
        }
        for (oy, oz) in [(2, 1), (0, 2), (1, 2), (2, 2)] {
            push_row(oy, oz, &row[..m]);
        }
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
        NeighborList { skin, block: FORCE_BLOCK, ..Default::default() }
    }

    /// Index the pairs by force blocks unless the index is current for `n` particles.
    pub fn ensure_blocks(&mut self, n: usize) {
        let block = force_block(n);
        let blocks = n.div_ceil(block).max(1);
        let current = self.block == block
            && self.block_pairs.len() == blocks + 1
            && self.block_pairs[blocks] as usize == self.pairs.len();
        if !current {
            self.index_blocks(n, block);
        }
    }

    /// Heap bytes held for the candidate pairs: the list, its cross-pair index and the search's
    /// buffers (capacities).
    pub fn pair_bytes(&self) -> usize {
        let pairs = |v: &Vec<[u32; 2]>| v.capacity() * std::mem::size_of::<[u32; 2]>();
        pairs(&self.pairs) + self.cross.capacity() * 4 + self.search.iter().map(|b| pairs(&b.pairs)).sum::<usize>()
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
        self.cross = Vec::new();
        self.pos_at_build = Vec::new();
        self.cell_of = Vec::new();
        self.sorted = Vec::new();
        self.search = Vec::new();
    }

    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// True if the list must be rebuilt: invalidated, or a particle moved more than skin/2.
    pub fn needs_rebuild(&self, p: &Particles, mi: &MinImage) -> bool {
        // a NaN position counts as moved
        let d2 = self.max_displacement2(p, mi);
        d2 > self.displacement_limit2() || d2.is_nan()
    }

    /// The largest squared displacement since the build, measured (∞ for an invalid list).
    fn max_displacement2(&self, p: &Particles, mi: &MinImage) -> f64 {
        if !self.valid || self.pos_at_build.len() != p.len() {
            return f64::INFINITY;
        }
        let wrapped = |i: usize| self.wrapped.get(i).copied().unwrap_or(true);
        let d2 = |(i, (x, x0)): (usize, (&Vec3, &[f32; 3]))| displacement2(x, x0, wrapped(i), mi);
        // the largest, or NaN if any is: the same in any order
        let larger = |m: f64, d: f64| if d > m || d.is_nan() { d } else { m };
        if self.parallel {
            p.pos.par_iter().zip(&self.pos_at_build).enumerate().map(d2).reduce(|| 0.0, larger)
        } else {
            p.pos.iter().zip(&self.pos_at_build).enumerate().map(d2).fold(0.0, larger)
        }
    }

    /// After a drift by at most `step` (m) per particle: true if the list must be rebuilt.
    /// The bound grows by `step` each call (plus a relative 10⁻⁹ for rounding); only when it
    /// passes skin/2 are the displacements measured, and then the measurement (if still
    /// within skin/2) becomes the new bound. The answer is the same as measuring every step;
    /// most steps cost one addition instead of a pass over the positions.
    pub fn check_drift(&mut self, step: f64, p: &Particles, mi: &MinImage) -> bool {
        self.drift += step * (1.0 + 1e-9);
        let limit2 = self.displacement_limit2();
        if self.drift * self.drift <= limit2 {
            return false;
        }
        let d2 = self.max_displacement2(p, mi);
        if d2 <= limit2 {
            self.drift = d2.sqrt() * (1.0 + 1e-9);
            false
        } else {
            true
        }
    }

    /// The squared displacement beyond which the list is stale: (skin/2 − rounding of the stored
    /// build positions)².
    pub fn displacement_limit2(&self) -> f64 {
        let h = (0.5 * self.skin - 2.0 * self.rounding).max(0.0);
        h * h
    }

    /// Rebuild the list from the current positions (the candidate search on rayon's threads
    /// with `parallel`; the list is the same).
    pub fn build(&mut self, p: &Particles, boundaries: &[PeriodicBoundary], mi: &MinImage, parallel: bool) {
        let n = p.len();
        self.pairs.clear();
        self.builds += 1;
        self.valid = true;
        self.parallel = parallel;
        self.drift = 0.0;
        let to_f32 = |x: &Vec3| [x.x as f32, x.y as f32, x.z as f32];
        self.pos_at_build.clear();
        if parallel {
            self.pos_at_build.par_extend(p.pos.par_iter().map(to_f32));
        } else {
            self.pos_at_build.extend(p.pos.iter().map(to_f32));
        }
        self.rounding = p.pos.iter().map(|x| x.amax()).fold(0.0, f64::max) * f32::EPSILON as f64;
        if n < 2 {
            return;
        }
        let (_, r_max) = p.radius_range();
        let grid = Grid::new(p, boundaries, 2.0 * r_max + self.skin);
        let ncell = grid.n[0] * grid.n[1] * grid.n[2];

        // counting sort of particles into cells
        self.cell_of.clear();
        if parallel {
            self.cell_of.par_extend(p.pos.par_iter().map(|x| grid.cell(x) as u32));
        } else {
            self.cell_of.extend(p.pos.iter().map(|x| grid.cell(x) as u32));
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        let sorted = &mut self.sorted;
        let by_cell = self.cell_of.iter().enumerate().map(|(i, &c)| (c as usize, i as u32));
        counting_sort(&mut self.cell_start, ncell, by_cell, |slot, i| sorted[slot] = i);

        // every pair once, from the half stencil (the own cell and its 13 forward neighbours; all
        // neighbours when a short periodic axis makes −1 and +1 the same cell), in tasks of about
        // equal numbers of particles over runs of cells ...
        let table = grid.neighbour_table();
        let search = Search {
            grid: &grid,
            table: &table,
            half: grid.half_stencil_ok(),
            skin: self.skin,
            cell_start: &self.cell_start,
            sorted: &self.sorted,
            p,
            mi,
        };
        let tasks = if parallel { SEARCH_TASKS_PER_THREAD * rayon::current_num_threads() } else { 1 };
        self.search.resize_with(tasks, SearchBuf::default);
        self.task_cells.clear();
        self.task_cells.extend((0..tasks).map(|k| self.cell_start.partition_point(|&s| (s as usize) < k * n / tasks)));
        self.task_cells.push(ncell);
        let bounds = &self.task_cells;
        if parallel {
            self.search.par_iter_mut().enumerate().for_each(|(k, buf)| search.run(bounds[k]..bounds[k + 1], buf));
        } else {
            search.run(0..ncell, &mut self.search[0]);
        }
        // ... then ordered by (P, I): a counting sort by P, then each P's partners sorted
        let found = &self.search[..tasks];
        self.pairs.resize(found.iter().map(|b| b.pairs.len()).sum(), [0, 0]);
        let pairs = &mut self.pairs;
        let by_p = found.iter().flat_map(|b| &b.pairs).map(|pr| (pr[0] as usize, *pr));
        counting_sort(&mut self.cell_start, n, by_p, |slot, pr| pairs[slot] = pr);
        for i in 0..n {
            self.pairs[self.cell_start[i] as usize..self.cell_start[i + 1] as usize].sort_unstable_by_key(|pr| pr[1]);
        }
        self.index_blocks(n, force_block(n));
    }

    /// Build the candidate particles of every wall: every particle for a wall with
    /// `moving(w)`, else those `fill(w, parallel, list)` puts into the empty `list`, in increasing
    /// order (the particles that may reach wall w within the skin; `parallel` as the last build).
    pub fn build_wall_lists(
        &mut self,
        n: usize,
        walls: usize,
        moving: impl Fn(usize) -> bool,
        fill: impl Fn(usize, bool, &mut Vec<u32>),
    ) {
        self.wrapped.clear();
        self.wrapped.resize(n, false);
        self.wrapped_list.clear();
        self.wall_near.resize_with(walls, Vec::new);
        self.wall_all.clear();
        for w in 0..walls {
            let all = moving(w);
            self.wall_all.push(all);
            let list = &mut self.wall_near[w];
            list.clear();
            if !all {
                fill(w, self.parallel, list);
            }
        }
    }

    /// Index the sorted pairs by force blocks of `block` particles: each block's own pairs
    /// (by P) and its cross pairs (by I, P in an earlier block), a counting sort in pair order.
    pub(crate) fn index_blocks(&mut self, n: usize, block: usize) {
        let blocks = n.div_ceil(block).max(1);
        self.block = block;
        // the pairs are sorted by P: each block's own pairs are a run, found by bisection
        let pairs = &self.pairs;
        self.block_pairs.clear();
        self.block_pairs.extend((0..=blocks).map(|t| pairs.partition_point(|pr| (pr[0] as usize) < t * block) as u32));
        self.cross.clear();
        if blocks == 1 {
            // one block: every pair is its own
            self.cross_start.clear();
            self.cross_start.extend([0, 0]);
            return;
        }
        let cross_pairs = pairs.iter().enumerate().filter_map(|(k, pr)| {
            let (tp, ti) = (pr[0] as usize / block, pr[1] as usize / block);
            (ti != tp).then_some((ti, k as u32))
        });
        self.cross.resize(cross_pairs.clone().count(), 0);
        let cross = &mut self.cross;
        counting_sort(&mut self.cross_start, blocks, cross_pairs, |slot, k| cross[slot] = k);
    }
}

/// A stable counting sort of `items` (bucket, item) into `buckets` buckets: `starts` becomes the
/// bucket starts (`buckets + 1` entries, the last the total) and `place(slot, item)` puts each
/// item at its slot. No scratch array: the starts serve as the cursors, from each bucket's end.
fn counting_sort<T>(
    starts: &mut Vec<u32>,
    buckets: usize,
    items: impl DoubleEndedIterator<Item = (usize, T)> + Clone,
    mut place: impl FnMut(usize, T),
) {
    starts.clear();
    starts.resize(buckets + 1, 0);
    for (b, _) in items.clone() {
        starts[b + 1] += 1;
    }
    for b in 0..buckets {
        starts[b + 1] += starts[b];
    }
    let total = starts[buckets];
    // the last item first, each bucket filled from its end: the items keep their order
    for (b, item) in items.rev() {
        starts[b + 1] -= 1;
        place(starts[b + 1] as usize, item);
    }
    // starts[b + 1] is bucket b's start now
    starts.copy_within(1..=buckets, 0);
    starts[buckets] = total;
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

    #[test]
    fn blocks_are_cut_where_the_pairs_halve() {
        assert_eq!((force_block(1), force_block(8000), force_block(1 << 20)), (1024, 1024, FORCE_BLOCK));
        // pairs per block 10, 0, 0, 30, 5, 5: half of the 50 pairs lies after block 3
        let starts = [0, 10, 10, 10, 40, 45, 50];
        assert_eq!(halve(&starts, 0..6), 4);
        // each side keeps a block, however the pairs lie
        assert_eq!(halve(&[0, 0, 100], 0..2), 1);
        assert_eq!(halve(&[0, 100, 100, 100], 0..3), 1);
        assert_eq!(halve(&[0, 0, 0, 100], 0..3), 2);
        // a sub-range: blocks 3..6 hold 30, 5, 5
        assert_eq!(halve(&starts, 3..6), 4);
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
        assert_eq!(Grid::new(&thin, &short(), 1.2).n[1], 2);
        for (name, p, b) in
            [("none", &p, vec![]), ("x", &p, vec![x()]), ("xyz", &p, all()), ("short y", &thin, short())]
        {
            for parallel in [false, true] {
                let mi = MinImage::from_boundaries(&b);
                let mut nl = NeighborList::new(0.1);
                two.install(|| nl.build(p, &b, &mi, parallel));
                assert!(nl.pairs.windows(2).all(|w| w[0] < w[1]), "pairs sorted by (P, I)");
                assert_eq!(nl.pairs, brute_force(p, &mi, 1.2), "periodic {name}, parallel={parallel}");
            }
        }
        for (periodic, parallel) in [(false, false), (true, false), (false, true), (true, true)] {
            let b = if periodic { vec![x()] } else { vec![] };
            let mi = MinImage::from_boundaries(&b);
            let mut nl = NeighborList::new(0.1);
            two.install(|| nl.build(&p, &b, &mi, parallel));
            let want = brute_force(&p, &mi, 1.2);
            // wall candidates: what `fill` gives (see also `Wall::near_particles`)
            let near = |i: usize, w: usize| p.pos[i][w] < 2.0;
            let fill = |w: usize, _: bool, list: &mut Vec<u32>| {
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
            nl.index_blocks(p.len(), 50);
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
        assert_eq!(Grid::new(&flat, &[], 1.2).n[2], 1);
        let mut nl = NeighborList::new(0.1);
        nl.build(&flat, &[], &MinImage::default(), false);
        assert_eq!(nl.pairs, brute_force(&flat, &MinImage::default(), 1.2));
        let mut one = Particles::default();
        one.push(&ParticleData { radius: 0.4, ..Default::default() }, 1.0, 1.0);
        let mut nl = NeighborList::new(0.1);
        nl.build(&one, &[], &MinImage::default(), false);
        assert!(nl.pairs.is_empty() && nl.cell_of.is_empty() && nl.cell_start.is_empty());
    }

    /// The drift bound answers as a measurement would: no rebuild while every particle is
    /// within skin/2 of its build position, a rebuild once one is not (one fast particle among
    /// slow ones, speeds changing from step to step).
    #[test]
    fn the_drift_bound_never_misses_a_particle_that_moved_far() {
        let mut p = lattice(5, 1.0, 0.45);
        let mi = MinImage::default();
        let mut nl = NeighborList::new(0.2);
        nl.build(&p, &[], &mi, false);
        let mut start = p.pos.clone();
        let dt = 1e-3;
        let mut state = 7u64;
        let mut rand = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let dirs: Vec<Vec3> =
            (0..p.len()).map(|_| Vec3::new(rand() - 0.5, rand() - 0.5, rand() - 0.5).normalize()).collect();
        let (mut rebuilds, mut measured) = (0, 0);
        for step in 0..4000 {
            // each particle keeps its direction; most crawl, particle 3 is fast in bursts
            let mut vmax: f64 = 0.0;
            for (i, (x, dir)) in p.pos.iter_mut().zip(&dirs).enumerate() {
                let speed = if i == 3 && step % 300 < 100 { 2.0 } else { 0.05 * rand() };
                *x += dir * speed * dt;
                vmax = vmax.max(speed);
            }
            let far = (0..p.len()).map(|i| (p.pos[i] - start[i]).norm()).fold(0.0, f64::max);
            let before = nl.drift;
            let rebuild = nl.check_drift(vmax * dt, &p, &mi);
            if nl.drift < before {
                measured += 1;
            }
            if rebuild {
                assert!(nl.needs_rebuild(&p, &mi), "step {step}: rebuild only when a particle moved far");
                nl.build(&p, &[], &mi, false);
                start.clone_from(&p.pos);
                rebuilds += 1;
            } else {
                assert!(far <= 0.5 * nl.skin, "step {step}: a particle moved {far} > skin/2 unnoticed");
                // the bound is on the distance from the stored f32 positions, which are within
                // `rounding` of the true ones
                assert!(nl.drift + nl.rounding >= far, "step {step}: bound {} < displacement {far}", nl.drift);
            }
        }
        assert!(rebuilds >= 10, "{rebuilds} rebuilds");
        assert!(measured >= 5, "the bound was tightened by measurements {measured} times");
    }
}
