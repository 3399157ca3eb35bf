//! `.restart` files: MercuryDPM's layout (`DPMBase::write` / `DPMBase::read`, see
//! `shared/reference/mercurydpm-conventions.md` §1.4), written so that dem continues bit for bit.
//!
//! # Layout written
//!
//! One record per line, `key value...` pairs separated by single spaces, every number in
//! [`format::exact`] (shortest round-trip text, not MercuryDPM's 15 digits):
//!
//! ```text
//! MercuryDPM 1.0 name <name> revision  repository
//! dataFile    [name <file>] fileType <type> saveCount s counter c [lastSavedTimeStep n]
//! fStatFile   ...            (also eneFile, restartFile, statFile, interactionFile)
//! xMin .. xMax .. yMin .. yMax .. zMin .. zMax ..
//! timeStep dt time t ntimeSteps n timeMax T
//! systemDimensions d particleDimensions d gravity gx gy gz backgroundDrag b
//!   writeVTK <particles 0/1> <walls type> NO_FILE 0 <particle vtk counter> <wall vtk counter> 0 0
//!   random 0 1103515245 12345 1073741824 607 273 <lcg state> xBallsArguments <rest of line>
//! Species N
//! <Kind>Species id i density rho stiffness k dissipation g [constantRestitution 1] [friction keys]
//! <Kind>MixedSpecies idA a idB b stiffness k ...      (order S0, S1, M(1,0), S2, M(2,0), M(2,1), ...)
//! Walls N
//! InfiniteWall id i indSpecies s position p orientation q velocity v angularVelocity w force f torque t
//! IntersectionOfWalls <as above> numIntersectionOfWalls n (position p orientation q) x n
//! AxisymmetricIntersectionOfWalls <as above>           (faces in the (r, 0, z) half-plane)
//! Boundaries N
//! PeriodicBoundary id i normal n scaleFactor s distanceLeft l distanceRight r shift v
//! Particles N
//! BaseParticle id i indSpecies s position .. orientation .. velocity .. angularVelocity .. force ..
//!   torque .. radius r invMass m timeStamp 0
//! Interactions N
//! <Kind>Interaction particleIds P I | particleWallIds P W  timeStamp n contactPoint c force f
//!   torque t [slidingSpring s [rollingSpring r torsionSpring o]]
//! hGrid method TOPDOWN distribution EXPONENTIAL cellOverSizeRatio 1 numberOfBuckets 10 cellSizes c ...
//! ```
//!
//! Face orientations are `Quat::from_normal(face normal)`; the interaction `torque` is the contact
//! torque τ_c on P (rolling and torsion), as in MercuryDPM; `slidingSpring` is written for both
//! friction kinds, `rollingSpring`/`torsionSpring` for `LinearViscoelasticFriction` only.
//!
//! # dem's own state, after the hGrid line
//!
//! MercuryDPM's reader stops at the hGrid line, so what only dem needs to continue exactly comes
//! after it:
//!
//! ```text
//! dem version 1 integrator <name> forcesValid 0|1 verletSkin s skinAuto 0|1 [vtkLastSavedTimeStep n] rngSeed s rngDraws n [script <path, %XX-escaped> scriptHash <16 hex digits>]
//!   [dataBytes n] [fStatBytes n] [eneBytes n] [pvdBytes n] [wallPvdBytes n]   (lengths of the appended files)
//! demWall id i normal nx ny nz                        (InfiniteWall: the exact cached normal)
//! demWall id i faceNormals k n1x n1y n1z ... [displayedSegments m z1 .. zm]
//! demInteractions N
//! demPairTorque particleIds P I torqueP x y z torqueI x y z   (friction runs: torques of each pair)
//! demWallContact particleWallIds P W normalForce f
//! ```
//!
//! Quaternion axes and face normals do not survive `from_normal`/`axis` bit for bit, hence the
//! exact normals; the pair torques and wall normal forces let [`Simulation::contact_records`]
//! give the same contacts after loading as before, so `.fstat`, `.ene` and a rewritten restart
//! file match too.
//!
//! # Reading
//!
//! [`from_str`] reads dem's files and MercuryDPM's (first token `MercuryDPM`, or
//! `restart_version 1.0` / `0.14` as in Tutorial 10). Each line is split into keys (words) and
//! their values (the numeric tokens and file-type words that follow); `name`, `method`,
//! `distribution` and `integrator` take one word, `xBallsArguments` the rest of the line. Keys a
//! record does not need are ignored (e.g. `nextSavedTimeStep`, `factor`); an `InfiniteWall` with
//! `normal n` is set from n and its position; `angularVelocity` may have 4 numbers (old files: the
//! first 3 are used). Missing records or keys, wrong counts, non-numbers, NaN, unknown species or
//! particle ids and unsupported classes are errors naming the file, line and key.
//!
//! Particles are written in storage order with their ids (forces are summed in storage order),
//! and a dem file restores both. The loaded simulation has the Verlet list built and the contacts of
//! the file in place (pair springs in the list, wall contacts in `contacts.wall_contacts`), so the
//! next force evaluation continues them. A dem file (it has the `dem` line) also restores the
//! forces as valid, so `prepare()` does not re-evaluate them and the run continues bit for bit;
//! a MercuryDPM file leaves them invalid (MercuryDPM re-evaluates the forces when a run starts),
//! and its particle ids are renumbered 0, 1, ... in file order.

use crate::boundary::{MinImage, PeriodicBoundary};
use crate::contact::History;
use crate::error::{Error, Result};
use crate::files::{AppendedLengths, FileSettings, FileType};
use crate::integrator::Integrator;
use crate::math::format::{self, parse_f64};
use crate::math::{MercuryRng, Quat, Vec3};
use crate::observables::Partner;
use crate::particles::ParticleData;
use crate::simulation::{Simulation, WallContact};
use crate::species::{ContactParams, Species, SpeciesKind};
use crate::walls::intersection::Face;
use crate::walls::{Axisymmetric, Polytope, Wall, WallShape, infinite};
use std::collections::HashMap;
use std::fmt::Write as _;

/// Constants of MercuryDPM's random number generator record (`random type a c m p q seed`).
const RANDOM_PREFIX: &str = "random 0 1103515245 12345 1073741824 607 273";

/// Keys of the lengths of the appended files on the `dem` line: data, fstat, ene, particle and
/// wall `.pvd` ([`AppendedLengths`]).
const LENGTH_KEYS: [&str; 5] = ["dataBytes", "fStatBytes", "eneBytes", "pvdBytes", "wallPvdBytes"];

/// Names of the six file records, in file order, with the default extension of each.
const FILE_RECORDS: [(&str, &str); 6] = [
    ("dataFile", "data"),
    ("fStatFile", "fstat"),
    ("eneFile", "ene"),
    ("restartFile", "restart"),
    ("statFile", "stat"),
    ("interactionFile", "interaction"),
];

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Line builder: `key v v v` with exact numbers.
struct Out(String);

impl Out {
    fn word(&mut self, w: &str) -> &mut Self {
        if !self.0.is_empty() && !self.0.ends_with('\n') {
            self.0.push(' ');
        }
        self.0.push_str(w);
        self
    }
    fn num(&mut self, x: f64) -> &mut Self {
        if !self.0.is_empty() && !self.0.ends_with('\n') {
            self.0.push(' ');
        }
        format::write_exact(&mut self.0, x);
        self
    }
    fn int(&mut self, n: u64) -> &mut Self {
        self.word(&n.to_string())
    }
    fn key_num(&mut self, k: &str, x: f64) -> &mut Self {
        self.word(k).num(x)
    }
    fn key_int(&mut self, k: &str, n: u64) -> &mut Self {
        self.word(k).int(n)
    }
    fn key_vec(&mut self, k: &str, v: &Vec3) -> &mut Self {
        self.word(k).num(v.x).num(v.y).num(v.z)
    }
    fn key_quat(&mut self, k: &str, q: &Quat) -> &mut Self {
        self.word(k).num(q.q0).num(q.q1).num(q.q2).num(q.q3)
    }
    fn end(&mut self) {
        self.0.push('\n');
    }
}

fn species_name(kind: SpeciesKind, mixed: bool) -> String {
    format!("{}{}Species", kind.base_name(), if mixed { "Mixed" } else { "" })
}

fn interaction_name(kind: SpeciesKind) -> String {
    format!("{}Interaction", kind.base_name())
}

/// The contact keys of a species or mixed-species record.
fn write_contact(o: &mut Out, c: &ContactParams) {
    o.key_num("stiffness", c.stiffness).key_num("dissipation", c.dissipation);
    if c.constant_restitution {
        o.key_int("constantRestitution", 1);
    }
    if c.kind.has_sliding() {
        o.key_num("slidingStiffness", c.sliding_stiffness)
            .key_num("slidingDissipation", c.sliding_dissipation)
            .key_num("slidingFrictionCoefficient", c.sliding_friction)
            .key_num("slidingFrictionCoefficientStatic", c.sliding_friction_static);
    }
    if c.kind.has_rolling_and_torsion() {
        o.key_num("rollingStiffness", c.rolling_stiffness)
            .key_num("rollingDissipation", c.rolling_dissipation)
            .key_num("rollingFrictionCoefficient", c.rolling_friction)
            .key_num("rollingFrictionCoefficientStatic", c.rolling_friction_static)
            .key_num("torsionStiffness", c.torsion_stiffness)
            .key_num("torsionDissipation", c.torsion_dissipation)
            .key_num("torsionFrictionCoefficient", c.torsion_friction)
            .key_num("torsionFrictionCoefficientStatic", c.torsion_friction_static);
    }
}

fn write_file_record(o: &mut Out, label: &str, f: &FileSettings) {
    let _ = write!(o.0, "{label:<11}");
    if let Some(name) = &f.name {
        o.word("name").word(name);
    }
    o.word("fileType").word(f.file_type.as_str());
    o.key_int("saveCount", f.save_count).key_int("counter", f.counter);
    if let Some(last) = f.last_saved_step {
        o.key_int("lastSavedTimeStep", last);
    }
    o.end();
}

fn write_faces(o: &mut Out, p: &Polytope) {
    o.key_int("numIntersectionOfWalls", p.faces.len() as u64);
    for f in &p.faces {
        o.key_vec("position", &f.point);
        o.key_quat("orientation", &Quat::from_normal(f.normal));
    }
}

