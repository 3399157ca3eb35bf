//! The values scripts hold: a handle to the simulation, and species, particles and walls that are
//! either being built by the script (owned) or live in the simulation (by index or id), so
//! `sim.species[0].dissipation = 0.5` changes the running simulation.

use crate::boundary::PeriodicBoundary;
use crate::files::FileSettings;
use crate::particles::ParticleData;
use crate::simulation::Simulation;
use crate::species::{ContactParams, Species};
use crate::walls::Wall;
use rhai::{Dynamic, EvalAltResult, INT, Position};
use std::cell::RefCell;
use std::collections::HashMap;
use std::marker::PhantomData;
use std::path::{Component, Path, PathBuf};
use std::rc::Rc;

pub type RResult<T> = Result<T, Box<EvalAltResult>>;

/// A runtime error for scripts (Rhai adds the call position).
pub fn err<T>(msg: impl Into<String>) -> RResult<T> {
    Err(Box::new(EvalAltResult::ErrorRuntime(Dynamic::from(msg.into()), Position::NONE)))
}

/// A number from an INT or FLOAT argument.
pub fn num(d: &Dynamic, what: &str) -> RResult<f64> {
    if let Some(f) = d.clone().try_cast::<f64>() {
        Ok(f)
    } else if let Some(i) = d.clone().try_cast::<INT>() {
        Ok(i as f64)
    } else {
        err(format!("{what} must be a number, got {}", d.type_name()))
    }
}

/// What the host tells the bindings: where relative file paths go; what the bindings tell the
/// host: where the script added things.
#[derive(Debug, Default)]
pub struct HostContext {
    pub out_dir: PathBuf,
    pub origins: RefCell<Origins>,
}

/// Where the script added each particle (by id), wall (by index) and periodic boundary, as
/// `file:line`, so an error of a check of the whole scene (at the start of a run) can point at
/// the script.
#[derive(Debug, Default)]
pub struct Origins {
    pub particles: ParticleOrigins,
    pub walls: HashMap<usize, String>,
    pub boundaries: Vec<String>,
}

impl Origins {
    /// `file:line` of a call (the file is the source of the code that calls; typed input has
    /// none).
    pub fn of_call(ctx: &rhai::NativeCallContext) -> String {
        let file = ctx.call_source().unwrap_or("input");
        match ctx.call_position().line() {
            Some(l) => format!("{file}:{l}"),
            None => file.to_string(),
        }
    }

    /// The origins an engine error names: `particle N`, `particles N and M`, `wall N`,
    /// `periodic boundary`.
    pub fn named_in(&self, param: &str) -> Vec<(String, &str)> {
        let ids = |rest: &str| -> Vec<usize> { rest.split(' ').filter_map(|w| w.parse().ok()).take(2).collect() };
        let mut out = Vec::new();
        if let Some(rest) = param.strip_prefix("particles ").or_else(|| param.strip_prefix("particle ")) {
            for id in ids(rest) {
                if let Some(o) = self.particles.get(id) {
                    out.push((format!("particle {id}"), o));
                }
            }
        } else if let Some(rest) = param.strip_prefix("wall ") {
            for i in ids(rest) {
                if let Some(o) = self.walls.get(&i) {
                    out.push((format!("wall {i}"), o.as_str()));
                }
            }
        } else if param == "periodic boundary" {
            out.extend(self.boundaries.iter().map(|o| ("periodic boundary".to_string(), o.as_str())));
        }
        out
    }
}

/// The origin of each particle by id, 4 bytes a particle: an index into the distinct
/// `file:line` strings (a million particles from one loop share one string).
#[derive(Debug, Default)]
pub struct ParticleOrigins {
    site_of: Vec<u32>,
    sites: Vec<String>,
    index: HashMap<String, u32>,
}

impl ParticleOrigins {
    const NONE: u32 = u32::MAX;

