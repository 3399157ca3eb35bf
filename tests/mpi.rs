//! `mpirun -np K dem run`: the files of a decomposed run are the serial run's, byte for byte
//! (tutorials, a frictional periodic scene with fixed particles whose particles cross every
//! brick face and periodic boundary), a restart written on 3 ranks continues on 2 and on 1 as
//! the uninterrupted run, and a killed rank ends the run. Needs `--features mpi` and Open MPI's
//! `mpirun` (`.ci/run` installs it).
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One MPI test at a time: each starts several ranks on a machine of few cores.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn dem() -> &'static str {
    env!("CARGO_BIN_EXE_dem")
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// `mpirun -np k dem ARGS` (more ranks than cores allowed; as root if the tests run as root).
fn mpirun(k: usize, args: &[&str]) -> Command {
    mpirun_with(k, args, &[])
}

/// [`mpirun`] with the environment variables `env` set on every rank.
fn mpirun_with(k: usize, args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--oversubscribe", "-np", &k.to_string()]);
    for (name, value) in env {
        c.args(["-x", name]).env(name, value);
    }
    // one thread a rank, and ranks that wait give their core away (more ranks than cores)
    c.arg(dem()).args(args).args(["--threads", "1"]);
    c.env("OMPI_ALLOW_RUN_AS_ROOT", "1").env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    c.env("OMPI_MCA_mpi_yield_when_idle", "1");
    c
}

fn serial(args: &[&str]) -> Command {
    let mut c = Command::new(dem());
    c.args(args);
    c
}

fn ok(mut c: Command) -> String {
    let out = c.output().expect("the command starts");
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{c:?} failed:\n{text}");
    text
}

/// Every file of `a` and `b` (the same names, the same bytes); returns how many.
fn same_files(a: &Path, b: &Path) -> usize {
    let names = |d: &Path| {
        let mut v: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
        v.sort();
        v
    };
    let (na, nb) = (names(a), names(b));
    assert_eq!(na, nb, "the same files in {} and {}", a.display(), b.display());
    for n in &na {
        let (x, y) = (std::fs::read(a.join(n)).unwrap(), std::fs::read(b.join(n)).unwrap());
        assert!(x == y, "{} differs between {} and {}", n.to_string_lossy(), a.display(), b.display());
    }
    na.len()
}

/// The script run serially and on each of `ranks`: the same files.
fn decomposed_equals_serial(script: &str, ranks: &[usize], extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let script = repo(script);
    let script = script.to_str().unwrap();
    let out = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let s = out("serial");
    ok(serial(&[&["run", script, "-q", "--out", &s], extra].concat()));
    for &k in ranks {
        let m = out(&format!("np{k}"));
        let log = ok(mpirun(k, &[&["run", script, "-q", "--out", &m], extra].concat()));
        assert!(!log.contains("rank"), "no rank reports anything: {log}");
        assert!(same_files(Path::new(&s), Path::new(&m)) > 3, "{script} on {k} ranks wrote files");
    }
}

#[test]
fn tutorials_on_two_and_three_ranks_write_the_serial_files() {
    let _one = one_at_a_time();
    for t in [5, 6, 9, 11, 12] {
        decomposed_equals_serial(&format!("scripts/tutorial{t}.rhai"), &[2, 3], &[]);
    }
}

#[test]
fn a_frictional_periodic_scene_whose_particles_cross_every_brick_face_writes_the_serial_files() {
    let _one = one_at_a_time();
    decomposed_equals_serial("tests/scenes/mpi_crossing.rhai", &[2, 3, 4], &[]);
    // and its particles did change ranks, across the bricks' inner faces and the periodic one
    let dir = tempfile::tempdir().unwrap();
    let script = repo("tests/scenes/mpi_crossing.rhai");
    let args = ["run", script.to_str().unwrap(), "-q", "--out", dir.path().to_str().unwrap()];
    let log = ok(mpirun_with(3, &args, &[("DEM_MPI_TRACE", "1")]));
    let arrived: usize =
        log.lines().filter_map(|l| l.split("arrived ").nth(1)?.split(' ').next()?.parse::<usize>().ok()).sum();
    let count = |what: &str| log.lines().filter(|l| l.contains(what)).count();
    let redistributions = count(": redistributed in");
    assert!(redistributions > 30, "the ranks redistributed {redistributions} times:\n{log}");
    assert!(arrived > 1000, "particles arrived from other ranks {arrived} times");
    // and between redistributions the ghosts (chosen with slack) still held every particle in
    // reach: the lists were rebuilt from what each rank had, most times (particles deep inside
    // a brick or moving along a cut do not call for a redistribution)
    let rebuilds = count(": rebuilt the lists in");
    assert!(rebuilds > 30, "the ranks rebuilt their lists alone {rebuilds} times");
    assert!(rebuilds > 2 * redistributions, "{rebuilds} rebuilds alone, {redistributions} redistributions");
}

