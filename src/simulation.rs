//! The simulation: every data set of a scene (species, particles, walls, boundaries, output
//! settings, time) plus the derived contact state. `pipeline` steps it; `io` reads and writes it.

use crate::boundary::PeriodicBoundary;
use crate::contact::History;
use crate::contact::friction::Springs;
use crate::error::{Error, Result};
use crate::files::OutputSettings;
use crate::integrator::{Gear, Integrator};
use crate::math::{MercuryRng, Vec3, is_finite};
use crate::neighbor::NeighborList;
use crate::particles::{ParticleData, Particles, inertia_of, mass_of};
use crate::species::{ContactParams, SpeciesTable};
use crate::walls::Wall;
use std::collections::HashMap;

/// A particle-wall contact found in the last force evaluation (storage index of the particle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallContact {
    pub particle: u32,
    pub wall: u32,
    /// Total contact force on the particle (N).
    pub force: Vec3,
    /// Torque on the particle from this contact (N m).
    pub torque: Vec3,
    /// Contact torque τ_c (rolling, torsion), on the particle.
    pub contact_torque: Vec3,
    pub contact_point: Vec3,
    pub overlap: f64,
    /// Unit normal from the wall to the particle.
    pub normal: Vec3,
    pub normal_force: f64,
    pub history: History,
}

impl WallContact {
    /// A record to fill: no force, no spring.
    pub const EMPTY: WallContact = WallContact {
        particle: 0,
        wall: 0,
        force: Vec3::new(0.0, 0.0, 0.0),
        torque: Vec3::new(0.0, 0.0, 0.0),
        contact_torque: Vec3::new(0.0, 0.0, 0.0),
        contact_point: Vec3::new(0.0, 0.0, 0.0),
        overlap: 0.0,
        normal: Vec3::new(0.0, 0.0, 0.0),
        normal_force: 0.0,
        history: History::ZERO,
    };
}

/// The script a scene came from, as its restart files record it: `dem run --restart FILE`
/// finds the script there, and warns when its text has changed since.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScriptOrigin {
    /// The script's path (absolute where it could be made so).
    pub path: std::path::PathBuf,
    /// FNV-1a (64 bit) of its text: a change, not a cryptographic check.
    pub hash: u64,
}

impl ScriptOrigin {
    /// The origin of the script at `path` with text `text`.
    pub fn new(path: &std::path::Path, text: &str) -> Self {
        let path = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        ScriptOrigin { path, hash: fnv1a(text.as_bytes()) }
    }

    /// Whether `text` is the text this origin recorded.
    pub fn matches(&self, text: &str) -> bool {
        fnv1a(text.as_bytes()) == self.hash
    }
}

/// FNV-1a, 64 bit.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// What the force loop must model for this scene (decided when a run starts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Model {
    /// Some species pair has a non-zero friction coefficient: tangential springs and torques.
    pub friction: bool,
    /// Some species pair has rolling or torsion friction: those springs too (else a contact
    /// keeps its sliding spring alone, and those laws are not compiled into the kernel).
    pub rolling: bool,
    /// Angular velocities are integrated.
    pub rotation: bool,
    /// Orientations are integrated too: rotation is on and something reads them (an output file
    /// that writes them, a script callback, the REPL: [`Simulation::orientation_observed`]). No
    /// force on a sphere depends on its orientation.
    pub orientation: bool,
    /// Some boundary is periodic.
    pub periodic: bool,
}

impl Model {
    /// Everything on: what [`Simulation::force_full_model`] selects.
    pub const FULL: Model = Model { friction: true, rolling: true, rotation: true, orientation: true, periodic: true };
}

/// `friction` or `frictionless`, then `+rolling`, `+rotation`, `+orientation` and `+periodic`
/// where on (`frictionless+periodic`, `friction+rotation+periodic`).
impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.friction { "friction" } else { "frictionless" })?;
        if self.rolling {
            f.write_str("+rolling")?;
        }
        if self.rotation {
            f.write_str("+rotation")?;
        }
        if self.orientation {
            f.write_str("+orientation")?;
        }
        if self.periodic {
            f.write_str("+periodic")?;
        }
        Ok(())
    }
}

