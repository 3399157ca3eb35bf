//! Restarts and crashes through the command line:
//! * every tutorial run to a step N, then continued with `dem run --restart` to the end, leaves
//!   the same files, byte for byte, as a straight run (appended `.data`/`.ene`/`.fstat`/`.pvd`,
//!   every `.vtu`, the final restart file but for the adaptive Verlet skin);
//! * Ctrl-C (SIGINT) and SIGTERM finish the step, write a restart file and exit 130 with a message;
//!   the run continued from it is the straight run;
//! * a run killed with SIGKILL leaves complete records and a restart file that loads; continued
//!   from it, the files are those of the straight run (what was written after the restart file
//!   is cut, not duplicated);
//! * a full disk or an output path that is a file gives an error naming the file, no panic, and
//!   the last good restart file stays as it was.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

/// Run `dem` to completion; (exit code, stderr).
fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = dem().args(args).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file of a directory and its bytes.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
        })
        .collect()
}

/// A restart file's text without the value of `verletSkin` (work, not state: its schedule
/// restarts with the loaded neighbour list).
fn without_skin(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes)
        .lines()
        .map(|l| match l.split_once(" verletSkin ") {
            Some((a, b)) => format!("{a} verletSkin _ {}", b.split_once(' ').map_or("", |x| x.1)),
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Assert that two output directories hold the same files with the same bytes (restart files
/// compared without the skin).
fn assert_same_outputs(expected: &Path, got: &Path, what: &str) {
    let (a, b) = (contents(expected), contents(got));
    let names = |m: &BTreeMap<String, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "{what}: different files");
    for (name, bytes) in &a {
        let other = &b[name];
        if name.ends_with(".restart") {
            assert!(without_skin(bytes) == without_skin(other), "{what}: {name} differs");
        } else {
            assert!(bytes == other, "{what}: {name} differs ({} vs {} bytes)", bytes.len(), other.len());
        }
    }
}

/// Number of complete blocks of a `.data` file; panics on a partial or malformed record.
fn data_blocks(path: &Path) -> usize {
    blocks_of(&std::fs::read_to_string(path).unwrap(), path)
}

/// [`data_blocks`] of the text of `path`.
fn blocks_of(text: &str, path: &Path) -> usize {
    let mut lines = text.lines();
    let mut blocks = 0;
    while let Some(header) = lines.next() {
        let h: Vec<f64> = header.split_whitespace().map(|t| t.parse().unwrap()).collect();
        assert!(h.len() == 8 || h.len() == 6, "{}: header '{header}'", path.display());
        let mut columns = None;
        for _ in 0..h[0] as usize {
            let l = lines.next().unwrap_or_else(|| panic!("{}: block {blocks} is cut", path.display()));
            let cols: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            let n = cols.len();
            assert_eq!(*columns.get_or_insert(n), n, "{}: line '{l}'", path.display());
        }
        blocks += 1;
    }
    assert!(text.is_empty() || text.ends_with('\n'), "{}: the last record is cut", path.display());
    blocks
}

/// (time step, save count of the data file) of a script, from the restart file of a run of 0 steps.
fn schedule(script: &Path, name: &str) -> (f64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = run(&["run", s(script), "--quiet", "--tmax", "0", "--out", s(dir.path())]);
    assert_eq!(code, Some(0), "{err}");
    let sim = dem::io::restart::read_file(&dir.path().join(format!("{name}.restart"))).unwrap();
    (sim.time_step, sim.output.data.save_count)
}

#[test]
fn every_tutorial_continued_from_its_restart_file_writes_the_straight_runs_files() {
    for n in 1..=12 {
        let script = root().join(format!("scripts/tutorial{n}.rhai"));
        let name = format!("Tutorial{n}");
        let (dt, sc) = schedule(&script, &name);
        // stop on a save (the end of the first part writes every file), end between saves
        let k = 300u64.div_ceil(sc).max(1);
        let (n1, n_end) = (k * sc, 2 * k * sc + 7);
        let t = |steps: u64| format!("{}", (steps as f64 - 0.5) * dt);
        let straight = tempfile::tempdir().unwrap();
        let split = tempfile::tempdir().unwrap();
        let (code, err) = run(&["run", s(&script), "--quiet", "--tmax", &t(n_end), "--out", s(straight.path())]);
        assert_eq!(code, Some(0), "{name}: {err}");
        let (code, err) = run(&["run", s(&script), "--quiet", "--tmax", &t(n1), "--out", s(split.path())]);
        assert_eq!(code, Some(0), "{name}: {err}");
        let restart = split.path().join(format!("{name}.restart"));
        assert_eq!(dem::io::restart::read_file(&restart).unwrap().steps, n1, "{name}");
        let (code, err) = run(&[
            "run",
            s(&script),
            "--quiet",
            "--restart",
            s(&restart),
            "--tmax",
            &t(n_end),
            "--out",
            s(split.path()),
        ]);
        assert_eq!(code, Some(0), "{name}: {err}");
        assert!(!err.contains("note:"), "{name}: nothing to cut, got {err}");
        assert_same_outputs(straight.path(), split.path(), &name);
        let ene = split.path().join(format!("{name}.ene"));
        if let Ok(text) = std::fs::read_to_string(&ene) {
            assert_eq!(text.matches("traKineticEnergy").count(), 1, "{name}.ene: one header");
        }
        assert!(data_blocks(&split.path().join(format!("{name}.data"))) >= 3, "{name}.data");
    }
}

#[test]
fn a_run_continued_into_a_new_directory_starts_its_files_with_headers() {
    let script = root().join("scripts/tutorial5.rhai");
    let (first, second) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (code, err) = run(&["run", s(&script), "--quiet", "--tmax", "0.05", "--out", s(first.path())]);
    assert_eq!(code, Some(0), "{err}");
    let restart = first.path().join("Tutorial5.restart");
    let (code, err) =
        run(&["run", s(&script), "--quiet", "--restart", s(&restart), "--tmax", "0.1", "--out", s(second.path())]);
    assert_eq!(code, Some(0), "{err}");
    let ene = std::fs::read_to_string(second.path().join("Tutorial5.ene")).unwrap();
    assert!(ene.starts_with(&dem::io::ene::header()), "{ene}");
    let pvd = std::fs::read_to_string(second.path().join("Tutorial5.pvd")).unwrap();
    assert!(pvd.starts_with("<?xml") && pvd.ends_with(dem::io::vtk::PVD_TAIL), "{pvd}");
    assert!(data_blocks(&second.path().join("Tutorial5.data")) > 40);
}

// ---------------------------------------------------------------------------------------------
// Signals and kills, on tests/scripts/settling.rhai (343 particles, about 15 000 steps; restart
// files every 2000 steps, everything else every 200)
// ---------------------------------------------------------------------------------------------

fn settling() -> PathBuf {
    root().join("tests/scripts/settling.rhai")
}

/// The output of an uninterrupted run of the settling scene (made once per test binary).
fn straight_settling() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("crash-straight");
        let _ = std::fs::remove_dir_all(&dir);
        let (code, err) = run(&["run", s(&settling()), "--quiet", "--out", s(&dir)]);
        assert_eq!(code, Some(0), "{err}");
        dir
    })
}