/// The restart file of the current state (see the module documentation for the layout).
pub fn to_string(sim: &Simulation) -> String {
    let p = &sim.particles;
    let mut o = Out(String::with_capacity(4096 + 400 * p.len()));
    o.word("MercuryDPM 1.0 name").word(&sim.name).word("revision  repository").end();
    let out = &sim.output;
    let files = [&out.data, &out.fstat, &out.ene, &out.restart, &out.stat, &out.interaction];
    for ((label, _), f) in FILE_RECORDS.iter().zip(files) {
        write_file_record(&mut o, label, f);
    }
    let (lo, hi) = (sim.domain_min, sim.domain_max);
    o.key_num("xMin", lo.x).key_num("xMax", hi.x).key_num("yMin", lo.y).key_num("yMax", hi.y);
    o.key_num("zMin", lo.z).key_num("zMax", hi.z).end();
    o.key_num("timeStep", sim.time_step).key_num("time", sim.time);
    o.key_int("ntimeSteps", sim.steps).key_num("timeMax", sim.time_max).end();
    o.key_int("systemDimensions", sim.system_dimensions as u64);
    o.key_int("particleDimensions", sim.particle_dimensions as u64);
    o.key_vec("gravity", &sim.gravity).key_num("backgroundDrag", sim.background_drag);
    o.key_int("writeVTK", out.particles_vtk as u64).word(out.walls_vtk.as_str()).word("NO_FILE 0");
    o.int(out.vtk_particle_counter).int(out.vtk_wall_counter).word("0 0");
    o.word(RANDOM_PREFIX).int(sim.rng.lcg);
    o.word("xBallsArguments");
    let args: Vec<&str> = out.xballs_arguments.split_whitespace().collect();
    if !args.is_empty() {
        o.word(&args.join(" "));
    }
    o.end();

    // species, each followed by its mixed entries with the earlier species
    let ns = sim.species.len();
    o.key_int("Species", ns as u64).end();
    for (i, s) in sim.species.iter().enumerate() {
        o.word(&species_name(s.kind(), false)).key_int("id", i as u64).key_num("density", s.density);
        write_contact(&mut o, &s.contact);
        o.end();
        for j in 0..i {
            let m = sim.species.contact(i, j);
            o.word(&species_name(m.kind, true)).key_int("idA", i as u64).key_int("idB", j as u64);
            write_contact(&mut o, &m);
            o.end();
        }
    }

    o.key_int("Walls", sim.walls.len() as u64).end();
    for (i, w) in sim.walls.iter().enumerate() {
        o.word(w.type_name()).key_int("id", i as u64).key_int("indSpecies", w.species as u64);
        o.key_vec("position", &w.position).key_quat("orientation", &w.orientation);
        o.key_vec("velocity", &w.velocity).key_vec("angularVelocity", &w.angular_velocity);
        o.key_vec("force", &w.force).key_vec("torque", &w.torque);
        match &w.shape {
            WallShape::Infinite { .. } => {}
            WallShape::Intersection(poly) => write_faces(&mut o, poly),
            WallShape::Axisymmetric(a) => write_faces(&mut o, &a.profile),
        }
        o.end();
    }

    o.key_int("Boundaries", sim.boundaries.len() as u64).end();
    for (i, b) in sim.boundaries.iter().enumerate() {
        o.word("PeriodicBoundary").key_int("id", i as u64).key_vec("normal", &b.normal);
        o.key_num("scaleFactor", b.scale_factor).key_num("distanceLeft", b.left);
        o.key_num("distanceRight", b.right).key_vec("shift", &b.shift()).end();
    }

    // in storage order (with ids): force sums run in that order, so a restart must keep it
    o.key_int("Particles", p.len() as u64).end();
    for i in 0..p.len() {
        o.word("BaseParticle").key_int("id", p.id[i] as u64).key_int("indSpecies", p.species[i] as u64);
        o.key_vec("position", &p.pos[i]).key_quat("orientation", &p.orientation_of(i));
        o.key_vec("velocity", &p.vel[i]).key_vec("angularVelocity", &p.angular_velocity_of(i));
        o.key_vec("force", &p.force[i]).key_vec("torque", &p.torque_of(i));
        o.key_num("radius", p.radius[i]).key_num("invMass", p.inv_mass[i]);
        o.word("timeStamp 0").end();
    }

    let records = sim.contact_records();
    let species_of = |id: u32| p.index(id as usize).map_or(0, |i| p.species[i] as usize);
    o.key_int("Interactions", records.len() as u64).end();
    for r in &records {
        let sp = species_of(r.p);
        let (other, ids) = match r.partner {
            Partner::Particle(q) => (species_of(q), ("particleIds", q)),
            Partner::Wall(w) => (sim.walls.get(w as usize).map_or(0, |w| w.species), ("particleWallIds", w)),
        };
        let kind =
            if sp < ns && other < ns { sim.species.contact(sp, other).kind } else { SpeciesKind::LinearViscoelastic };
        o.word(&interaction_name(kind)).key_int(ids.0, r.p as u64).int(ids.1 as u64);
        o.key_int("timeStamp", sim.steps).key_vec("contactPoint", &r.contact_point);
        o.key_vec("force", &r.force).key_vec("torque", &r.torque);
        if kind.has_sliding() {
            o.key_vec("slidingSpring", &r.history.sliding);
        }
        if kind.has_rolling_and_torsion() {
            o.key_vec("rollingSpring", &r.history.rolling).key_vec("torsionSpring", &r.history.torsion);
        }
        o.end();
    }

    let (_, r_max) = p.radius_range();
    o.word("hGrid method TOPDOWN distribution EXPONENTIAL cellOverSizeRatio 1 numberOfBuckets 10");
    o.key_num("cellSizes", 2.0 * r_max);
    o.word(
        "gridNeedsUpdate 0 updateEachTimeStep 1 currentMaxRelativeDisplacement 0 totalCurrentMaxRelativeDisplacement 0",
    );
    o.end();

    write_dem_tail(sim, &records, &mut o);
    o.0
}

/// dem's own state (after the hGrid line, unseen by MercuryDPM's reader).
fn write_dem_tail(sim: &Simulation, records: &[crate::observables::ContactRecord], o: &mut Out) {
    o.word("dem version 1 integrator").word(sim.integrator.as_str());
    o.key_int("forcesValid", sim.forces_valid() as u64);
    // an automatic skin is work, not state (it adapts to how often the lists were rebuilt,
    // which depends on the ranks of a decomposed run): the continued run chooses it again
    let skin = if sim.contacts.skin_auto { 0.0 } else { sim.contacts.neighbors.skin };
    o.key_num("verletSkin", skin);
    o.key_int("skinAuto", sim.contacts.skin_auto as u64);
    if let Some(n) = sim.output.vtk_last_saved_step {
        o.key_int("vtkLastSavedTimeStep", n);
    }
    o.key_int("rngSeed", sim.rng.seed()).key_int("rngDraws", sim.rng.draws());
    if let Some(s) = &sim.script {
        o.word("script").word(&encode_path(&s.path)).word("scriptHash").word(&format!("{:016x}", s.hash));
    }
    let l = &sim.output.lengths;
    for (key, n) in LENGTH_KEYS.iter().zip([l.data, l.fstat, l.ene, l.particles_pvd, l.walls_pvd]) {
        if let Some(n) = n {
            o.key_int(key, n);
        }
    }
    o.end();

    for (i, w) in sim.walls.iter().enumerate() {
        o.key_int("demWall id", i as u64);
        match &w.shape {
            WallShape::Infinite { normal } => {
                o.key_vec("normal", normal);
            }
            WallShape::Intersection(poly) => write_face_normals(o, poly),
            WallShape::Axisymmetric(a) => {
                write_face_normals(o, &a.profile);
                o.key_int("displayedSegments", a.displayed_segments.len() as u64);
                for &z in &a.displayed_segments {
                    o.num(z);
                }
            }
        }
        o.end();
    }

    let p = &sim.particles;
    let c = &sim.contacts;
    let mut torques: Vec<(u32, u32, [Vec3; 2])> = Vec::new();
    for (k, pr) in c.neighbors.pairs.iter().enumerate() {
        let (a, b) = (pr[0] as usize, pr[1] as usize);
        if c.pair_touch.get(k).copied().unwrap_or(false)
            && a < p.len()
            && b < p.len()
            && let Some(t) = c.pair_torque.get(k)
        {
            torques.push((p.id[a], p.id[b], *t));
        }
    }
    torques.sort_by_key(|t| (t.0, t.1));
    let walls: Vec<_> = records.iter().filter(|r| matches!(r.partner, Partner::Wall(_))).collect();
    o.key_int("demInteractions", (torques.len() + walls.len()) as u64).end();
    for (a, b, t) in &torques {
        o.key_int("demPairTorque particleIds", *a as u64).int(*b as u64);
        o.key_vec("torqueP", &t[0]).key_vec("torqueI", &t[1]).end();
    }
    for r in walls {
        if let Partner::Wall(w) = r.partner {
            o.key_int("demWallContact particleWallIds", r.p as u64).int(w as u64);
            o.key_num("normalForce", r.normal_force).end();
        }
    }
}

fn write_face_normals(o: &mut Out, p: &Polytope) {
    o.key_int("faceNormals", p.faces.len() as u64);
    for f in &p.faces {
        o.num(f.normal.x).num(f.normal.y).num(f.normal.z);
    }
}

// ---------------------------------------------------------------------------------------------
// Reading: tokenizer
// ---------------------------------------------------------------------------------------------

/// Keys whose value is the next word, whatever it looks like.
const STRING_KEYS: [&str; 6] = ["name", "method", "distribution", "integrator", "script", "scriptHash"];

