//! The Rhai surface: live handles, mixed species, stdlib modules, random numbers, type errors.

use dem::script::{Limits, ScriptError, ScriptHost};

fn run(src: &str) -> Result<ScriptHost, ScriptError> {
    let dir = tempfile::tempdir().unwrap();
    ScriptHost::load_source("test.rhai", src, dir.path(), &[], Limits::default())
}

const SETUP: &str = r#"
let s = LinearViscoelasticFrictionSpecies();
s.density = 2500.0;
s.stiffness = 100.0;
s.sliding_stiffness = 20.0;
s.sliding_friction_coefficient = 0.4;
let s0 = sim.add_species(s);
s.stiffness = 300;
s.sliding_friction_coefficient = 0;
let s1 = sim.add_species(s);
"#;

#[test]
fn live_handles_change_the_simulation() {
    let host = run(&format!(
        "{SETUP}
        sim.species[0].dissipation = 0.5;
        let p = SphericalParticle();
        p.radius = 0.01;
        p.species = s1;
        let live = sim.add_particle(p);
        p.radius = 0.02;                 // the template, not the particle
        sim.particles[0].velocity = vec3(0, 1, 0);
        live.position = vec3(1, 2, 3);"
    ))
    .unwrap();
    let s = host.simulation().borrow();
    assert_eq!(s.species.get(0).unwrap().contact.dissipation, 0.5);
    assert_eq!(s.particles.radius[0], 0.01);
    assert_eq!(s.particles.species[0], 1);
    assert_eq!(s.particles.vel[0], dem::prelude::vec3(0.0, 1.0, 0.0));
    assert_eq!(s.particles.pos[0], dem::prelude::vec3(1.0, 2.0, 3.0));
    let m = s.particles.mass[0];
    assert!((m - 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6).abs() < 1e-15);
}

#[test]
fn mixed_species_default_to_harmonic_means_and_can_be_overridden() {
    let host = run(&format!(
        "{SETUP}
        let m = sim.mixed_species(s0, s1);
        if m.stiffness != 150.0 {{ throw `stiffness ${{m.stiffness}}`; }}
        if m.sliding_friction_coefficient != 0.0 {{ throw `mu ${{m.sliding_friction_coefficient}}`; }}
        m.sliding_friction_coefficient = 0.5;"
    ))
    .unwrap();
    let s = host.simulation().borrow();
    let c = s.species.contact(1, 0);
    assert_eq!((c.stiffness, c.sliding_friction, c.sliding_friction_static), (150.0, 0.5, 0.5));
}

