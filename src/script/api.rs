//! Registers dem's types and functions into a Rhai engine: `vec3` and its operators, species,
//! particles, walls, periodic boundaries, output files and the simulation handle `sim`.
//! Names follow MercuryDPM's setters in snake case (`setSlidingFrictionCoefficient` →
//! `sliding_friction_coefficient`); numbers may be written as integers or floats.
//!
//! Costs, in the number of particles N: `sim.particles`, `sim.walls` and `sim.species` are live
//! handles ([`Live`]), so indexing, `len` and reading or setting a property of a particle, wall
//! or species are O(1). A `for` loop over a collection, `to_array()`, printing a collection,
//! `sim.energies()`, `sim.write_restart_file` and an `"auto"` `sim.time_step` are O(N).
//! Deferred work is done once: a density change updates the masses at the next read of a
//! particle or the end of the script call ([`SimRef::read_particles`]); the first change after
//! a step, or a read of a wall's force or the energies, may compute the step's contact records
//! ([`SimRef::write`]).

use super::handles::*;
use crate::boundary::PeriodicBoundary;
use crate::files::FileType;
use crate::integrator::Integrator;
use crate::math::{Quat, Vec3};
use crate::particles::ParticleData;
use crate::simulation::Simulation;
use crate::species::{ContactParams, Species, SpeciesKind};
use crate::walls::{Axisymmetric, Polytope, Wall, WallShape};
use rhai::{Array, Dynamic, Engine, FLOAT, INT, NativeCallContext};
use std::cell::RefCell;
use std::rc::Rc;

/// Register a float property with a getter and a setter taking FLOAT or INT.
macro_rules! float_prop {
    ($e:expr, $ty:ty, $name:expr, $get:expr, $set:expr) => {{
        let get = $get;
        let set = $set;
        $e.register_get($name, move |x: &mut $ty| -> RResult<FLOAT> { get(x) });
        $e.register_set($name, move |x: &mut $ty, v: FLOAT| -> RResult<()> { set(x, v) });
        $e.register_set($name, move |x: &mut $ty, v: INT| -> RResult<()> { set(x, v as FLOAT) });
    }};
}

/// Register a Vec3 property.
macro_rules! vec_prop {
    ($e:expr, $ty:ty, $name:expr, $get:expr, $set:expr) => {{
        $e.register_get($name, $get);
        $e.register_set($name, $set);
    }};
}

fn finite(name: &str, v: f64) -> RResult<f64> {
    if v.is_finite() { Ok(v) } else { err(format!("{name} must be finite, got {v}")) }
}

fn non_negative(name: &str, v: f64) -> RResult<f64> {
    if v >= 0.0 && !v.is_nan() { Ok(v) } else { err(format!("{name} must be a non-negative number, got {v}")) }
}

fn non_negative_finite(name: &str, v: f64) -> RResult<f64> {
    if v >= 0.0 && v.is_finite() { Ok(v) } else { err(format!("{name} must be non-negative and finite, got {v}")) }
}

fn positive(name: &str, v: f64) -> RResult<f64> {
    if v > 0.0 && v.is_finite() { Ok(v) } else { err(format!("{name} must be positive and finite, got {v}")) }
}

fn vec_finite(name: &str, v: Vec3) -> RResult<Vec3> {
    if crate::math::is_finite(&v) {
        Ok(v)
    } else {
        err(format!("{name} must be finite, got ({}, {}, {})", v.x, v.y, v.z))
    }
}

/// Format a vector as scripts print it.
pub fn vec_to_string(v: &Vec3) -> String {
    format!("vec3({}, {}, {})", v.x, v.y, v.z)
}

fn vec_list(a: &Array, what: &str) -> RResult<Vec<Vec3>> {
    a.iter()
        .enumerate()
        .map(|(i, d)| {
            d.clone()
                .try_cast::<Vec3>()
                .map_or_else(|| err(format!("{what}[{i}] must be a vec3, got {}", d.type_name())), Ok)
        })
        .collect()
}

fn float_list(a: &Array, what: &str) -> RResult<Vec<f64>> {
    a.iter().enumerate().map(|(i, d)| num(d, &format!("{what}[{i}]"))).collect()
}

fn file_type_of(d: &Dynamic, what: &str) -> RResult<FileType> {
    if let Some(t) = d.clone().try_cast::<FileType>() {
        Ok(t)
    } else if let Some(s) = d.clone().try_cast::<String>() {
        s.parse().or_else(|e: String| err(format!("{what}: {e}")))
    } else if let Some(b) = d.clone().try_cast::<bool>() {
        Ok(if b { FileType::MultipleFiles } else { FileType::NoFile })
    } else if let Some(i) = d.clone().try_cast::<INT>() {
        FileType::from_code(i).map_or_else(|| err(format!("{what}: file type code must be 0..3, got {i}")), Ok)
    } else {
        err(format!("{what} must be NO_FILE, ONE_FILE, MULTIPLE_FILES or MULTIPLE_FILES_PADDED, got {}", d.type_name()))
    }
}

/// The species index a value denotes: an INT or a species of this simulation.
fn species_index(d: &Dynamic) -> RResult<usize> {
    if let Some(i) = d.clone().try_cast::<INT>() {
        usize::try_from(i).or_else(|_| err(format!("species index must be >= 0, got {i}")))
    } else if let Some(s) = d.clone().try_cast::<SpeciesRef>() {
        s.index().map_or_else(|| err("this species is not part of the simulation yet: add it with sim.add_species(species) and use what that returns"), Ok)
    } else {
        err(format!("species must be an index or a species, got {}", d.type_name()))
    }
}