/// A chute with no wall: the ranks' lists age by the flow beyond the drift they agree on at
/// each build (the midrange of their particles' velocities, ~0.55 m/s over a fixed base and a
/// flow at 1.1), while the flow crosses every brick face; the files are the serial run's.
#[test]
fn a_chute_whose_lists_age_beyond_the_ranks_common_drift_writes_the_serial_files() {
    let _one = one_at_a_time();
    decomposed_equals_serial("tests/scenes/mpi_chute.rhai", &[2, 3], &[]);
    let dir = tempfile::tempdir().unwrap();
    let script = repo("tests/scenes/mpi_chute.rhai");
    let args = ["run", script.to_str().unwrap(), "-q", "--out", dir.path().to_str().unwrap()];
    let log = ok(mpirun_with(3, &args, &[("DEM_MPI_TRACE", "1")]));
    let builds: Vec<&str> = log.lines().filter(|l| l.contains(": rebuilt the lists in")).collect();
    assert!(builds.len() > 30, "{log}");
    for l in &builds {
        let drift = l.split("beyond a drift of (").nth(1).and_then(|d| d.split(',').next()?.parse::<f64>().ok());
        assert!(drift.is_some_and(|vx| (0.3..0.8).contains(&vx)), "the drift down the chute: {l}");
    }
    // one drift for all ranks at each build
    let at = |step: &str| -> Vec<&str> {
        builds
            .iter()
            .filter(|l| l.contains(&format!("step {step} rank")))
            .map(|l| l.split(" m/s").next().unwrap().rsplit('(').next().unwrap())
            .collect()
    };
    let first = builds[0].split(" rank").next().unwrap().trim_start_matches("dem mpi: step ");
    let drifts = at(first);
    assert_eq!(drifts.len(), 3, "{log}");
    assert!(drifts.iter().all(|d| d == &drifts[0]), "{drifts:?}");
    let redistributions = log.lines().filter(|l| l.contains(": redistributed in")).count();
    assert!(redistributions > 30, "the flow crossed the faces: {redistributions} redistributions");
}

