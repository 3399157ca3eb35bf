//! A scene decomposed over several processes (ranks): the hooks through which the stepping
//! pipeline, the run loop and the output writer work on one rank's part of it. The `mpi`
//! feature's [`crate::mpi::Decomposition`] implements them; a serial run has no [`Domain`] and
//! pays one `Option` test at each hook.
//!
//! A rank's [`Simulation`] holds the particles it owns and copies of the other ranks' particles
//! near its part of space (ghosts), all in the order the whole scene stores them, so that every
//! sum over a particle's contacts runs in the serial order ([`crate::neighbor`]): a rank's
//! forces on its own particles are the serial run's, bit for bit. Ghosts are stored with inverse
//! mass 0 (they drift with their velocity, and no force moves them); after every drift their
//! owners' states replace those that some pair reads ([`Domain::update_ghosts`]).

use crate::particles::Particles;
use crate::simulation::Simulation;

/// One rank's side of a decomposition. Every method marked collective must be called by every
/// rank at the same point of the same step.
pub trait Domain: Send + Sync {
    /// Number of ranks.
    fn size(&self) -> usize;
    /// This rank (0 writes the files).
    fn rank(&self) -> usize;
    /// Particles in the whole scene.
    fn whole_len(&self) -> usize;
    /// Ranks on this rank's machine, itself included (they share its last-level cache).
    fn ranks_here(&self) -> usize;
    /// Whether the next force evaluation must redistribute whatever the lists say (the scene
    /// is not cut into bricks yet).
    fn wants_redistribute(&self) -> bool;
    /// Per local slot: whether it holds a copy of another rank's particle (empty: none does).
    fn ghosts(&self) -> &[bool];
    /// The runs [begin, end) of local slots the particle pass covers, in storage order: every
    /// slot that is not a ghost, and ghosts in short gaps between them (their owners' states
    /// replace what the pass makes of them; ghosts have inverse mass 0, so no force is set).
    fn pass_runs(&self) -> &[[u32; 2]];
    /// Whether `b` holds on any rank (collective).
    fn any(&self, b: bool) -> bool;
    /// The largest `x` over the ranks (collective; NaN if any is NaN).
    fn max(&self, x: f64) -> f64;
    /// Σ `x` over the ranks, in rank order (collective).
    fn sum(&self, x: f64) -> f64;
    /// After the drift: the ghosts that some pair of this rank's list reads take their owners'
    /// positions and velocities, and angular velocities with `rotation` (collective; the others
    /// are brought up to date before the lists are rebuilt); a ghost its owner's periodic
    /// boundary moved is marked wrapped in `nb`, as the owner marks it. With `stale` (whether
    /// this rank's lists must be rebuilt), whether any rank's must, where the update's messages
    /// can say it (each rank sends to every other; else `None`, and [`Domain::any`] must ask).
    fn update_ghosts(
        &mut self,
        p: &mut Particles,
        nb: &mut crate::neighbor::NeighborList,
        mi: &crate::boundary::MinImage,
        rotation: bool,
        stale: Option<bool>,
    ) -> Option<bool>;
    /// Before the neighbour lists are rebuilt: particles move to the ranks whose part of space
    /// they are in, with their contact histories, ghosts are chosen again, and the lists are
    /// rebuilt (collective).
    fn redistribute(&mut self, sim: &mut Simulation);
    /// The memory reorder of this step ([`Simulation::sort_by_cell`]): the owned particles
    /// take their places in the whole scene's new order (collective; they move at the next
    /// [`Domain::redistribute`], which the reorder asks for).
    fn reorder(&mut self, sim: &mut Simulation);
    /// The whole scene, on rank 0 (collective; `None` on the other ranks): every particle in the
    /// serial storage order, the contacts of the last evaluation, the walls' force sums.
    fn gather(&mut self, sim: &Simulation) -> Option<Simulation>;
    /// Make `sim` the whole scene on every rank (collective), until the next force evaluation
    /// cuts it again: what a script callback that reads or changes particles sees.
    fn make_whole(&mut self, sim: &mut Simulation);
}

/// Whether this process is one of several ranks `mpirun` started (Open MPI's or a PMI
/// launcher's environment says so); a build without the `mpi` feature refuses to run as one.
pub fn launched_by_mpirun() -> bool {
    std::env::var("OMPI_COMM_WORLD_SIZE").or_else(|_| std::env::var("PMI_SIZE")).is_ok_and(|s| s != "1")
}

/// The optional domain of a [`Simulation`]. A copy of a simulation (for a background save, a
/// study) is a serial scene: it has none.
#[derive(Default)]
pub struct DomainSlot(pub Option<Box<dyn Domain>>);

impl Clone for DomainSlot {
    fn clone(&self) -> Self {
        DomainSlot(None)
    }
}

impl std::fmt::Debug for DomainSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(d) => write!(f, "rank {} of {}", d.rank(), d.size()),
            None => f.write_str("serial"),
        }
    }
}

impl Simulation {
    /// Whether local slot `i` is a ghost (never in a serial run).
    pub fn is_ghost(&self, i: usize) -> bool {
        self.ghosts().get(i).copied().unwrap_or(false)
    }

    /// [`Domain::ghosts`]; empty in a serial run.
    pub fn ghosts(&self) -> &[bool] {
        self.domain.0.as_ref().map_or(&[], |d| d.ghosts())
    }

    /// Whether this simulation is one rank's part of a decomposed scene.
    pub fn is_decomposed(&self) -> bool {
        self.domain.0.is_some()
    }

    /// Particles in the whole scene (this simulation's in a serial run).
    pub fn whole_len(&self) -> usize {
        match &self.domain.0 {
            // a rank holding the whole scene (what a script added included)
            Some(d) if !d.wants_redistribute() => d.whole_len(),
            _ => self.particles.len(),
        }
    }

    /// The particles this machine's caches hold for the scene, as the pair kernel's fetch
    /// thresholds ([`crate::simulation::Parallelism`]) count them: this simulation's, times the
    /// ranks on its machine (their particles share the last-level cache).
    pub fn cached_len(&self) -> usize {
        self.particles.len() * self.domain.0.as_ref().map_or(1, |d| d.ranks_here())
    }

    /// Whether `b` holds on any rank (`b` itself in a serial run; collective).
    pub fn any_rank(&self, b: bool) -> bool {
        self.domain.0.as_ref().map_or(b, |d| d.any(b))
    }

    /// The largest `x` over the ranks (collective).
    pub fn max_over_ranks(&self, x: f64) -> f64 {
        self.domain.0.as_ref().map_or(x, |d| d.max(x))
    }

    /// Σ `x` over the ranks (collective).
    pub fn sum_over_ranks(&self, x: f64) -> f64 {
        self.domain.0.as_ref().map_or(x, |d| d.sum(x))
    }

    /// Hold the whole scene on every rank until the next force evaluation (collective; nothing
    /// in a serial run): a script's access to the particles. Costs a gather of every particle
    /// to every rank.
    pub fn hold_whole(&mut self) {
        self.with_domain(|d, s| d.make_whole(s));
    }

    /// Run `f` with the domain taken out of the simulation (it works on the simulation).
    pub(crate) fn with_domain(&mut self, f: impl FnOnce(&mut dyn Domain, &mut Simulation)) {
        if let Some(mut d) = self.domain.0.take() {
            f(d.as_mut(), self);
            self.domain.0 = Some(d);
        }
    }
}
