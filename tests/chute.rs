//! The benchmark scene chute-N (shared/bench/chute.md, `examples/chute.rhai`) at small N: a
//! dense frictional flow with rotation, periodic in x and y, over a base of fixed spheres. The
//! same bits at one and two threads, the scene-minimal model equal to the full one, and
//! `dem bench chute-N`'s cache of the developed flow.

mod common;

use assert_cmd::Command;
use dem::prelude::*;
use predicates::prelude::*;

/// chute-N's initial state (the lattice above the base) for `n` flowing particles.
fn chute(n: usize) -> Simulation {
    let dir = tempfile::tempdir().unwrap();
    let host = common::load("examples/chute.rhai", &[("n", &n.to_string())], dir.path());
    host.simulation().borrow().clone()
}

/// The open contacts' tangential springs, (ids, spring bits), the lower id first.
fn springs(s: &Simulation) -> Vec<(u32, u32, [u64; 3])> {
    let mut out: Vec<_> = s
        .contact_records()
        .iter()
        .filter_map(|r| match r.partner {
            dem::observables::Partner::Particle(q) => {
                let h = r.history.sliding;
                Some((r.p, q, [h.x.to_bits(), h.y.to_bits(), h.z.to_bits()]))
            }
            dem::observables::Partner::Wall(_) => None,
        })
        .collect();
    out.sort();
    out
}

/// Contacts per moving particle (a contact with the fixed base counts once).
fn contacts_per_particle(s: &Simulation) -> f64 {
    let p = &s.particles;
    let moving = |id: u32| !p.is_fixed(p.index_of[id as usize] as usize);
    let ends: usize = s
        .contact_records()
        .iter()
        .filter_map(|r| match r.partner {
            dem::observables::Partner::Particle(q) => Some(moving(r.p) as usize + moving(q) as usize),
            dem::observables::Partner::Wall(_) => None,
        })
        .sum();
    ends as f64 / (0..p.len()).filter(|&i| !p.is_fixed(i)).count() as f64
}

/// chute-N after `steps` steps from the lattice, on one thread: the lattice collapses onto the
/// base and flows (~16000 steps until most particles touch others).
fn developed(n: usize, steps: u64) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        let sim = std::cell::RefCell::new(chute(n));
        let mut ctl = dem::run::RunControl { max_steps: Some(steps), final_write: false, ..Default::default() };
        dem::run::run(&sim, &mut dem::io::OutputWriter::disabled(), &mut dem::run::NoHooks, &mut ctl).unwrap();
        let mut sim = sim.into_inner();
        sim.sync_velocities();
        sim
    })
}

#[test]
fn chute_is_bit_identical_at_one_and_two_threads() {
    // 2500 flowing particles: three force blocks, so pairs cross blocks; every pass parallel.
    // From a developed flow (springs loaded, particles spinning), 1500 steps on each count.
    let start = developed(2500, 16000);
    let run = |threads: usize| common::run_on_threads(start.clone(), threads, 1500);
    let (a, b) = (run(1), run(2));
    assert_eq!(a.contacts.model.to_string(), "friction+rotation+periodic");
    assert!(a.contacts.neighbors.block_start.len() > 2, "more than one force block");
    let fixed = (0..a.particles.len()).filter(|&i| a.particles.is_fixed(i)).count();
    assert!(fixed > 40, "the base: {fixed} fixed particles");
    // a dense frictional state: many contacts, springs loaded, particles spinning
    let c = contacts_per_particle(&a);
    let loaded = springs(&a).iter().filter(|s| s.2 != [0; 3]).count();
    assert!(c > 1.0 && loaded > 1000, "contacts per particle {c}, {loaded} loaded springs");
    assert!(a.energies().rotational > 0.0);
    assert!(common::state_by_id(&a) == common::state_by_id(&b), "positions, velocities or angular velocities differ");
    assert!(springs(&a) == springs(&b), "the tangential springs differ");
    assert_eq!(a.energies().kinetic.to_bits(), b.energies().kinetic.to_bits());
}

#[test]
fn chute_minimal_model_equals_the_full_model() {
    // from a developed flow with open, loaded contacts; the minimal model skips the rolling and
    // torsion springs (no rolling friction here) and the orientations (no output reads them)
    let sim = developed(500, 20000);
    let loaded = springs(&sim).iter().filter(|s| s.2 != [0; 3]).count();
    assert!(contacts_per_particle(&sim) > 1.0 && loaded > 200, "{loaded} loaded springs");
    let run = |full: bool| {
        let mut s = sim.clone();
        s.force_full_model = full;
        s.prepare().unwrap();
        for _ in 0..1000 {
            s.step();
        }
        s.sync_velocities();
        s
    };
    let (minimal, full) = (run(false), run(true));
    assert!(!minimal.contacts.model.rolling && !minimal.contacts.model.orientation, "{}", minimal.contacts.model);
    assert!(full.contacts.model.rolling && full.contacts.model.orientation, "{}", full.contacts.model);
    assert!(dem::study::model::same_state(&minimal, &full), "the two models end in different states");
    let bits = |s: &Simulation| {
        let p = &s.particles;
        p.in_id_order()
            .flat_map(|i| [p.pos[i], p.vel[i]])
            .map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
            .collect::<Vec<_>>()
    };
    assert!(bits(&minimal) == bits(&full), "positions or velocities differ in their bits");
    assert!(springs(&minimal) == springs(&full), "the tangential springs differ");
    // the comparison `dem bench` reports says so too
    let m = dem::study::model::compare(&sim, 100).unwrap();
    assert!(m.identical && m.max_position_difference == 0.0, "{m:?}");
}

