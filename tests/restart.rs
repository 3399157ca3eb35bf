//! Restart fidelity: running N+M steps, or N steps, writing a restart file, loading it and running
//! M more, gives bit-identical states for every tutorial (callbacks included). `tests/crash.rs`
//! checks the same through the command line, with the files a run appends to.

mod common;
use common::*;
use dem::io::{OutputWriter, restart};
use dem::prelude::*;
use dem::run::{RunControl, run};

fn advance(host: &mut dem::script::ScriptHost, steps: u64) {
    let sim = host.simulation().clone();
    let mut ctl = RunControl { max_steps: Some(steps), final_write: false, ..Default::default() };
    run(&sim, &mut OutputWriter::disabled(), &mut host.hooks(), &mut ctl).unwrap();
}

fn state_bits(s: &Simulation) -> Vec<u64> {
    let p = &s.particles;
    let mut out = vec![s.time.to_bits(), s.steps];
    for i in p.in_id_order() {
        for v in [p.pos[i], p.vel[i], p.angular_velocity_of(i), p.force[i], p.torque_of(i)] {
            out.extend([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]);
        }
        let q = p.orientation_of(i);
        out.extend([q.q0.to_bits(), q.q1.to_bits(), q.q2.to_bits(), q.q3.to_bits()]);
    }
    for w in &s.walls {
        out.extend([w.position.x.to_bits(), w.position.y.to_bits(), w.position.z.to_bits()]);
        let q = w.orientation;
        out.extend([q.q0.to_bits(), q.q1.to_bits(), q.q2.to_bits(), q.q3.to_bits()]);
    }
    for r in s.contact_records() {
        for v in [r.history.sliding, r.history.rolling, r.history.torsion] {
            out.extend([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]);
        }
    }
    out.push(s.rng.clone().next_unit().to_bits());
    let o = &s.output;
    for f in [&o.data, &o.fstat, &o.ene, &o.restart] {
        out.extend([f.counter, f.last_saved_step.unwrap_or(u64::MAX)]);
    }
    out.extend([o.vtk_particle_counter, o.vtk_wall_counter]);
    out
}

fn check(script: &str, n: u64, m: u64) {
    let dir = tempfile::tempdir().unwrap();
    let mut straight = load(script, &[], dir.path());
    advance(&mut straight, n + m);

    let mut first = load(script, &[], dir.path());
    advance(&mut first, n);
    let text = restart::to_string(&first.simulation().borrow());
    let mut second = load(script, &[], dir.path());
    *second.simulation().borrow_mut() = restart::from_str(&text, "mid.restart").unwrap();
    advance(&mut second, m);

    let (a, b) = (straight.simulation().borrow(), second.simulation().borrow());
    assert_eq!(a.steps, n + m, "{script}");
    assert!(state_bits(&a) == state_bits(&b), "{script}: state after restart differs");
    // identical restart files, but for the adaptive Verlet skin (work, not state)
    let strip = |s: &Simulation| {
        restart::to_string(s)
            .lines()
            .map(|l| l.split(" verletSkin ").next().unwrap_or(l).to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&a), strip(&b), "{script}: restart files differ");
}

#[test]
fn tutorials_1_to_6_continue_bit_for_bit() {
    for n in 1..=6 {
        check(&format!("scripts/tutorial{n}.rhai"), 3000, 3000);
    }
}

#[test]
fn tutorials_7_to_10_and_12_continue_bit_for_bit() {
    for n in [7, 8, 10, 12] {
        check(&format!("scripts/tutorial{n}.rhai"), 2500, 2500);
    }
    // T9 lasts 4001 steps; its friction springs are active throughout
    check("scripts/tutorial9.rhai", 2000, 1500);
}

#[test]
fn tutorial_11_continues_through_the_wall_shift() {
    // dt = tc/10 ≈ 2.99e-5 s: the flat wall moves at t = 0.9 s, in the second part
    check("scripts/tutorial11.rhai", 29_000, 2_500);
}