    pub fn insert(&mut self, id: usize, site: String) {
        let next = self.sites.len() as u32;
        let k = *self.index.entry(site).or_insert_with_key(|s| {
            self.sites.push(s.clone());
            next
        });
        if self.site_of.len() <= id {
            self.site_of.resize(id + 1, Self::NONE);
        }
        self.site_of[id] = k;
    }

    pub fn get(&self, id: usize) -> Option<&str> {
        let k = *self.site_of.get(id)?;
        self.sites.get(k as usize).map(String::as_str)
    }

    pub fn clear(&mut self) {
        *self = ParticleOrigins::default();
    }
}

impl HostContext {
    /// Resolve a path the user typed (REPL commands): relative paths are relative to the output
    /// directory.
    pub fn resolve(&self, path: &str) -> PathBuf {
        let p = PathBuf::from(path);
        if p.is_absolute() { p } else { self.out_dir.join(p) }
    }

    /// Resolve a path a script gives to a file function: a relative path is inside the output
    /// directory and may not leave it through `..`; an absolute path is the user's explicit
    /// choice and is taken as it is.
    pub fn script_path(&self, path: &str) -> RResult<PathBuf> {
        let p = Path::new(path);
        if !p.is_absolute() && p.components().any(|c| matches!(c, Component::ParentDir)) {
            return err(format!(
                "'{path}' leaves the output directory: relative paths are inside it ({}); give an absolute path to use another place",
                self.out_dir.display()
            ));
        }
        Ok(self.resolve(path))
    }
}

/// The simulation as scripts see it (`sim`).
#[derive(Clone, Debug)]
pub struct SimRef(pub Rc<RefCell<Simulation>>);

impl SimRef {
    pub fn new(sim: Simulation) -> Self {
        SimRef(Rc::new(RefCell::new(sim)))
    }

    /// Whether both are handles of the same simulation.
    pub fn is(&self, other: &SimRef) -> bool {
        Rc::ptr_eq(&self.0, &other.0)
    }

    pub fn read<R>(&self, f: impl FnOnce(&Simulation) -> R) -> RResult<R> {
        match self.0.try_borrow() {
            Ok(s) => Ok(f(&s)),
            Err(_) => err("the simulation is busy (it cannot be used from inside this call)"),
        }
    }

    /// As [`SimRef::read`], with the masses brought up to date first: a change of a density
    /// defers their update ([`Simulation::defer_mass_update`]) to the next access that needs
    /// them, or to the end of the script call ([`SimRef::refresh_masses`]).
    pub fn read_particles<R>(&self, f: impl FnOnce(&Simulation) -> R) -> RResult<R> {
        self.refresh_masses()?;
        self.hold_whole()?;
        self.read(f)
    }

    /// On a rank of a decomposed run, gather the whole scene first ([`Simulation::hold_whole`]):
    /// every rank runs the same script, so every rank gets here at the same call.
    fn hold_whole(&self) -> RResult<()> {
        if self.read(Simulation::is_decomposed)? {
            match self.0.try_borrow_mut() {
                Ok(mut s) => s.hold_whole(),
                Err(_) => return err("the simulation is busy (it cannot be used from inside this call)"),
            }
        }
        Ok(())
    }

    /// At the end of a script call (the top level, a callback, a line typed in the REPL): no
    /// deferred update of the masses is left to the Rust side, which reads them directly. If
    /// the caller holds a borrow, [`Simulation::prepare`] updates them before the next run.
    pub fn refresh_masses_after_call(&self) {
        if let Ok(mut s) = self.0.try_borrow_mut() {
            s.refresh_masses();
        }
    }

    /// Do a deferred update of the masses ([`Simulation::refresh_masses`]).
    pub fn refresh_masses(&self) -> RResult<()> {
        if self.read(Simulation::masses_stale)? {
            match self.0.try_borrow_mut() {
                Ok(mut s) => s.refresh_masses(),
                Err(_) => return err("the simulation is busy (it cannot be changed from inside this call)"),
            }
        }
        Ok(())
    }