/// Register a live collection (see [`Live`]) as the type `name`: `sim.particles` (and
/// `sim.particles()`), `sim.particle(i)`; on the collection `[i]` (negative from the end), `len`,
/// `is_empty`, `for x in list`, `to_array()`, and printing as the array of its items.
fn register_list<K: Items>(e: &mut Engine, name: &str, text: fn(&K::Item) -> String) {
    e.register_type_with_name::<Live<K>>(name);
    let list = |s: &mut SimRef| Live::<K>::new(s);
    e.register_get(K::MANY, list);
    e.register_fn(K::MANY, list);
    e.register_fn(K::ONE, |s: &mut SimRef, i: INT| Live::<K>::new(s).numbered(i));
    e.register_indexer_get(|l: &mut Live<K>, i: INT| l.get(i));
    // Rhai ends `sim.particles[i].fixed = v` by writing back: `sim.particles[i] = handle`, then
    // `sim.particles = list`. Taking back the same handle and list (nothing to do) halves the
    // time of such an assignment, which otherwise looks both up and fails; other values are
    // refused
    e.register_indexer_set(|l: &mut Live<K>, i: INT, h: K::Item| -> RResult<()> {
        if K::same(&h, &l.get(i)?) {
            Ok(())
        } else {
            err(format!("sim.{}[{i}] cannot be replaced: change its properties", K::MANY))
        }
    });
    e.register_set(K::MANY, |s: &mut SimRef, l: Live<K>| -> RResult<()> {
        if s.is(&l.0) { Ok(()) } else { err(format!("sim.{} cannot be replaced", K::MANY)) }
    });
    let len = |l: &mut Live<K>| l.len().map(|n| n as INT);
    e.register_fn("len", len);
    e.register_get("len", len);
    e.register_fn("is_empty", |l: &mut Live<K>| l.is_empty());
    e.register_fn("to_array", |l: &mut Live<K>| l.to_array());
    e.register_iterator_result::<Live<K>, K::Item>();
    let show = move |l: &mut Live<K>| -> RResult<String> {
        let items = l.clone().into_iter().map(|h| h.map(|h| text(&h))).collect::<RResult<Vec<_>>>()?;
        Ok(format!("[{}]", items.join(", ")))
    };
    e.register_fn("to_string", show);
    e.register_fn("to_debug", show);
}

/// Register everything.
pub fn register(engine: &mut Engine, host: Rc<HostContext>) {
    register_vec3(engine);
    register_species(engine);
    register_particle(engine);
    register_wall(engine);
    register_boundary(engine);
    register_files(engine);
    register_sim(engine, host.clone());
    engine.register_fn("write_to_file", move |path: &str, text: &str| -> RResult<()> {
        let p = host.script_path(path)?;
        std::fs::write(&p, text).or_else(|e| err(format!("cannot write {}: {e}", p.display())))
    });
    engine.register_fn("log", |msg: Dynamic| super::print_line(&msg.to_string()));
}

fn register_vec3(e: &mut Engine) {
    e.register_type_with_name::<Vec3>("Vec3");
    e.register_fn("vec3", |x: Dynamic, y: Dynamic, z: Dynamic| -> RResult<Vec3> {
        Ok(Vec3::new(num(&x, "x")?, num(&y, "y")?, num(&z, "z")?))
    });
    e.register_get_set("x", |v: &mut Vec3| v.x, |v: &mut Vec3, x: FLOAT| v.x = x);
    e.register_get_set("y", |v: &mut Vec3| v.y, |v: &mut Vec3, y: FLOAT| v.y = y);
    e.register_get_set("z", |v: &mut Vec3| v.z, |v: &mut Vec3, z: FLOAT| v.z = z);
    e.register_set("x", |v: &mut Vec3, x: INT| v.x = x as f64);
    e.register_set("y", |v: &mut Vec3, y: INT| v.y = y as f64);
    e.register_set("z", |v: &mut Vec3, z: INT| v.z = z as f64);
    e.register_indexer_get(|v: &mut Vec3, i: INT| -> RResult<FLOAT> {
        if (0..3).contains(&i) { Ok(v[i as usize]) } else { err(format!("vec3 index must be 0, 1 or 2, got {i}")) }
    });
    e.register_fn("+", |a: Vec3, b: Vec3| a + b);
    e.register_fn("-", |a: Vec3, b: Vec3| a - b);
    e.register_fn("-", |a: Vec3| -a);
    e.register_fn("*", |a: Vec3, s: FLOAT| a * s);
    e.register_fn("*", |s: FLOAT, a: Vec3| a * s);
    e.register_fn("*", |a: Vec3, s: INT| a * s as f64);
    e.register_fn("*", |s: INT, a: Vec3| a * s as f64);
    e.register_fn("/", |a: Vec3, s: FLOAT| a / s);
    e.register_fn("/", |a: Vec3, s: INT| a / s as f64);
    e.register_fn("+=", |a: &mut Vec3, b: Vec3| *a += b);
    e.register_fn("-=", |a: &mut Vec3, b: Vec3| *a -= b);
    e.register_fn("==", |a: Vec3, b: Vec3| a == b);
    e.register_fn("!=", |a: Vec3, b: Vec3| a != b);
    e.register_fn("dot", |a: &mut Vec3, b: Vec3| a.dot(&b));
    e.register_fn("cross", |a: &mut Vec3, b: Vec3| a.cross(&b));
    e.register_fn("norm", |a: &mut Vec3| a.norm());
    e.register_fn("length", |a: &mut Vec3| a.norm());
    e.register_fn("normalized", |a: &mut Vec3| -> RResult<Vec3> {
        a.try_normalize(0.0).map_or_else(|| err("cannot normalise a zero vector"), Ok)
    });
    e.register_fn("to_string", |a: &mut Vec3| vec_to_string(a));
    e.register_fn("to_debug", |a: &mut Vec3| vec_to_string(a));
}

