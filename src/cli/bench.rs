//! `dem bench [SCENE…] [--threads N[,N…]]`: the benchmark scenes, each in its own process so its peak
//! memory is its own. Scenes: `settle-N` (shared/bench/settle.md, dilute and frictionless, N a cube
//! such as 1000, 8000, 64000; `examples/settle.rhai`), `chute-N` (shared/bench/chute.md, dense,
//! frictional and rotating, N = 8000 or 64000 or any other; `examples/chute.rhai`), `t11`
//! (tutorial 11 with its own output files), or a script path.
//! A scene whose script defines `develop` (chute-N) is first stepped that many steps untimed, and
//! the developed state is cached as a restart file (and a `.data` file for the peer codes) in
//! `--cache DIR`; later runs start from it. A script's `steps` sets the timed steps.
//! Prints particle-steps per second, ns per particle-step, contacts per particle, peak memory and
//! bytes per particle (`B/particle`: the peak above the process's start; `w/o pairs`: less the
//! memory held for the `pairs/p` candidate pairs of the neighbour list at the end, which grows
//! with the contacts), the neighbour list's builds in the timed steps (rank 0's under MPI),
//! threads, and what the scene-minimal model saves: the settled state stepped
//! on with the model the scene needs and with the full one (`full/min`, [`study::model::compare`]).
//! `--ranks 1,2` runs each scene under `mpirun` as well; `mpirun -np K dem bench …` itself
//! measures on those K ranks, in their processes (rank 0 prints; the peak memory is rank 0's,
//! from the start of each run).

use super::run::reports;
use crate::io::OutputWriter;
use crate::run::{RunControl, run};
use crate::script::{Limits, ScriptHost};
use crate::study;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The settle-N scene, built into the binary.
pub const SETTLE: &str = include_str!("../../examples/settle.rhai");
/// The chute-N scene, built into the binary.
pub const CHUTE: &str = include_str!("../../examples/chute.rhai");
/// Tutorial 11, built into the binary.
pub const TUTORIAL11: &str = include_str!("../../scripts/tutorial11.rhai");

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scenes: settle-1000, settle-8000, settle-64000 (any cube), chute-8000, chute-64000 (any N),
    /// t11, or a script path [default: settle-1000 settle-8000 settle-64000 chute-8000 t11]
    pub scenes: Vec<String>,
    /// Threads for the force loop (default: all cores). Several (`1,2`) run one after the other
    /// in each round, and each one's speed-up over the first is the median of the rounds' ratios
    #[arg(long, value_name = "N[,N...]", value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Steps per scene, past its time_max if need be (default: the scene's own, 10000 for settle-N; t11 runs to its tmax)
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,
    /// Steps of the minimal-vs-full model comparison after each scene (0: skip)
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub model_steps: u64,
    /// Runs of each scene: the table shows the median run (by speed) and the spread below it (on a
    /// shared machine one run can be far off)
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub repeat: usize,
    /// Where developed states are cached (`NAME-HASH.restart` and `.data`, keyed by the script and
    /// its settings) [default: dem-bench-cache in the temporary directory]
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// MPI ranks (`mpirun -np N` of a build with the `mpi` feature; default 1: no mpirun).
    /// Several (`1,2`) run like several thread counts; each rank runs `--threads` threads.
    /// Under `mpirun -np N dem bench`, leave it out: the scenes run on mpirun's N ranks
    #[arg(long, value_name = "N[,N...]", value_delimiter = ',')]
    pub ranks: Vec<usize>,
    /// Run one scene in this process and print its result line (used by the parent)
    #[arg(long, hide = true)]
    pub child: bool,
}