/// Contact state carried between steps.
#[derive(Clone, Debug, Default)]
pub struct ContactState {
    pub neighbors: NeighborList,
    /// Force on P of each candidate pair in the last evaluation (valid where `pair_touch`).
    pub pair_force: Vec<Vec3>,
    pub pair_touch: Vec<bool>,
    /// Spring history of each pair (friction only).
    pub pair_hist: PairSprings,
    /// Torques on P and I of each pair (friction only).
    pub pair_torque: Vec<[Vec3; 2]>,
    /// Particle-wall contacts of the last evaluation, sorted by (particle, wall) where friction
    /// needs it (see the wall pass), else possibly by (wall, particle).
    pub wall_contacts: Vec<WallContact>,
    /// The previous step's contacts while the wall pass runs (their springs), scratch after.
    pub(crate) prev_wall_contacts: Vec<WallContact>,
    /// Scratch of the wall pass: where each run of contacts (one per wall, then the wrapped
    /// particles') starts, and the runs' read positions while they are merged.
    pub(crate) wall_runs: Vec<(usize, usize)>,
    /// Histories restored from a restart file, keyed by (id P, id I), taken at the next build.
    pub pending_pair_history: HashMap<(u32, u32), History>,
    pub(crate) pair_table: Vec<ContactParams>,
    pub(crate) table_species: usize,
    pub(crate) table_version: Option<u64>,
    pub model: Model,
    /// The Verlet skin was chosen by dem and may adapt; false once a user sets it.
    pub skin_auto: bool,
    /// Step of the last neighbour build of this run (None before the first).
    pub(crate) last_build_step: Option<u64>,
    /// The last evaluation did not record its contacts (`pair_force`, `pair_touch` of its own
    /// pairs, `wall_contacts`, and the walls' force and torque): [`Simulation::record_contacts`]
    /// computes them from the state, which is still the evaluation's until the run loop's next
    /// drift.
    pub(crate) records_deferred: bool,
    /// No evaluation defers its records before this step (set when deferred records were
    /// needed, so a script that reads or writes after every step pays no second evaluation).
    pub(crate) defer_from_step: u64,
}

impl ContactState {
    /// Forget what each candidate pair holds (force, touching flag, springs, torques): the
    /// particles they index are replaced.
    pub(crate) fn forget_pair_records(&mut self) {
        self.pair_force.clear();
        self.pair_touch.clear();
        self.pair_hist.release();
        self.pair_torque.clear();
    }

    /// Heap bytes held per candidate pair, all pairs together: the neighbour list's and the
    /// per-pair results (force, touching, springs and torques with friction), as allocated.
    pub fn pair_bytes(&self) -> usize {
        use std::mem::size_of;
        self.neighbors.pair_bytes()
            + self.pair_force.capacity() * size_of::<Vec3>()
            + self.pair_touch.capacity()
            + self.pair_hist.bytes()
            + self.pair_torque.capacity() * size_of::<[Vec3; 2]>()
    }
}

/// The spring histories of the candidate pairs, one per pair (friction only): the sliding springs
/// alone, or all three springs where some species pair has rolling or torsion friction
/// ([`Model::rolling`]). The pair kernel reads and writes them as [`Springs`].
#[derive(Clone, Debug)]
pub enum PairSprings {
    Sliding(Vec<Vec3>),
    Full(Vec<History>),
}

impl Default for PairSprings {
    fn default() -> Self {
        PairSprings::Sliding(Vec::new())
    }
}