/// A path as one word: `%`, whitespace and control characters as `%XX`.
fn encode_path(p: &std::path::Path) -> String {
    let mut out = String::new();
    for c in p.to_string_lossy().chars() {
        if c == '%' || c.is_whitespace() || c.is_control() {
            let mut b = [0; 4];
            for byte in c.encode_utf8(&mut b).bytes() {
                out.push_str(&format!("%{byte:02X}"));
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// [`encode_path`] undone (None if an escape is malformed).
fn decode_path(w: &str) -> Option<std::path::PathBuf> {
    let mut bytes = Vec::new();
    let mut it = w.bytes();
    while let Some(b) = it.next() {
        if b == b'%' {
            let hex = [it.next()?, it.next()?];
            bytes.push(u8::from_str_radix(std::str::from_utf8(&hex).ok()?, 16).ok()?);
        } else {
            bytes.push(b);
        }
    }
    String::from_utf8(bytes).ok().map(std::path::PathBuf::from)
}

/// A file-type word (`ONE_FILE`) or a numeric code (`1`).
fn file_type_token(tok: &str) -> Option<FileType> {
    tok.parse::<FileType>().ok().or_else(|| tok.parse::<i64>().ok().and_then(FileType::from_code))
}

/// Whether a token is a value (number or file-type word) rather than a key.
fn is_value(tok: &str) -> bool {
    parse_f64(tok).is_some() || tok.parse::<FileType>().is_ok()
}

/// One key of a record and the value tokens that follow it.
#[derive(Debug)]
struct Item<'a> {
    key: &'a str,
    vals: Vec<&'a str>,
    /// The token after the values (for messages).
    next: Option<&'a str>,
}

/// One line of the file, split into keys and values.
#[derive(Debug)]
struct Rec<'a> {
    src: &'a str,
    no: usize,
    toks: Vec<&'a str>,
    items: Vec<Item<'a>>,
}

impl<'a> Rec<'a> {
    fn new(src: &'a str, no: usize, line: &'a str) -> Self {
        let toks: Vec<&str> = line.split_whitespace().collect();
        let mut items: Vec<Item> = Vec::new();
        let mut i = 0;
        while i < toks.len() {
            let t = toks[i];
            if is_value(t) {
                // a value with no key before it (only possible at the start of a line)
                items.push(Item { key: "", vals: vec![t], next: toks.get(i + 1).copied() });
                i += 1;
                continue;
            }
            if t == "xBallsArguments" {
                items.push(Item { key: t, vals: toks[i + 1..].to_vec(), next: None });
                break;
            }
            let end = if STRING_KEYS.contains(&t) {
                (i + 2).min(toks.len())
            } else {
                let mut j = i + 1;
                while j < toks.len() && is_value(toks[j]) {
                    j += 1;
                }
                j
            };
            items.push(Item { key: t, vals: toks[i + 1..end].to_vec(), next: toks.get(end).copied() });
            i = end;
        }
        Rec { src, no, toks, items }
    }

    /// The record type: the first token.
    fn kind(&self) -> &'a str {
        self.toks.first().copied().unwrap_or("")
    }

    fn err(&self, msg: impl std::fmt::Display) -> Error {
        Error::parse(self.src, self.no, format!("{}: {msg}", self.kind()))
    }

    fn get(&self, key: &str) -> Option<&Item<'a>> {
        self.items.iter().find(|it| it.key == key)
    }

    /// At least n numbers of an item (NaN rejected; ±∞ only if `allow_inf`).
    fn numbers(&self, it: &Item, n: usize, allow_inf: bool) -> Result<Vec<f64>> {
        if it.vals.len() < n {
            let what = if n == 1 { "a number".to_string() } else { format!("{n} numbers") };
            let found = match it.next {
                Some(t) if it.vals.is_empty() => format!("found '{t}'"),
                Some(t) => format!("found {} then '{t}'", it.vals.len()),
                None => format!("found {} before the end of the line", it.vals.len()),
            };
            return Err(self.err(format!("key '{}' needs {what}, {found}", it.key)));
        }
        let mut out = Vec::with_capacity(it.vals.len());
        for tok in &it.vals {
            let x = match tok.parse::<FileType>() {
                Ok(t) => FileType::ALL.iter().position(|&a| a == t).unwrap_or(0) as f64,
                Err(_) => parse_f64(tok).unwrap_or(f64::NAN),
            };
            if x.is_nan() || (!allow_inf && x.is_infinite()) {
                return Err(self.err(format!("key '{}': '{tok}' is not a finite number", it.key)));
            }
            out.push(x);
        }
        Ok(out)
    }

    fn required(&self, key: &str) -> Result<&Item<'a>> {
        self.get(key).ok_or_else(|| self.err(format!("missing key '{key}'")))
    }

    fn f64(&self, key: &str) -> Result<f64> {
        Ok(self.numbers(self.required(key)?, 1, false)?[0])
    }

    fn opt_f64(&self, key: &str, allow_inf: bool) -> Result<Option<f64>> {
        self.get(key).map(|it| self.numbers(it, 1, allow_inf).map(|v| v[0])).transpose()
    }

    fn vec3(&self, key: &str) -> Result<Vec3> {
        self.opt_vec3(key)?.ok_or_else(|| self.err(format!("missing key '{key}'")))
    }

    fn opt_vec3(&self, key: &str) -> Result<Option<Vec3>> {
        self.get(key).map(|it| self.item_vec3(it)).transpose()
    }

    fn item_vec3(&self, it: &Item) -> Result<Vec3> {
        let v = self.numbers(it, 3, false)?;
        Ok(Vec3::new(v[0], v[1], v[2]))
    }

    fn item_quat(&self, it: &Item) -> Result<Quat> {
        let v = self.numbers(it, 4, false)?;
        Ok(Quat::new(v[0], v[1], v[2], v[3]))
    }

    fn quat(&self, key: &str) -> Result<Quat> {
        self.item_quat(self.required(key)?)
    }

    /// A non-negative integer value token.
    fn int_token(&self, key: &str, tok: &str) -> Result<u64> {
        if let Ok(n) = tok.parse::<u64>() {
            return Ok(n);
        }
        match parse_f64(tok) {
            Some(x) if x >= 0.0 && x.fract() == 0.0 && x < 9.0e15 => Ok(x as u64),
            _ => Err(self.err(format!("key '{key}': '{tok}' is not a non-negative integer"))),
        }
    }

    fn item_int(&self, it: &Item, i: usize) -> Result<u64> {
        match it.vals.get(i) {
            Some(tok) => self.int_token(it.key, tok),
            None => {
                Err(self.err(format!("key '{}' needs {} integer value(s), found {}", it.key, i + 1, it.vals.len())))
            }
        }
    }

    fn u64(&self, key: &str) -> Result<u64> {
        self.item_int(self.required(key)?, 0)
    }

    fn opt_u64(&self, key: &str) -> Result<Option<u64>> {
        self.get(key).map(|it| self.item_int(it, 0)).transpose()
    }

    /// An index value below `len` (species, walls).
    fn index(&self, key: &str, len: usize, what: &str) -> Result<usize> {
        let i = self.u64(key)?;
        if i >= len as u64 {
            return Err(self.err(format!("key '{key}': {what} {i} does not exist (there are {len})")));
        }
        Ok(i as usize)
    }

    /// The count of a section header `Name N`.
    fn count(&self) -> Result<usize> {
        let it = &self.items[0];
        Ok(self.item_int(it, 0)? as usize)
    }
}

// ---------------------------------------------------------------------------------------------
// Reading: records
// ---------------------------------------------------------------------------------------------

/// A contact read from the Interactions section (ids are dem's, P < I for pairs).
struct ContactIn {
    p: u32,
    partner: Partner,
    contact_point: Vec3,
    force: Vec3,
    torque: Vec3,
    history: History,
    line: usize,
}

/// Everything the dem-only lines say.
#[derive(Default)]
struct DemTail {
    present: bool,
    integrator: Option<Integrator>,
    forces_valid: bool,
    skin: Option<f64>,
    /// The skin adapts (dem chose it); false if the user set it.
    skin_auto: bool,
    vtk_last: Option<u64>,
    script: Option<crate::simulation::ScriptOrigin>,
    /// (seed, draws) of the random number generator.
    rng: Option<(u64, u64)>,
    lengths: AppendedLengths,
    wall_normals: HashMap<usize, Vec<Vec3>>,
    displayed: HashMap<usize, Vec<f64>>,
    pair_torques: HashMap<(u32, u32), [Vec3; 2]>,
    wall_normal_forces: HashMap<(u32, u32), f64>,
}

fn parse_contact(r: &Rec, kind: SpeciesKind) -> Result<ContactParams> {
    let mut c = ContactParams::new(kind);
    c.stiffness = r.f64("stiffness")?;
    c.dissipation = r.f64("dissipation")?;
    c.constant_restitution = r.opt_f64("constantRestitution", false)?.is_some_and(|v| v != 0.0);
    let get = |k: &str| r.opt_f64(k, true).map(|v| v.unwrap_or(0.0));
    c.sliding_stiffness = get("slidingStiffness")?;
    c.sliding_dissipation = get("slidingDissipation")?;
    c.sliding_friction = get("slidingFrictionCoefficient")?;
    c.sliding_friction_static = r.opt_f64("slidingFrictionCoefficientStatic", true)?.unwrap_or(c.sliding_friction);
    c.rolling_stiffness = get("rollingStiffness")?;
    c.rolling_dissipation = get("rollingDissipation")?;
    c.rolling_friction = get("rollingFrictionCoefficient")?;
    c.rolling_friction_static = r.opt_f64("rollingFrictionCoefficientStatic", true)?.unwrap_or(c.rolling_friction);
    c.torsion_stiffness = get("torsionStiffness")?;
    c.torsion_dissipation = get("torsionDissipation")?;
    c.torsion_friction = get("torsionFrictionCoefficient")?;
    c.torsion_friction_static = r.opt_f64("torsionFrictionCoefficientStatic", true)?.unwrap_or(c.torsion_friction);
    c.validate().map_err(|m| r.err(m))?;
    Ok(c)
}

/// `(kind, mixed)` of a species record name.
fn species_kind(name: &str) -> Option<(SpeciesKind, bool)> {
    if let Some(base) = name.strip_suffix("MixedSpecies") {
        return SpeciesKind::from_base_name(base).map(|k| (k, true));
    }
    SpeciesKind::from_base_name(name.strip_suffix("Species")?).map(|k| (k, false))
}

fn parse_file_record(r: &Rec, default_name: &str) -> Result<FileSettings> {
    let it = r.required("fileType")?;
    let tok = it.vals.first().copied().or(it.next).unwrap_or("");
    let file_type = file_type_token(tok).ok_or_else(|| r.err(format!("key 'fileType': unknown file type '{tok}'")))?;
    let mut f = FileSettings::new(file_type, r.u64("saveCount")?);
    f.counter = r.opt_u64("counter")?.unwrap_or(0);
    f.last_saved_step = r.opt_u64("lastSavedTimeStep")?;
    if let Some(it) = r.get("name") {
        let name = it.vals.first().ok_or_else(|| r.err("key 'name' needs a file name"))?;
        if *name != default_name {
            f.name = Some(name.to_string());
        }
    }
    Ok(f)
}

/// Faces after `numIntersectionOfWalls n`: each `position` starts a face, the next `orientation`
/// (or `normal`) gives its normal; other keys are skipped.
fn parse_faces(r: &Rec, exact_normals: Option<&Vec<Vec3>>, dem: bool) -> Result<Polytope> {
    let start = r.items.iter().position(|it| it.key == "numIntersectionOfWalls");
    let Some(start) = start else {
        return Err(r.err("missing key 'numIntersectionOfWalls'"));
    };
    let n = r.item_int(&r.items[start], 0)? as usize;
    let mut faces = Vec::new();
    let mut point: Option<Vec3> = None;
    for it in &r.items[start + 1..] {
        match it.key {
            "position" => point = Some(r.item_vec3(it)?),
            "orientation" | "normal" if point.is_some() => {
                let normal = if it.key == "normal" { r.item_vec3(it)? } else { r.item_quat(it)?.normalized().axis() };
                let normal = infinite::unit_normal(normal).map_err(|m| r.err(format!("face {}: {m}", faces.len())))?;
                faces.push(Face { normal, point: point.take().unwrap_or_default() });
            }
            _ => {}
        }
    }
    if faces.len() != n {
        return Err(r.err(format!(
            "numIntersectionOfWalls is {n} but {} faces (position .. orientation ..) follow",
            faces.len()
        )));
    }
    if let Some(ns) = exact_normals.filter(|ns| dem && ns.len() == faces.len()) {
        for (f, n) in faces.iter_mut().zip(ns) {
            f.normal = *n;
        }
    }
    Ok(Polytope { faces })
}

/// The header line: name (tokens after `name` up to `revision`/`repository`/`runNumber`).
fn parse_header(r: &Rec) -> Result<String> {
    match r.kind() {
        "MercuryDPM" => {}
        "restart_version" => {
            let v = r.toks.get(1).copied().unwrap_or("");
            if !matches!(v, "1.0" | "1" | "0.14") {
                return Err(r.err(format!("unsupported restart_version '{v}' (dem reads 1.0 and 0.14)")));
            }
        }
        other => {
            return Err(Error::parse(
                r.src,
                r.no,
                format!(
                    "not a restart file: the first line starts with '{other}' (expected 'MercuryDPM' or 'restart_version')"
                ),
            ));
        }
    }
    let Some(i) = r.toks.iter().position(|&t| t == "name") else {
        return Ok("dem".to_string());
    };
    let name: Vec<&str> = r.toks[i + 1..]
        .iter()
        .copied()
        .take_while(|t| !matches!(*t, "revision" | "repository" | "runNumber"))
        .collect();
    Ok(name.join(" "))
}

