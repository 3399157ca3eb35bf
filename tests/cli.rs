//! The command line end to end: every tutorial runs and writes files that parse; errors name
//! file, line and parameter and exit non-zero.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

fn dem() -> Command {
    Command::cargo_bin("dem").unwrap()
}

/// The standard output of `dem ARGS`, which must succeed.
fn stdout_of(args: &[&str]) -> String {
    String::from_utf8(dem().args(args).assert().success().get_output().stdout.clone()).unwrap()
}

/// Split a `.data` file into blocks, checking every header and line shape.
fn data_blocks(path: &Path, columns: usize) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut blocks = 0;
    while let Some(header) = lines.next() {
        let h: Vec<f64> = header.split_whitespace().map(|t| t.parse().unwrap()).collect();
        assert!(h.len() == 8 || h.len() == 6, "header {header}");
        for _ in 0..h[0] as usize {
            let l = lines.next().expect("particle line");
            let cols: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            assert_eq!(cols.len(), columns, "line {l}");
        }
        blocks += 1;
    }
    blocks
}

#[test]
fn every_tutorial_runs_and_its_files_parse() {
    for n in 1..=12 {
        let dir = tempfile::tempdir().unwrap();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scripts/tutorial{n}.rhai"));
        dem().args(["run", script.to_str().unwrap(), "--quiet", "--out"]).arg(dir.path()).assert().success();
        let name = format!("Tutorial{n}");
        let data = dir.path().join(format!("{name}.data"));
        let columns = if [7, 8, 12].contains(&n) { 8 } else { 14 };
        assert!(data_blocks(&data, columns) >= 2, "{name}.data");
        let restart = dir.path().join(format!("{name}.restart"));
        assert!(std::fs::metadata(&restart).is_ok(), "{name}.restart");
        let ene = dir.path().join(format!("{name}.ene"));
        if let Ok(text) = std::fs::read_to_string(&ene) {
            let mut lines = text.lines();
            assert!(lines.next().unwrap().contains("traKineticEnergy"));
            for l in lines {
                let cols: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
                assert_eq!(cols.len(), 8);
            }
        }
        // the restart file of every run loads again
        dem::io::restart::read_file(&restart).unwrap_or_else(|e| panic!("{e}"));
        if n != 10 {
            let pvd = dir.path().join(format!("{name}.pvd"));
            assert!(pvd.exists(), "{name}.pvd");
            assert!(dir.path().join(format!("{name}Particle_0.vtu")).exists());
        }
    }
}

#[test]
fn summary_reports_steps_and_speed() {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tutorial5.rhai");
    dem().args(["run", script.to_str().unwrap(), "--tmax", "0.1", "--out"]).arg(dir.path()).assert().success().stderr(
        predicate::str::contains("1000 steps")
            .and(predicate::str::contains("particle-steps/s"))
            .and(predicate::str::contains("Tutorial5.data")),
    );
}

#[test]
fn command_line_overrides_apply_after_the_script() {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tutorial2.rhai");
    dem()
        .args([
            "run",
            script.to_str().unwrap(),
            "--quiet",
            "--tmax",
            "0.01",
            "--dt",
            "0.001",
            "--save-count",
            "5",
            "--out",
        ])
        .arg(dir.path())
        .assert()
        .success();
    // saves at steps 0 and 5; after 10 steps t = 0.010000000000000002 ≥ tmax ends the loop and
    // the final write records step 10 (MercuryDPM's `while t < tmax`, `t += dt`)
    assert_eq!(data_blocks(&dir.path().join("Tutorial2.data"), 14), 3);
}

