//! `dem run SCRIPT`: load the script, apply the command-line overrides (after the script's own
//! settings, like MercuryDPM's `-tmax`, `-dt`, `-saveCount`), run to tmax, and summarise.

use super::ScriptOptions;
use crate::io::OutputWriter;
use crate::run::{RunControl, run};
use crate::script::{Limits, ScriptHost};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The Rhai script (e.g. scripts/tutorial1.rhai); with --restart, the one the restart file
    /// records if left out
    pub script: Option<PathBuf>,
    #[command(flatten)]
    pub opts: ScriptOptions,
    /// Final time (overrides the script's sim.time_max)
    #[arg(long, value_name = "T")]
    pub tmax: Option<f64>,
    /// Time step (overrides the script's sim.time_step)
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
    /// Choose dt by accuracy (overrides the script's sim.time_step): the largest whose predicted
    /// restitution and contact-time errors stay below this relative error, e.g. 1e-3
    #[arg(long, value_name = "ERROR", conflicts_with = "dt")]
    pub accuracy: Option<f64>,
    /// Steps between saves, for all files (overrides the script's sim.save_count)
    #[arg(long, value_name = "N")]
    pub save_count: Option<u64>,
    /// Continue from a restart file instead of the script's initial conditions
    #[arg(long, value_name = "FILE")]
    pub restart: Option<PathBuf>,
    /// Worker threads for the force loop (default: all cores)
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bar and no summary
    #[arg(long, short)]
    pub quiet: bool,
    /// Run even if dt is beyond the stability limit of the stiffest contact (the blow-up check
    /// still stops a run that explodes)
    #[arg(long)]
    pub allow_unstable: bool,
}

/// Set by Ctrl-C / SIGTERM: the run finishes its step, writes a restart file and stops. A
/// second signal quits at once (the restart files on disk stay whole: they are renamed into
/// place).
fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        let _ = ctrlc::set_handler(move || {
            if g.swap(true, Ordering::SeqCst) {
                eprintln!("interrupted again: quitting without a new restart file");
                std::process::exit(130);
            }
        });
        f
    })
    .clone()
}

pub fn main(args: RunArgs) -> i32 {
    #[cfg(feature = "mpi")]
    let universe = crate::mpi::start();
    match in_pool(args.threads, || execute(&args)).and_then(|r| r) {
        Ok(()) => 0,
        Err(e) => {
            #[cfg(feature = "mpi")]
            if let Some(u) = &universe {
                use mpi::topology::Communicator;
                let w = u.world();
                // every rank stopped together at an interrupt: rank 0 tells
                if e.code() == 130 {
                    if w.rank() == 0 {
                        eprintln!("{e}");
                    }
                    return e.code();
                }
                // the other ranks may wait for this one: stop them all
                eprintln!("rank {} of {}: {e}", w.rank(), w.size());
                crate::mpi::Decomposition::abort(e.code());
            }
            eprintln!("{e}");
            e.code()
        }
    }
}

/// Whether this process is one of several MPI ranks (then rank 0 alone reports and writes).
fn decomposed() -> bool {
    cfg!(feature = "mpi") && crate::domain::launched_by_mpirun()
}

/// A build without MPI started as several ranks would run the scene that many times into the
/// same files: refused.
pub(super) fn refuse_ranks_without_mpi() -> Result<(), Failure> {
    if !cfg!(feature = "mpi") && crate::domain::launched_by_mpirun() {
        return Err(Failure::script(
            "this dem was built without MPI, and mpirun started it as several ranks: build it with `cargo build --release --features mpi`",
        ));
    }
    Ok(())
}

/// Whether this process reports: a serial run, or rank 0 of a decomposed one.
pub(super) fn reports() -> bool {
    #[cfg(feature = "mpi")]
    if decomposed() {
        return crate::mpi::Decomposition::writes();
    }
    true
}

/// An error with the exit code it maps to (2: script or usage, 1: run).
pub struct Failure {
    message: String,
    code: i32,
}