/// What one scene measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BenchResult {
    pub scene: String,
    /// Particles that move (fixed ones are not counted).
    pub particles: usize,
    /// Threads per rank.
    pub threads: usize,
    /// MPI ranks (1 without MPI).
    pub ranks: usize,
    pub steps: u64,
    pub seconds: f64,
    /// Contacts per moving particle at the end (coordination): a pair of moving particles counts
    /// for both, a pair with a fixed one (chute-N's base) for the moving one; walls do not count.
    pub contacts_per_particle: f64,
    pub peak_bytes: u64,
    pub baseline_bytes: u64,
    /// Candidate pairs of the neighbour list at the end, and the bytes held for them.
    pub pairs: usize,
    pub pair_bytes: u64,
    /// Builds of the neighbour list during the timed steps (rank 0's, under MPI).
    pub builds: u64,
    /// Translational kinetic energy Σ ½ m v² of the moving particles (J).
    pub kinetic_energy: f64,
    /// Rotational kinetic energy Σ ½ I ω² (J; 0 where nothing rotates).
    pub rotational_energy: f64,
    /// Mean height of the moving particles (m).
    pub mean_z: f64,
    /// The model the scene needs ([`crate::simulation::Model`] as `friction+rotation`).
    pub model: String,
    /// Time of the full model / time of the minimal one on the final state (0: not measured).
    pub full_over_minimal: f64,
    /// Whether the two models ended in the same state, bit for bit.
    pub model_identical: bool,
    /// max |x_minimal − x_full| after the comparison (m).
    pub model_difference: f64,
}

impl BenchResult {
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.seconds
    }

    /// `2 threads`, or `2 ranks x 1 threads` under MPI.
    fn layout(&self) -> String {
        let threads = format!("{} threads", self.threads);
        if self.ranks > 1 { format!("{} ranks x {threads}", self.ranks) } else { threads }
    }

    fn line(&self) -> String {
        format!(
            "RESULT scene={} particles={} threads={} ranks={} steps={} seconds={} contacts={} peak={} baseline={} pairs={} pair_bytes={} builds={} ke={} erot={} zmean={} \
             model={} full_over_minimal={} identical={} difference={}",
            self.scene,
            self.particles,
            self.threads,
            self.ranks,
            self.steps,
            self.seconds,
            self.contacts_per_particle,
            self.peak_bytes,
            self.baseline_bytes,
            self.pairs,
            self.pair_bytes,
            self.builds,
            self.kinetic_energy,
            self.rotational_energy,
            self.mean_z,
            self.model,
            self.full_over_minimal,
            self.model_identical,
            self.model_difference
        )
    }

    fn parse(line: &str) -> Option<BenchResult> {
        let rest = line.strip_prefix("RESULT ")?;
        let mut r = BenchResult::default();
        for kv in rest.split(' ') {
            let (k, v) = kv.split_once('=')?;
            match k {
                "scene" => r.scene = v.to_string(),
                "particles" => r.particles = v.parse().ok()?,
                "threads" => r.threads = v.parse().ok()?,
                "ranks" => r.ranks = v.parse().ok()?,
                "steps" => r.steps = v.parse().ok()?,
                "seconds" => r.seconds = v.parse().ok()?,
                "contacts" => r.contacts_per_particle = v.parse().ok()?,
                "peak" => r.peak_bytes = v.parse().ok()?,
                "baseline" => r.baseline_bytes = v.parse().ok()?,
                "pairs" => r.pairs = v.parse().ok()?,
                "pair_bytes" => r.pair_bytes = v.parse().ok()?,
                "builds" => r.builds = v.parse().ok()?,
                "ke" => r.kinetic_energy = v.parse().ok()?,
                "erot" => r.rotational_energy = v.parse().ok()?,
                "zmean" => r.mean_z = v.parse().ok()?,
                "model" => r.model = v.to_string(),
                "full_over_minimal" => r.full_over_minimal = v.parse().ok()?,
                "identical" => r.model_identical = v.parse().ok()?,
                "difference" => r.model_difference = v.parse().ok()?,
                _ => {}
            }
        }
        Some(r)
    }
}