/// Contact parameters as script properties: (name, getter, setter, needs sliding, needs rolling).
type Field = (&'static str, fn(&ContactParams) -> f64, fn(&mut ContactParams, f64), SpeciesKind);
const FIELDS: &[Field] = &[
    ("stiffness", |c| c.stiffness, |c, v| c.stiffness = v, SpeciesKind::LinearViscoelastic),
    ("dissipation", |c| c.dissipation, |c, v| c.dissipation = v, SpeciesKind::LinearViscoelastic),
    (
        "sliding_stiffness",
        |c| c.sliding_stiffness,
        |c, v| c.sliding_stiffness = v,
        SpeciesKind::LinearViscoelasticSlidingFriction,
    ),
    (
        "sliding_dissipation",
        |c| c.sliding_dissipation,
        |c, v| c.sliding_dissipation = v,
        SpeciesKind::LinearViscoelasticSlidingFriction,
    ),
    (
        "sliding_friction_coefficient",
        |c| c.sliding_friction,
        |c, v| {
            c.sliding_friction = v;
            c.sliding_friction_static = v;
        },
        SpeciesKind::LinearViscoelasticSlidingFriction,
    ),
    (
        "sliding_friction_coefficient_static",
        |c| c.sliding_friction_static,
        |c, v| c.sliding_friction_static = v,
        SpeciesKind::LinearViscoelasticSlidingFriction,
    ),
    (
        "rolling_stiffness",
        |c| c.rolling_stiffness,
        |c, v| c.rolling_stiffness = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "rolling_dissipation",
        |c| c.rolling_dissipation,
        |c, v| c.rolling_dissipation = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "rolling_friction_coefficient",
        |c| c.rolling_friction,
        |c, v| {
            c.rolling_friction = v;
            c.rolling_friction_static = v;
        },
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "rolling_friction_coefficient_static",
        |c| c.rolling_friction_static,
        |c, v| c.rolling_friction_static = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "torsion_stiffness",
        |c| c.torsion_stiffness,
        |c, v| c.torsion_stiffness = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "torsion_dissipation",
        |c| c.torsion_dissipation,
        |c, v| c.torsion_dissipation = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "torsion_friction_coefficient",
        |c| c.torsion_friction,
        |c, v| {
            c.torsion_friction = v;
            c.torsion_friction_static = v;
        },
        SpeciesKind::LinearViscoelasticFriction,
    ),
    (
        "torsion_friction_coefficient_static",
        |c| c.torsion_friction_static,
        |c, v| c.torsion_friction_static = v,
        SpeciesKind::LinearViscoelasticFriction,
    ),
];

/// Names of the species properties (for completion and help).
pub fn species_property_names() -> impl Iterator<Item = &'static str> {
    FIELDS.iter().map(|f| f.0).chain(["density", "constant_restitution"])
}

fn register_species(e: &mut Engine) {
    e.register_type_with_name::<SpeciesRef>("Species");
    for (ctor, kind) in [
        ("LinearViscoelasticSpecies", SpeciesKind::LinearViscoelastic),
        ("LinearViscoelasticSlidingFrictionSpecies", SpeciesKind::LinearViscoelasticSlidingFriction),
        ("LinearViscoelasticFrictionSpecies", SpeciesKind::LinearViscoelasticFriction),
    ] {
        e.register_fn(ctor, move || SpeciesRef::Own(Rc::new(RefCell::new(Species::new(kind)))));
    }
    for &(name, get, set, needs) in FIELDS {
        float_prop!(
            e,
            SpeciesRef,
            name,
            move |s: &mut SpeciesRef| s.get(|c, _| get(c)),
            move |s: &mut SpeciesRef, v: f64| {
                // friction coefficients may be infinite (no sliding), springs not
                let v = if name.ends_with("coefficient") || name.ends_with("static") {
                    non_negative(name, v)?
                } else {
                    non_negative_finite(name, v)?
                };
                s.set(|c, _| {
                    if c.kind < needs {
                        return err(format!(
                            "{name}: a {}Species has no such parameter; use {}Species()",
                            c.kind.base_name(),
                            needs.base_name()
                        ));
                    }
                    set(c, v);
                    Ok(())
                })
            }
        );
    }
    float_prop!(
        e,
        SpeciesRef,
        "density",
        |s: &mut SpeciesRef| s.get(|_, d| d)?.map_or_else(|| err("a mixed species has no density"), Ok),
        |s: &mut SpeciesRef, v: f64| {
            let v = positive("density", v)?;
            s.set(|_, d| match d {
                Some(d) => {
                    *d = v;
                    Ok(())
                }
                None => err("a mixed species has no density"),
            })
        }
    );
    e.register_get_set(
        "constant_restitution",
        |s: &mut SpeciesRef| s.get(|c, _| c.constant_restitution),
        |s: &mut SpeciesRef, v: bool| {
            s.set(|c, _| {
                c.constant_restitution = v;
                Ok(())
            })
        },
    );
    e.register_get("kind", |s: &mut SpeciesRef| s.get(|c, _| format!("{}Species", c.kind.base_name())));
    e.register_get("index", |s: &mut SpeciesRef| -> RResult<INT> {
        s.index().map_or_else(|| err("this species was not added to the simulation"), |i| Ok(i as INT))
    });
    e.register_fn("collision_time", |s: &mut SpeciesRef, m: Dynamic| -> RResult<FLOAT> {
        let m = num(&m, "mass")?;
        s.get(|c, _| c.collision_time(m))?.or_else(err)
    });
    for name in ["restitution_coefficient", "restitution"] {
        e.register_fn(name, |s: &mut SpeciesRef, m: Dynamic| -> RResult<FLOAT> {
            let m = num(&m, "mass")?;
            s.get(|c, _| c.restitution(m))?.or_else(err)
        });
    }
    for name in ["set_collision_time_and_restitution_coefficient", "set_collision_time_and_restitution"] {
        e.register_fn(name, |s: &mut SpeciesRef, tc: Dynamic, r: Dynamic, m: Dynamic| -> RResult<()> {
            let (tc, r, m) = (num(&tc, "collision time")?, num(&r, "restitution")?, num(&m, "mass")?);
            s.set(|c, _| c.set_collision_time_and_restitution(tc, r, m).or_else(err))
        });
    }
    for name in ["set_stiffness_and_restitution_coefficient", "set_stiffness_and_restitution"] {
        e.register_fn(name, |s: &mut SpeciesRef, k: Dynamic, r: Dynamic, m: Dynamic| -> RResult<()> {
            let (k, r, m) = (num(&k, "stiffness")?, num(&r, "restitution")?, num(&m, "mass")?);
            s.set(|c, _| c.set_stiffness_and_restitution(k, r, m).or_else(err))
        });
    }
    e.register_fn(
        "set_collision_time_and_normal_and_tangential_restitution_coefficient",
        |s: &mut SpeciesRef, tc: Dynamic, r: Dynamic, beta: Dynamic, m: Dynamic| -> RResult<()> {
            let (tc, r, beta, m) = (
                num(&tc, "collision time")?,
                num(&r, "restitution")?,
                num(&beta, "tangential restitution")?,
                num(&m, "mass")?,
            );
            s.set(|c, _| {
                if !c.kind.has_sliding() {
                    return err("tangential restitution needs a friction species");
                }
                c.set_collision_time_and_normal_and_tangential_restitution(tc, r, beta, m).or_else(err)
            })
        },
    );
    e.register_fn("max_velocity", |s: &mut SpeciesRef, r: Dynamic, m: Dynamic| -> RResult<FLOAT> {
        let (r, m) = (num(&r, "radius")?, num(&m, "mass")?);
        s.get(|c, _| c.max_velocity(r, m))
    });
    e.register_fn("mass_from_radius", |s: &mut SpeciesRef, r: Dynamic| -> RResult<FLOAT> {
        let r = positive("radius", num(&r, "radius")?)?;
        let rho = s.get(|_, d| d)?.map_or_else(|| err("a mixed species has no density"), Ok)?;
        Ok(crate::particles::mass_of(rho, r, 3))
    });
    e.register_fn("to_string", |s: &mut SpeciesRef| species_text(s));
    e.register_fn("to_debug", |s: &mut SpeciesRef| species_text(s));
    register_list::<AllSpecies>(e, "SpeciesList", species_text);
}