#[test]
fn chute_lists_that_age_by_the_flow_beyond_its_common_drift_miss_no_contact() {
    // the flow carries its particles along together: the lists are checked against each
    // particle's displacement beyond the common drift, and last longer. Every number is that of
    // a skin ten times thinner, rebuilt far more often
    let start = developed(500, 16000);
    let run = |skin: f64| {
        let mut s = start.clone();
        s.contacts.neighbors.skin = skin;
        s.contacts.skin_auto = false;
        let builds = s.contacts.neighbors.builds;
        let s = common::run_on_threads(s, 1, 1500);
        let built = s.contacts.neighbors.builds - builds;
        (s, built)
    };
    let ((a, a_builds), (b, b_builds)) = (run(2e-4), run(2e-5));
    assert!(a_builds >= 5 && b_builds > 4 * a_builds, "{a_builds} and {b_builds} builds");
    assert!(common::state_by_id(&a) == common::state_by_id(&b), "positions, velocities or angular velocities differ");
    assert!(springs(&a) == springs(&b), "the tangential springs differ");
}

#[test]
fn chute_ends_in_the_bits_of_the_baseline_instructions() {
    // the pair and particle passes run in AVX-512 or AVX2 where the processor has them
    // (dem::math::wide); without FMA every path computes the same roundings
    let start = developed(500, 16000);
    let (wide, baseline) = common::wide_and_baseline(|| common::run_on_threads(start.clone(), 1, 1000));
    assert!(contacts_per_particle(&wide) > 1.0);
    assert!(
        common::state_by_id(&wide) == common::state_by_id(&baseline),
        "positions, velocities or angular velocities differ"
    );
    assert!(springs(&wide) == springs(&baseline), "the tangential springs differ");
}

/// The value after `key` in `text` (`final kinetic energy 1.2e-3 J`), parsed.
fn number_after(text: &str, key: &str) -> f64 {
    text.split(key)
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .unwrap_or_else(|| panic!("'{key}' in {text}"))
        .parse()
        .unwrap_or_else(|e| panic!("{key}: {e} in {text}"))
}

#[test]
fn bench_chute_develops_the_flow_once_and_reuses_it() {
    let cache = tempfile::tempdir().unwrap();
    let bench = || {
        let out = Command::cargo_bin("dem")
            .unwrap()
            .args(["bench", "chute-300", "--steps", "50", "--model-steps", "0", "--threads", "1", "--cache"])
            .arg(cache.path())
            .assert()
            .success()
            .get_output()
            .clone();
        (String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
    };
    let (table, log) = bench();
    assert!(log.contains("developing the flow") && !log.contains(" from "), "{log}");
    // the developed state is cached as a restart file and a .data file for the peers
    let names: Vec<String> = std::fs::read_dir(cache.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().any(|n| n.starts_with("chute-300-") && n.ends_with(".restart")), "{names:?}");
    assert!(names.iter().any(|n| n.starts_with("chute-300-") && n.ends_with(".data")), "{names:?}");
    // the row counts the 300 flowing particles, not the fixed base
    let row: Vec<&str> = table
        .lines()
        .find(|l| l.starts_with("chute-300"))
        .unwrap_or_else(|| panic!("{table}"))
        .split_whitespace()
        .collect();
    assert_eq!((row[1], row[3]), ("300", "50"), "{table}");
    let (table2, log2) = bench();
    assert!(log2.contains("the developed state of examples/chute.rhai from"), "{log2}");
    assert!(!log2.contains("developing the flow"), "{log2}");
    assert!(table2.contains("chute-300"), "{table2}");
    // the restart file is exact: the same timed run from it
    let (e1, e2) = (number_after(&log, "final kinetic energy"), number_after(&log2, "final kinetic energy"));
    assert!(e1 > 0.0 && e1 == e2, "{e1} vs {e2}");
    let (r1, r2) = (number_after(&log, "(rotational"), number_after(&log2, "(rotational"));
    assert!(r1 > 0.0 && r1 == r2, "{r1} vs {r2}");
}

#[test]
fn bench_rejects_a_chute_too_small() {
    Command::cargo_bin("dem")
        .unwrap()
        .args(["bench", "chute-10", "--steps", "10"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("chute-N needs a number of flowing particles"));
}