impl PairSprings {
    pub fn len(&self) -> usize {
        match self {
            PairSprings::Sliding(v) => v.len(),
            PairSprings::Full(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The springs of pair `k`.
    pub fn get(&self, k: usize) -> Option<History> {
        match self {
            PairSprings::Sliding(v) => v.get(k).map(Springs::history),
            PairSprings::Full(v) => v.get(k).copied(),
        }
    }

    /// Set the springs of pair `k` (those the store keeps).
    pub fn set(&mut self, k: usize, h: &History) {
        match self {
            PairSprings::Sliding(v) => v[k] = Springs::from_history(h),
            PairSprings::Full(v) => v[k] = *h,
        }
    }

    /// Heap bytes held.
    pub fn bytes(&self) -> usize {
        match self {
            PairSprings::Sliding(v) => v.capacity() * std::mem::size_of::<Vec3>(),
            PairSprings::Full(v) => v.capacity() * std::mem::size_of::<History>(),
        }
    }

    /// Fill with `springs(k)` for pairs 0..n (called in that order), keeping all three springs
    /// with `rolling` (the memory is kept where the kind stays, else given back).
    pub(crate) fn refill(&mut self, rolling: bool, n: usize, mut springs: impl FnMut(usize) -> History) {
        fn fill<H: Springs>(v: &mut Vec<H>, n: usize, mut springs: impl FnMut(usize) -> History) {
            v.clear();
            crate::neighbor::snug(v, n);
            v.extend((0..n).map(|k| H::from_history(&springs(k))));
        }
        match (self, rolling) {
            (PairSprings::Sliding(v), false) => fill(v, n, springs),
            (PairSprings::Full(v), true) => fill(v, n, springs),
            (me, false) => *me = PairSprings::Sliding((0..n).map(|k| springs(k).sliding).collect()),
            (me, true) => *me = PairSprings::Full((0..n).map(&mut springs).collect()),
        }
    }

    /// No pair (the memory is given back).
    pub(crate) fn release(&mut self) {
        *self = PairSprings::default();
    }
}

/// When the force loop uses several threads (if rayon has more than one), and when its pair
/// kernel prefetches. Results depend on neither: sums run in the same order either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parallelism {
    /// Go parallel from this many candidate pairs ...
    pub min_pairs: usize,
    /// ... or this many particles.
    pub min_particles: usize,
    /// From this many particles the pair kernel asks for the position and radius of the I of
    /// the pair 32 places on while it computes this one (a scene whose positions are far beyond
    /// a core's cache).
    pub prefetch_from: usize,
    /// From this many particles the pair kernel of sliding friction fetches, a chunk ahead, the
    /// particles its pairs reach first and the springs ([`crate::pipeline`]'s `Front`).
    /// Both thresholds count a rank's particles times the ranks on its machine
    /// ([`Simulation::cached_len`]): they share its last-level cache (two ranks of chute-64000,
    /// ~33000 particles and their ghosts each, ran faster fetching the front in 13 of 14
    /// alternating rounds on a loaded VM, by up to 40 %).
    pub fetch_front_from: usize,
}

impl Parallelism {
    /// Whether a pass over `n` particles runs on rayon's threads: there are several, and at
    /// least [`Parallelism::min_particles`] particles.
    pub fn over_particles(&self, n: usize) -> bool {
        n >= self.min_particles && rayon::current_num_threads() > 1
    }
}

impl Default for Parallelism {
    /// Measured on 2 cores (settle-N, force blocks balanced by pairs): threads lose at 4096
    /// particles (6600 pairs) and win from 8000 (11400 pairs). Prefetching the positions took
    /// 5–8 % off settle-10⁶'s steps, changed nothing at 64000 and 262144 particles, and cost T11
    /// (612) 6 %; prefetching the radii too took another 15–20 % off settle-10⁶'s pair pass and
    /// would cost settle-64000's 4 %. Fetching the front took 8–12 % off chute-64000's pair
    /// pass (66000 particles) and cost chute-24000's 1–7 % and chute-8000's 10 %.
    fn default() -> Self {
        Parallelism { min_pairs: 16_384, min_particles: 6144, prefetch_from: 200_000, fetch_front_from: 40_000 }
    }
}

/// A DEM simulation (MercuryDPM's `DPMBase`).
#[derive(Clone, Debug)]
pub struct Simulation {
    pub name: String,
    /// The domain box: sizes outputs and is the default for periodic boundaries; not a wall.
    pub domain_min: Vec3,
    pub domain_max: Vec3,
    /// Gravitational acceleration (m/s²).
    pub gravity: Vec3,
    /// Background drag b: every particle feels −b v (kg/s).
    pub background_drag: f64,
    pub time: f64,
    pub steps: u64,
    pub time_step: f64,
    /// `sim.time_step = "auto"`: [`Simulation::prepare`] sets dt = t_c,min/50 from the real
    /// masses ([`Simulation::auto_time_step`]).
    pub time_step_auto: bool,
    /// `sim.accuracy = 1e-3`: with [`Simulation::time_step_auto`], dt is the largest whose
    /// predicted restitution and contact-time errors stay below this ([`crate::study::accuracy`]).
    pub accuracy: Option<f64>,
    /// Run even if dt is beyond the stability limit of the stiffest contact (`--allow-unstable`);
    /// the blow-up check of the time loop still stops a run that explodes.
    pub allow_unstable: bool,
    /// Use the full model (friction kernel with tangential history, rotation, periodic images)
    /// even where the scene-minimal one is exact; for comparisons and benchmarks.
    pub force_full_model: bool,
    /// Something outside the engine reads orientations while or after it steps (a script
    /// callback, the REPL; set it where your own code reads them): rotating particles then
    /// integrate their orientations even where no output file writes them ([`Model::orientation`]).
    pub orientation_observed: bool,
    pub time_max: f64,
    /// 2 or 3: the `.data` format and the domain check (`setSystemDimensions`).
    pub system_dimensions: u8,
    /// 3 = spheres, 2 = discs: mass and inertia (`setParticleDimensions`).
    pub particle_dimensions: u8,
    pub species: SpeciesTable,
    pub particles: Particles,
    pub walls: Vec<Wall>,
    pub boundaries: Vec<PeriodicBoundary>,
    pub rng: MercuryRng,
    pub integrator: Integrator,
    /// Derivative arrays of the Gear scheme, allocated when it first steps.
    pub(crate) gear: Option<Gear>,
    pub output: OutputSettings,
    pub contacts: ContactState,
    pub parallel: Parallelism,
    pub(crate) phase: crate::pipeline::Phase,
    /// Forces and torques stored in the particles belong to the current state.
    pub(crate) forces_valid: bool,
    /// Counts changes made from outside the time loop ([`Simulation::touch`],
    /// [`Simulation::touch_forces`]): energy put in by a script, so the blow-up check resets.
    pub(crate) external_changes: u64,
    /// A density or the particle dimension changed since the masses were computed
    /// ([`Simulation::defer_mass_update`]).
    masses_stale: bool,
    /// The ranks of a decomposed scene ([`crate::domain`]); none in a serial run.
    pub domain: crate::domain::DomainSlot,
    /// The whole scene's smallest and largest radius, where this is one rank's part of it.
    pub(crate) radius_whole: Option<(f64, f64)>,
    /// The script this scene came from (written to restart files).
    pub script: Option<ScriptOrigin>,
}

impl Default for Simulation {
    fn default() -> Self {
        Simulation::new("dem")
    }
}

impl Simulation {
    /// An empty simulation with MercuryDPM's defaults (domain `[0, 1]³`, no gravity, tmax 1,
    /// dt unset).
    pub fn new(name: &str) -> Self {
        Simulation {
            name: name.to_string(),
            domain_min: Vec3::zeros(),
            domain_max: Vec3::new(1.0, 1.0, 1.0),
            gravity: Vec3::zeros(),
            background_drag: 0.0,
            time: 0.0,
            steps: 0,
            time_step: 0.0,
            time_step_auto: false,
            accuracy: None,
            allow_unstable: false,
            force_full_model: false,
            orientation_observed: false,
            time_max: 1.0,
            system_dimensions: 3,
            particle_dimensions: 3,
            species: SpeciesTable::default(),
            particles: Particles::default(),
            walls: Vec::new(),
            boundaries: Vec::new(),
            rng: MercuryRng::default(),
            integrator: Integrator::default(),
            gear: None,
            output: OutputSettings::default(),
            contacts: ContactState { neighbors: NeighborList::new(0.0), skin_auto: true, ..Default::default() },
            parallel: Parallelism::default(),
            phase: Default::default(),
            forces_valid: false,
            external_changes: 0,
            masses_stale: false,
            domain: Default::default(),
            radius_whole: None,
            script: None,
        }
    }

    /// Smallest and largest radius of the scene (of the whole scene on a rank of a decomposed
    /// one; 0, 0 when empty).
    pub fn radius_range(&self) -> (f64, f64) {
        self.radius_whole.unwrap_or_else(|| self.particles.radius_range())
    }

    /// Mark the state as changed from outside the time loop (forces are recomputed and the
    /// neighbour list rebuilt before the next step).
    /// Gear's derivative history restarts from the current forces.
    pub fn touch(&mut self) {
        self.forces_valid = false;
        self.contacts.neighbors.invalidate();
        self.gear = None;
        self.external_changes += 1;
    }

    /// Mark only the forces as stale (velocities or walls changed; the neighbour list stays).
    pub fn touch_forces(&mut self) {
        self.forces_valid = false;
        self.external_changes += 1;
    }

    /// Replace the state of particle `id`; recomputes its mass if radius or species changed.
    pub fn set_particle(&mut self, id: usize, d: &ParticleData) -> Result<()> {
        let i = self.particles.index(id).ok_or_else(|| {
            Error::invalid("particle", format!("particle {id} does not exist (there are {})", self.particles.len()))
        })?;
        validate_particle(d, self.species.len())?;
        let p = &mut self.particles;
        let moved = p.pos[i] != d.position || p.radius[i] != d.radius || p.species[i] as usize != d.species;
        p.pos[i] = d.position;
        p.vel[i] = d.velocity;
        p.set_spin(i, d.angular_velocity, d.orientation, d.torque);
        p.force[i] = d.force;
        p.radius[i] = d.radius;
        p.species[i] = d.species as u32;
        let (m, inertia) = self.mass_and_inertia(d.species, d.radius);
        self.particles.set_mass(i, m, inertia, d.fixed);
        if moved {
            self.touch()
        } else {
            self.touch_forces()
        }
        Ok(())
    }

    /// Whether the stored forces belong to the current state.
    pub fn forces_valid(&self) -> bool {
        self.forces_valid
    }

    /// Declare loaded forces valid (a restart continues without a fresh force evaluation).
    pub fn set_forces_valid(&mut self) {
        self.forces_valid = true;
    }

    /// Add a particle; its mass follows from its species' density. Returns its id.
    pub fn add_particle(&mut self, p: &ParticleData) -> Result<usize> {
        validate_particle(p, self.species.len())?;
        let (m, i) = self.mass_and_inertia(p.species, p.radius);
        self.check_mass(p.species, p.radius).map_err(|msg| Error::invalid("radius", msg))?;
        let id = self.particles.push(p, m, i);
        self.touch();
        Ok(id)
    }

    /// Mass and moment of inertia of a particle of the given species and radius.
    pub fn mass_and_inertia(&self, species: usize, radius: f64) -> (f64, f64) {
        let rho = self.species.get(species).map_or(0.0, |s| s.density);
        let m = mass_of(rho, radius, self.particle_dimensions);
        (m, inertia_of(m, radius, self.particle_dimensions))
    }

    /// Whether a particle of this species and radius has a positive, finite mass and moment of
    /// inertia with finite inverses (a radius of 1e308 or 1e-300 does not).
    pub(crate) fn check_mass(&self, species: usize, radius: f64) -> std::result::Result<(), String> {
        let (m, inertia) = self.mass_and_inertia(species, radius);
        let ok = |x: f64| x > 0.0 && x.is_finite() && (1.0 / x).is_finite();
        if ok(m) && ok(inertia) {
            return Ok(());
        }
        let density = self.species.get(species).map_or(0.0, |s| s.density);
        Err(format!(
            "radius {radius:?} with density {density:?} gives the mass {m:?} and the moment of inertia {inertia:?}: both must be positive and finite, and so must their inverses"
        ))
    }

    /// Recompute every particle's mass and inertia from its species (after a density change).
    pub fn update_masses(&mut self) {
        self.masses_stale = false;
        for i in 0..self.particles.len() {
            let s = self.particles.species[i] as usize;
            let (m, inertia) = self.mass_and_inertia(s, self.particles.radius[i]);
            let fixed = self.particles.is_fixed(i);
            self.particles.set_mass(i, m, inertia, fixed);
        }
    }

    /// Leave the masses and inertias as they are until [`Simulation::refresh_masses`] (after a
    /// change of a density or of the particle dimension): many changes, one O(N) update, to the
    /// values an update after each change would give. [`Simulation::prepare`] updates them in
    /// any case.
    pub fn defer_mass_update(&mut self) {
        self.masses_stale = true;
    }

    /// Whether [`Simulation::defer_mass_update`] left the masses to update.
    pub fn masses_stale(&self) -> bool {
        self.masses_stale
    }

    /// [`Simulation::update_masses`] if an update was deferred.
    pub fn refresh_masses(&mut self) {
        if self.masses_stale {
            self.update_masses();
        }
    }

    /// Add a wall; returns its index.
    pub fn add_wall(&mut self, w: Wall) -> Result<usize> {
        if w.species >= self.species.len() {
            return Err(Error::invalid(
                "wall species",
                format!("species index {} does not exist (there are {} species)", w.species, self.species.len()),
            ));
        }
        self.walls.push(w);
        self.touch();
        Ok(self.walls.len() - 1)
    }

    /// Add a periodic boundary; at most one per axis.
    pub fn add_boundary(&mut self, b: PeriodicBoundary) -> Result<usize> {
        if self.boundaries.iter().any(|o| o.axis == b.axis) {
            return Err(Error::invalid(
                "periodic boundary",
                format!("axis {} already has a periodic boundary", "xyz".as_bytes()[b.axis] as char),
            ));
        }
        self.boundaries.push(b);
        self.touch();
        Ok(self.boundaries.len() - 1)
    }

    /// Smallest and largest particle mass (non-fixed particles), if any.
    pub fn mass_range(&self) -> Option<(f64, f64)> {
        let p = &self.particles;
        let mut it = (0..p.len()).filter(|&i| !p.is_fixed(i)).map(|i| p.mass[i]);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), m| (lo.min(m), hi.max(m))))
    }

    /// Check every parameter before a run; messages name the parameter and its value.
    pub fn validate(&self) -> Result<()> {
        if !(self.time_step > 0.0 && self.time_step.is_finite()) {
            return Err(Error::invalid("time_step", format!("must be positive and finite, got {}", self.time_step)));
        }
        if !(self.time_max >= 0.0 && self.time_max.is_finite()) {
            return Err(Error::invalid("time_max", format!("must be non-negative and finite, got {}", self.time_max)));
        }
        if !self.time.is_finite() {
            return Err(Error::invalid("time", format!("must be finite, got {}", self.time)));
        }
        if !(is_finite(&self.gravity)) {
            return Err(Error::invalid("gravity", "must be finite"));
        }
        if !(self.background_drag.is_finite()) {
            return Err(Error::invalid("background_drag", format!("must be finite, got {}", self.background_drag)));
        }
        if !matches!(self.system_dimensions, 1..=3) {
            return Err(Error::invalid(
                "system_dimensions",
                format!("must be 1, 2 or 3, got {}", self.system_dimensions),
            ));
        }
        if !matches!(self.particle_dimensions, 1..=3) {
            return Err(Error::invalid(
                "particle_dimensions",
                format!("must be 1, 2 or 3, got {}", self.particle_dimensions),
            ));
        }
        for k in 0..3 {
            let (lo, hi) = (self.domain_min[k], self.domain_max[k]);
            let axis = ["x", "y", "z"][k];
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(Error::invalid(
                    format!("domain {axis}"),
                    format!("needs finite {axis}_min <= {axis}_max, got {lo} and {hi}"),
                ));
            }
        }
        if self.system_dimensions == 3 && self.domain_max.z <= self.domain_min.z {
            return Err(Error::invalid(
                "domain z",
                format!("a 3D simulation needs z_max > z_min, got {} and {}", self.domain_min.z, self.domain_max.z),
            ));
        }
        for (i, s) in self.species.iter().enumerate() {
            if !(s.density > 0.0 && s.density.is_finite()) {
                return Err(Error::invalid(
                    format!("species {i} density"),
                    format!("must be positive and finite, got {}", s.density),
                ));
            }
            s.contact.validate().map_err(|m| Error::invalid(format!("species {i}"), m))?;
        }
        for a in 0..self.species.len() {
            for b in 0..a {
                if self.species.is_mixed_overridden(a, b) {
                    self.species
                        .contact(a, b)
                        .validate()
                        .map_err(|m| Error::invalid(format!("mixed species ({a}, {b})"), m))?;
                }
            }
        }
        let ns = self.species.len();
        let p = &self.particles;
        for slot in p.in_id_order() {
            let d = p.data(slot);
            validate_particle(&d, ns).map_err(|e| match e {
                Error::Invalid { param, msg } => Error::invalid(format!("particle {} {param}", p.id[slot]), msg),
                other => other,
            })?;
            self.check_mass(d.species, d.radius)
                .map_err(|msg| Error::invalid(format!("particle {} radius", p.id[slot]), msg))?;
        }
        for (i, w) in self.walls.iter().enumerate() {
            if w.species >= ns {
                return Err(Error::invalid(
                    format!("wall {i} species"),
                    format!("species index {} does not exist (there are {ns} species)", w.species),
                ));
            }
            if !(is_finite(&w.position) && is_finite(&w.velocity) && is_finite(&w.angular_velocity)) {
                return Err(Error::invalid(
                    format!("wall {i}"),
                    "position, velocity and angular velocity must be finite",
                ));
            }
        }
        let (_, r_max) = p.radius_range();
        for b in &self.boundaries {
            let needed = 4.0 * r_max;
            if b.length() < needed {
                return Err(Error::invalid(
                    "periodic boundary",
                    format!(
                        "the period along {} is {} but must be at least 4 r_max = {needed} for the minimum-image convention",
                        ["x", "y", "z"][b.axis],
                        b.length()
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Simulation {
    /// Checks of a scene before its first step, beyond [`Simulation::validate`]: two particles at
    /// the same position (their contact normal is undefined; the pair would be skipped silently)
    /// and a particle whose centre is inside a wall (an overlap larger than its radius, which the
    /// wall's spring turns into a shot). Both are errors naming the particles or the wall. A
    /// running simulation may get there (a soft wall lets a ball sink through), so this is for
    /// the start of a run from initial conditions only.
    pub fn check_initial_placement(&self) -> Result<()> {
        let p = &self.particles;
        if let Some((i, j)) = first_coincident(&p.pos) {
            let (a, b) = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
            let x = p.pos[i];
            return Err(Error::invalid(
                format!("particles {a} and {b}"),
                format!(
                    "both are at ({}, {}, {}): coincident particles have no contact normal; move one of them",
                    x.x, x.y, x.z
                ),
            ));
        }
        for slot in p.in_id_order() {
            let (x, r) = (p.pos[slot], p.radius[slot]);
            for (k, w) in self.walls.iter().enumerate() {
                if let Some((d, _)) = w.contact(&x, r)
                    && d < 0.0
                {
                    return Err(Error::invalid(
                        format!("particle {} position", p.id[slot]),
                        format!(
                            "its centre ({}, {}, {}) is inside wall {k} ({}): the overlap {} exceeds its radius {r}",
                            x.x,
                            x.y,
                            x.z,
                            w.type_name(),
                            r - d
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Two of the positions that are equal, if there are any (the pair with the smallest first
/// index among the equal ones, in increasing order); −0 equals 0.
pub fn first_coincident(pos: &[Vec3]) -> Option<(usize, usize)> {
    // + 0.0 turns −0 into 0, so equal positions sort next to each other
    let key = |i: usize| [pos[i].x + 0.0, pos[i].y + 0.0, pos[i].z + 0.0];
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.sort_unstable_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        ka[0].total_cmp(&kb[0]).then(ka[1].total_cmp(&kb[1])).then(ka[2].total_cmp(&kb[2])).then(a.cmp(&b))
    });
    order.windows(2).filter(|w| key(w[0]) == key(w[1])).map(|w| (w[0], w[1])).min()
}

/// Check one particle's values.
pub fn validate_particle(p: &ParticleData, n_species: usize) -> Result<()> {
    if !(p.radius > 0.0 && p.radius.is_finite()) {
        return Err(Error::invalid("radius", format!("must be positive and finite, got {}", p.radius)));
    }
    if p.species >= n_species {
        return Err(Error::invalid(
            "species",
            if n_species == 0 {
                format!("species index {} does not exist: add a species before adding particles", p.species)
            } else {
                format!("species index {} does not exist (there are {n_species} species)", p.species)
            },
        ));
    }
    for (name, v) in [("position", p.position), ("velocity", p.velocity), ("angular_velocity", p.angular_velocity)] {
        if !is_finite(&v) {
            return Err(Error::invalid(name, format!("must be finite, got ({}, {}, {})", v.x, v.y, v.z)));
        }
    }
    Ok(())
}