fn species_text(s: &SpeciesRef) -> String {
    let label = match s {
        SpeciesRef::Own(_) => "species (not added)".to_string(),
        SpeciesRef::Table(_, i) => format!("species {i}"),
        SpeciesRef::Mixed(_, a, b) => format!("mixed species ({a}, {b})"),
    };
    s.get(|c, d| {
        let mut t = format!("{label}: {}Species", c.kind.base_name());
        if let Some(d) = d {
            t.push_str(&format!(" density {d}"));
        }
        t.push_str(&format!(" stiffness {} dissipation {}", c.stiffness, c.dissipation));
        if c.kind.has_sliding() {
            t.push_str(&format!(
                " sliding_stiffness {} sliding_friction_coefficient {}",
                c.sliding_stiffness, c.sliding_friction
            ));
        }
        if c.kind.has_rolling_and_torsion() {
            t.push_str(&format!(
                " rolling_stiffness {} rolling_friction_coefficient {}",
                c.rolling_stiffness, c.rolling_friction
            ));
        }
        t
    })
    .unwrap_or_else(|e| format!("{label}: {e}"))
}

fn register_particle(e: &mut Engine) {
    e.register_type_with_name::<ParticleRef>("Particle");
    for ctor in ["SphericalParticle", "BaseParticle"] {
        e.register_fn(ctor, || ParticleRef::Own(Rc::new(RefCell::new(ParticleData::default()))));
    }
    vec_prop!(
        e,
        ParticleRef,
        "position",
        |p: &mut ParticleRef| p.get().map(|d| d.position),
        |p: &mut ParticleRef, v: Vec3| {
            let v = vec_finite("position", v)?;
            p.set(|d| {
                d.position = v;
                Ok(())
            })
        }
    );
    vec_prop!(
        e,
        ParticleRef,
        "velocity",
        |p: &mut ParticleRef| p.get().map(|d| d.velocity),
        |p: &mut ParticleRef, v: Vec3| {
            let v = vec_finite("velocity", v)?;
            p.set(|d| {
                d.velocity = v;
                Ok(())
            })
        }
    );
    vec_prop!(
        e,
        ParticleRef,
        "angular_velocity",
        |p: &mut ParticleRef| p.get().map(|d| d.angular_velocity),
        |p: &mut ParticleRef, v: Vec3| {
            let v = vec_finite("angular_velocity", v)?;
            p.set(|d| {
                d.angular_velocity = v;
                Ok(())
            })
        }
    );
    float_prop!(
        e,
        ParticleRef,
        "radius",
        |p: &mut ParticleRef| p.get().map(|d| d.radius),
        |p: &mut ParticleRef, v: f64| {
            let v = positive("radius", v)?;
            p.set(|d| {
                d.radius = v;
                Ok(())
            })
        }
    );
    e.register_get("species", |p: &mut ParticleRef| p.get().map(|d| d.species as INT));
    e.register_set("species", |p: &mut ParticleRef, s: Dynamic| -> RResult<()> {
        let i = species_index(&s)?;
        p.set(|d| {
            d.species = i;
            Ok(())
        })
    });
    e.register_get_set(
        "fixed",
        |p: &mut ParticleRef| p.get().map(|d| d.fixed),
        |p: &mut ParticleRef, v: bool| {
            p.set(|d| {
                d.fixed = v;
                Ok(())
            })
        },
    );
    e.register_get("force", |p: &mut ParticleRef| p.get().map(|d| d.force));
    e.register_get("torque", |p: &mut ParticleRef| p.get().map(|d| d.torque));
    e.register_get("euler", |p: &mut ParticleRef| p.get().map(|d| d.orientation.euler()));
    e.register_get("id", |p: &mut ParticleRef| -> RResult<INT> {
        match p {
            ParticleRef::Live(_, id) => Ok(*id as INT),
            ParticleRef::Own(_) => err("this particle was not added to the simulation"),
        }
    });
    e.register_get("mass", |p: &mut ParticleRef| -> RResult<FLOAT> {
        match p {
            ParticleRef::Live(sim, id) => sim
                .read_particles(|s| s.particles.index(*id).map(|i| s.particles.mass[i]))?
                .map_or_else(|| err(format!("particle {id} does not exist")), Ok),
            ParticleRef::Own(_) => {
                err("the mass is known once the particle is added (it follows from its species' density)")
            }
        }
    });
    e.register_fn("to_string", |p: &mut ParticleRef| particle_text(p));
    e.register_fn("to_debug", |p: &mut ParticleRef| particle_text(p));
    register_list::<AllParticles>(e, "ParticleList", particle_text);
}

