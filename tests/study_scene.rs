//! `dem study --scene` on scenes with closed forms, and the time step chosen by accuracy
//! (`sim.accuracy`, ACCURACY.md).

mod common;
use assert_cmd::Command;
use common::root;
use dem::cli::study::ScriptScene;
use dem::integrator::Integrator;
use dem::study::scene::{self, Observable, SceneSweep};
use dem::study::{TC, accuracy, free_fall, normal_wall, oblique, pair, scene_chart};
use predicates::prelude::*;

fn script(name: &str) -> String {
    root().join("tests/scripts").join(name).display().to_string()
}

/// The sweep of `file` at the final state (no window, one member) for `observables`.
fn final_state_sweep(
    file: &str,
    n: &[f64],
    observables: Vec<Observable>,
) -> (ScriptScene, SceneSweep, scene::SceneReport) {
    let mut sc = ScriptScene::load(&script(file), &[], None).unwrap();
    let remaining = {
        let s = sc.host.simulation().borrow();
        s.time_max - s.time
    };
    let mut sw = SceneSweep::new(remaining);
    sw.steps_per_tc = n.to_vec();
    sw.window = 0.0;
    sw.ensemble = 1;
    sw.observables = observables;
    let report = scene::sweep(&mut sc, &sw, |_| {}).unwrap();
    (sc, sw, report)
}

#[test]
fn the_scene_sweep_of_a_free_fall_reproduces_the_study() {
    let n = [5.0, 10.0, 50.0, 500.0];
    let (_, sw, report) = final_state_sweep("free_fall.rhai", &n, vec![Observable::CenterOfMass]);
    // the script's t_c is the study's (5 ms) to rounding, so dt and the step counts are the same
    assert!((report.tc_min / TC - 1.0).abs() < 1e-12, "t_c,min = {}", report.tc_min);
    let exact = |it| free_fall::run(it, 500.0).measurements[0].exact;
    for it in Integrator::ALL {
        for &k in &n {
            let run = report.runs.iter().find(|r| r.integrator == it && r.steps_per_tc == k).unwrap();
            let study = free_fall::run(it, k).measurements[0];
            assert_eq!(run.steps, (free_fall::DURATION * k).round() as u64);
            // the fall distance: −z of the centre of mass (z₀ = 0)
            let fall = -run.values[0][2];
            assert!(
                (fall / study.value - 1.0).abs() < 1e-12,
                "{it} t_c/dt = {k}: {fall} vs the study's {}",
                study.value
            );
            // the error against velocity Verlet at t_c/dt = 500 (exact for a constant force, to
            // the rounding of 20000 steps) is the study's error against the closed form: 1/N for
            // both Euler schemes, rounding for velocity Verlet and Gear
            let s = report.summary.iter().find(|s| s.integrator == it && s.steps_per_tc == k).unwrap();
            let relative = s.error * 2.0 * free_fall_radius() / exact(it);
            let tolerance = 1e-11 + 1e-9 * study.error;
            assert!(
                (relative - study.error).abs() < tolerance,
                "{it} t_c/dt = {k}: error {relative:e} vs the study's {:e}",
                study.error
            );
        }
    }
    assert_eq!(sw.finest(), 500.0);
}

fn free_fall_radius() -> f64 {
    dem::study::RADIUS
}

#[test]
fn the_scene_sweep_of_a_single_bounce_reproduces_the_study() {
    let n = [5.0, 10.0, 20.0, 50.0, 100.0, 200.0];
    let observables = vec![Observable::Function("restitution".into()), Observable::MeanVelocity];
    let (sc, _, report) = final_state_sweep("bounce.rhai", &n, observables);
    let gap = sc.host.simulation().borrow().particles.pos[0].z - dem::study::RADIUS;
    let mut compared = 0;
    for it in Integrator::ALL {
        for &k in &n {
            let run = report.runs.iter().find(|r| r.integrator == it && r.steps_per_tc == k).unwrap();
            if run.blew_up.is_some() {
                continue;
            }
            // the study's case at the same dt (its t_c is the wall contact's, the scene's t_c,min
            // the pair's) and the same onset: gap = (2 + φ) v dt
            let dt = report.tc_min / k;
            let phase = gap / (normal_wall::SPEED * dt) - 2.0;
            let study = normal_wall::run(it, TC / dt, phase).measurements[0];
            let e = run.values[0][0];
            assert!((e - study.value).abs() < 1e-9, "{it} t_c,min/dt = {k}: e = {e} vs the study's {}", study.value);
            let v = run.values[1][2];
            assert!((v / normal_wall::SPEED - e).abs() < 1e-12, "the mean velocity is the rebound velocity");
            compared += 1;
        }
    }
    assert!(compared >= 20, "only {compared} runs compared");
}