impl Failure {
    pub fn script(m: impl std::fmt::Display) -> Self {
        Failure { message: m.to_string(), code: 2 }
    }
    pub fn run(m: impl std::fmt::Display) -> Self {
        Failure { message: format!("error: {m}"), code: 1 }
    }
    pub fn code(&self) -> i32 {
        self.code
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// Run `body` on a thread of a rayon pool of `n` threads (all cores if `None`). The stepping
/// loop then runs on a pool thread: a parallel pass hands half its work to the other threads
/// and takes part itself, instead of waking the whole pool from outside and sleeping (which on
/// two cores left three threads competing for them, and made 2 threads slower than 1).
pub fn in_pool<R: Send>(n: Option<usize>, body: impl FnOnce() -> R + Send) -> Result<R, Failure> {
    if n == Some(0) {
        return Err(Failure::script("--threads must be at least 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n.unwrap_or(0))
        // the script interpreter recurses; give it the stack a main thread has
        .stack_size(SCRIPT_STACK)
        .build()
        .map_err(|e| Failure::run(format!("cannot start {} threads: {e}", n.unwrap_or(0))))?;
    Ok(pool.install(body))
}

/// [`in_pool`] for a command's body that returns its exit code; a pool that cannot start is
/// reported and exits with its own code.
pub fn exit_code_in_pool(n: Option<usize>, body: impl FnOnce() -> i32 + Send) -> i32 {
    in_pool(n, body).unwrap_or_else(|e| {
        eprintln!("{e}");
        e.code()
    })
}

/// Stack of the thread that runs scripts and steps, bytes.
const SCRIPT_STACK: usize = 16 << 20;

/// Load a script and apply the command-line settings to its simulation.
pub fn load(
    script: &Path,
    opts: &ScriptOptions,
    tmax: Option<f64>,
    dt: Option<f64>,
    save_count: Option<u64>,
    restart: Option<&Path>,
) -> Result<ScriptHost, Failure> {
    let out = opts.out.clone().unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::run(format!("cannot create the output directory {}: {e}", out.display())))?;
    let limits = Limits { max_operations: opts.max_ops, ..Limits::default() };
    let mut host = ScriptHost::load_file(script, &out, &opts.set, limits).map_err(Failure::script)?;
    let origin = crate::io::read_text(script).ok().map(|text| crate::simulation::ScriptOrigin::new(script, &text));
    {
        let mut s = host.simulation().borrow_mut();
        if let Some(t) = tmax {
            if !(t >= 0.0 && t.is_finite()) {
                return Err(Failure::script(format!("--tmax must be a non-negative number, got {t}")));
            }
            s.time_max = t;
        }
        if let Some(d) = dt {
            if !(d > 0.0 && d.is_finite()) {
                return Err(Failure::script(format!("--dt must be a positive number, got {d}")));
            }
            s.time_step = d;
            s.time_step_auto = false;
        }
        if let Some(n) = save_count {
            if n == 0 {
                return Err(Failure::script("--save-count must be at least 1"));
            }
            s.output.set_save_count(n);
        }
    }
    if let Some(r) = restart {
        let loaded = crate::io::restart::read_file(r).map_err(Failure::run)?;
        if let (Some(was), Some(now)) = (&loaded.script, &origin)
            && reports()
        {
            if was.path != now.path {
                eprintln!(
                    "warning: {} was written by the script {}, and continues with {}",
                    r.display(),
                    was.path.display(),
                    now.path.display()
                );
            } else if was.hash != now.hash {
                eprintln!("warning: the script {} has changed since {} was written", now.path.display(), r.display());
            }
        }
        let mut s = host.simulation().borrow_mut();
        let t_max = tmax.unwrap_or(loaded.time_max);
        *s = loaded;
        s.time_max = t_max;
    } else {
        host.call("setup_initial_conditions").map_err(Failure::script)?;
    }
    host.simulation().borrow_mut().script = origin;
    Ok(host)
}

/// The script of a run: the one given, or the one the restart file records.
fn script_of(args: &RunArgs) -> Result<PathBuf, Failure> {
    if let Some(s) = &args.script {
        return Ok(s.clone());
    }
    let Some(r) = &args.restart else {
        return Err(Failure::script(
            "give the script to run (dem run SCRIPT), or a restart file (dem run --restart FILE)",
        ));
    };
    let loaded = crate::io::restart::read_file(r).map_err(Failure::run)?;
    loaded.script.map(|o| o.path).ok_or_else(|| {
        Failure::script(format!(
            "{} does not record the script it came from: give it (dem run SCRIPT --restart {})",
            r.display(),
            r.display()
        ))
    })
}

fn execute(args: &RunArgs) -> Result<(), Failure> {
    refuse_ranks_without_mpi()?;
    if !reports() {
        crate::script::silence_prints();
    }
    let script = script_of(args)?;
    let mut host = load(&script, &args.opts, args.tmax, args.dt, args.save_count, args.restart.as_deref())?;
    let out = host.out_dir();
    let mut writer = OutputWriter::new(&out).appending(args.restart.is_some());
    if args.restart.is_some() && reports() {
        // continue the files of the run, cut back to where the restart file was written
        writer.resume(&mut host.simulation().borrow_mut()).map_err(Failure::run)?;
        for note in writer.take_notes() {
            eprintln!("note: {note}");
        }
    }
    let show = !args.quiet && reports();
    {
        let mut s = host.simulation().borrow_mut();
        if args.allow_unstable {
            s.allow_unstable = true;
        }
        if let Some(a) = args.accuracy {
            if !(a > 0.0 && a < 1.0) {
                return Err(Failure::script(format!("--accuracy must be a relative error in (0, 1), got {a}")));
            }
            s.accuracy = Some(a);
            s.time_step_auto = true;
        }
        if s.time_step_auto {
            s.time_step = s.auto_time_step().map_err(Failure::run)?;
        }
    }
    if show {
        let s = host.simulation().borrow();
        eprintln!(
            "{}: {} particles, {} walls, {} species; dt = {}, tmax = {} (about {} steps)",
            s.name,
            s.particles.len(),
            s.walls.len(),
            s.species.len(),
            s.time_step,
            s.time_max,
            ((s.time_max - s.time) / s.time_step).ceil().max(0.0)
        );
    }
    {
        // the advisor: collision times, restitution, dt against them, the model; then the guard
        let s = host.simulation().borrow();
        let advice = crate::advisor::advise(&s);
        if show {
            for l in advice.lines() {
                eprintln!("{l}");
            }
        }
        if let Some(w) = advice.warning()
            && reports()
            && (s.allow_unstable || advice.verdict() != crate::advisor::Verdict::Unstable)
        {
            eprintln!("{w}");
        }
        crate::advisor::check_time_step(&s).map_err(Failure::run)?;
    }
    if decomposed() {
        #[cfg(feature = "mpi")]
        crate::mpi::Decomposition::attach(&mut host.simulation().borrow_mut()).map_err(Failure::run)?;
    }
    let (t0, t_end, dt) = {
        let s = host.simulation().borrow();
        (s.time, s.time_max, s.time_step)
    };
    let bar = progress_bar(((t_end - t0) / dt).ceil().max(0.0) as u64, show);
    let mut progress = |t: f64| {
        bar.set_position(((t - t0) / dt) as u64);
        bar.set_message(format!("{t:.4}"));
    };
    let mut ctl = RunControl { stop: Some(stop_flag()), progress: Some(&mut progress), ..Default::default() };
    let sim = host.simulation().clone();
    let result = run(&sim, &mut writer, &mut host.hooks(), &mut ctl);
    bar.finish_and_clear();
    let summary = match result {
        Ok(s) => s,
        Err(e) => return Err(run_failure(&e, &writer, &host, args)),
    };
    if let Some(path) = &summary.interrupted {
        return Err(interrupted(&sim.borrow(), path, &script));
    }
    host.call("after_solve").map_err(Failure::script)?;
    if show {
        eprintln!(
            "{}: {} steps in {:.3} s ({:.3} M particle-steps/s), t = {}",
            sim.borrow().name,
            summary.steps,
            summary.wall_seconds,
            summary.particle_steps_per_second() / 1e6,
            sim.borrow().time
        );
        if let Some(files) = files_summary(&writer) {
            eprintln!("{files}");
        }
    }
    Ok(())
}

/// A run that failed: the error, located (a check of the scene at the start in the restart file
/// or at the script line that added what it names; a callback's error is located already), and
/// the last good restart file. No restart file of the state is written: it may be half a step on.
fn run_failure(e: &crate::error::Error, writer: &OutputWriter, host: &ScriptHost, args: &RunArgs) -> Failure {
    use crate::error::Error;
    let message = match (e, &args.restart) {
        (Error::Invalid { .. }, Some(r)) => format!("{}: error: {e}", r.display()),
        (Error::Invalid { .. }, None) => host.explain(e),
        (Error::Run(m), _) => m.clone(),
        _ => format!("error: {e}"),
    };
    let last = match writer.last_restart().or(args.restart.as_deref()) {
        Some(p) => {
            format!("\nthe last good restart file is {p} (dem run --restart {p} continues from it)", p = p.display())
        }
        None => String::new(),
    };
    Failure { message: format!("{message}{last}"), code: 1 }
}

/// A run stopped by Ctrl-C or SIGTERM, with the restart file it wrote and how to continue.
fn interrupted(sim: &crate::simulation::Simulation, restart: &Path, script: &Path) -> Failure {
    Failure {
        message: format!(
            "interrupted at t = {} (step {}): wrote {p}; dem run {} --restart {p} (or dem run --restart {p}) continues the run",
            sim.time,
            sim.steps,
            script.display(),
            p = restart.display()
        ),
        code: 130,
    }
}

/// A progress bar over `steps` steps on stderr (hidden when `show` is false or stderr is not a
/// terminal).
pub(super) fn progress_bar(steps: u64, show: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(steps);
    if show {
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% t = {msg} eta {eta}")
                .expect("valid template"),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

/// "wrote A.data, A.ene and 41 .vtu files in DIR", or None if nothing was written.
pub(super) fn files_summary(writer: &OutputWriter) -> Option<String> {
    let files: Vec<String> =
        writer.files_written().iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
    let vtu = files.iter().filter(|f| f.ends_with(".vtu")).count();
    let mut names: Vec<&str> = files.iter().filter(|f| !f.ends_with(".vtu")).map(String::as_str).collect();
    names.sort_unstable();
    let dir = writer.dir().display();
    match (names.is_empty(), vtu) {
        (true, 0) => None,
        (true, n) => Some(format!("wrote {n} .vtu files in {dir}")),
        (false, 0) => Some(format!("wrote {} in {dir}", names.join(", "))),
        (false, n) => Some(format!("wrote {} and {n} .vtu files in {dir}", names.join(", "))),
    }
}