fn particle_text(p: &ParticleRef) -> String {
    let label = match p {
        ParticleRef::Live(_, id) => format!("particle {id}"),
        ParticleRef::Own(_) => "particle (not added)".into(),
    };
    match p.get() {
        Ok(d) => format!(
            "{label}: position {} velocity {} radius {} species {}{}",
            vec_to_string(&d.position),
            vec_to_string(&d.velocity),
            d.radius,
            d.species,
            if d.fixed { " fixed" } else { "" }
        ),
        Err(e) => format!("{label}: {e}"),
    }
}

fn register_wall(e: &mut Engine) {
    e.register_type_with_name::<WallRef>("Wall");
    let own = |w: Wall| WallRef::Own(Rc::new(RefCell::new(w)));
    e.register_fn("InfiniteWall", move || own(Wall::infinite(Vec3::x(), Vec3::zeros()).expect("unit normal")));
    e.register_fn("IntersectionOfWalls", move || own(Wall::intersection(Polytope::default())));
    e.register_fn("AxisymmetricIntersectionOfWalls", move || own(Wall::axisymmetric(Axisymmetric::default())));
    e.register_fn("set", |w: &mut WallRef, n: Vec3, p: Vec3| w.set(|w| w.set_infinite(n, p).or_else(err)));
    for name in ["add_plane", "add_object"] {
        e.register_fn(name, |w: &mut WallRef, n: Vec3, p: Vec3| {
            w.set(|w| match &mut w.shape {
                WallShape::Intersection(poly) => poly.add_plane(n, p).or_else(err),
                WallShape::Axisymmetric(a) => a.profile.add_plane(n, p).or_else(err),
                WallShape::Infinite { .. } => err("add_plane applies to IntersectionOfWalls and AxisymmetricIntersectionOfWalls; use set(normal, point) for an InfiniteWall"),
            })
        });
    }
    for (name, closed) in [("create_prism", true), ("create_open_prism", false)] {
        e.register_fn(name, move |w: &mut WallRef, pts: Array| -> RResult<()> {
            let pts = vec_list(&pts, "points")?;
            let poly =
                if closed { Polytope::create_prism(&pts) } else { Polytope::create_open_prism(&pts) }.or_else(err)?;
            w.set(|w| match &mut w.shape {
                WallShape::Intersection(p) => {
                    *p = poly;
                    Ok(())
                }
                WallShape::Axisymmetric(a) => {
                    a.profile = poly;
                    Ok(())
                }
                WallShape::Infinite { .. } => err("prisms are IntersectionOfWalls or AxisymmetricIntersectionOfWalls"),
            })
        });
    }
    let set_axis = |w: &mut WallRef, a: Vec3| -> RResult<()> {
        let a = a.try_normalize(0.0).map_or_else(|| err("axis must be a non-zero vector"), Ok)?;
        w.set(|w| match w.shape {
            WallShape::Axisymmetric(_) => {
                w.set_orientation(Quat::from_normal(a));
                Ok(())
            }
            _ => err("set_axis applies to an AxisymmetricIntersectionOfWalls"),
        })
    };
    e.register_fn("set_axis", set_axis);
    e.register_set("axis", set_axis);
    e.register_get("axis", |w: &mut WallRef| w.get(|w| w.orientation.axis()));
    e.register_get("normal", |w: &mut WallRef| -> RResult<Vec3> {
        w.get(|w| match w.shape {
            WallShape::Infinite { normal } => Ok(normal),
            _ => err("only an InfiniteWall has a single normal"),
        })?
    });
    e.register_set("displayed_segments", |w: &mut WallRef, segs: Array| -> RResult<()> {
        let v = float_list(&segs, "displayed_segments")?;
        w.set(|w| match &mut w.shape {
            WallShape::Axisymmetric(a) => {
                a.displayed_segments = v;
                Ok(())
            }
            _ => err("displayed_segments applies to an AxisymmetricIntersectionOfWalls"),
        })
    });
    e.register_fn("set_displayed_segments", |w: &mut WallRef, segs: Array| -> RResult<()> {
        let v = float_list(&segs, "displayed_segments")?;
        w.set(|w| match &mut w.shape {
            WallShape::Axisymmetric(a) => {
                a.displayed_segments = v;
                Ok(())
            }
            _ => err("displayed_segments applies to an AxisymmetricIntersectionOfWalls"),
        })
    });
    vec_prop!(e, WallRef, "position", |w: &mut WallRef| w.get(|w| w.position), |w: &mut WallRef, v: Vec3| {
        let v = vec_finite("position", v)?;
        w.set(|w| {
            w.position = v;
            Ok(())
        })
    });
    vec_prop!(e, WallRef, "velocity", |w: &mut WallRef| w.get(|w| w.velocity), |w: &mut WallRef, v: Vec3| {
        let v = vec_finite("velocity", v)?;
        w.set(|w| {
            w.velocity = v;
            Ok(())
        })
    });
    vec_prop!(
        e,
        WallRef,
        "angular_velocity",
        |w: &mut WallRef| w.get(|w| w.angular_velocity),
        |w: &mut WallRef, v: Vec3| {
            let v = vec_finite("angular_velocity", v)?;
            w.set(|w| {
                w.angular_velocity = v;
                Ok(())
            })
        }
    );
    e.register_get("orientation", |w: &mut WallRef| {
        w.get(|w| -> Array {
            [w.orientation.q0, w.orientation.q1, w.orientation.q2, w.orientation.q3]
                .into_iter()
                .map(Dynamic::from)
                .collect()
        })
    });
    e.register_get("euler", |w: &mut WallRef| w.get(|w| w.orientation.euler()));
    e.register_get("force", |w: &mut WallRef| w.get_recorded(|w| w.force));
    e.register_get("torque", |w: &mut WallRef| w.get_recorded(|w| w.torque));
    e.register_get("type_name", |w: &mut WallRef| w.get(|w| w.type_name().to_string()));
    e.register_get("species", |w: &mut WallRef| w.get(|w| w.species as INT));
    e.register_set("species", |w: &mut WallRef, s: Dynamic| -> RResult<()> {
        let i = species_index(&s)?;
        w.set(|w| {
            w.species = i;
            Ok(())
        })
    });
    e.register_fn("to_string", |w: &mut WallRef| wall_text(w));
    e.register_fn("to_debug", |w: &mut WallRef| wall_text(w));
    register_list::<AllWalls>(e, "WallList", wall_text);
}