/// The crossing scene with 9000 moving particles: memory reorders (every 1000 steps from 8192
/// particles on) give every particle a new place in the order while the bricks are cut across a
/// periodic axis; the files are still the serial run's, also where the bricks are cut again in
/// the reorders' steps (`DEM_MPI_RECUT`).
#[test]
fn memory_reorders_of_a_decomposed_scene_keep_the_serial_files() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(repo("tests/scenes/mpi_crossing.rhai")).unwrap();
    let big = base
        .replace("while placed < 1200", "while placed < 9000")
        .replace("sim.z_max = 40.0 * r;", "sim.z_max = 100.0 * r;");
    assert_ne!(big, base, "the scene grew");
    let script = dir.path().join("crossing9000.rhai");
    std::fs::write(&script, big).unwrap();
    let script = script.to_str().unwrap();
    let (s, m) = (dir.path().join("serial"), dir.path().join("np2"));
    let args = |out: &Path| {
        ["run", script, "-q", "--set", "steps=2500", "--out", out.to_str().unwrap()].map(str::to_string).to_vec()
    };
    ok(serial(&args(&s).iter().map(String::as_str).collect::<Vec<_>>()));
    let log = ok(mpirun_with(2, &args(&m).iter().map(String::as_str).collect::<Vec<_>>(), &[("DEM_MPI_TRACE", "1")]));
    same_files(&s, &m);
    // both ranks know they share one machine (and its caches: the pair kernel's fetch
    // thresholds count both ranks' particles)
    for rank in 0..2 {
        assert!(log.contains(&format!("dem mpi: rank {rank} of 2, 2 on this machine")), "{log}");
    }
    // at steps 1000 and 2000, each rank sorted what it held where it was: nothing moved
    // between the ranks for it
    let in_place = log.lines().filter(|l| l.contains(": reordered in place")).count();
    assert_eq!(in_place, 4, "{log}");
    // the bricks cut again in the step of each reorder (the rebuild it asks for comes 1000
    // steps after the last cut): the redistribution then carries the springs the reorder keeps
    // by ids (a re-cut by measured time at step 1000 once lost them)
    let r = dir.path().join("recut");
    let env = [("DEM_MPI_TRACE", "1"), ("DEM_MPI_RECUT", "1")];
    let log = ok(mpirun_with(2, &args(&r).iter().map(String::as_str).collect::<Vec<_>>(), &env));
    same_files(&s, &r);
    // and only there: the cut by the measured times at step 1000, where the reorder had let the
    // pairs go, is not undone by the work estimate before step 2000
    let cuts: Vec<&str> = log.lines().filter(|l| l.contains(": bricks cut ")).collect();
    let timed = |step| format!("dem mpi: step {step}: bricks cut by the ranks' measured time");
    assert_eq!(cuts.len(), 3, "{log}");
    assert!(cuts[0].starts_with("dem mpi: step 0: bricks cut by the work estimate"), "{log}");
    assert!(cuts[1].starts_with(&timed(1000)) && cuts[2].starts_with(&timed(2000)), "{log}");
}

/// Callbacks that read every particle and change some: the whole scene is gathered for them,
/// and the files are the serial run's; a script's `log` prints once.
#[test]
fn callbacks_that_read_and_change_particles_see_the_whole_scene() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(repo("tests/scenes/mpi_crossing.rhai")).unwrap();
    let script = dir.path().join("callbacks.rhai");
    let callbacks = r#"
fn before_step(sim) {
    if sim.steps % 500 == 250 {
        let z = 0.0;
        for p in sim.particles { z += p.position.z; }
        log(`mean height ${z / sim.num_particles}`);
        sim.particles[20].velocity = vec3(0.5, 0.0, 0.0);
    }
}
fn after_step(sim) {
    if sim.steps % 1000 == 0 {
        sim.particles[30].position = sim.particles[30].position + vec3(0.0, 0.0, 1e-4);
    }
}
"#;
    std::fs::write(&script, format!("{base}\n{callbacks}")).unwrap();
    let script = script.to_str().unwrap();
    let (s, m) = (dir.path().join("serial"), dir.path().join("np3"));
    let (s_out, m_out) = (s.to_str().unwrap(), m.to_str().unwrap());
    let args = |out| vec!["run", script, "-q", "--set", "steps=4000", "--out", out];
    let serial_out = serial(&args(s_out)).output().unwrap();
    assert!(serial_out.status.success());
    let out = mpirun(3, &args(m_out)).output().unwrap();
    assert!(out.status.success());
    same_files(&s, &m);
    let lines = |t: &[u8]| String::from_utf8_lossy(t).lines().filter(|l| l.starts_with("mean height")).count();
    assert_eq!(lines(&serial_out.stdout), 8);
    assert_eq!(lines(&out.stdout), 8, "rank 0 alone prints");
}