fn parse_dem_line(r: &Rec, tail: &mut DemTail) -> Result<()> {
    if tail.present {
        return Err(r.err("a second 'dem' line"));
    }
    tail.present = true;
    if let Some(it) = r.get("integrator") {
        let name = it.vals.first().copied().unwrap_or("");
        tail.integrator = Some(name.parse().map_err(|m: String| r.err(format!("key 'integrator': {m}")))?);
    }
    tail.forces_valid = r.opt_u64("forcesValid")?.is_none_or(|v| v != 0);
    if let Some(s) = r.opt_f64("verletSkin", false)? {
        if s < 0.0 {
            return Err(r.err(format!("key 'verletSkin' must be non-negative, got {s}")));
        }
        tail.skin = Some(s);
    }
    tail.skin_auto = r.opt_u64("skinAuto")?.is_none_or(|v| v != 0);
    tail.vtk_last = r.opt_u64("vtkLastSavedTimeStep")?;
    if let Some(it) = r.get("script") {
        let word = it.vals.first().copied().unwrap_or("");
        let path = decode_path(word).ok_or_else(|| r.err(format!("key 'script': cannot read the path {word:?}")))?;
        let hash = r.get("scriptHash").and_then(|h| h.vals.first()).and_then(|h| u64::from_str_radix(h, 16).ok());
        let hash = hash.ok_or_else(|| r.err("key 'script' needs 'scriptHash' and 16 hex digits after it"))?;
        tail.script = Some(crate::simulation::ScriptOrigin { path, hash });
    }
    if let Some(seed) = r.opt_u64("rngSeed")? {
        tail.rng = Some((seed, r.opt_u64("rngDraws")?.unwrap_or(0)));
    }
    let [data, fstat, ene, particles_pvd, walls_pvd] = LENGTH_KEYS.map(|k| r.opt_u64(k));
    tail.lengths =
        AppendedLengths { data: data?, fstat: fstat?, ene: ene?, particles_pvd: particles_pvd?, walls_pvd: walls_pvd? };
    Ok(())
}

fn parse_dem_wall(r: &Rec, tail: &mut DemTail, n_walls: usize) -> Result<()> {
    let id = r.index("id", n_walls, "wall")?;
    if let Some(n) = r.opt_vec3("normal")? {
        tail.wall_normals.insert(id, vec![n]);
    }
    if let Some(it) = r.get("faceNormals") {
        let k = r.item_int(it, 0)? as usize;
        let v = r.numbers(it, 1, false)?;
        if v.len() != 1 + 3 * k {
            return Err(r.err(format!(
                "key 'faceNormals' {k} needs {} numbers after the count, found {}",
                3 * k,
                v.len() - 1
            )));
        }
        tail.wall_normals.insert(id, v[1..].chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect());
    }
    if let Some(it) = r.get("displayedSegments") {
        let k = r.item_int(it, 0)? as usize;
        // segments may be open-ended: ±inf (T11's cylinder)
        let v = r.numbers(it, 1, true)?;
        if v.len() != 1 + k {
            return Err(
                r.err(format!("key 'displayedSegments' {k} needs {k} numbers after the count, found {}", v.len() - 1))
            );
        }
        tail.displayed.insert(id, v[1..].to_vec());
    }
    Ok(())
}

fn parse_wall(r: &Rec, n_species: usize, dem: bool, tail: &DemTail, id: usize) -> Result<Wall> {
    let species = r.index("indSpecies", n_species, "species")?;
    let position = r.vec3("position")?;
    let mut orientation = r.quat("orientation")?;
    if !dem {
        orientation = orientation.normalized();
    }
    let velocity = r.vec3("velocity")?;
    // old files write four numbers; the first three are the angular velocity
    let angular_velocity = r.vec3("angularVelocity")?;
    let force = r.opt_vec3("force")?.unwrap_or_default();
    let torque = r.opt_vec3("torque")?.unwrap_or_default();
    let exact = tail.wall_normals.get(&id);
    let shape = match r.kind() {
        "InfiniteWall" => {
            if let Some(n) = r.opt_vec3("normal")? {
                // Tutorial 10's form: the normal sets the orientation (`InfiniteWall::set`)
                let mut w = Wall::infinite(n, position).map_err(|m| r.err(m))?;
                w.species = species;
                w.velocity = velocity;
                w.angular_velocity = angular_velocity;
                w.force = force;
                w.torque = torque;
                return Ok(w);
            }
            let normal = match exact.filter(|v| dem && v.len() == 1) {
                Some(v) => v[0],
                None => infinite::unit_normal(orientation.axis()).map_err(|m| r.err(format!("key 'orientation': {m}")))?,
            };
            WallShape::Infinite { normal }
        }
        "IntersectionOfWalls" => WallShape::Intersection(parse_faces(r, exact, dem)?),
        "AxisymmetricIntersectionOfWalls" => {
            let profile = parse_faces(r, exact, dem)?;
            let displayed_segments = tail.displayed.get(&id).cloned().unwrap_or_default();
            WallShape::Axisymmetric(Axisymmetric { profile, displayed_segments })
        }
        other => return Err(r.err(format!("unsupported wall type '{other}' (dem has InfiniteWall, IntersectionOfWalls, AxisymmetricIntersectionOfWalls)"))),
    };
    Ok(Wall { shape, species, position, orientation, velocity, angular_velocity, force, torque })
}

fn parse_boundary(r: &Rec) -> Result<PeriodicBoundary> {
    if r.kind() != "PeriodicBoundary" {
        return Err(r.err("unsupported boundary type (dem has PeriodicBoundary)"));
    }
    let normal = r.vec3("normal")?;
    let left = r.f64("distanceLeft")?;
    let right = r.f64("distanceRight")?;
    let scale = r.opt_f64("scaleFactor", false)?.unwrap_or(1.0);
    let mut b = PeriodicBoundary::new(normal, left, right).map_err(|m| r.err(m))?;
    // keep the stored (already normalised and scaled) values exactly
    b.normal = normal;
    b.left = left;
    b.right = right;
    b.scale_factor = scale;
    let s = normal[b.axis].signum();
    let (lo, hi) = (s * left, s * right);
    b.lo = lo.min(hi);
    b.hi = lo.max(hi);
    Ok(b)
}

fn parse_particle(r: &Rec, n_species: usize, dem: bool) -> Result<ParticleData> {
    if !matches!(r.kind(), "BaseParticle" | "SphericalParticle") {
        return Err(r.err("unsupported particle type (dem has BaseParticle / SphericalParticle)"));
    }
    let species = r.index("indSpecies", n_species, "species")?;
    let mut orientation = match r.get("orientation") {
        Some(it) => r.item_quat(it)?,
        None => Quat::IDENTITY,
    };
    if !dem {
        orientation = orientation.normalized();
    }
    let inv_mass = r.opt_f64("invMass", false)?;
    if inv_mass.is_some_and(|m| m < 0.0) {
        return Err(r.err("key 'invMass' must not be negative"));
    }
    Ok(ParticleData {
        position: r.vec3("position")?,
        velocity: r.opt_vec3("velocity")?.unwrap_or_default(),
        angular_velocity: r.opt_vec3("angularVelocity")?.unwrap_or_default(),
        orientation,
        radius: r.f64("radius")?,
        species,
        fixed: inv_mass == Some(0.0),
        force: r.opt_vec3("force")?.unwrap_or_default(),
        torque: r.opt_vec3("torque")?.unwrap_or_default(),
    })
}

/// An interaction record, with file ids mapped to dem's ids (pairs oriented P < I).
fn parse_interaction(r: &Rec, ids: &HashMap<u64, u32>, n_walls: usize) -> Result<ContactIn> {
    let map = |key: &str, tok: u64| {
        ids.get(&tok).copied().ok_or_else(|| r.err(format!("key '{key}': particle id {tok} does not exist")))
    };
    let mut history = History {
        sliding: r.opt_vec3("slidingSpring")?.unwrap_or_default(),
        rolling: r.opt_vec3("rollingSpring")?.unwrap_or_default(),
        torsion: r.opt_vec3("torsionSpring")?.unwrap_or_default(),
    };
    let mut force = r.vec3("force")?;
    let mut torque = r.opt_vec3("torque")?.unwrap_or_default();
    let contact_point = r.vec3("contactPoint")?;
    let (p, partner) = if let Some(it) = r.get("particleIds") {
        let (a, b) = (map("particleIds", r.item_int(it, 0)?)?, map("particleIds", r.item_int(it, 1)?)?);
        if a == b {
            return Err(r.err("key 'particleIds': a particle cannot touch itself"));
        }
        if a > b {
            // dem orients pairs with P the lower id: the force, the contact torque and the
            // sliding and torsion springs change sign, the rolling spring does not
            force = -force;
            torque = -torque;
            history.sliding = -history.sliding;
            history.torsion = -history.torsion;
            (b, Partner::Particle(a))
        } else {
            (a, Partner::Particle(b))
        }
    } else if let Some(it) = r.get("particleWallIds") {
        let a = map("particleWallIds", r.item_int(it, 0)?)?;
        let w = r.item_int(it, 1)?;
        if w >= n_walls as u64 {
            return Err(r.err(format!("key 'particleWallIds': wall {w} does not exist (there are {n_walls})")));
        }
        (a, Partner::Wall(w as u32))
    } else {
        return Err(r.err("missing key 'particleIds' or 'particleWallIds'"));
    };
    Ok(ContactIn { p, partner, contact_point, force, torque, history, line: r.no })
}

// ---------------------------------------------------------------------------------------------
// Reading: the file
// ---------------------------------------------------------------------------------------------

struct Cursor<'a> {
    recs: Vec<Rec<'a>>,
    pos: usize,
    src: &'a str,
    last_line: usize,
}

impl<'a> Cursor<'a> {
    fn peek(&self) -> Option<&Rec<'a>> {
        self.recs.get(self.pos)
    }

    fn missing(&self, what: &str) -> Error {
        match self.peek() {
            Some(r) => Error::parse(self.src, r.no, format!("expected {what}, found '{}'", r.kind())),
            None => Error::parse(self.src, self.last_line + 1, format!("expected {what}, the file ends")),
        }
    }

    /// A section header `name N` and the records after it that `belongs` accepts.
    fn section(&mut self, name: &str, belongs: impl Fn(&str) -> bool) -> Result<(usize, usize, usize)> {
        let header = match self.peek() {
            Some(r) if r.kind() == name => r,
            _ => return Err(self.missing(&format!("'{name} N'"))),
        };
        let n = header.count()?;
        let no = header.no;
        self.pos += 1;
        let start = self.pos;
        while self.peek().is_some_and(|r| belongs(r.kind()) && !SECTIONS.contains(&r.kind())) {
            self.pos += 1;
        }
        Ok((n, no, start))
    }
}

const SECTIONS: [&str; 5] = ["Species", "Walls", "Boundaries", "Particles", "Interactions"];

/// Read a restart file from disk ([`from_str`] of its text).
pub fn read_file(path: &std::path::Path) -> Result<Simulation> {
    from_str(&super::read_text(path)?, &path.display().to_string())
}