/// Start the settling run in `dir` and wait until its `.data` file has `fraction` of the
/// straight run's length (the run is that far) and `ready(dir)`; the child is still running then.
fn start_settling(dir: &Path, fraction: f64, ready: impl Fn(&Path) -> bool) -> Child {
    let full = std::fs::metadata(straight_settling().join("Settling.data")).unwrap().len();
    let mut child = dem()
        .args(["run", s(&settling()), "--quiet", "--out", s(dir)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let data = dir.join("Settling.data");
    let start = Instant::now();
    loop {
        if std::fs::metadata(&data).is_ok_and(|m| m.len() as f64 >= fraction * full as f64) && ready(dir) {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be stopped");
        assert!(start.elapsed() < Duration::from_secs(120), "the run does not progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be stopped");
    child
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill").arg(format!("-{sig}")).arg(child.id().to_string()).status().unwrap();
    assert!(ok.success(), "kill -{sig} failed");
}

/// Wait for the child; (exit code, stderr).
fn finish(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Continue the settling run in `dir` from its restart file to the end; stderr.
fn resume_settling(dir: &Path) -> String {
    let restart = dir.join("Settling.restart");
    let (code, err) = run(&["run", s(&settling()), "--quiet", "--restart", s(&restart), "--out", s(dir)]);
    assert_eq!(code, Some(0), "{err}");
    err
}

#[test]
fn ctrl_c_writes_a_restart_file_and_the_continued_run_is_the_straight_run() {
    let dir = tempfile::tempdir().unwrap();
    let child = start_settling(dir.path(), 0.4, |_| true);
    signal(&child, "INT");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("interrupted at t = ") && err.contains("Settling.restart") && err.contains("--restart"),
        "{err}"
    );
    // a state between the scheduled restart files, which it leaves alone
    let sim = dem::io::restart::read_file(&dir.path().join("Settling.restart")).unwrap();
    assert!(sim.steps > 0 && sim.steps < 14_000, "stopped at step {}", sim.steps);
    assert!(!dir.path().join("Settling.restart.tmp").exists());
    let err = resume_settling(dir.path());
    assert!(!err.contains("note:"), "nothing to cut after an interrupt: {err}");
    assert_same_outputs(straight_settling(), dir.path(), "Ctrl-C, then --restart");
}

#[test]
fn sigterm_writes_a_restart_file_that_continues() {
    let dir = tempfile::tempdir().unwrap();
    let child = start_settling(dir.path(), 0.2, |_| true);
    signal(&child, "TERM");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted at t = "), "{err}");
    let restart = dir.path().join("Settling.restart");
    let sim = dem::io::restart::read_file(&restart).unwrap();
    let blocks = data_blocks(&dir.path().join("Settling.data"));
    let tmax = format!("{}", sim.time + 400.0 * sim.time_step);
    let (code, err) =
        run(&["run", s(&settling()), "--quiet", "--restart", s(&restart), "--tmax", &tmax, "--out", s(dir.path())]);
    assert_eq!(code, Some(0), "{err}");
    assert!(data_blocks(&dir.path().join("Settling.data")) >= blocks + 2);
}

#[test]
fn a_killed_run_leaves_complete_records_and_continues_from_its_last_restart_file() {
    let dir = tempfile::tempdir().unwrap();
    // killed when records were written after the last restart file
    let after_restart = |dir: &Path| {
        let recorded =
            dem::io::restart::read_file(&dir.join("Settling.restart")).ok().and_then(|s| s.output.lengths.data);
        let len = std::fs::metadata(dir.join("Settling.data")).map_or(0, |m| m.len());
        recorded.is_some_and(|n| n > 0 && len > n)
    };
    let mut child = start_settling(dir.path(), 0.55, after_restart);
    child.kill().unwrap(); // SIGKILL
    let (code, _) = finish(child);
    assert_eq!(code, None, "killed by a signal");
    // a restart file that loads, and complete records up to the lengths it records (a record
    // written when the kill came may be cut: the kernel can stop a write between memory pages,
    // and a record of the .fstat file spans ~20 of them)
    let sim = dem::io::restart::read_file(&dir.path().join("Settling.restart")).unwrap();
    let lengths = sim.output.lengths;
    for (ext, recorded) in [("data", lengths.data), ("ene", lengths.ene), ("fstat", lengths.fstat)] {
        let bytes = std::fs::read(dir.path().join(format!("Settling.{ext}"))).unwrap();
        let n = recorded.expect("the restart file records the length") as usize;
        assert!(n > 0 && bytes.len() >= n, "Settling.{ext}: {} bytes, {n} recorded", bytes.len());
        assert!(bytes[..n].ends_with(b"\n"), "Settling.{ext}: a record cut before the recorded length");
    }
    // the collection's entries up to its recorded length (whose closing tags later entries
    // overwrote)
    let pvd = std::fs::read(dir.path().join("Settling.pvd")).unwrap();
    let n = lengths.particles_pvd.expect("the restart file records the collection's length") as usize;
    let entries = n - dem::io::vtk::PVD_TAIL.len();
    assert!(pvd.len() >= n && pvd[..entries].ends_with(b"\n"), "Settling.pvd: {n} bytes recorded");
    assert!(sim.steps >= 2000 && sim.steps.is_multiple_of(2000), "last restart file at step {}", sim.steps);
    // the recorded length holds the saves up to the restart file's (every 200 steps), and
    // records follow it
    let data_path = dir.path().join("Settling.data");
    let data = std::fs::read_to_string(&data_path).unwrap_or_default();
    let n = lengths.data.unwrap() as usize;
    assert_eq!(blocks_of(&data[..n], &data_path) as u64, sim.steps / 200 + 1, "saves up to the restart file");
    assert!(data.len() > n, "records after the restart file");
    // continued: what was written after the restart file is cut first, then written again
    let err = resume_settling(dir.path());
    assert!(err.contains("note:") && err.contains("Settling.data: cut from"), "{err}");
    assert_same_outputs(straight_settling(), dir.path(), "SIGKILL, then --restart");
}

// ---------------------------------------------------------------------------------------------
// Full disks and unwritable places
// ---------------------------------------------------------------------------------------------

#[cfg(unix)]
fn full_disk(path: &Path) {
    let _ = std::fs::remove_file(path);
    std::os::unix::fs::symlink("/dev/full", path).unwrap();
}

#[cfg(unix)]
#[test]
fn a_full_disk_is_an_error_naming_the_file_and_the_last_restart_file_stays() {
    let script = root().join("scripts/tutorial5.rhai");
    let dir = tempfile::tempdir().unwrap();
    let out = s(dir.path());

    // a data file on a full disk, from the start
    full_disk(&dir.path().join("Tutorial5.data"));
    let (code, err) = run(&["run", s(&script), "--quiet", "--tmax", "0.01", "--out", out]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("Tutorial5.data") && err.contains("No space left on device"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_file(dir.path().join("Tutorial5.data")).unwrap();

    // a good run, then its continuation cannot write its restart file: the old one stays
    let (code, err) = run(&["run", s(&script), "--quiet", "--tmax", "0.05", "--out", out]);
    assert_eq!(code, Some(0), "{err}");
    let restart = dir.path().join("Tutorial5.restart");
    let good = std::fs::read(&restart).unwrap();
    full_disk(&dir.path().join("Tutorial5.restart.tmp"));
    let (code, err) = run(&["run", s(&script), "--quiet", "--restart", s(&restart), "--tmax", "0.1", "--out", out]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("Tutorial5.restart: No space left on device"), "{err}");
    assert!(err.contains("the last good restart file is") && err.contains("Tutorial5.restart (dem run"), "{err}");
    assert_eq!(std::fs::read(&restart).unwrap(), good, "the last good restart file changed");
    assert!(!dir.path().join("Tutorial5.restart.tmp").exists(), "the temporary file is removed");
    dem::io::restart::read_file(&restart).unwrap();

    // and its continuation cannot append to the data file: the restart file stays too
    full_disk(&dir.path().join("Tutorial5.data"));
    let (code, err) = run(&["run", s(&script), "--quiet", "--restart", s(&restart), "--tmax", "0.1", "--out", out]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("Tutorial5.data") && err.contains("No space left on device"), "{err}");
    assert_eq!(std::fs::read(&restart).unwrap(), good);
}

#[test]
fn an_output_directory_that_is_a_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not_a_directory");
    std::fs::write(&file, "x").unwrap();
    let script = root().join("scripts/tutorial1.rhai");
    for out in [file.clone(), file.join("sub")] {
        let (code, err) = run(&["run", s(&script), "--quiet", "--out", s(&out)]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("cannot create the output directory") && err.contains("not_a_directory"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}

#[test]
fn a_closed_stdout_does_not_stop_the_run() {
    // `dem run ... | head`: the script's prints are dropped, the run goes on
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("prints.rhai");
    std::fs::write(
        &script,
        "for i in 0..20000 { print(`line ${i}`); log(i); }\nlet s = LinearViscoelasticSpecies();\ns.density = 2500.0;\ns.stiffness = 100.0;\nsim.add_species(s);\nsim.time_step = 1e-4;\nsim.time_max = 1e-3;\n",
    )
    .unwrap();
    let mut child = dem()
        .args(["run", s(&script), "--quiet", "--out", s(dir.path())])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let (code, err) = finish(child);
    assert_eq!(code, Some(0), "{err}");
    assert!(dir.path().join("prints.restart").exists());
}