fn write_script(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("bad.rhai");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn script_errors_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_script(dir.path(), "let s = LinearViscoelasticSpecies();\nsim.add_species(s;\n");
    dem()
        .args(["run", p.to_str().unwrap(), "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("bad.rhai:2:").and(predicate::str::contains("sim.add_species(s;")));
    let p = write_script(dir.path(), "let p = SphericalParticle();\np.radius = -0.1;\n");
    dem().args(["run", p.to_str().unwrap(), "--out"]).arg(dir.path()).assert().code(2).stderr(
        predicate::str::contains("bad.rhai:2:")
            .and(predicate::str::contains("radius must be positive and finite, got -0.1")),
    );
    let p = write_script(dir.path(), "sim.explode(3);\n");
    dem()
        .args(["run", p.to_str().unwrap(), "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("bad.rhai:1:5").and(predicate::str::contains("Function not found")));
}

#[test]
fn invalid_values_are_rejected_with_their_name() {
    let dir = tempfile::tempdir().unwrap();
    let base = "let s = LinearViscoelasticSpecies();\ns.density = 2500.0;\ns.stiffness = 100.0;\nsim.add_species(s);\nlet p = SphericalParticle();\np.radius = 0.01;\n";
    let cases = [
        ("p.species = 3;\nsim.add_particle(p);\nsim.time_step = 1e-4;\n", "species index 3 does not exist"),
        ("sim.add_particle(p);\n", "invalid time_step: must be positive and finite, got 0"),
        (
            "sim.add_particle(p);\nsim.time_step = 1e-4;\nsim.time_max = -1.0;\n",
            "time_max must be non-negative and finite, got -1",
        ),
        ("sim.add_particle(p);\nsim.time_step = 0.0;\n", "time_step must be positive and finite, got 0"),
        ("s.density = -5.0;\n", "density must be positive and finite, got -5"),
    ];
    for (tail, msg) in cases {
        let p = write_script(dir.path(), &format!("{base}{tail}"));
        dem()
            .args(["run", p.to_str().unwrap(), "--quiet", "--out"])
            .arg(dir.path())
            .assert()
            .failure()
            .stderr(predicate::str::contains(msg));
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tutorial1.rhai");
    dem()
        .args(["run", script.to_str().unwrap(), "--dt", "nan", "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--dt must be a positive number, got NaN"));
    dem()
        .args(["run", script.to_str().unwrap(), "--tmax=-1", "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--tmax"));
}

#[test]
fn set_overrides_a_declared_constant_and_lists_the_names_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tutorial1.rhai");
    dem()
        .args([
            "run",
            script.to_str().unwrap(),
            "--quiet",
            "--tmax",
            "0.1",
            "--set",
            "vy=0.1",
            "--set",
            "vx=0",
            "--out",
        ])
        .arg(dir.path())
        .assert()
        .success();
    let text = std::fs::read_to_string(dir.path().join("Tutorial1.data")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let t: f64 = lines[lines.len() - 2].split_whitespace().nth(1).unwrap().parse().unwrap();
    let last = lines[lines.len() - 1];
    let cols: Vec<f64> = last.split_whitespace().map(|t| t.parse().unwrap()).collect();
    assert_eq!(cols[0], 0.1, "x must not move with vx = 0");
    assert!((cols[1] - (0.1 + 0.1 * t)).abs() < 1e-9, "{last} at t = {t}");
    dem()
        .args(["run", script.to_str().unwrap(), "--set", "speed=2", "--out"])
        .arg(dir.path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no top-level constant 'speed'").and(predicate::str::contains("vx, vy, vz")));
}

#[test]
fn bench_reports_speed_memory_and_the_minimal_model_gain() {
    let table = stdout_of(&["bench", "settle-1000", "t11", "--steps", "200", "--model-steps", "50", "--threads", "1"]);
    let row = |scene: &str| -> Vec<String> {
        let line = table.lines().find(|l| l.starts_with(scene)).unwrap_or_else(|| panic!("{scene} row in\n{table}"));
        line.split_whitespace().map(str::to_string).collect()
    };
    for (scene, particles) in [("settle-1000", "1000"), ("t11", "612")] {
        let cols = row(scene);
        assert_eq!(cols[1], particles, "{table}");
        assert_eq!(cols[2], "1", "threads: {table}");
        assert_eq!(cols[3], "200", "steps: {table}");
        let speed: f64 = cols[5].parse().unwrap();
        assert!(speed > 0.0 && speed.is_finite(), "{table}");
        // bytes per particle with and without the candidate pairs' memory
        let (with, pairs, without): (f64, f64, f64) =
            (cols[9].parse().unwrap(), cols[10].parse().unwrap(), cols[11].parse().unwrap());
        assert!(with > 0.0 && pairs >= 0.0 && without <= with, "{table}");
        let gain: f64 = cols[12].trim_end_matches('x').parse().unwrap();
        assert!(gain > 0.0, "{table}");
    }
    assert!(table.contains("settle-1000: frictionless+periodic"), "{table}");
    assert!(table.contains("t11: frictionless ("), "{table}");
}

#[test]
fn bench_runs_the_steps_asked_for_past_the_scenes_time_max() {
    // settle-N's time_max is its 10000 steps
    let table = stdout_of(&["bench", "settle-1000", "--steps", "10040", "--model-steps", "0", "--threads", "1"]);
    let row = table.lines().find(|l| l.starts_with("settle-1000")).unwrap_or_else(|| panic!("{table}"));
    assert_eq!(row.split_whitespace().nth(3), Some("10040"), "{table}");
}

#[test]
fn bench_runs_several_thread_counts_in_rounds_and_reports_the_speed_up() {
    let out = dem()
        .args(["bench", "settle-1000", "--steps", "100", "--model-steps", "0", "--threads", "1,2", "--repeat", "2"])
        .assert()
        .success()
        .get_output()
        .clone();
    let (table, log) = (String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap());
    let threads: Vec<&str> =
        table.lines().filter(|l| l.starts_with("settle-1000")).map(|l| l.split_whitespace().nth(2).unwrap()).collect();
    assert_eq!(threads, ["1", "2"], "one row per thread count: {table}");
    // the rounds alternate: 1, 2, 1, 2
    let order: Vec<&str> = log.lines().filter_map(|l| l.trim().split_once(" threads:").map(|(t, _)| t)).collect();
    assert_eq!(order, ["1", "2", "1", "2"], "{log}");
    let line = table.lines().find(|l| l.contains("settle-1000: 2 threads")).unwrap_or_else(|| panic!("{table}"));
    let ratio: f64 = line.split_whitespace().nth(3).unwrap().trim_end_matches('x').parse().unwrap();
    assert!(ratio > 0.0 && ratio.is_finite() && line.contains("over 2 rounds"), "{line}");
}

#[test]
fn bench_runs_the_scripts_callbacks_as_dem_run_does() {
    // one particle at rest without gravity until after_step switches gravity on: over 1000
    // steps of 1 ms it falls ½ g t² ≈ 4.9 m (a benchmark that skipped the callback, as T11's
    // once did, would time a scene that never moves: its hourglass never opened)
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fall.rhai");
    let text = "let s = LinearViscoelasticSpecies();\ns.density = 1000.0;\ns.stiffness = 1.0;\nsim.add_species(s);\n\
                let p = SphericalParticle();\np.radius = 0.01;\np.position = vec3(0.0, 0.0, 10.0);\nsim.add_particle(p);\n\
                sim.gravity = vec3(0.0, 0.0, 0.0);\nsim.time_step = 1e-3;\nsim.time_max = 1.0;\nsim.file_type = NO_FILE;\n\
                fn after_step(sim) { sim.gravity = vec3(0.0, 0.0, -9.81); }\n";
    std::fs::write(&p, text).unwrap();
    let out = dem()
        .args(["bench", p.to_str().unwrap(), "--model-steps", "0", "--threads", "1"])
        .current_dir(dir.path())
        .assert()
        .success()
        .get_output()
        .clone();
    let log = String::from_utf8(out.stderr).unwrap();
    let z: f64 = log
        .split("mean z ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .unwrap_or_else(|| panic!("mean z in {log}"))
        .parse()
        .unwrap();
    assert!((z - (10.0 - 0.5 * 9.81)).abs() < 0.05, "mean z {z}: {log}");
}

#[test]
fn bench_rejects_a_scene_it_does_not_know() {
    dem()
        .args(["bench", "settle-999", "--steps", "10"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("settle-N needs a cube N"));
    dem().args(["bench", "nowhere.rhai"]).assert().failure().stderr(predicate::str::contains("nowhere.rhai"));
}