/// Read a restart file (dem's or MercuryDPM's); `source` names it in error messages.
pub fn from_str(text: &str, source: &str) -> Result<Simulation> {
    let mut recs = Vec::new();
    let mut last_line = 0;
    for (i, line) in text.lines().enumerate() {
        last_line = i + 1;
        if !line.trim().is_empty() {
            recs.push(Rec::new(source, i + 1, line));
        }
    }
    let Some(first) = recs.first() else {
        return Err(Error::parse(source, 1, "empty restart file"));
    };
    let name = parse_header(first)?;
    let dem = recs.iter().any(|r| r.kind() == "dem");
    let mut sim = Simulation::new(&name);
    let mut cur = Cursor { recs, pos: 1, src: source, last_line };

    // global records, up to the species
    let (mut domain, mut times, mut dims) = (false, false, false);
    let mut lines = Lines::default();
    let mut rng_lcg: Option<u64> = None;
    while let Some(r) = cur.peek() {
        let kind = r.kind();
        if kind == "Species" {
            break;
        }
        if let Some(k) = FILE_RECORDS.iter().position(|(n, _)| *n == kind) {
            let f = parse_file_record(r, &format!("{name}.{}", FILE_RECORDS[k].1))?;
            *sim.output.all_mut()[k] = f;
        } else if kind == "xMin" {
            sim.domain_min = Vec3::new(r.f64("xMin")?, r.f64("yMin")?, r.f64("zMin")?);
            sim.domain_max = Vec3::new(r.f64("xMax")?, r.f64("yMax")?, r.f64("zMax")?);
            domain = true;
            lines.domain = r.no;
        } else if kind == "timeStep" {
            sim.time_step = r.f64("timeStep")?;
            sim.time = r.opt_f64("time", false)?.unwrap_or(0.0);
            sim.steps = r.opt_u64("ntimeSteps")?.unwrap_or(0);
            sim.time_max = r.f64("timeMax")?;
            times = true;
            lines.times = r.no;
        } else if kind == "systemDimensions" {
            read_globals(r, &mut sim, &mut rng_lcg)?;
            dims = true;
            lines.globals = r.no;
        } else if matches!(kind, "MercuryDPM" | "restart_version") {
            return Err(r.err("a second header line"));
        }
        cur.pos += 1;
    }
    for (ok, what) in
        [(domain, "'xMin .. zMax ..'"), (times, "'timeStep .. timeMax ..'"), (dims, "'systemDimensions ..'")]
    {
        if !ok {
            return Err(cur.missing(&format!("the record {what} before the species")));
        }
    }

    // dem-only lines first: walls and interactions need them
    let mut tail = DemTail::default();
    let tail_start = cur.recs.iter().position(|r| r.kind() == "dem").unwrap_or(cur.recs.len());
    for r in &cur.recs[tail_start..] {
        if r.kind() == "dem" {
            parse_dem_line(r, &mut tail)?;
        }
    }

    // species
    let (n, no, start) = cur.section("Species", |k| k.ends_with("Species"))?;
    lines.species = no;
    let mut mixed = Vec::new();
    for r in &cur.recs[start..cur.pos] {
        let (kind, is_mixed) = species_kind(r.kind()).ok_or_else(|| {
            r.err("unsupported species (dem has LinearViscoelastic, LinearViscoelasticSlidingFriction, LinearViscoelasticFriction)")
        })?;
        let contact = parse_contact(r, kind)?;
        if is_mixed {
            mixed.push((r, contact));
        } else {
            let density = r.f64("density")?;
            if density <= 0.0 {
                return Err(r.err(format!("key 'density' must be positive, got {density}")));
            }
            sim.species.push(Species { density, contact });
        }
    }
    let ns = sim.species.len();
    if ns != n {
        return Err(Error::parse(
            source,
            no,
            format!("Species: the header says {n} species, {ns} species records follow"),
        ));
    }
    for (r, contact) in mixed {
        let a = r.index("idA", ns, "species")?;
        let b = r.index("idB", ns, "species")?;
        if a == b {
            return Err(r.err("idA and idB must differ"));
        }
        if sim.species.contact(a, b) != contact {
            sim.species.set_mixed(a, b, contact);
        }
    }

    // walls (dem's exact normals come from the demWall lines)
    let (n, no, start) = cur.section("Walls", |k| k.ends_with("Wall") || k.ends_with("Walls"))?;
    lines.walls = no;
    let wall_recs = start..cur.pos;
    if wall_recs.len() != n {
        return Err(Error::parse(
            source,
            no,
            format!("Walls: the header says {n} walls, {} wall records follow", wall_recs.len()),
        ));
    }
    for r in &cur.recs[tail_start..] {
        if r.kind() == "demWall" {
            parse_dem_wall(r, &mut tail, n)?;
        }
    }
    for (id, r) in cur.recs[wall_recs].iter().enumerate() {
        lines.wall.push(r.no);
        let w = parse_wall(r, ns, dem, &tail, id)?;
        sim.walls.push(w);
    }

    let (n, no, start) = cur.section("Boundaries", |k| k.ends_with("Boundary"))?;
    lines.boundaries = no;
    if cur.pos - start != n {
        return Err(Error::parse(
            source,
            no,
            format!("Boundaries: the header says {n} boundaries, {} records follow", cur.pos - start),
        ));
    }
    for r in &cur.recs[start..cur.pos] {
        let b = parse_boundary(r)?;
        sim.add_boundary(b).map_err(|e| r.err(e))?;
    }

    // particles, in file order; file ids map to dem ids 0, 1, ...
    let (n, no, start) = cur.section("Particles", |k| k.ends_with("Particle"))?;
    lines.particles = no;
    if cur.pos - start != n {
        return Err(Error::parse(
            source,
            no,
            format!("Particles: the header says {n} particles, {} particle records follow", cur.pos - start),
        ));
    }
    let mut ids: HashMap<u64, u32> = HashMap::with_capacity(n);
    let mut file_ids = Vec::with_capacity(n);
    for r in &cur.recs[start..cur.pos] {
        let d = parse_particle(r, ns, dem)?;
        let file_id = r.u64("id")?;
        let id = sim.add_particle(&d).map_err(|e| r.err(e))?;
        lines.particle.push(r.no);
        if ids.insert(file_id, id as u32).is_some() {
            return Err(r.err(format!("key 'id': particle id {file_id} occurs twice")));
        }
        file_ids.push(file_id);
    }
    // dem writes particles in storage order with their ids: keep both
    if dem && file_ids.iter().all(|&i| i < n as u64) {
        let kept: Vec<u32> = file_ids.iter().map(|&i| i as u32).collect();
        if sim.particles.set_ids(&kept).is_ok() {
            ids = file_ids.iter().map(|&i| (i, i as u32)).collect();
        }
    }

    let (n, no, start) = cur.section("Interactions", |k| k.ends_with("Interaction"))?;
    if cur.pos - start != n {
        return Err(Error::parse(
            source,
            no,
            format!("Interactions: the header says {n} interactions, {} records follow", cur.pos - start),
        ));
    }
    let mut contacts = Vec::with_capacity(n);
    for r in &cur.recs[start..cur.pos] {
        contacts.push(parse_interaction(r, &ids, sim.walls.len())?);
    }

    // what follows: hGrid (ignored), dem lines; anything else is ignored
    let mut dem_count: Option<(usize, usize, usize)> = None;
    let mut k = cur.pos;
    while k < cur.recs.len() {
        let r = &cur.recs[k];
        if r.kind() == "demInteractions" {
            if dem_count.is_some() {
                return Err(r.err("a second 'demInteractions' line"));
            }
            dem_count = Some((r.count()?, r.no, 0));
        } else if matches!(r.kind(), "demPairTorque" | "demWallContact") {
            let Some(c) = dem_count.as_mut() else {
                return Err(r.err("found before 'demInteractions N'"));
            };
            c.2 += 1;
            parse_dem_contact(r, &ids, &mut tail)?;
        } else if SECTIONS.contains(&r.kind()) {
            return Err(r.err("this section must come before the interactions' end"));
        }
        k += 1;
    }
    if let Some((n, no, found)) = dem_count
        && n != found
    {
        return Err(Error::parse(source, no, format!("demInteractions: the header says {n} records, {found} follow")));
    }

    // dem state
    if let Some(i) = tail.integrator {
        sim.integrator = i;
    }
    sim.output.vtk_last_saved_step = tail.vtk_last;
    sim.script = tail.script.clone();
    sim.output.lengths = tail.lengths;
    sim.rng = match (tail.rng, rng_lcg) {
        (Some((seed, draws)), _) => MercuryRng::replayed(seed, draws),
        // MercuryDPM re-seeds its lagged Fibonacci generator from the stored LCG state
        (None, Some(lcg)) => MercuryRng::with_seed(lcg),
        (None, None) => MercuryRng::default(),
    };
    // the scene as a whole, as a run checks it, with the line to blame
    sim.validate().map_err(|e| lines.locate(e, source))?;
    if let Some((i, j)) = crate::simulation::first_coincident(&sim.particles.pos) {
        let (a, b) = (sim.particles.id[i].min(sim.particles.id[j]), sim.particles.id[i].max(sim.particles.id[j]));
        let x = sim.particles.pos[i];
        return Err(Error::parse(
            source,
            lines.particle.get(b as usize).copied().unwrap_or(lines.particles),
            format!(
                "BaseParticle: this particle and the one on line {} are both at ({}, {}, {}): coincident particles have no contact normal",
                lines.particle.get(a as usize).copied().unwrap_or(lines.particles),
                x.x,
                x.y,
                x.z
            ),
        ));
    }
    restore_contacts(&mut sim, &contacts, &tail, source)?;
    if dem && tail.forces_valid {
        sim.set_forces_valid();
    }
    Ok(sim)
}

/// Line numbers of the records, to name the line of a scene-wide check's error.
#[derive(Default)]
struct Lines {
    domain: usize,
    times: usize,
    globals: usize,
    species: usize,
    walls: usize,
    boundaries: usize,
    particles: usize,
    /// Of each wall, by index.
    wall: Vec<usize>,
    /// Of each particle, by dem id.
    particle: Vec<usize>,
}

impl Lines {
    /// An error of [`Simulation::validate`] as a parse error on the line of its record.
    fn locate(&self, e: Error, source: &str) -> Error {
        let Error::Invalid { param, msg } = e else { return e };
        let numbered = |prefix: &str, of: &[usize], section: usize| {
            param
                .strip_prefix(prefix)
                .and_then(|rest| rest.split(' ').next()?.parse::<usize>().ok())
                .and_then(|i| of.get(i).copied())
                .unwrap_or(section)
        };
        let line = match param.as_str() {
            "time_step" | "time_max" | "time" => self.times,
            "gravity" | "background_drag" | "system_dimensions" | "particle_dimensions" => self.globals,
            "periodic boundary" => self.boundaries,
            p if p.starts_with("domain") => self.domain,
            p if p.starts_with("species") || p.starts_with("mixed species") => self.species,
            p if p.starts_with("wall") => numbered("wall ", &self.wall, self.walls),
            p if p.starts_with("particle") => numbered("particle ", &self.particle, self.particles),
            _ => 1,
        };
        Error::parse(source, line, format!("invalid {param}: {msg}"))
    }
}

/// `systemDimensions d particleDimensions d gravity g backgroundDrag b writeVTK .. random .. xBallsArguments ..`
fn read_globals(r: &Rec, sim: &mut Simulation, rng_lcg: &mut Option<u64>) -> Result<()> {
    let dim = |key: &str| -> Result<Option<u8>> {
        match r.opt_u64(key)? {
            None => Ok(None),
            Some(d @ 1..=3) => Ok(Some(d as u8)),
            Some(d) => Err(r.err(format!("key '{key}' must be 1, 2 or 3, got {d}"))),
        }
    };
    sim.system_dimensions = dim("systemDimensions")?.unwrap_or(3);
    sim.particle_dimensions = dim("particleDimensions")?.unwrap_or(3);
    sim.gravity = r.opt_vec3("gravity")?.unwrap_or_default();
    sim.background_drag = r.opt_f64("backgroundDrag", false)?.unwrap_or(0.0);
    if let Some(it) = r.get("writeVTK") {
        if it.vals.len() < 6 {
            return Err(r.err(format!("key 'writeVTK' needs at least 6 values, found {}", it.vals.len())));
        }
        sim.output.particles_vtk = r.item_int(it, 0)? != 0;
        sim.output.walls_vtk = file_type_token(it.vals[1])
            .ok_or_else(|| r.err(format!("key 'writeVTK': unknown file type '{}'", it.vals[1])))?;
        sim.output.vtk_particle_counter = r.item_int(it, 4)?;
        sim.output.vtk_wall_counter = r.item_int(it, 5)?;
    }
    if let Some(it) = r.get("random") {
        *rng_lcg = Some(r.item_int(it, 6)?);
    }
    if let Some(it) = r.get("xBallsArguments") {
        sim.output.xballs_arguments = it.vals.join(" ");
    }
    Ok(())
}