    /// Change the simulation (or read what needs its contacts: a deferred evaluation's are
    /// recorded first, before anything can move).
    pub fn write<R>(&self, f: impl FnOnce(&mut Simulation) -> RResult<R>) -> RResult<R> {
        self.hold_whole()?;
        match self.0.try_borrow_mut() {
            Ok(mut s) => {
                s.record_contacts();
                f(&mut s)
            }
            Err(_) => err("the simulation is busy (it cannot be changed from inside this call)"),
        }
    }
}

/// A species: owned while the script builds it, or an entry of the simulation's table.
#[derive(Clone, Debug)]
pub enum SpeciesRef {
    Own(Rc<RefCell<Species>>),
    Table(SimRef, usize),
    Mixed(SimRef, usize, usize),
}

impl SpeciesRef {
    pub fn get<R>(&self, f: impl FnOnce(&ContactParams, Option<f64>) -> R) -> RResult<R> {
        match self {
            SpeciesRef::Own(s) => {
                let s = s.borrow();
                Ok(f(&s.contact, Some(s.density)))
            }
            SpeciesRef::Table(sim, i) => sim
                .read(|sm| sm.species.get(*i).map(|s| f(&s.contact, Some(s.density))))?
                .map_or_else(|| no_species(*i), Ok),
            SpeciesRef::Mixed(sim, a, b) => sim
                .read(|sm| {
                    (*a < sm.species.len() && *b < sm.species.len()).then(|| f(&sm.species.contact(*a, *b), None))
                })?
                .map_or_else(|| no_species((*a).max(*b)), Ok),
        }
    }

    pub fn set(&self, f: impl FnOnce(&mut ContactParams, Option<&mut f64>) -> RResult<()>) -> RResult<()> {
        match self {
            SpeciesRef::Own(s) => {
                let mut s = s.borrow_mut();
                let s = &mut *s;
                f(&mut s.contact, Some(&mut s.density))
            }
            SpeciesRef::Table(sim, i) => sim.write(|sm| {
                let s = match sm.species.get_mut(*i) {
                    Some(s) => s,
                    None => return no_species(*i),
                };
                let before = s.density;
                f(&mut s.contact, Some(&mut s.density))?;
                if s.density != before {
                    sm.defer_mass_update();
                }
                sm.touch_forces();
                Ok(())
            }),
            SpeciesRef::Mixed(sim, a, b) => sim.write(|sm| {
                if *a >= sm.species.len() || *b >= sm.species.len() {
                    return no_species((*a).max(*b));
                }
                f(sm.species.mixed_mut(*a, *b), None)?;
                sm.touch_forces();
                Ok(())
            }),
        }
    }

    /// The index in the simulation's table, if added.
    pub fn index(&self) -> Option<usize> {
        match self {
            SpeciesRef::Table(_, i) => Some(*i),
            _ => None,
        }
    }
}

fn no_species<T>(i: usize) -> RResult<T> {
    err(format!("species {i} does not exist"))
}

/// A particle: owned while the script builds it (`SphericalParticle()`), or a live particle by id.
#[derive(Clone, Debug)]
pub enum ParticleRef {
    Own(Rc<RefCell<ParticleData>>),
    Live(SimRef, usize),
}

impl ParticleRef {
    pub fn get(&self) -> RResult<ParticleData> {
        match self {
            ParticleRef::Own(p) => Ok(p.borrow().clone()),
            ParticleRef::Live(sim, id) => sim
                .read_particles(|s| s.particles.index(*id).map(|i| s.particles.data(i)))?
                .map_or_else(|| no_particle(*id), Ok),
        }
    }

    pub fn set(&self, f: impl FnOnce(&mut ParticleData) -> RResult<()>) -> RResult<()> {
        match self {
            ParticleRef::Own(p) => f(&mut p.borrow_mut()),
            ParticleRef::Live(sim, id) => sim.write(|s| {
                // the masses first: `fixed` is read from them
                s.refresh_masses();
                let Some(i) = s.particles.index(*id) else { return no_particle(*id) };
                let mut d = s.particles.data(i);
                f(&mut d)?;
                s.set_particle(*id, &d).or_else(|e| err(e.to_string()))
            }),
        }
    }
}