/// Resident memory in bytes from /proc/self/status (`VmHWM` = peak, `VmRSS` = now); 0 elsewhere.
fn memory(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Run one scene here and measure it; then, unless `model_steps` is 0, time that many steps of
/// the final state with the minimal and with the full model.
/// Under `mpirun` (the `mpi` feature) the scene is decomposed over the ranks and rank 0 measures
/// the gathered result (its peak memory is its own); the other ranks return `None`.
pub fn run_scene(
    scene: &str,
    steps: Option<u64>,
    model_steps: u64,
    cache: &Path,
) -> Result<Option<BenchResult>, String> {
    // the peak from here on (a process under mpirun measures its runs one after another)
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let baseline = memory("VmRSS:");
    let out = std::env::temp_dir().join(format!("dem-bench-{}-{scene}", std::process::id()));
    let script = scene_script(scene)?;
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let with_output = script.with_output;
    let result = (|| {
        let (mut host, steps_of_scene) = script.load(&out, cache)?;
        let sim = host.simulation().clone();
        #[cfg(feature = "mpi")]
        if crate::mpi::Decomposition::launched() {
            crate::mpi::Decomposition::attach(&mut sim.borrow_mut()).map_err(|e| e.to_string())?;
        }
        let mut writer = if with_output { OutputWriter::new(&out) } else { OutputWriter::disabled() };
        sim.borrow_mut().prepare().map_err(|e| e.to_string())?;
        // steps asked for on the command line are run even past the scene's time_max (after
        // `prepare`, which resolves an automatic time step)
        if let Some(n) = steps {
            let mut s = sim.borrow_mut();
            s.time_max = s.time_max.max(s.time + (n as f64 + 1.0) * s.time_step);
        }
        let steps = steps.or(steps_of_scene);
        let mut ctl = RunControl { max_steps: steps, ..Default::default() };
        let built = sim.borrow().contacts.neighbors.builds;
        // the script's callbacks run as in `dem run` (T11's after_step opens the hourglass)
        let summary = run(&sim, &mut writer, &mut host.hooks(), &mut ctl).map_err(|e| e.to_string())?;
        let mut local = sim.borrow_mut();
        let ranks = local.domain.0.as_ref().map_or(1, |d| d.size());
        let builds = local.contacts.neighbors.builds - built;
        // a decomposed scene is measured whole, on rank 0
        let mut gathered = None;
        if local.is_decomposed() {
            local.with_domain(|d, s| gathered = d.gather(s));
            if gathered.is_none() {
                return Ok(None);
            }
        }
        let s: &crate::simulation::Simulation = gathered.as_ref().unwrap_or(&local);
        // before the comparison, which holds two more copies of the scene
        let peak = memory("VmHWM:");
        let model = if model_steps > 0 {
            Some(study::model::compare(s, model_steps).map_err(|e| e.to_string())?)
        } else {
            None
        };
        let e = s.energies();
        // particle-steps and contacts count the particles that move: fixed ones cost little
        // (chute-N's base)
        let p = &s.particles;
        let movers = (0..p.len()).filter(|&i| !p.is_fixed(i)).count();
        let zmean = (0..p.len()).filter(|&i| !p.is_fixed(i)).map(|i| p.pos[i].z).sum::<f64>() / movers.max(1) as f64;
        Ok(Some(BenchResult {
            scene: scene.to_string(),
            particles: movers,
            threads: rayon::current_num_threads(),
            ranks,
            steps: summary.steps,
            seconds: summary.wall_seconds,
            contacts_per_particle: study::scene::contacts_per_particle(s),
            peak_bytes: peak,
            baseline_bytes: baseline,
            pairs: s.contacts.neighbors.pairs.len(),
            pair_bytes: s.contacts.pair_bytes() as u64,
            builds,
            kinetic_energy: e.kinetic,
            rotational_energy: e.rotational,
            mean_z: zmean,
            model: s.contacts.model.to_string(),
            full_over_minimal: model.as_ref().map_or(0.0, |m| m.speedup()),
            model_identical: model.as_ref().is_some_and(|m| m.identical),
            model_difference: model.as_ref().map_or(0.0, |m| m.max_position_difference),
        }))
    })();
    let _ = std::fs::remove_dir_all(&out);
    result
}

/// A benchmark scene's script: its file name (for messages), text and `--set` overrides, and
/// whether it writes its own output files.
pub(crate) struct SceneScript {
    pub file: String,
    pub source: String,
    pub overrides: Vec<(String, String)>,
    pub with_output: bool,
}

/// The script of `scene`: settle-N, chute-N, t11 (built into the binary) or a script path.
pub(crate) fn scene_script(scene: &str) -> Result<SceneScript, String> {
    let (file, source, overrides, with_output) = if let Some(n) = scene.strip_prefix("settle-") {
        let n: u64 = n.parse().map_err(|_| format!("settle-N needs a number of particles, got '{scene}'"))?;
        let side = (n as f64).cbrt().round() as u64;
        if side.pow(3) != n || side == 0 {
            return Err(format!("settle-N needs a cube N (1000, 8000, 64000, ...), got {n}"));
        }
        ("examples/settle.rhai".to_string(), SETTLE.to_string(), vec![("n".to_string(), side.to_string())], false)
    } else if let Some(n) = scene.strip_prefix("chute-") {
        match n.parse::<u64>() {
            Ok(n) if n >= 100 => {}
            _ => return Err(format!("chute-N needs a number of flowing particles of at least 100, got '{scene}'")),
        }
        ("examples/chute.rhai".to_string(), CHUTE.to_string(), vec![("n".to_string(), n.to_string())], false)
    } else if scene == "t11" {
        ("scripts/tutorial11.rhai".to_string(), TUTORIAL11.to_string(), vec![], true)
    } else {
        let text = std::fs::read_to_string(scene).map_err(|e| format!("{scene}: {e}"))?;
        (scene.to_string(), text, vec![], true)
    };
    Ok(SceneScript { file, source, overrides, with_output })
}

impl SceneScript {
    /// Add `--set` overrides after the scene's own (a later one wins).
    pub fn with_overrides(mut self, more: &[(String, String)]) -> Self {
        self.overrides.extend_from_slice(more);
        self
    }

    /// Load the script with its output in `out`, set up its initial conditions and, if it
    /// defines `develop`, put the developed state in place (from `cache` or by stepping);
    /// returns the host and the script's `steps`, if it defines them.
    pub fn load(&self, out: &Path, cache: &Path) -> Result<(ScriptHost, Option<u64>), String> {
        let mut host = ScriptHost::load_source(&self.file, &self.source, out, &self.overrides, Limits::default())
            .map_err(|e| e.to_string())?;
        host.call("setup_initial_conditions").map_err(|e| e.to_string())?;
        // the script's own step counts: `develop` untimed steps first, then `steps` timed ones
        let mut constant = |name: &str| host.eval_line("bench", name).ok().and_then(|v| v.as_int().ok());
        let develop = constant("develop").unwrap_or(0).max(0) as u64;
        let steps = constant("steps").map(|s| s.max(0) as u64);
        if develop > 0 {
            developed(&mut host, &self.file, &self.source, &self.overrides, develop, cache)?;
        }
        Ok((host, steps))
    }
}

/// Put the state after `develop` steps of the script's initial state into the host's
/// simulation: from `cache` if an earlier run left it there (keyed by the script's text and its
/// settings), else by stepping (untimed, no output) and caching the result as a restart file
/// (exact: the timed run is the same as one that went on) and a `.data` file (for the peers).
fn developed(
    host: &mut ScriptHost,
    file: &str,
    source: &str,
    overrides: &[(String, String)],
    develop: u64,
    cache: &Path,
) -> Result<(), String> {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (source, overrides, develop).hash(&mut h);
    let sim = host.simulation().clone();
    let name = sim.borrow().name.clone();
    let path = cache.join(format!("{name}-{:016x}.restart", h.finish()));
    if path.exists() {
        let loaded = crate::io::restart::read_file(&path).map_err(|e| e.to_string())?;
        let mut s = sim.borrow_mut();
        let t_max = s.time_max;
        *s = loaded;
        s.time_max = t_max;
        eprintln!("  {name}: the developed state of {file} from {}", path.display());
        return Ok(());
    }
    eprintln!("  {name}: developing the flow of {file} over {develop} steps (cached in {}) ...", cache.display());
    sim.borrow_mut().prepare().map_err(|e| e.to_string())?;
    let mut ctl = RunControl { max_steps: Some(develop), ..Default::default() };
    run(&sim, &mut OutputWriter::disabled(), &mut host.hooks(), &mut ctl).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(cache).map_err(|e| format!("{}: {e}", cache.display()))?;
    let mut s = sim.borrow_mut();
    s.sync_velocities();
    crate::io::writer::write_atomic(&path, &crate::io::restart::to_string(&s)).map_err(|e| e.to_string())?;
    let data = path.with_extension("data");
    crate::io::writer::write_atomic(&data, &crate::io::data::block(&s)).map_err(|e| e.to_string())?;
    Ok(())
}

/// The cache of developed states: `--cache`, or dem-bench-cache in the temporary directory.
fn cache_dir(args: &BenchArgs) -> PathBuf {
    default_cache(args.cache.as_deref())
}

/// `dir`, or dem-bench-cache in the temporary directory.
pub(crate) fn default_cache(dir: Option<&Path>) -> PathBuf {
    dir.map_or_else(|| std::env::temp_dir().join("dem-bench-cache"), Path::to_path_buf)
}

/// Run each scene in a child process (so peak memory is per scene), on `threads` threads (all
/// cores if `None`).
fn run_child(scene: &str, threads: Option<usize>, ranks: usize, args: &BenchArgs) -> Result<BenchResult, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the dem executable: {e}"))?;
    let mut cmd = if ranks > 1 {
        // as root too, and more ranks than cores if asked
        let mut c = Command::new("mpirun");
        c.args(["--oversubscribe", "-np", &ranks.to_string()]).arg(exe);
        c.env("OMPI_ALLOW_RUN_AS_ROOT", "1").env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        c
    } else {
        Command::new(exe)
    };
    cmd.args(["bench", "--child", scene]);
    if let Some(t) = threads {
        cmd.args(["--threads", &t.to_string()]);
    }
    if let Some(s) = args.steps {
        cmd.args(["--steps", &s.to_string()]);
    }
    cmd.args(["--model-steps", &args.model_steps.to_string()]);
    cmd.arg("--cache").arg(cache_dir(args));
    let out = cmd.output().map_err(|e| format!("cannot start the benchmark of {scene}: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    let result = stdout.lines().find_map(BenchResult::parse).ok_or_else(|| format!("{scene}: {}", err.trim()))?;
    // what the child said besides (where its developed state came from or went)
    eprint!("{err}");
    Ok(result)
}

/// The table of results.
pub fn table(results: &[BenchResult]) -> String {
    let mut s = format!(
        "{:<14} {:>9} {:>7} {:>7} {:>8} {:>9} {:>7} {:>10} {:>8} {:>10} {:>8} {:>9} {:>6} {:>9} {:>5}\n",
        "scene",
        "particles",
        "threads",
        "steps",
        "wall s",
        "M ps/s",
        "ns/ps",
        "contacts/p",
        "peak MB",
        "B/particle",
        "pairs/p",
        "w/o pairs",
        "builds",
        "full/min",
        "ranks"
    );
    for r in results {
        let n = r.particles.max(1) as f64;
        let above = r.peak_bytes.saturating_sub(r.baseline_bytes);
        s.push_str(&format!(
            "{:<14} {:>9} {:>7} {:>7} {:>8.3} {:>9.2} {:>7.1} {:>10.2} {:>8.1} {:>10.0} {:>8.2} {:>9.0} {:>6} {:>9} {:>5}\n",
            r.scene,
            r.particles,
            r.threads,
            r.steps,
            r.seconds,
            r.particle_steps_per_second() / 1e6,
            1e9 / r.particle_steps_per_second(),
            r.contacts_per_particle,
            r.peak_bytes as f64 / 1048576.0,
            above as f64 / n,
            r.pairs as f64 / n,
            above.saturating_sub(r.pair_bytes) as f64 / n,
            r.builds,
            model_cell(r),
            r.ranks.max(1)
        ));
    }
    let models: Vec<String> = results
        .iter()
        .filter(|r| r.full_over_minimal > 0.0)
        .map(|r| {
            let same = if r.model_identical {
                "same bits".to_string()
            } else {
                format!("positions differ by up to {:.1e} m", r.model_difference)
            };
            format!("  {}: {} ({same})", r.scene, r.model)
        })
        .collect();
    if !models.is_empty() {
        s.push_str(&format!("full/min: time of the full model over the scene's own model\n{}\n", models.join("\n")));
    }
    s
}

/// `1.84x`, or `-` where the comparison was skipped.
fn model_cell(r: &BenchResult) -> String {
    if r.full_over_minimal > 0.0 { format!("{:.2}x", r.full_over_minimal) } else { "-".to_string() }
}

pub fn main(args: BenchArgs) -> i32 {
    // a child, or `dem bench` itself under mpirun, measures here: one rank of the scene
    let here = args.child || crate::domain::launched_by_mpirun();
    #[cfg(feature = "mpi")]
    let _universe = if here { crate::mpi::start() } else { None };
    // one that measures here runs on its one thread count; a parent only waits
    let pool = if here { args.threads.first().copied() } else { None };
    super::run::exit_code_in_pool(pool, || bench(&args))
}

/// Run `scene` in this process ([`run_scene`]); an error stops the other ranks too, which may
/// wait for this one.
fn run_here(scene: &str, args: &BenchArgs) -> Result<Option<BenchResult>, String> {
    run_scene(scene, args.steps, args.model_steps, &cache_dir(args)).inspect_err(|e| {
        eprintln!("{e}");
        #[cfg(feature = "mpi")]
        if crate::mpi::Decomposition::launched() {
            crate::mpi::Decomposition::abort(1);
        }
    })
}

fn bench(args: &BenchArgs) -> i32 {
    if let Err(e) = super::run::refuse_ranks_without_mpi() {
        eprintln!("{e}");
        return e.code();
    }
    if args.child {
        let Some(scene) = args.scenes.first() else {
            eprintln!("--child needs a scene");
            return 2;
        };
        return match run_here(scene, args) {
            Ok(Some(r)) => {
                println!("{}", r.line());
                0
            }
            Ok(None) => 0,
            Err(_) => 1,
        };
    }
    // under mpirun every rank measures each run here, together (rank 0 reports): the ranks are
    // mpirun's, on one thread count
    let under_mpirun = crate::domain::launched_by_mpirun();
    if under_mpirun && (!args.ranks.is_empty() || args.threads.len() > 1) {
        if reports() {
            eprintln!(
                "under mpirun, dem bench runs on mpirun's ranks with one --threads count: leave out --ranks (`dem bench --ranks 1,2` starts mpirun itself)"
            );
        }
        return 2;
    }
    let scenes: Vec<String> = if args.scenes.is_empty() {
        ["settle-1000", "settle-8000", "settle-64000", "chute-8000", "t11"].iter().map(|s| s.to_string()).collect()
    } else {
        args.scenes.clone()
    };
    let threads: Vec<Option<usize>> =
        if args.threads.is_empty() { vec![None] } else { args.threads.iter().map(|&t| Some(t)).collect() };
    let ranks: Vec<usize> = if args.ranks.is_empty() { vec![1] } else { args.ranks.clone() };
    if ranks.contains(&0) {
        eprintln!("--ranks must be at least 1");
        return 2;
    }
    if !cfg!(feature = "mpi") && ranks.iter().any(|&r| r > 1) {
        eprintln!("--ranks needs a dem built with MPI: cargo build --release --features mpi");
        return 2;
    }
    // every (threads, ranks) configuration, ranks varying fastest
    let counts: Vec<(Option<usize>, usize)> =
        threads.iter().flat_map(|&t| ranks.iter().map(move |&r| (t, r))).collect();
    let mut results = Vec::new();
    let mut spreads = Vec::new();
    let mut speedups = Vec::new();
    let mut failed = false;
    for scene in &scenes {
        if Path::new(scene).extension().is_some_and(|e| e == "rhai") && !PathBuf::from(scene).exists() {
            if reports() {
                eprintln!("{scene}: no such file");
            }
            failed = true;
            continue;
        }
        if reports() {
            eprintln!("running {scene} ...");
        }
        // runs[k]: the runs on counts[k] threads, one a round
        let mut runs: Vec<Vec<BenchResult>> = vec![Vec::new(); counts.len()];
        'rounds: for _ in 0..args.repeat.max(1) {
            for (k, &(threads, ranks)) in counts.iter().enumerate() {
                let run =
                    if under_mpirun { run_here(scene, args) } else { run_child(scene, threads, ranks, args).map(Some) };
                match run {
                    // another rank's share of a run that rank 0 measures
                    Ok(None) => {}
                    Ok(Some(r)) => {
                        eprintln!(
                            "  {}: {:.3} s, {:.2} M particle-steps/s; final kinetic energy {:.6e} J (rotational {:.6e} J), mean z {:.6e} m",
                            r.layout(),
                            r.seconds,
                            r.particle_steps_per_second() / 1e6,
                            r.kinetic_energy,
                            r.rotational_energy,
                            r.mean_z
                        );
                        runs[k].push(r);
                    }
                    Err(e) => {
                        eprintln!("{e}");
                        failed = true;
                        break 'rounds;
                    }
                }
            }
        }
        for k in 1..runs.len() {
            let mut ratios: Vec<f64> = runs[k]
                .iter()
                .zip(&runs[0])
                .map(|(r, base)| r.particle_steps_per_second() / base.particle_steps_per_second())
                .collect();
            if let Some((m, lo, hi)) = median(&mut ratios) {
                let (t, t0) = (runs[k][0].layout(), runs[0][0].layout());
                speedups.push(format!("  {scene}: {t} {m:.2}x {t0} ({lo:.2}–{hi:.2} over {} rounds)", ratios.len()));
            }
        }
        for scene_runs in runs {
            let count = scene_runs.len();
            if let Some((median, lo, hi)) = median_run(scene_runs) {
                if count > 1 {
                    spreads.push(format!(
                        "  {scene}, {}: {:.2}–{:.2} M particle-steps/s over {count} runs",
                        median.layout(),
                        lo / 1e6,
                        hi / 1e6
                    ));
                }
                results.push(median);
            }
        }
    }
    if !reports() {
        return i32::from(failed);
    }
    print!("{}", table(&results));
    if !spreads.is_empty() {
        println!("median of the runs above; their spread:\n{}", spreads.join("\n"));
    }
    if !speedups.is_empty() {
        println!("speed-up: the median of the ratios of runs made back to back:\n{}", speedups.join("\n"));
    }
    if failed { 1 } else { 0 }
}

/// The median (the lower of the two middle values for an even count), lowest and highest of
/// `v`; `None` if empty.
fn median(v: &mut [f64]) -> Option<(f64, f64, f64)> {
    v.sort_by(f64::total_cmp);
    Some((v[(v.len().checked_sub(1)?) / 2], v[0], v[v.len() - 1]))
}

/// The run of median speed (the slower of the two middle ones for an even count), and the
/// lowest and highest speeds (particle-steps per second); `None` without runs.
fn median_run(mut runs: Vec<BenchResult>) -> Option<(BenchResult, f64, f64)> {
    let mut speeds: Vec<f64> = runs.iter().map(BenchResult::particle_steps_per_second).collect();
    let (m, lo, hi) = median(&mut speeds)?;
    let at = runs.iter().position(|r| r.particle_steps_per_second() == m)?;
    Some((runs.swap_remove(at), lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_lower_middle_value() {
        assert_eq!(median(&mut []), None);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some((2.0, 1.0, 3.0)));
        assert_eq!(median(&mut [2.0, 1.0]), Some((1.0, 1.0, 2.0)));
    }

    #[test]
    fn the_median_run_is_the_middle_speed() {
        let run = |seconds: f64| BenchResult { particles: 1000, steps: 1000, seconds, ..Default::default() };
        assert!(median_run(vec![]).is_none());
        let (m, lo, hi) = median_run(vec![run(2.0), run(1.0), run(4.0)]).unwrap();
        assert_eq!((m.seconds, lo, hi), (2.0, 0.25e6, 1e6));
        let (m, _, _) = median_run(vec![run(1.0), run(2.0)]).unwrap();
        assert_eq!(m.seconds, 2.0, "the slower of the middle two");
    }

    #[test]
    fn result_lines_round_trip() {
        let r = BenchResult {
            scene: "settle-1000".into(),
            particles: 1000,
            threads: 2,
            ranks: 1,
            steps: 10000,
            seconds: 0.25,
            contacts_per_particle: 1.18,
            peak_bytes: 12 << 20,
            baseline_bytes: 8 << 20,
            pairs: 1500,
            pair_bytes: 61_500,
            builds: 37,
            kinetic_energy: 2.9e-4,
            rotational_energy: 1.5e-6,
            mean_z: 6.77e-3,
            model: "frictionless+periodic".into(),
            full_over_minimal: 1.9,
            model_identical: true,
            model_difference: 0.0,
        };
        assert_eq!(BenchResult::parse(&r.line()), Some(r.clone()));
        // 4 MiB above the start over 1000 particles: 4194 B each, 4133 without the pairs
        let t = table(&[r]);
        assert!(
            t.contains("settle-1000") && t.contains(" 4194 ") && t.contains(" 4133 ") && t.contains(" 1.50 "),
            "{t}"
        );
    }
}