#[test]
fn stdlib_modules_and_random_numbers() {
    let src = format!(
        "{SETUP}
        import \"shapes\" as shapes;
        import \"packing\" as packing;
        import \"units\" as units;
        sim.x_max = 0.1; sim.y_max = 0.1;
        let walls = shapes::box_walls_2d(sim, s0);
        let n = packing::cubic_lattice(sim, s0, 3, 2, 1, 0.02, vec3(0.02, 0.02, 0), 0.005, 0.1);
        if (units::deg(180.0) - PI()).abs() > 1e-15 {{ throw \"deg\"; }}
        let r = random(0.0, 1.0);"
    );
    let a = run(&src).unwrap();
    let b = run(&src).unwrap();
    let (sa, sb) = (a.simulation().borrow(), b.simulation().borrow());
    assert_eq!(sa.walls.len(), 4);
    assert_eq!(sa.particles.len(), 6);
    // reproducible: the same script gives the same random velocities
    assert_eq!(sa.particles.vel, sb.particles.vel);
    assert!(sa.particles.vel.iter().all(|v| v.x.abs() <= 0.1 && v.x != 0.0));
    assert_eq!(sa.rng.draws(), 19);
}

#[test]
fn wrong_types_and_values_are_reported_at_their_line() {
    let cases = [
        ("let s = LinearViscoelasticSpecies();\ns.stiffness = \"soft\";", 2, "stiffness"),
        (
            "let s = LinearViscoelasticSpecies();\ns.sliding_friction_coefficient = 0.5;",
            2,
            "use LinearViscoelasticSlidingFrictionSpecies()",
        ),
        ("sim.data_file.file_type = \"TWO_FILES\";", 1, "unknown file type 'TWO_FILES'"),
        ("let p = SphericalParticle();\nsim.add_particle(p);", 2, "invalid radius: must be positive and finite, got 0"),
        (
            "let w = InfiniteWall();\nw.set(vec3(0, 0, 0), vec3(0, 0, 0));",
            2,
            "wall normal must be a non-zero finite vector",
        ),
        ("sim.species(4);", 1, "species 4 does not exist (there are 0 species)"),
        ("sim.integrator = \"rk4\";", 1, "unknown integrator 'rk4'"),
    ];
    for (src, line, msg) in cases {
        let e = match run(src) {
            Ok(_) => panic!("no error for {src}"),
            Err(e) => e,
        };
        assert_eq!(e.line, Some(line as u32), "{src}: {e}");
        assert!(e.to_string().contains(msg), "{src}: {e}");
    }
}

#[test]
fn limits_stop_endless_loops_and_recursion_at_their_line() {
    assert!(Limits::default().max_operations > 0 && Limits::default().max_call_levels > 0, "limits by default");
    let dir = tempfile::tempdir().unwrap();
    let small = Limits { max_operations: 10_000, ..Limits::default() };
    let e = ScriptHost::load_source("loop.rhai", "let i = 0;\nwhile true {\n    i += 1;\n}\n", dir.path(), &[], small)
        .err()
        .unwrap();
    assert_eq!(e.line, Some(3), "{e}");
    assert!(e.to_string().contains("too many operations"), "{e}");
    let e = run("fn down(n) {\n    down(n + 1)\n}\ndown(0);\n").err().unwrap();
    assert_eq!(e.line, Some(4), "{e}");
    assert!(e.to_string().contains("too many nested function calls"), "{e}");
    // a callback stopped by the limit names itself
    let mut host =
        ScriptHost::load_source("cb.rhai", "fn after_step(sim) { loop { } }\n", dir.path(), &[], small).unwrap();
    let e = host.call("after_step").err().unwrap();
    assert!(e.to_string().contains("too many operations") && e.to_string().contains("after_step"), "{e}");
}

#[test]
fn script_paths_stay_in_the_output_directory_unless_absolute() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let load = |src: &str| ScriptHost::load_source("paths.rhai", src, &out, &[], Limits::default());
    load("write_to_file(\"inside.txt\", \"a\");").unwrap();
    assert!(out.join("inside.txt").exists());
    for bad in ["../outside.txt", "sub/../../outside.txt", "../../../../etc/dem-test"] {
        let e = load(&format!("write_to_file(\"{bad}\", \"a\");")).err().unwrap();
        assert!(e.to_string().contains("leaves the output directory"), "{e}");
        let e = load(&format!("sim.write_restart_file(\"{bad}\");")).err().unwrap();
        assert!(e.to_string().contains("leaves the output directory"), "{e}");
        let e = load(&format!("sim.read_data_file(\"{bad}\");")).err().unwrap();
        assert!(e.to_string().contains("leaves the output directory"), "{e}");
    }
    assert!(!dir.path().join("outside.txt").exists());
    // an absolute path is the user's explicit choice
    let explicit = dir.path().join("explicit.txt");
    load(&format!("write_to_file({:?}, \"b\");", explicit.display().to_string())).unwrap();
    assert_eq!(std::fs::read_to_string(&explicit).unwrap(), "b");
}

#[test]
fn import_finds_the_stdlib_and_files_below_the_script_only() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("lib")).unwrap();
    std::fs::write(dir.path().join("lib/helper.rhai"), "fn twice(x) { 2 * x }").unwrap();
    std::fs::write(dir.path().join("secret.rhai"), "fn leak() { 1 }").unwrap();
    let script = dir.path().join("lib/main.rhai");
    let load = |src: &str| {
        std::fs::write(&script, src).unwrap();
        ScriptHost::load_file(&script, dir.path(), &[], Limits::default())
    };
    load("import \"helper\" as h;\nimport \"shapes\" as shapes;\nif h::twice(2) != 4 { throw \"no\"; }").unwrap();
    for bad in ["../secret", "/etc/passwd", "sub/../../secret"] {
        let e = load(&format!("import \"{bad}\" as m;")).err().unwrap();
        assert_eq!(e.line, Some(1), "{e}");
        assert!(e.to_string().contains(&format!("cannot import '{bad}'")), "{e}");
    }
}