#[test]
fn the_scene_csv_has_the_columns_the_chart_draws() {
    let dir = tempfile::tempdir().unwrap();
    Command::cargo_bin("dem")
        .unwrap()
        .args(["study", "--scene", &script("bounce.rhai"), "--reduced", "--ensemble", "2"])
        .args(["--observable", "restitution", "--observable", "traKineticEnergy", "--observable", "positions"])
        .arg("--out")
        .arg(dir.path())
        .assert()
        .success()
        .stderr(predicate::str::contains("scene.png").and(predicate::str::contains("chaos floor")));
    let summary = dir.path().join("scene_summary.csv");
    let header = std::fs::read_to_string(&summary).unwrap().lines().next().unwrap().to_string();
    let columns: Vec<&str> = header.split(',').collect();
    for c in scene_chart::COLUMNS {
        assert!(columns.contains(&c), "scene_summary.csv lacks '{c}': {header}");
    }
    assert!(columns.contains(&"dt_s"));
    let points = scene_chart::read(&summary).unwrap();
    assert_eq!(points.len(), 3 * 4 * 6, "3 observables x 4 integrators x 6 time steps");
    assert!(points.iter().all(|p| p.floor.is_finite()), "two members give a chaos floor");
    assert!(points.iter().all(|p| p.predicted > 0.0), "every point has the single-contact prediction");
    for f in ["scene.png", "scene.svg", "scene.csv"] {
        assert!(dir.path().join(f).metadata().unwrap().len() > 1000, "{f}");
    }
    assert!(std::fs::read(dir.path().join("scene.png")).unwrap().starts_with(b"\x89PNG"));
    // the chart is drawn from the CSV alone: --redraw draws it again
    std::fs::remove_file(dir.path().join("scene.png")).unwrap();
    Command::cargo_bin("dem").unwrap().args(["study", "--redraw", "--out"]).arg(dir.path()).assert().success();
    assert!(std::fs::read(dir.path().join("scene.png")).unwrap().starts_with(b"\x89PNG"));
    // a summary without a column the chart needs is a clear error
    let broken = dir.path().join("broken.csv");
    std::fs::write(&broken, header.replace("chaos_floor", "floor") + "\n").unwrap();
    let e = scene_chart::read(&broken).unwrap_err();
    assert!(e.contains("broken.csv") && e.contains("'chaos_floor'"), "{e}");
}