fn no_particle<T>(id: usize) -> RResult<T> {
    err(format!("particle {id} does not exist"))
}

/// A wall: owned while being built, or a wall of the simulation by index.
#[derive(Clone, Debug)]
pub enum WallRef {
    Own(Rc<RefCell<Wall>>),
    Live(SimRef, usize),
}

impl WallRef {
    pub fn get<R>(&self, f: impl FnOnce(&Wall) -> R) -> RResult<R> {
        match self {
            WallRef::Own(w) => Ok(f(&w.borrow())),
            WallRef::Live(sim, i) => sim.read(|s| s.walls.get(*i).map(f))?.map_or_else(|| no_wall(*i), Ok),
        }
    }

    /// As [`WallRef::get`], with the contacts of the last evaluation recorded: the wall's force
    /// and torque are sums over them.
    pub fn get_recorded<R>(&self, f: impl FnOnce(&Wall) -> R) -> RResult<R> {
        match self {
            WallRef::Own(w) => Ok(f(&w.borrow())),
            WallRef::Live(sim, i) => sim.write(|s| s.walls.get(*i).map(f).map_or_else(|| no_wall(*i), Ok)),
        }
    }

    pub fn set(&self, f: impl FnOnce(&mut Wall) -> RResult<()>) -> RResult<()> {
        match self {
            WallRef::Own(w) => f(&mut w.borrow_mut()),
            WallRef::Live(sim, i) => sim.write(|s| {
                let n = s.species.len();
                let Some(w) = s.walls.get_mut(*i) else { return no_wall(*i) };
                f(w)?;
                if w.species >= n {
                    return err(format!("wall species {} does not exist (there are {n} species)", w.species));
                }
                // the candidate-wall lists of the neighbour search depend on the wall's place
                s.touch();
                Ok(())
            }),
        }
    }
}

fn no_wall<T>(i: usize) -> RResult<T> {
    err(format!("wall {i} does not exist"))
}

/// What a [`Live`] collection holds: the count, and the handle of item `i`.
pub trait Items: 'static {
    type Item: Clone + 'static;
    /// The item in messages (`particle`) and its plural.
    const ONE: &'static str;
    const MANY: &'static str;
    fn count(sim: &Simulation) -> usize;
    fn item(sim: &SimRef, i: usize) -> Self::Item;
    /// Whether two handles are of the same item.
    fn same(a: &Self::Item, b: &Self::Item) -> bool;
}

/// The particles, by id.
#[derive(Debug)]
pub enum AllParticles {}
/// The walls, by index.
#[derive(Debug)]
pub enum AllWalls {}
/// The species table, by index.
#[derive(Debug)]
pub enum AllSpecies {}

impl Items for AllParticles {
    type Item = ParticleRef;
    const ONE: &'static str = "particle";
    const MANY: &'static str = "particles";
    fn count(sim: &Simulation) -> usize {
        sim.whole_len()
    }
    fn item(sim: &SimRef, i: usize) -> ParticleRef {
        ParticleRef::Live(sim.clone(), i)
    }
    fn same(a: &ParticleRef, b: &ParticleRef) -> bool {
        matches!((a, b), (ParticleRef::Live(s, i), ParticleRef::Live(t, j)) if s.is(t) && i == j)
    }
}

impl Items for AllWalls {
    type Item = WallRef;
    const ONE: &'static str = "wall";
    const MANY: &'static str = "walls";
    fn count(sim: &Simulation) -> usize {
        sim.walls.len()
    }
    fn item(sim: &SimRef, i: usize) -> WallRef {
        WallRef::Live(sim.clone(), i)
    }
    fn same(a: &WallRef, b: &WallRef) -> bool {
        matches!((a, b), (WallRef::Live(s, i), WallRef::Live(t, j)) if s.is(t) && i == j)
    }
}