/// A callback sees the contacts of the step it follows, although the run loop does not record
/// them when nothing asks: a particle bouncing on a floor, where the wall's force, the number
/// of contacts and the elastic energy change every step of an impact, checked against the
/// particle's own force and position (always current) after every third step.
#[test]
fn callbacks_see_the_contacts_of_their_step() {
    let mut host = run(r#"
        let s = LinearViscoelasticSpecies();
        s.density = 2000.0;
        s.stiffness = 1000.0;
        s.dissipation = 0.002;
        sim.add_species(s);
        sim.gravity = vec3(0.0, 0.0, -9.81);
        let floor = InfiniteWall();
        floor.set(vec3(0.0, 0.0, -1.0), vec3(0.0, 0.0, 0.0));
        sim.add_wall(floor);
        let p = SphericalParticle();
        p.radius = 0.01;
        p.position = vec3(0.0, 0.0, 0.012);
        sim.add_particle(p);
        sim.time_step = 2e-5;
        sim.time_max = 0.5;
        fn after_step(sim) {
            if sim.steps % 3 != 0 { return; }
            let p = sim.particles[0];
            // the floor's force is the reaction to the contact force on the particle
            let contact = p.force - sim.gravity * p.mass;
            let wall = sim.walls[0].force;
            if (wall.z + contact.z).abs() > 1e-9 * (contact.z.abs() + 1e-6) {
                throw `step ${sim.steps}: wall force ${wall.z}, contact force ${contact.z}`;
            }
            let overlap = p.radius - p.position.z;
            let e = sim.energies();
            let touching = if overlap > 0.0 { 1 } else { 0 };
            if e.contacts != touching {
                throw `step ${sim.steps}: ${e.contacts} contacts at overlap ${overlap}`;
            }
            let elastic = if overlap > 0.0 { 500.0 * overlap * overlap } else { 0.0 };
            if (e.elastic - elastic).abs() > 1e-12 + 1e-9 * elastic {
                throw `step ${sim.steps}: elastic energy ${e.elastic}, expected ${elastic}`;
            }
        }
    "#)
    .unwrap();
    let sim = host.simulation().clone();
    let mut ctl = dem::run::RunControl { final_write: false, ..Default::default() };
    let summary = dem::run::run(&sim, &mut dem::io::OutputWriter::disabled(), &mut host.hooks(), &mut ctl).unwrap();
    assert!(summary.steps > 20000, "{} steps", summary.steps);
    let s = sim.borrow();
    assert!(s.contacts.neighbors.builds > 0);
}

/// `sim.particles[i]` and `for p in sim.particles` reach the same particles in the same order:
/// on 10⁵ particles, a loop by index and one by iteration that fix the particles of one species
/// and change their velocities leave the same state, bit for bit.
#[test]
fn loops_by_index_and_by_iteration_change_the_same_particles() {
    let scene = |change: &str| {
        let host = run(&format!(
            "{SETUP}
            import \"packing\" as packing;
            packing::cubic_lattice(sim, s0, 50, 50, 40, 0.03, vec3(0.015, 0.015, 0.015), 0.01, 0.1);
            for p in sim.particles {{ if p.id % 3 == 0 {{ p.species = s1; }} }}
            {change}"
        ))
        .unwrap();
        host.simulation().borrow().clone()
    };
    let by_index = scene(
        "for i in 0..sim.num_particles {
            if sim.particles[i].species == 1 {
                sim.particles[i].fixed = true;
                sim.particles[i].velocity = sim.particles[i].velocity * 0.5 + vec3(0, 0, i);
            }
        }",
    );
    let by_iteration = scene(
        "for p in sim.particles {
            if p.species == 1 {
                p.fixed = true;
                p.velocity = p.velocity * 0.5 + vec3(0, 0, p.id);
            }
        }",
    );
    let p = &by_index.particles;
    assert_eq!(p.len(), 100_000);
    assert_eq!((0..p.len()).filter(|&i| p.is_fixed(i)).count(), 33_334);
    assert!((0..p.len()).all(|i| p.is_fixed(i) == (p.species[i] == 1)));
    let bits = |s: &dem::prelude::Simulation| -> Vec<[u64; 4]> {
        let p = &s.particles;
        (0..p.len())
            .map(|i| [p.vel[i].x.to_bits(), p.vel[i].y.to_bits(), p.vel[i].z.to_bits(), p.inv_mass[i].to_bits()])
            .collect()
    };
    assert_eq!(bits(&by_index), bits(&by_iteration));
    assert_eq!(dem::io::restart::to_string(&by_index), dem::io::restart::to_string(&by_iteration));
}