/// Run `script` on 3 ranks, stop it with SIGTERM once its restart file exists, and continue the
/// restart file's state on `k` ranks: the files of the uninterrupted serial run.
#[test]
fn a_restart_written_on_three_ranks_continues_on_two_and_on_one_as_the_uninterrupted_run() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let script = repo("tests/scenes/mpi_crossing.rhai");
    let script = script.to_str().unwrap();
    let long = ["--set", "steps=60000"];
    let s = dir.path().join("serial");
    ok(serial(&[&["run", script, "-q", "--out", s.to_str().unwrap()], &long[..]].concat()));
    let m = dir.path().join("np3");
    let mut run = mpirun(3, &[&["run", script, "-q", "--out", m.to_str().unwrap()], &long[..]].concat());
    let child = run.stderr(Stdio::piped()).spawn().unwrap();
    // stop it once it is under way (its first save of the restart file is on disk)
    let t0 = Instant::now();
    while !m.join("crossing.restart").exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no restart file after a minute");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(log.contains("interrupted at t ="), "the run was stopped by the signal:\n{log}");
    assert_eq!(log.matches("interrupted at").count(), 1, "rank 0 alone reports it:\n{log}");
    for k in [2, 1] {
        let d = dir.path().join(format!("continued{k}"));
        std::fs::create_dir_all(&d).unwrap();
        for e in std::fs::read_dir(&m).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), d.join(e.file_name())).unwrap();
        }
        let r = d.join("crossing.restart");
        // the restart file names its script: none given
        let args = ["run", "--restart", r.to_str().unwrap(), "-q", "--out", d.to_str().unwrap()];
        ok(if k == 1 { serial(&args) } else { mpirun(k, &args) });
        same_files(&s, &d);
    }
}

#[test]
fn a_killed_rank_ends_the_run_within_seconds() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let script = repo("tests/scenes/mpi_crossing.rhai");
    let out = dir.path().join("killed");
    let args = ["run", script.to_str().unwrap(), "-q", "--out", out.to_str().unwrap(), "--set", "steps=2000000"];
    let mut child = mpirun(3, &args).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    // the ranks: dem processes writing into this run's directory
    let rank = loop {
        let ps = Command::new("pgrep").args(["-f", out.to_str().unwrap()]).output().unwrap();
        let pids: Vec<u32> = String::from_utf8_lossy(&ps.stdout)
            .lines()
            .filter_map(|l| l.trim().parse().ok())
            .filter(|&p| p != child.id())
            .collect();
        if pids.len() >= 3 && out.join("crossing.restart").exists() {
            break *pids.last().unwrap();
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "the ranks did not start");
        std::thread::sleep(Duration::from_millis(50));
    };
    let _ = Command::new("kill").args(["-KILL", &rank.to_string()]).status();
    let killed = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(!status.success(), "a run with a killed rank fails");
            break;
        }
        assert!(killed.elapsed() < Duration::from_secs(20), "mpirun still runs 20 s after a rank was killed");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(killed.elapsed() < Duration::from_secs(10), "ended {:?} after the kill", killed.elapsed());
}

#[test]
fn dem_bench_under_mpirun_measures_on_mpiruns_ranks_and_rank_0_reports() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().to_str().unwrap();
    let args = ["bench", "settle-1000", "--steps", "300", "--model-steps", "0", "--cache", cache];
    let out = mpirun(2, &[&args[..], &["--repeat", "2"]].concat()).output().unwrap();
    let (table, log) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{log}");
    // one table, from rank 0: the median of the two runs, on 2 ranks
    let rows: Vec<Vec<&str>> =
        table.lines().filter(|l| l.starts_with("settle-1000")).map(|l| l.split_whitespace().collect()).collect();
    assert_eq!(rows.len(), 1, "{table}");
    assert_eq!((rows[0][3], rows[0].last().copied()), ("300", Some("2")), "steps and ranks: {table}");
    assert_eq!(log.matches("running settle-1000").count(), 1, "{log}");
    // both runs end where the serial run does, to the bit
    let energy = |text: &str| -> Vec<String> {
        text.lines()
            .filter_map(|l| Some(l.split_once("final kinetic energy ")?.1.split(' ').next()?.to_string()))
            .collect()
    };
    let serial_log = ok(serial(&[&args[..], &["--threads", "1"]].concat()));
    let e = energy(&serial_log);
    assert_eq!(e.len(), 1, "{serial_log}");
    assert_eq!(energy(&log), [e[0].clone(), e[0].clone()], "{log}");
    // the ranks are mpirun's: --ranks is refused, once, with what to do instead
    let out = mpirun(2, &[&args[..], &["--ranks", "2"]].concat()).output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(log.matches("leave out --ranks").count(), 1, "{log}");
}