impl Items for AllSpecies {
    type Item = SpeciesRef;
    const ONE: &'static str = "species";
    const MANY: &'static str = "species";
    fn count(sim: &Simulation) -> usize {
        sim.species.len()
    }
    fn item(sim: &SimRef, i: usize) -> SpeciesRef {
        SpeciesRef::Table(sim.clone(), i)
    }
    fn same(a: &SpeciesRef, b: &SpeciesRef) -> bool {
        matches!((a, b), (SpeciesRef::Table(s, i), SpeciesRef::Table(t, j)) if s.is(t) && i == j)
    }
}

/// A live collection of the simulation (`sim.particles`, `sim.walls`, `sim.species`; to scripts
/// a `ParticleList`, `WallList`, `SpeciesList`): a handle, not a copy. Its length and items are
/// the simulation's when asked for; indexing and the length are O(1), iterating makes one
/// handle per item as the loop goes.
#[derive(Debug)]
pub struct Live<K>(pub SimRef, PhantomData<K>);

impl<K> Clone for Live<K> {
    fn clone(&self) -> Self {
        Live(self.0.clone(), PhantomData)
    }
}

impl<K: Items> Live<K> {
    pub fn new(sim: &SimRef) -> Self {
        Live(sim.clone(), PhantomData)
    }

    pub fn len(&self) -> RResult<usize> {
        self.0.read(K::count)
    }

    pub fn is_empty(&self) -> RResult<bool> {
        self.len().map(|n| n == 0)
    }

    /// Item `i`; a negative `i` counts from the end (−1 is the last), as for arrays.
    pub fn get(&self, i: INT) -> RResult<K::Item> {
        self.at(i, true)
    }

    /// Item number `i` (`sim.particle(id)`): no counting from the end.
    pub fn numbered(&self, i: INT) -> RResult<K::Item> {
        self.at(i, false)
    }

    fn at(&self, i: INT, from_end: bool) -> RResult<K::Item> {
        let n = self.len()?;
        let k = if from_end && i < 0 { i.checked_add(n as INT) } else { Some(i) };
        match k.and_then(|k| usize::try_from(k).ok()) {
            Some(k) if k < n => Ok(K::item(&self.0, k)),
            _ => err(format!("{} {i} does not exist (there are {n} {})", K::ONE, K::MANY)),
        }
    }

    /// Every item's handle (O(N)).
    pub fn to_array(&self) -> RResult<rhai::Array> {
        self.clone().into_iter().map(|h| h.map(Dynamic::from)).collect()
    }
}

/// The items that exist when the loop starts, in index order, one handle at a time.
impl<K: Items> IntoIterator for Live<K> {
    type Item = RResult<K::Item>;
    type IntoIter = Box<dyn Iterator<Item = RResult<K::Item>>>;

    fn into_iter(self) -> Self::IntoIter {
        match self.len() {
            Ok(n) => Box::new((0..n).map(move |i| Ok(K::item(&self.0, i)))),
            Err(e) => Box::new(std::iter::once(Err(e))),
        }
    }
}

/// A periodic boundary being built (`PeriodicBoundary()` then `.set(normal, left, right)`).
#[derive(Clone, Debug, Default)]
pub struct BoundaryRef(pub Rc<RefCell<Option<PeriodicBoundary>>>);

/// One of the simulation's output files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    Data,
    Fstat,
    Ene,
    Restart,
    Stat,
}

#[derive(Clone, Debug)]
pub struct FileRef(pub SimRef, pub FileKind);

impl FileRef {
    pub fn with<R>(&self, f: impl FnOnce(&mut FileSettings) -> RResult<R>) -> RResult<R> {
        let kind = self.1;
        self.0.write(|s| {
            let o = &mut s.output;
            f(match kind {
                FileKind::Data => &mut o.data,
                FileKind::Fstat => &mut o.fstat,
                FileKind::Ene => &mut o.ene,
                FileKind::Restart => &mut o.restart,
                FileKind::Stat => &mut o.stat,
            })
        })
    }
}