#[test]
fn scene_study_input_errors_are_named() {
    let dir = tempfile::tempdir().unwrap();
    Command::cargo_bin("dem")
        .unwrap()
        .args(["study", "--scene", &script("bounce.rhai"), "--observable", "no_such_thing", "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("--observable no_such_thing").and(predicate::str::contains("traKineticEnergy")),
        );
    Command::cargo_bin("dem")
        .unwrap()
        .args(["study", "--scene", &script("bounce.rhai"), "--window", "2", "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("window"));
    Command::cargo_bin("dem")
        .unwrap()
        .args(["study", "--scene", "no/such/scene.rhai"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no/such/scene.rhai"));
}

/// Onset phases the model does not use: k/64 (the model's are (k + ½)/8).
fn phases() -> impl Iterator<Item = f64> {
    (0..64).map(|k| k as f64 / 64.0)
}

#[test]
fn the_accuracy_chosen_dt_meets_its_target_on_the_study_cases_at_every_onset_phase() {
    for it in Integrator::ALL {
        for (e, target) in [(0.88f64, 1e-2), (0.88, 1e-3), (0.5, 1e-3)] {
            if it == Integrator::ExplicitEuler && e == 0.5 {
                continue; // the cost of t_c/dt ~ 10^4 belongs in the docs
            }
            let zeta = {
                let l = e.ln();
                -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
            };
            let p = accuracy::steps_per_tc(it, zeta, false, target).unwrap();
            let n = p.steps_per_tc;
            assert!(p.worst() <= target, "{it}: the prediction {p:?} misses its own target");
            for phase in phases() {
                let out = normal_wall::run_with(it, n, phase, e);
                for m in &out.measurements {
                    assert!(
                        m.error <= target,
                        "{it} e = {e}, t_c/dt = {n:.1}, φ = {phase}: {} error {:e} > {target:e}",
                        m.quantity,
                        m.error
                    );
                }
                if e == pair::E {
                    for m in pair::run(it, n, phase).measurements {
                        assert!(
                            m.error <= target,
                            "{it} pair, t_c/dt = {n:.1}, φ = {phase}: {} error {:e}",
                            m.quantity,
                            m.error
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn the_accuracy_chosen_dt_meets_its_target_on_the_sticking_oblique_impact() {
    for it in [Integrator::VelocityVerlet, Integrator::Gear5] {
        let target = 1e-2;
        let p = accuracy::steps_per_tc(it, 0.0, true, target).unwrap();
        assert!(p.tangential.is_some());
        for phase in phases() {
            let b = oblique::stick_error(it, p.steps_per_tc, phase);
            assert!(b <= target, "{it} t_c/dt = {:.1}, φ = {phase}: |β − 1| = {b:e}", p.steps_per_tc);
        }
    }
    // Gear's sliding spring is first order: friction needs many more steps per contact
    let frictionless = accuracy::steps_per_tc(Integrator::Gear5, 0.0, false, 1e-2).unwrap();
    let frictional = accuracy::steps_per_tc(Integrator::Gear5, 0.0, true, 1e-2).unwrap();
    assert!(frictional.steps_per_tc > 3.0 * frictionless.steps_per_tc, "{frictional:?} vs {frictionless:?}");
}

#[test]
fn sim_accuracy_chooses_dt_and_the_advisor_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bounce_accuracy.rhai");
    let text = std::fs::read_to_string(script("bounce.rhai")).unwrap();
    std::fs::write(&file, text.replace("sim.time_step = 1e-4;", "sim.accuracy = 1e-3;")).unwrap();
    let out = Command::cargo_bin("dem").unwrap().arg("run").arg(&file).arg("-o").arg(dir.path()).assert().success();
    let err = String::from_utf8(out.get_output().stderr.clone()).unwrap();
    let line = err.lines().find(|l| l.starts_with("accuracy 1e-3: dt = ")).unwrap_or_else(|| panic!("{err}"));
    assert!(line.contains("predicted worst errors") && line.contains("basis: velocity_verlet"), "{line}");
    // the dt the advisor prints is the one that ran, and it is what the model chose
    let sim = common::sim_of(file.to_str().unwrap(), &[]);
    let choice = accuracy::choose(&sim, 1e-3).unwrap();
    assert!(err.contains(&format!("dt = {:e} s", choice.dt)), "{err}");
    assert!(choice.prediction.worst() <= 1e-3);
    // --accuracy on the command line, and bad targets
    let t = script("bounce.rhai");
    Command::cargo_bin("dem")
        .unwrap()
        .args(["run", &t, "--accuracy", "1e-2", "-o"])
        .arg(dir.path())
        .assert()
        .success()
        .stderr(predicate::str::contains("accuracy 1e-2: dt = "));
    Command::cargo_bin("dem")
        .unwrap()
        .args(["run", &t, "--accuracy", "2", "-o"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--accuracy must be a relative error in (0, 1), got 2"));
    std::fs::write(&file, text.replace("sim.time_step = 1e-4;", "sim.accuracy = -1;")).unwrap();
    Command::cargo_bin("dem")
        .unwrap()
        .arg("run")
        .arg(&file)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("accuracy must be a relative error in (0, 1), got -1"));
    // a target the model cannot reach within t_c/dt = 20000 is refused with the reason
    let e = accuracy::steps_per_tc(Integrator::ExplicitEuler, 0.0407, false, 1e-7).unwrap_err().to_string();
    assert!(e.contains("accuracy") && e.contains("explicit_euler") && e.contains("20000"), "{e}");
}