fn wall_text(w: &WallRef) -> String {
    let label = match w {
        WallRef::Live(_, i) => format!("wall {i}"),
        WallRef::Own(_) => "wall (not added)".into(),
    };
    w.get(|w| {
        let detail = match &w.shape {
            WallShape::Infinite { normal } => {
                format!("normal {} through {}", vec_to_string(normal), vec_to_string(&w.position))
            }
            WallShape::Intersection(p) => format!("{} faces, position {}", p.faces.len(), vec_to_string(&w.position)),
            WallShape::Axisymmetric(a) => format!(
                "{} profile faces, axis {} through {}",
                a.profile.faces.len(),
                vec_to_string(&w.orientation.axis()),
                vec_to_string(&w.position)
            ),
        };
        format!("{label}: {} {detail} species {}", w.type_name(), w.species)
    })
    .unwrap_or_else(|e| format!("{label}: {e}"))
}

fn register_boundary(e: &mut Engine) {
    e.register_type_with_name::<BoundaryRef>("PeriodicBoundary");
    e.register_fn("PeriodicBoundary", BoundaryRef::default);
    e.register_fn("set", |b: &mut BoundaryRef, n: Vec3, left: Dynamic, right: Dynamic| -> RResult<()> {
        let pb = PeriodicBoundary::new(n, num(&left, "left")?, num(&right, "right")?).or_else(err)?;
        *b.0.borrow_mut() = Some(pb);
        Ok(())
    });
}

fn register_files(e: &mut Engine) {
    e.register_type_with_name::<FileType>("FileType");
    e.register_fn("to_string", |t: &mut FileType| t.as_str().to_string());
    e.register_fn("to_debug", |t: &mut FileType| t.as_str().to_string());
    e.register_fn("==", |a: FileType, b: FileType| a == b);
    e.register_type_with_name::<FileRef>("File");
    e.register_get("file_type", |f: &mut FileRef| f.with(|s| Ok(s.file_type)));
    e.register_set("file_type", |f: &mut FileRef, t: Dynamic| -> RResult<()> {
        let t = file_type_of(&t, "file_type")?;
        f.with(|s| {
            s.file_type = t;
            Ok(())
        })
    });
    e.register_get_set(
        "save_count",
        |f: &mut FileRef| f.with(|s| Ok(s.save_count as INT)),
        |f: &mut FileRef, n: INT| -> RResult<()> {
            if n < 1 {
                return err(format!("save_count must be at least 1, got {n}"));
            }
            f.with(|s| {
                s.save_count = n as u64;
                Ok(())
            })
        },
    );
    e.register_fn("to_string", |f: &mut FileRef| {
        f.with(|s| Ok(format!("{} every {} steps ({} saved)", s.file_type, s.save_count, s.counter)))
            .unwrap_or_default()
    });
}