/// The live collections: length, indexing from either end, errors that name the index and the
/// count, iteration in index order over what exists when the loop starts, conversion to an
/// array, printing; for particles, walls and species alike.
#[test]
fn live_collections_index_count_and_iterate() {
    let mut host = run(&format!(
        "{SETUP}
        let p = SphericalParticle();
        p.radius = 0.01;
        for k in 0..3 {{ p.position = vec3(0.1 * k, 0, 0); sim.add_particle(p); }}
        let w = InfiniteWall();
        w.set(vec3(0, 0, -1), vec3(0, 0, 0));
        sim.add_wall(w);
        w.set(vec3(0, 0, 1), vec3(0, 0, 1));
        sim.add_wall(w);
        fn check(what, got, want) {{ if got != want {{ throw `${{what}}: ${{got}}, not ${{want}}`; }} }}
        let ps = sim.particles;
        check(\"len\", [ps.len(), ps.len, sim.walls.len(), sim.species.len], [3, 3, 2, 2]);
        check(\"is_empty\", ps.is_empty(), false);
        check(\"last\", [ps[-1].id, sim.walls[-1].normal.z, sim.species[-2].index], [2, 1.0, 0]);
        check(\"same handle\", sim.particles()[1].position.x, sim.particle(1).position.x);
        let seen = [];
        for p in ps {{ seen.push(p.id); sim.add_particle(p); }}
        check(\"iteration order, the particles there at its start\", seen, [0, 1, 2]);
        check(\"live length\", ps.len(), 6);
        let seen = [];
        for (w, i) in sim.walls {{ seen.push([i, w.normal.z]); }}
        check(\"walls\", seen, [[0, -1.0], [1, 1.0]]);
        let seen = [];
        for s in sim.species {{ seen.push(s.stiffness); }}
        check(\"species\", seen, [100.0, 300.0]);
        check(\"to_array\", ps.to_array().filter(|p| p.position.x > 0.15).len(), 2);
        check(\"printed\", `${{sim.walls}}`, `${{sim.walls.to_array()}}`);
        sim.particles[5].velocity.x += 2;
        check(\"compound assignment\", sim.particles[5].velocity.x, 2.0);"
    ))
    .unwrap();
    assert_eq!(host.simulation().borrow().particles.vel[5].x, 2.0);
    for (src, msg) in [
        ("sim.particles[6]", "particle 6 does not exist (there are 6 particles)"),
        ("sim.particles[-7]", "particle -7 does not exist (there are 6 particles)"),
        ("sim.particle(-1)", "particle -1 does not exist (there are 6 particles)"),
        ("sim.walls[2].position", "wall 2 does not exist (there are 2 walls)"),
        ("sim.species[2].density = 1.0", "species 2 does not exist (there are 2 species)"),
        ("sim.particles[0] = SphericalParticle()", "sim.particles[0] cannot be replaced: change its properties"),
    ] {
        let e = host.eval_line("input", src).err().unwrap_or_else(|| panic!("no error for {src}"));
        assert!(e.to_string().contains(msg), "{src}: {e}");
    }
}

/// A density change updates the masses (once, however many changes come before): for the
/// script's next read of a particle, and for the Rust side when the script call ends.
#[test]
fn density_changes_reach_the_masses() {
    let mut host = run(&format!(
        "{SETUP}
        let p = SphericalParticle();
        p.radius = 0.01;
        sim.add_particle(p);
        p.species = s1;
        sim.add_particle(p);
        for s in sim.species {{ s.density = 1000.0; }}
        let m = sim.particles[1].mass;
        if m != s0.mass_from_radius(0.01) {{ throw `mass ${{m}}`; }}
        sim.species[0].density = 2000.0;"
    ))
    .unwrap();
    let mass = |rho: f64, dims: u8| dem::particles::mass_of(rho, 0.01, dims);
    assert_eq!(host.simulation().borrow().particles.mass, [mass(2000.0, 3), mass(1000.0, 3)]);
    host.eval_line("input", "sim.species(1).density = 500.0; sim.particle_dimensions = 2;").map(drop).unwrap();
    assert_eq!(host.simulation().borrow().particles.mass, [mass(2000.0, 2), mass(500.0, 2)]);
    assert!(!host.simulation().borrow().masses_stale());
}

/// `sim.verlet_skin` set by a script is the skin of the whole run; left alone, dem adapts its
/// own (settle-216: the lattice's lists last so long at first that the skin shrinks).
#[test]
fn a_verlet_skin_set_by_the_script_is_kept() {
    let settle = include_str!("../examples/settle.rhai").replace("const n = 10;", "const n = 6;");
    let end_skin = |extra: &str| {
        let host = run(&format!("{settle}\n{extra}")).unwrap();
        let mut s = host.simulation().borrow_mut();
        s.prepare().unwrap();
        for _ in 0..3000 {
            s.step();
        }
        assert!(s.contacts.neighbors.builds >= 5, "{} builds", s.contacts.neighbors.builds);
        (s.contacts.neighbors.skin, s.contacts.skin_auto)
    };
    let (adapted, auto) = end_skin("");
    assert!(auto && adapted != 2e-4, "dem's own skin 0.2 r_max adapts: {adapted}");
    assert_eq!(end_skin("sim.verlet_skin = 4e-4;"), (4e-4, false));
}