fn parse_dem_contact(r: &Rec, ids: &HashMap<u64, u32>, tail: &mut DemTail) -> Result<()> {
    let map = |key: &str, tok: u64| {
        ids.get(&tok).copied().ok_or_else(|| r.err(format!("key '{key}': particle id {tok} does not exist")))
    };
    if r.kind() == "demPairTorque" {
        let it = r.required("particleIds")?;
        let (a, b) = (map("particleIds", r.item_int(it, 0)?)?, map("particleIds", r.item_int(it, 1)?)?);
        tail.pair_torques.insert((a, b), [r.vec3("torqueP")?, r.vec3("torqueI")?]);
    } else {
        let it = r.required("particleWallIds")?;
        let a = map("particleWallIds", r.item_int(it, 0)?)?;
        let w = r.item_int(it, 1)?;
        tail.wall_normal_forces.insert((a, w.min(u32::MAX as u64) as u32), r.f64("normalForce")?);
    }
    Ok(())
}

/// Put the contacts of the file where the next force evaluation finds them: the Verlet list is
/// built and its pairs get the file's forces, springs and torques; wall contacts become the
/// `wall_contacts` of the "last evaluation".
fn restore_contacts(sim: &mut Simulation, contacts: &[ContactIn], tail: &DemTail, source: &str) -> Result<()> {
    // a state saved before its first step has no skin yet: prepare() will choose it
    let skin = tail.skin.unwrap_or(0.0);
    sim.contacts.neighbors.skin = skin;
    sim.contacts.skin_auto = tail.skin_auto;
    sim.rebuild_contacts();
    if skin == 0.0 {
        sim.contacts.neighbors.skin = 0.0;
        sim.contacts.neighbors.invalidate();
    }
    let friction = sim.contacts.model.friction;
    let mi = MinImage::from_boundaries(&sim.boundaries);
    let p = &sim.particles;
    let c = &mut sim.contacts;
    c.pending_pair_history.clear();
    let index: HashMap<(u32, u32), usize> =
        c.neighbors.pairs.iter().enumerate().map(|(k, pr)| ((p.id[pr[0] as usize], p.id[pr[1] as usize]), k)).collect();
    let mut walls = Vec::new();
    for ci in contacts {
        let Some(i) = p.index(ci.p as usize) else {
            continue;
        };
        match ci.partner {
            Partner::Particle(q) => {
                // records name the lower id first (as MercuryDPM does); the list holds a pair as
                // (lower storage index, higher): after a memory reorder these can differ, and
                // then force and springs change sign. Pairs out of reach of the list cannot be in
                // contact: dropped
                let (k, flipped) = match (index.get(&(ci.p, q)), index.get(&(q, ci.p))) {
                    (Some(&k), _) => (k, false),
                    (None, Some(&k)) => (k, true),
                    (None, None) => continue,
                };
                let sign = if flipped { -1.0 } else { 1.0 };
                c.pair_touch[k] = true;
                c.pair_force[k] = ci.force * sign;
                if friction {
                    let h = &ci.history;
                    c.pair_hist.set(
                        k,
                        &History { sliding: h.sliding * sign, rolling: h.rolling * sign, torsion: h.torsion * sign },
                    );
                    let [a, b] = c.neighbors.pairs[k];
                    let (a, b) = (a as usize, b as usize);
                    c.pair_torque[k] = match tail.pair_torques.get(&(p.id[a], p.id[b])) {
                        Some(t) => *t,
                        None => {
                            // torques on P and I as the pair kernel forms them
                            let mut d = p.pos[a] - p.pos[b];
                            mi.apply(&mut d);
                            let xb = p.pos[a] - d;
                            let (cp, f, tau) = (ci.contact_point, ci.force * sign, ci.torque * sign);
                            [tau + (cp - p.pos[a]).cross(&f), -tau + (xb - cp).cross(&f)]
                        }
                    };
                }
            }
            Partner::Wall(w) => {
                let Some(wall) = sim.walls.get(w as usize) else {
                    return Err(Error::parse(source, ci.line, format!("wall {w} does not exist")));
                };
                let (x, r) = (p.pos[i], p.radius[i]);
                let (overlap, normal) = match wall.contact(&x, r) {
                    Some((dist, nw)) => (r - dist, -nw),
                    None => {
                        // not touching now (a MercuryDPM file written with 15 digits): from the contact point
                        let d = x - ci.contact_point;
                        let len = d.norm();
                        (2.0 * (r - len), if len > 0.0 { d / len } else { Vec3::zeros() })
                    }
                };
                let normal_force =
                    tail.wall_normal_forces.get(&(ci.p, w)).copied().unwrap_or_else(|| ci.force.dot(&normal));
                let torque = if friction { ci.torque + (ci.contact_point - x).cross(&ci.force) } else { Vec3::zeros() };
                walls.push(WallContact {
                    particle: i as u32,
                    wall: w,
                    force: ci.force,
                    torque,
                    contact_torque: ci.torque,
                    contact_point: ci.contact_point,
                    overlap,
                    normal,
                    normal_force,
                    history: ci.history,
                });
            }
        }
    }
    walls.sort_by_key(|wc| (wc.particle, wc.wall));
    walls.dedup_by_key(|wc| (wc.particle, wc.wall));
    c.wall_contacts = walls;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    /// Tutorial 10's hand-written restart file (`restart_version 1.0`).
    const T10: &str = "restart_version 1.0 name Tutorial10
dataFile name Tutorial10.data fileType ONE_FILE saveCount 10 counter 0 nextSavedTimeStep 0
fStatFile name Tutorial10.fstat fileType NO_FILE saveCount 10 counter 0 nextSavedTimeStep 0
eneFile name Tutorial10.ene fileType ONE_FILE saveCount 10 counter 0 nextSavedTimeStep 0
restartFile name Tutorial10.restart fileType ONE_FILE saveCount 10 counter 0 nextSavedTimeStep 0
statFile name Tutorial10.stat fileType ONE_FILE saveCount 10 counter 0 nextSavedTimeStep 0
xMin 0 xMax 2 yMin 0 yMax 2 zMin 0 zMax 2
timeStep 1e-03 time 0 ntimeSteps 0 timeMax 10
systemDimensions 3 particleDimensions 3 gravity 0 0 -1
Species 1
LinearViscoelasticSpecies id 0 density 1.9098593 stiffness 2000 dissipation 10
Walls 1
InfiniteWall id 0 indSpecies 0 position 0 0 0 orientation 0 0 0 1 velocity 0 0 0 angularVelocity 0 0 0 0 force 0 0 0 torque 0 0 0 normal 0 0 -1 factor 1
Boundaries 0
Particles 0
Interactions 0
";

    /// A restart file as MercuryDPM writes it (Tutorial 3, from the conventions reference).
    const T3: &str = "MercuryDPM 1.0 name Tutorial3 revision  repository 
dataFile    fileType ONE_FILE saveCount 100 counter 202 lastSavedTimeStep 20001
fStatFile   fileType NO_FILE saveCount 100 counter 0
eneFile     fileType NO_FILE saveCount 100 counter 0
restartFile fileType ONE_FILE saveCount 100 counter 202 lastSavedTimeStep 20001
statFile    fileType ONE_FILE saveCount 100 counter 0
interactionFile fileType NO_FILE saveCount 0 counter 0
xMin 0 xMax 0.5 yMin 0 yMax 0.5 zMin 0 zMax 0.5
timeStep 0.0001 time 2.0000999999998 ntimeSteps 20001 timeMax 2
systemDimensions 3 particleDimensions 3 gravity 0 0 -9.81 backgroundDrag 0 writeVTK 1 ONE_FILE NO_FILE 0 202 1 0 0 random  0 1103515245 12345 1073741824 607 273 784607267 xBallsArguments -solidf -v0
Species 1
LinearViscoelasticSpecies id 0 density 2500 stiffness 258.5 dissipation 0
Walls 1
InfiniteWall id 0 indSpecies 0 position 0 0 0 orientation 0.707106781186548 0 0.707106781186548 0 velocity 0 0 0 angularVelocity 0 0 0 force 0 0 0 torque 0 0 0
Boundaries 0
Particles 1
BaseParticle id 0 indSpecies 0 position 0.25 0.25 0.474035552269419 orientation 1 0 0 0 velocity 0 0 -0.713687383568154 angularVelocity 0 0 0 force 0 0 -0.0128412599715483 torque 0 0 0 radius 0.005 invMass 763.943726841098 timeStamp 0
Interactions 0
hGrid method TOPDOWN distribution EXPONENTIAL cellOverSizeRatio 1 numberOfBuckets 10 cellSizes 0.01 gridNeedsUpdate 0 updateEachTimeStep 1 currentMaxRelativeDisplacement 0 totalCurrentMaxRelativeDisplacement 0
";

    /// Set (stiffness, dissipation, μ, μ_s) of the sliding, rolling and torsion springs.
    fn friction(c: &mut ContactParams, sliding: [f64; 4], rolling: [f64; 4], torsion: [f64; 4]) {
        [c.sliding_stiffness, c.sliding_dissipation, c.sliding_friction, c.sliding_friction_static] = sliding;
        [c.rolling_stiffness, c.rolling_dissipation, c.rolling_friction, c.rolling_friction_static] = rolling;
        [c.torsion_stiffness, c.torsion_dissipation, c.torsion_friction, c.torsion_friction_static] = torsion;
    }

    /// Every kind of state: three species (friction kinds, overridden mixed pairs), an infinite
    /// floor, a moving and rotating cube, an axisymmetric tube along x, a periodic boundary along
    /// x, spinning and rotated particles, one of them fixed.
    fn scene(nx: usize) -> Simulation {
        let mut sim = Simulation::new("roundtrip");
        sim.gravity = vec3(0.0, 0.0, -9.81);
        sim.time_step = 2e-5;
        sim.time_max = 1.0;
        sim.domain_max = vec3(0.1, 0.1, 0.1);
        let mut s0 = Species::new(SpeciesKind::LinearViscoelastic);
        s0.density = 2000.0;
        s0.contact.stiffness = 1000.0;
        s0.contact.dissipation = 0.3;
        let mut s1 = Species::new(SpeciesKind::LinearViscoelasticFriction);
        s1.density = 2500.0;
        s1.contact.stiffness = 1500.0;
        s1.contact.dissipation = 0.4;
        friction(&mut s1.contact, [400.0, 0.02, 0.4, 0.5], [200.0, 0.01, 0.05, 0.06], [100.0, 0.005, 0.02, 0.03]);
        let mut s2 = Species::new(SpeciesKind::LinearViscoelasticSlidingFriction);
        s2.density = 1800.0;
        s2.contact.stiffness = 1200.0;
        s2.contact.dissipation = 0.3;
        friction(&mut s2.contact, [300.0, 0.01, 0.3, 0.3], [0.0; 4], [0.0; 4]);
        sim.species.push(s0);
        sim.species.push(s1);
        sim.species.push(s2);
        let m = sim.species.mixed_mut(1, 0);
        friction(m, [300.0, 0.01, 0.25, 0.25], [150.0, 0.01, 0.04, 0.05], [80.0, 0.004, 0.015, 0.02]);
        sim.species.mixed_mut(2, 1).stiffness = 1300.0;

        let mut floor = Wall::infinite(vec3(-0.1, 0.25, -1.0), vec3(0.0, 0.0, 0.01)).unwrap();
        floor.species = 1;
        sim.add_wall(floor).unwrap();
        let mut cube = Polytope::default();
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = 1.0;
            cube.add_plane(e, -e * 0.01).unwrap();
            cube.add_plane(-e, e * 0.01).unwrap();
        }
        let mut cube = Wall::intersection(cube);
        cube.species = 2;
        cube.position = vec3(0.05, 0.05, 0.03);
        cube.velocity = vec3(0.02, 0.0, 0.0);
        cube.angular_velocity = vec3(0.0, 0.0, 3.0);
        cube.set_orientation(Quat::from_axis_angle(Vec3::z(), 0.3));
        sim.add_wall(cube).unwrap();
        let mut profile = Polytope::default();
        profile.add_plane(vec3(1.0, 0.0, 0.0), vec3(0.035, 0.0, 0.0)).unwrap();
        let mut tube = Wall::axisymmetric(Axisymmetric { profile, displayed_segments: vec![0.0, 0.1] });
        tube.position = vec3(0.0, 0.05, 0.05);
        tube.set_orientation(Quat::from_normal(Vec3::x()));
        sim.add_wall(tube).unwrap();
        sim.add_boundary(PeriodicBoundary::new(Vec3::x(), 0.0, 0.1).unwrap()).unwrap();

        let mut n = 0;
        for i in 0..nx {
            for j in 0..3 {
                for k in 0..3 {
                    let f = n as f64;
                    let d = ParticleData {
                        position: vec3(
                            0.0125 + 0.1 / nx as f64 * i as f64,
                            0.03 + 0.02 * j as f64,
                            0.045 + 0.01 * k as f64,
                        ),
                        velocity: vec3(0.01 * (f * 0.7).sin(), 0.01 * (f * 1.3).cos(), -0.02),
                        angular_velocity: vec3(3.0 * (f * 0.3).cos(), -2.0, 1.0 + f),
                        orientation: Quat::from_axis_angle(vec3(1.0, f, 2.0), 0.1 * f),
                        radius: 0.004 + 0.001 * ((i + j + k) % 2) as f64,
                        species: (i + 2 * j + k) % 3,
                        fixed: n == 4,
                        ..Default::default()
                    };
                    sim.add_particle(&d).unwrap();
                    n += 1;
                }
            }
        }
        let out = &mut sim.output;
        out.set_save_count(50);
        out.data.counter = 5;
        out.data.last_saved_step = Some(100);
        out.fstat.name = Some("custom.fstat".into());
        out.particles_vtk = true;
        out.walls_vtk = FileType::OneFile;
        out.vtk_particle_counter = 3;
        out.vtk_wall_counter = 1;
        out.vtk_last_saved_step = Some(100);
        out.xballs_arguments = "-v0 -solidf".into();
        for _ in 0..1000 {
            sim.rng.next_unit();
        }
        sim
    }

    /// A restart text with the value of `verletSkin` blanked.
    pub(crate) fn without_skin(text: &str) -> String {
        text.lines()
            .map(|l| {
                let mut t: Vec<&str> = l.split(' ').collect();
                if let Some(i) = t.iter().position(|&w| w == "verletSkin") {
                    t[i + 1] = "_";
                }
                t.join(" ")
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn first_difference(a: &str, b: &str) -> String {
        for (k, (x, y)) in a.lines().zip(b.lines()).enumerate() {
            if x != y {
                return format!("line {}:\n  {x}\n  {y}", k + 1);
            }
        }
        format!("{} vs {} lines", a.lines().count(), b.lines().count())
    }

    fn assert_same_state(a: &Simulation, b: &Simulation) {
        assert_eq!(a.steps, b.steps);
        assert_eq!(a.time.to_bits(), b.time.to_bits());
        let bits = |v: &Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let qbits = |q: &Quat| [q.q0.to_bits(), q.q1.to_bits(), q.q2.to_bits(), q.q3.to_bits()];
        let (pa, pb) = (&a.particles, &b.particles);
        assert_eq!(pa.len(), pb.len());
        for id in 0..pa.len() {
            let (i, j) = (pa.index(id).unwrap(), pb.index(id).unwrap());
            assert_eq!(bits(&pa.pos[i]), bits(&pb.pos[j]), "position of {id}");
            assert_eq!(bits(&pa.vel[i]), bits(&pb.vel[j]), "velocity of {id}");
            assert_eq!(bits(&pa.angular_velocity_of(i)), bits(&pb.angular_velocity_of(j)), "angular velocity of {id}");
            assert_eq!(qbits(&pa.orientation_of(i)), qbits(&pb.orientation_of(j)), "orientation of {id}");
            assert_eq!(bits(&pa.force[i]), bits(&pb.force[j]), "force of {id}");
            assert_eq!(bits(&pa.torque_of(i)), bits(&pb.torque_of(j)), "torque of {id}");
        }
        for (wa, wb) in a.walls.iter().zip(&b.walls) {
            assert_eq!(bits(&wa.position), bits(&wb.position));
            assert_eq!(qbits(&wa.orientation), qbits(&wb.orientation));
            assert_eq!(bits(&wa.force), bits(&wb.force));
            assert_eq!(bits(&wa.torque), bits(&wb.torque));
        }
    }

    #[test]
    fn round_trip_continues_bit_for_bit() {
        let mut sim = scene(4);
        sim.prepare().unwrap();
        // run until the state holds every kind of history the file must carry
        let rolling_pair = |s: &Simulation| {
            s.contact_records().iter().any(|r| {
                matches!(r.partner, Partner::Particle(_))
                    && r.history.rolling != Vec3::zeros()
                    && r.torque != Vec3::zeros()
            })
        };
        for _ in 0..12000 {
            sim.step();
        }
        while !rolling_pair(&sim) && sim.steps < 40000 {
            sim.step();
        }
        let recs = sim.contact_records();
        assert!(recs.iter().any(|r| matches!(r.partner, Partner::Particle(_)) && r.history.sliding != Vec3::zeros()));
        let pair = |r: &&crate::observables::ContactRecord| matches!(r.partner, Partner::Particle(_));
        assert!(recs.iter().filter(pair).any(|r| r.history.rolling != Vec3::zeros() && r.torque != Vec3::zeros()));
        for w in 0..3 {
            assert!(recs.iter().any(|r| r.partner == Partner::Wall(w)), "no contact with wall {w}");
        }

        let text = to_string(&sim);
        let mut loaded = from_str(&text, "roundtrip.restart").unwrap();
        assert!(loaded.forces_valid());
        let again = to_string(&loaded);
        assert!(text == again, "rewritten restart differs at {}", first_difference(&text, &again));
        // the outputs of the restart step are those of the original
        assert_eq!(super::super::fstat::block(&sim), super::super::fstat::block(&loaded));
        assert_eq!(super::super::ene::line(&sim), super::super::ene::line(&loaded));
        assert_same_state(&sim, &loaded);

        loaded.prepare().unwrap();
        for _ in 0..3000 {
            sim.step();
            loaded.step();
        }
        assert_same_state(&sim, &loaded);
        // the adaptive skin is work, not state: its schedule restarts with the loaded list
        let (a, b) = (without_skin(&to_string(&sim)), without_skin(&to_string(&loaded)));
        assert!(a == b, "restart after continuing differs at {}", first_difference(&a, &b));
        for _ in 0..700 {
            assert_eq!(sim.rng.next_unit().to_bits(), loaded.rng.next_unit().to_bits());
        }
    }

    #[test]
    fn unprepared_state_round_trips() {
        let mut sim = scene(2);
        let text = to_string(&sim);
        assert!(text.contains(" forcesValid 0 verletSkin 0 skinAuto "));
        let mut loaded = from_str(&text, "fresh.restart").unwrap();
        assert!(!loaded.forces_valid());
        assert_eq!(to_string(&loaded), text);
        sim.prepare().unwrap();
        loaded.prepare().unwrap();
        for _ in 0..2000 {
            sim.step();
            loaded.step();
        }
        assert_same_state(&sim, &loaded);
    }

    #[test]
    fn layout_follows_mercury() {
        let mut sim = scene(1);
        sim.prepare().unwrap();
        let text = to_string(&sim);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "MercuryDPM 1.0 name roundtrip revision  repository");
        assert_eq!(lines[1], "dataFile    fileType ONE_FILE saveCount 50 counter 5 lastSavedTimeStep 100");
        assert_eq!(lines[2], "fStatFile   name custom.fstat fileType ONE_FILE saveCount 50 counter 0");
        assert_eq!(lines[6], "interactionFile fileType NO_FILE saveCount 50 counter 0");
        assert_eq!(lines[7], "xMin 0 xMax 0.1 yMin 0 yMax 0.1 zMin 0 zMax 0.1");
        assert_eq!(lines[8], "timeStep 0.00002 time 0 ntimeSteps 0 timeMax 1");
        assert!(lines[9].starts_with(
            "systemDimensions 3 particleDimensions 3 gravity 0 0 -9.81 backgroundDrag 0 writeVTK 1 ONE_FILE NO_FILE 0 3 1 0 0 random 0 1103515245 12345 1073741824 607 273 "
        ));
        assert!(lines[9].ends_with(" xBallsArguments -v0 -solidf"));
        assert_eq!(lines[10], "Species 3");
        assert!(lines[11].starts_with("LinearViscoelasticSpecies id 0 density 2000 stiffness 1000 dissipation 0.3"));
        assert!(lines[12].starts_with("LinearViscoelasticFrictionSpecies id 1 density 2500 stiffness 1500"));
        assert!(lines[13].starts_with("LinearViscoelasticFrictionMixedSpecies idA 1 idB 0 stiffness 1200 "));
        assert!(lines[14].starts_with("LinearViscoelasticSlidingFrictionSpecies id 2 "));
        assert!(lines[14].ends_with("slidingFrictionCoefficient 0.3 slidingFrictionCoefficientStatic 0.3"));
        assert!(lines[15].starts_with("LinearViscoelasticSlidingFrictionMixedSpecies idA 2 idB 0 "));
        assert!(lines[16].starts_with("LinearViscoelasticFrictionMixedSpecies idA 2 idB 1 stiffness 1300 "));
        assert_eq!(lines[17], "Walls 3");
        assert!(lines[18].starts_with("InfiniteWall id 0 indSpecies 1 position 0 0 0.01 orientation "));
        assert!(lines[19].contains(
            " numIntersectionOfWalls 6 position -0.01 -0 -0 orientation 1 0 -0 0 position 0.01 0 0 orientation 0 0 1 0 "
        ));
        assert!(lines[20].starts_with(
            "AxisymmetricIntersectionOfWalls id 2 indSpecies 0 position 0 0.05 0.05 orientation 1 0 -0 0 "
        ));
        assert!(lines[20].ends_with(" numIntersectionOfWalls 1 position 0.035 0 0 orientation 1 0 -0 0"));
        assert_eq!(
            lines[22],
            "PeriodicBoundary id 0 normal 1 0 0 scaleFactor 1 distanceLeft 0 distanceRight 0.1 shift 0.1 0 0"
        );
        assert_eq!(lines[23], "Particles 9");
        assert!(lines[24].starts_with(
            "BaseParticle id 0 indSpecies 0 position 0.0125 0.03 0.045 orientation 1 0 0 0 velocity 0 0.01 -0.02 "
        ));
        assert!(lines[28].contains(" invMass 0 timeStamp 0"), "particle 4 is fixed");
        let hgrid = lines.iter().position(|l| l.starts_with("hGrid ")).unwrap();
        assert!(lines[hgrid].contains(" cellSizes 0.01 "));
        assert_eq!(
            lines[hgrid + 1],
            // the automatic skin is not state: 0, chosen again by the run that continues
            "dem version 1 integrator velocity_verlet forcesValid 1 verletSkin 0 skinAuto 1 vtkLastSavedTimeStep 100 rngSeed 0 rngDraws 1000"
        );
        assert!(lines[hgrid + 2].starts_with("demWall id 0 normal -0.09656090991705353 "));
        assert_eq!(lines[hgrid + 3], "demWall id 1 faceNormals 6 1 0 0 -1 -0 -0 0 1 0 -0 -1 -0 0 0 1 -0 -0 -1");
        assert_eq!(lines[hgrid + 4], "demWall id 2 faceNormals 1 1 0 0 displayedSegments 2 0 0.1");
    }

    #[test]
    fn tutorial10_restart_loads() {
        let sim = from_str(T10, "Tutorial10.ini.restart").unwrap();
        assert_eq!(sim.name, "Tutorial10");
        assert_eq!((sim.domain_min, sim.domain_max), (Vec3::zeros(), vec3(2.0, 2.0, 2.0)));
        assert_eq!((sim.time_step, sim.time, sim.steps, sim.time_max), (1e-3, 0.0, 0, 10.0));
        assert_eq!(sim.gravity, vec3(0.0, 0.0, -1.0));
        assert_eq!((sim.system_dimensions, sim.particle_dimensions), (3, 3));
        assert_eq!(sim.species.len(), 1);
        let s = sim.species.get(0).unwrap();
        assert_eq!(
            (s.kind(), s.density, s.contact.stiffness, s.contact.dissipation),
            (SpeciesKind::LinearViscoelastic, 1.9098593, 2000.0, 10.0)
        );
        assert_eq!(sim.walls.len(), 1);
        let w = &sim.walls[0];
        assert_eq!(w.position, Vec3::zeros());
        match &w.shape {
            WallShape::Infinite { normal } => assert_eq!(*normal, vec3(0.0, 0.0, -1.0)),
            other => panic!("{other:?}"),
        }
        assert!((w.orientation.axis() - vec3(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!(sim.particles.is_empty() && sim.boundaries.is_empty());
        let out = &sim.output;
        assert_eq!(
            (out.data.file_type, out.data.save_count, out.data.counter, out.data.last_saved_step),
            (FileType::OneFile, 10, 0, None)
        );
        assert_eq!(out.data.name, None, "the default name is not stored");
        assert_eq!(out.fstat.file_type, FileType::NoFile);
        assert!(!sim.forces_valid(), "a MercuryDPM file leaves forces to be computed");
        // and dem writes it back in its own layout, which reads to the same scene
        let again = from_str(&to_string(&sim), "again").unwrap();
        assert_eq!(to_string(&again), to_string(&sim));
    }

    #[test]
    fn mercury_restart_loads() {
        let sim = from_str(T3, "Tutorial3.restart").unwrap();
        assert_eq!(sim.name, "Tutorial3");
        assert_eq!((sim.output.data.counter, sim.output.data.last_saved_step), (202, Some(20001)));
        assert_eq!(sim.output.interaction.save_count, 0);
        assert_eq!((sim.time, sim.steps), (2.0000999999998, 20001));
        assert_eq!(sim.output.xballs_arguments, "-solidf -v0");
        assert!(sim.output.particles_vtk);
        assert_eq!(
            (sim.output.walls_vtk, sim.output.vtk_particle_counter, sim.output.vtk_wall_counter),
            (FileType::OneFile, 202, 1)
        );
        // the generator is re-seeded from the stored LCG state, as MercuryDPM's RNG::read does
        assert_eq!(sim.rng, MercuryRng::with_seed(784_607_267));
        let WallShape::Infinite { normal } = sim.walls[0].shape else { panic!() };
        assert!((normal - vec3(0.0, 0.0, -1.0)).norm() < 1e-14);
        let p = sim.particles.data(0);
        assert_eq!(p.position, vec3(0.25, 0.25, 0.474035552269419));
        assert_eq!(p.force, vec3(0.0, 0.0, -0.0128412599715483));
        assert!(!p.fixed);
        assert!((sim.particles.inv_mass[0] - 763.943726841098).abs() < 1e-9);
        assert!(!sim.forces_valid());
    }

    #[test]
    fn mercury_interactions_are_oriented_and_kept() {
        let mut sim = scene(4);
        sim.prepare().unwrap();
        for _ in 0..12000 {
            sim.step();
        }
        // a MercuryDPM-style file: no dem lines, one pair written as (I, P)
        let text = to_string(&sim);
        let cut = text.find("\nhGrid").unwrap();
        let recs = sim.contact_records();
        let pair = recs.iter().find(|r| matches!(r.partner, Partner::Particle(_))).expect("a pair contact");
        let Partner::Particle(q) = pair.partner else { unreachable!() };
        let mut lines: Vec<String> = text[..cut].lines().map(String::from).collect();
        let k = lines.iter().position(|l| l.contains(&format!(" particleIds {} {q} ", pair.p))).unwrap();
        let neg = |v: &Vec3| format!("{} {} {}", format::exact(-v.x), format::exact(-v.y), format::exact(-v.z));
        let h = &pair.history;
        lines[k] = format!(
            "LinearViscoelasticFrictionInteraction particleIds {q} {} timeStamp 1 contactPoint 0 0 0 force {} torque {} slidingSpring {} rollingSpring {} {} {} torsionSpring {}",
            pair.p,
            neg(&pair.force),
            neg(&pair.torque),
            neg(&h.sliding),
            format::exact(h.rolling.x),
            format::exact(h.rolling.y),
            format::exact(h.rolling.z),
            neg(&h.torsion)
        );
        let loaded = from_str(&lines.join("\n"), "mercury.restart").unwrap();
        assert!(!loaded.forces_valid());
        let got = loaded.contact_records();
        assert_eq!(got.len(), recs.len());
        let g = got.iter().find(|r| r.p == pair.p && r.partner == pair.partner).unwrap();
        assert_eq!(g.history, pair.history);
        assert_eq!(g.force, pair.force);
    }

    fn parse_err(text: &str) -> (usize, String) {
        match from_str(text, "bad.restart") {
            Err(Error::Parse { path, line, msg }) => {
                assert_eq!(path, "bad.restart");
                (line, msg)
            }
            Err(e) => panic!("not a parse error: {e}"),
            Ok(_) => panic!("accepted:\n{text}"),
        }
    }

    fn line_of(text: &str, start: &str) -> usize {
        text.lines().position(|l| l.starts_with(start)).unwrap() + 1
    }

    #[test]
    fn errors_name_line_and_key() {
        let mut sim = scene(1);
        sim.prepare().unwrap();
        let text = to_string(&sim);
        let particles = line_of(&text, "Particles ");

        let (line, msg) = parse_err(&text.replace("Particles 9", "Particles 10"));
        assert_eq!(line, particles);
        assert!(msg.contains("10 particles") && msg.contains("9 particle records"), "{msg}");

        let bad = text.replacen("radius 0.004 ", "radius abc ", 1);
        let (line, msg) = parse_err(&bad);
        assert_eq!(line, particles + 1);
        assert!(msg.contains("'radius'") && msg.contains("'abc'"), "{msg}");

        let (line, msg) = parse_err(&text.replacen("position 0.0125 0.03 0.045", "position 0.0125 nan 0.045", 1));
        assert_eq!(line, particles + 1);
        assert!(msg.contains("'position'") && msg.contains("nan"), "{msg}");

        let (line, msg) =
            parse_err(&text.replacen("BaseParticle id 0 indSpecies 0", "BaseParticle id 0 indSpecies 7", 1));
        assert_eq!(line, particles + 1);
        assert!(msg.contains("species 7 does not exist"), "{msg}");

        let (line, msg) = parse_err(&text.replacen("BaseParticle id 1 ", "BaseParticle id 0 ", 1));
        assert_eq!(line, particles + 2);
        assert!(msg.contains("occurs twice"), "{msg}");

        let (_, msg) = parse_err(&text.replacen("xMin 0 xMax 0.1 yMin 0 yMax 0.1 zMin 0 zMax 0.1\n", "", 1));
        assert!(msg.contains("xMin"), "{msg}");

        let (line, msg) = parse_err(&text.replacen("Walls 3\n", "", 1));
        assert_eq!(line, line_of(&text, "Walls 3"));
        assert!(msg.contains("'Walls N'"), "{msg}");

        let (line, msg) = parse_err(&text.replacen("InfiniteWall", "ScrewWall", 1));
        assert_eq!(line, line_of(&text, "InfiniteWall"));
        assert!(msg.contains("unsupported wall type 'ScrewWall'"), "{msg}");

        let (line, msg) = parse_err(&text.replacen("LinearViscoelasticSpecies", "HertzianViscoelasticSpecies", 1));
        assert_eq!(line, line_of(&text, "Species ") + 1);
        assert!(msg.contains("unsupported species"), "{msg}");

        let (_, msg) = parse_err(&text.replacen("fileType ONE_FILE", "fileType TWO_FILES", 1));
        assert!(msg.contains("TWO_FILES"), "{msg}");

        let (_, msg) = parse_err(&text.replacen("numIntersectionOfWalls 6", "numIntersectionOfWalls 7", 1));
        assert!(msg.contains("numIntersectionOfWalls is 7 but 6 faces"), "{msg}");

        let (line, msg) = parse_err(&format!("hello world\n{text}"));
        assert_eq!(line, 1);
        assert!(msg.contains("not a restart file"), "{msg}");

        let (line, msg) = parse_err("");
        assert_eq!(line, 1);
        assert!(msg.contains("empty"), "{msg}");

        let (_, msg) = parse_err(&T10.replace("restart_version 1.0", "restart_version 3"));
        assert!(msg.contains("unsupported restart_version"), "{msg}");

        let (line, msg) = parse_err(&T10.replace("Interactions 0", "Interactions 1"));
        assert_eq!(line, line_of(T10, "Interactions"));
        assert!(msg.contains("1 interactions"), "{msg}");

        let (_, msg) = parse_err(&T10.replace("timeMax 10", "timeMax"));
        assert!(msg.contains("'timeMax'"), "{msg}");
    }

    #[test]
    fn garbled_input_never_panics() {
        let mut sim = scene(1);
        sim.prepare().unwrap();
        for _ in 0..6000 {
            sim.step();
        }
        let text = to_string(&sim);
        let texts = [text.as_str(), T10, T3];
        for t in texts {
            // every truncation (at char boundaries, in steps)
            let step = if t.len() > 20_000 { 7 } else { 1 };
            for cut in (0..t.len()).step_by(step).filter(|&c| t.is_char_boundary(c)) {
                let _ = from_str(&t[..cut], "cut");
            }
            // every line removed, duplicated, or emptied of its last token
            let lines: Vec<&str> = t.lines().collect();
            for k in 0..lines.len() {
                let mut v = lines.clone();
                v.remove(k);
                let _ = from_str(&v.join("\n"), "removed");
                let mut v = lines.clone();
                v.insert(k, lines[k]);
                let _ = from_str(&v.join("\n"), "duplicated");
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                if let Some(p) = v[k].rfind(' ') {
                    v[k].truncate(p);
                }
                let _ = from_str(&v.join("\n"), "shortened");
            }
        }
        // every token of the small files replaced by garbage of each kind
        for t in [T10, T3] {
            let toks: Vec<&str> = t.split(' ').collect();
            for k in 0..toks.len() {
                for junk in ["x", "-1", "nan", "inf", "1e400", "18446744073709551616", "3.5", "ONE_FILE", "name", ""] {
                    let mut v = toks.clone();
                    v[k] = junk;
                    let _ = from_str(&v.join(" "), "junk");
                }
            }
        }
    }
}