fn register_sim(e: &mut Engine, host: Rc<HostContext>) {
    e.register_type_with_name::<SimRef>("Simulation");
    macro_rules! sim_float {
        ($name:expr, $field:ident, $check:expr) => {
            float_prop!(e, SimRef, $name, |s: &mut SimRef| s.read(|s| s.$field), |s: &mut SimRef, v: f64| {
                let v = $check($name, v)?;
                s.write(|s| {
                    s.$field = v;
                    s.touch_forces();
                    Ok(())
                })
            });
        };
    }
    sim_float!("time_max", time_max, non_negative_finite);
    sim_float!("background_drag", background_drag, finite);
    float_prop!(
        e,
        SimRef,
        "time_step",
        |s: &mut SimRef| -> RResult<FLOAT> {
            s.read_particles(|s| {
                if s.time_step_auto { s.auto_time_step().or_else(|e| err(e.to_string())) } else { Ok(s.time_step) }
            })?
        },
        |s: &mut SimRef, v: f64| {
            let v = positive("time_step", v)?;
            s.write(|s| {
                s.time_step = v;
                s.time_step_auto = false;
                s.accuracy = None;
                Ok(())
            })
        }
    );
    // sim.time_step = "auto": t_c,min/50 from the real masses, resolved when the run starts
    e.register_set("time_step", |s: &mut SimRef, v: String| -> RResult<()> {
        if v != "auto" {
            return err(format!("time_step must be a positive number or \"auto\", got \"{v}\""));
        }
        s.write(|s| {
            s.time_step_auto = true;
            s.accuracy = None;
            Ok(())
        })
    });
    // sim.accuracy = 1e-3: the largest dt whose predicted errors stay below it (study::accuracy),
    // resolved when the run starts; reading it gives the target (0 when dt is not chosen by it)
    float_prop!(
        e,
        SimRef,
        "accuracy",
        |s: &mut SimRef| -> RResult<FLOAT> { s.read(|s| s.accuracy.unwrap_or(0.0)) },
        |s: &mut SimRef, v: f64| {
            if !(v > 0.0 && v < 1.0) {
                return err(format!("accuracy must be a relative error in (0, 1), got {v}"));
            }
            s.write(|s| {
                s.accuracy = Some(v);
                s.time_step_auto = true;
                Ok(())
            })
        }
    );
    e.register_get_set(
        "allow_unstable",
        |s: &mut SimRef| s.read(|s| s.allow_unstable),
        |s: &mut SimRef, v: bool| {
            s.write(|s| {
                s.allow_unstable = v;
                Ok(())
            })
        },
    );
    e.register_get_set(
        "force_full_model",
        |s: &mut SimRef| s.read(|s| s.force_full_model),
        |s: &mut SimRef, v: bool| {
            s.write(|s| {
                s.force_full_model = v;
                s.touch();
                Ok(())
            })
        },
    );
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        float_prop!(
            e,
            SimRef,
            &format!("{axis}_min"),
            move |s: &mut SimRef| s.read(|s| s.domain_min[k]),
            move |s: &mut SimRef, v: f64| {
                let v = finite("domain", v)?;
                s.write(|s| {
                    s.domain_min[k] = v;
                    Ok(())
                })
            }
        );
        float_prop!(
            e,
            SimRef,
            &format!("{axis}_max"),
            move |s: &mut SimRef| s.read(|s| s.domain_max[k]),
            move |s: &mut SimRef, v: f64| {
                let v = finite("domain", v)?;
                s.write(|s| {
                    s.domain_max[k] = v;
                    Ok(())
                })
            }
        );
    }
    vec_prop!(e, SimRef, "gravity", |s: &mut SimRef| s.read(|s| s.gravity), |s: &mut SimRef, g: Vec3| {
        let g = vec_finite("gravity", g)?;
        s.write(|s| {
            s.gravity = g;
            s.touch_forces();
            Ok(())
        })
    });
    e.register_get_set(
        "name",
        |s: &mut SimRef| s.read(|s| s.name.clone()),
        |s: &mut SimRef, n: String| -> RResult<()> {
            if n.is_empty() || n.contains(['/', '\\']) {
                return err(format!("name must be a non-empty file stem without '/', got '{n}'"));
            }
            s.write(|s| {
                s.name = n.to_string();
                Ok(())
            })
        },
    );
    e.register_get("time", |s: &mut SimRef| s.read(|s| s.time));
    e.register_get("steps", |s: &mut SimRef| s.read(|s| s.steps as INT));
    e.register_get("num_particles", |s: &mut SimRef| s.read(|s| s.whole_len() as INT));
    e.register_get("num_walls", |s: &mut SimRef| s.read(|s| s.walls.len() as INT));
    e.register_get("num_species", |s: &mut SimRef| s.read(|s| s.species.len() as INT));
    e.register_set("save_count", |s: &mut SimRef, n: INT| -> RResult<()> {
        if n < 1 {
            return err(format!("save_count must be at least 1, got {n}"));
        }
        s.write(|s| {
            s.output.set_save_count(n as u64);
            Ok(())
        })
    });
    e.register_get("save_count", |s: &mut SimRef| s.read(|s| s.output.data.save_count as INT));
    e.register_set("file_type", |s: &mut SimRef, t: Dynamic| -> RResult<()> {
        let t = file_type_of(&t, "file_type")?;
        s.write(|s| {
            s.output.set_file_type(t);
            Ok(())
        })
    });
    for (name, dims) in [("system_dimensions", true), ("particle_dimensions", false)] {
        e.register_get(name, move |s: &mut SimRef| {
            s.read(|s| (if dims { s.system_dimensions } else { s.particle_dimensions }) as INT)
        });
        e.register_set(name, move |s: &mut SimRef, d: INT| -> RResult<()> {
            if !(1..=3).contains(&d) {
                return err(format!("{name} must be 1, 2 or 3, got {d}"));
            }
            s.write(|s| {
                if dims {
                    s.system_dimensions = d as u8;
                } else {
                    s.particle_dimensions = d as u8;
                    s.defer_mass_update();
                }
                Ok(())
            })
        });
    }
    e.register_get_set(
        "integrator",
        |s: &mut SimRef| s.read(|s| s.integrator.as_str().to_string()),
        |s: &mut SimRef, n: String| -> RResult<()> {
            let i: Integrator = n.parse().or_else(|e: String| err(e))?;
            s.write(|s| {
                s.integrator = i;
                Ok(())
            })
        },
    );
    float_prop!(
        e,
        SimRef,
        "verlet_skin",
        |s: &mut SimRef| s.read(|s| s.contacts.neighbors.skin),
        |s: &mut SimRef, v: f64| {
            let v = positive("verlet_skin", v)?;
            s.write(|s| {
                // the user's skin: kept as set, not adapted
                s.contacts.neighbors.skin = v;
                s.contacts.skin_auto = false;
                s.contacts.neighbors.invalidate();
                Ok(())
            })
        }
    );
    for (name, kind) in [
        ("data_file", FileKind::Data),
        ("fstat_file", FileKind::Fstat),
        ("ene_file", FileKind::Ene),
        ("restart_file", FileKind::Restart),
        ("stat_file", FileKind::Stat),
    ] {
        e.register_get(name, move |s: &mut SimRef| FileRef(s.clone(), kind));
    }
    e.register_get_set(
        "particles_write_vtk",
        |s: &mut SimRef| s.read(|s| s.output.particles_vtk),
        |s: &mut SimRef, v: bool| {
            s.write(|s| {
                s.output.particles_vtk = v;
                Ok(())
            })
        },
    );
    e.register_get("walls_write_vtk", |s: &mut SimRef| s.read(|s| s.output.walls_vtk));
    e.register_set("walls_write_vtk", |s: &mut SimRef, t: Dynamic| -> RResult<()> {
        let t = file_type_of(&t, "walls_write_vtk")?;
        s.write(|s| {
            s.output.walls_vtk = t;
            Ok(())
        })
    });
    e.register_get_set(
        "xballs_arguments",
        |s: &mut SimRef| s.read(|s| s.output.xballs_arguments.clone()),
        |s: &mut SimRef, a: String| {
            s.write(|s| {
                s.output.xballs_arguments = a.to_string();
                Ok(())
            })
        },
    );

    // species
    e.register_fn("add_species", |s: &mut SimRef, sp: SpeciesRef| -> RResult<SpeciesRef> {
        let data = match &sp {
            SpeciesRef::Own(d) => d.borrow().clone(),
            _ => return err("add_species takes a new species, e.g. LinearViscoelasticSpecies(); this one is already in a simulation"),
        };
        if let Err(m) = data.contact.validate() {
            return err(m);
        }
        let i = s.write(|sim| Ok(sim.species.push(data)))?;
        Ok(SpeciesRef::Table(s.clone(), i))
    });
    e.register_fn("mixed_species", |s: &mut SimRef, a: Dynamic, b: Dynamic| -> RResult<SpeciesRef> {
        let (a, b) = (species_index(&a)?, species_index(&b)?);
        let n = s.read(|s| s.species.len())?;
        if a >= n || b >= n {
            return err(format!("species {} does not exist (there are {n} species)", a.max(b)));
        }
        Ok(if a == b { SpeciesRef::Table(s.clone(), a) } else { SpeciesRef::Mixed(s.clone(), a, b) })
    });

    // particles
    let h = host.clone();
    e.register_fn(
        "add_particle",
        move |ctx: NativeCallContext, s: &mut SimRef, p: ParticleRef| -> RResult<ParticleRef> {
            let d = p.get()?;
            let id = s.write(|sim| sim.add_particle(&d).or_else(|e| err(e.to_string())))?;
            h.origins.borrow_mut().particles.insert(id, Origins::of_call(&ctx));
            Ok(ParticleRef::Live(s.clone(), id))
        },
    );

    // walls and boundaries
    let h = host.clone();
    e.register_fn("add_wall", move |ctx: NativeCallContext, s: &mut SimRef, w: WallRef| -> RResult<WallRef> {
        let w = w.get(|w| w.clone())?;
        let i = s.write(|sim| sim.add_wall(w).or_else(|e| err(e.to_string())))?;
        h.origins.borrow_mut().walls.insert(i, Origins::of_call(&ctx));
        Ok(WallRef::Live(s.clone(), i))
    });
    e.register_fn("last_wall", |s: &mut SimRef| -> RResult<WallRef> {
        let n = s.read(|s| s.walls.len())?;
        if n == 0 {
            return err("there are no walls");
        }
        Ok(WallRef::Live(s.clone(), n - 1))
    });
    let h = host.clone();
    e.register_fn("add_boundary", move |ctx: NativeCallContext, s: &mut SimRef, b: BoundaryRef| -> RResult<()> {
        let pb = b.0.borrow().clone();
        let Some(pb) = pb else { return err("call set(normal, left, right) on the boundary before adding it") };
        s.write(|sim| sim.add_boundary(pb).map(|_| ()).or_else(|e| err(e.to_string())))?;
        h.origins.borrow_mut().boundaries.push(Origins::of_call(&ctx));
        Ok(())
    });
    let h = host.clone();
    e.register_fn(
        "add_periodic_boundary",
        move |ctx: NativeCallContext, s: &mut SimRef, n: Vec3, left: Dynamic, right: Dynamic| -> RResult<()> {
            let pb = PeriodicBoundary::new(n, num(&left, "left")?, num(&right, "right")?).or_else(err)?;
            s.write(|sim| sim.add_boundary(pb).map(|_| ()).or_else(|e| err(e.to_string())))?;
            h.origins.borrow_mut().boundaries.push(Origins::of_call(&ctx));
            Ok(())
        },
    );

    // random numbers (MercuryDPM's generator, reproducible)
    e.register_fn("random", |s: &mut SimRef, a: Dynamic, b: Dynamic| -> RResult<FLOAT> {
        let (a, b) = (num(&a, "a")?, num(&b, "b")?);
        s.write(|s| Ok(s.rng.uniform(a, b)))
    });
    e.register_fn("set_random_seed", |s: &mut SimRef, seed: INT| -> RResult<()> {
        if seed < 0 {
            return err(format!("seed must be >= 0, got {seed}"));
        }
        s.write(|s| {
            s.rng = crate::math::MercuryRng::with_seed(seed as u64);
            Ok(())
        })
    });

    // energies
    e.register_fn("energies", |s: &mut SimRef| -> RResult<rhai::Map> {
        // a write: the contacts of a deferred evaluation are recorded first
        s.write(|s| {
            s.refresh_masses();
            let en = s.energies();
            let mut m = rhai::Map::new();
            m.insert("gravitational".into(), en.gravitational.into());
            m.insert("kinetic".into(), en.kinetic.into());
            m.insert("rotational".into(), en.rotational.into());
            m.insert("elastic".into(), en.elastic.into());
            m.insert("total".into(), en.total().into());
            m.insert("center_of_mass".into(), Dynamic::from(en.center_of_mass));
            m.insert("contacts".into(), (en.contacts as INT).into());
            Ok(m)
        })
    });

    // files
    let h = host.clone();
    e.register_fn("read_restart_file", move |s: &mut SimRef, path: &str| -> RResult<()> {
        let p = h.script_path(path)?;
        let loaded = crate::io::restart::read_file(&p).or_else(|e| err(read_error(e)))?;
        s.write(|sim| {
            *sim = loaded;
            Ok(())
        })?;
        *h.origins.borrow_mut() = Origins::default();
        Ok(())
    });
    for with_species in [false, true] {
        let h = host.clone();
        let read = move |s: &mut SimRef, path: &str, read_species: bool| -> RResult<()> {
            let p = h.script_path(path)?;
            let text = crate::io::read_text(&p).or_else(|e| err(read_error(e)))?;
            s.write(|sim| {
                crate::io::data::read_data(sim, &text, &p.display().to_string(), read_species)
                    .or_else(|e| err(e.to_string()))
            })?;
            h.origins.borrow_mut().particles.clear();
            Ok(())
        };
        if with_species {
            e.register_fn("read_data_file", read);
        } else {
            e.register_fn("read_data_file", move |s: &mut SimRef, path: &str| read(s, path, false));
        }
    }
    let h = host.clone();
    e.register_fn("write_restart_file", move |s: &mut SimRef, path: &str| -> RResult<()> {
        let p = h.script_path(path)?;
        let text = s.read_particles(crate::io::restart::to_string)?;
        crate::io::writer::write_atomic(&p, &text).or_else(|e| err(format!("cannot write {e}")))
    });
    let _ = host;
    e.register_fn("to_string", |s: &mut SimRef| sim_text(s));
    e.register_fn("to_debug", |s: &mut SimRef| sim_text(s));
}

/// The message of a failed read: "cannot read PATH: why" or the parse error (file:line: ...).
fn read_error(e: crate::error::Error) -> String {
    match e {
        crate::error::Error::Io { .. } => format!("cannot read {e}"),
        other => other.to_string(),
    }
}

fn sim_text(s: &SimRef) -> String {
    s.read(|s: &Simulation| {
        format!(
            "simulation '{}': t = {} of {}, dt = {}, {} particles, {} walls, {} species",
            s.name,
            s.time,
            s.time_max,
            s.time_step,
            s.whole_len(),
            s.walls.len(),
            s.species.len()
        )
    })
    .unwrap_or_else(|e| e.to_string())
}
