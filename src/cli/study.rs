//! `dem study [--case NAME] [--out DIR] [--reduced]`: the speed-against-accuracy study of every
//! integrator (see [`crate::study`]): CSV files, the chart (PNG and SVG), and a printed summary
//! of the stability limits, explicit Euler's energy growth and the model gain.
//!
//! `dem study --scene SCRIPT --time T`: the same question on a user's scene ([`study::scene`]):
//! a sweep of dt and the integrators against a reference run, CSV files and `scene.png` / `.svg`;
//! `--stability` also bisects the largest stable dt of every integrator on the scene.

use super::run::Failure;
use crate::error::Result as DemResult;
use crate::integrator::Integrator;
use crate::script::ScriptHost;
use crate::simulation::Simulation;
use crate::study::scene::{self, Observable, Scene, SceneSweep};
use crate::study::{self, Case, Sweep};
use std::cell::RefCell;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// One case: normal_wall, pair, oblique, incline, free_fall, oscillator, stability, model
    /// (default: all)
    #[arg(long, value_name = "NAME")]
    pub case: Option<String>,
    /// Directory for the CSV files and the chart (default: study/)
    #[arg(long, short, value_name = "DIR", default_value = "study")]
    pub out: PathBuf,
    /// The reduced sweep of CI (7 time steps, 4 onset phases, shorter stability runs; with
    /// --scene: t_c/dt = 5, 10, 20, 50, 100, 200)
    #[arg(long)]
    pub reduced: bool,
    /// Sweep a scene instead: a script path, or chute-N, settle-N, t11 as `dem bench` runs them
    /// (a scene whose script defines `develop` starts from its developed state, cached)
    #[arg(long, value_name = "SCRIPT")]
    pub scene: Option<String>,
    /// Simulated time of every run of the scene, s (default: the script's time_max − time)
    #[arg(long, value_name = "T")]
    pub time: Option<f64>,
    /// The t_c,min/dt values of the scene sweep (default: 5, 7, 10, 14, 20, 30, 50, 70, 100,
    /// 140, 200, 300, 500)
    #[arg(long, value_name = "N,N...", value_delimiter = ',')]
    pub steps_per_tc: Vec<f64>,
    /// Integrators of the scene sweep (default: all four)
    #[arg(long, value_name = "NAME,NAME...", value_delimiter = ',')]
    pub integrators: Vec<String>,
    /// The reference run's integrator, at the finest dt
    #[arg(long, value_name = "NAME", default_value = "velocity_verlet")]
    pub reference: String,
    /// An observable (repeatable; replaces the defaults kinetic_energy, mean_velocity,
    /// center_of_mass, positions): one of those, a .ene column (name or number), or a script
    /// function NAME(sim) returning a number
    #[arg(long, value_name = "NAME")]
    pub observable: Vec<String>,
    /// Ensemble members: initial states perturbed by 1e-9 r (chaos shows as their spread)
    #[arg(long, value_name = "M", default_value_t = 3)]
    pub ensemble: usize,
    /// Observables are averaged over this last fraction of each run (0: the final state)
    #[arg(long, value_name = "F", default_value_t = 0.5)]
    pub window: f64,
    /// Also bisect the largest stable dt of every integrator on the scene (runs from the
    /// initial state, see --stability-time)
    #[arg(long)]
    pub stability: bool,
    /// Simulated time of each run of the stability bisection, s (default: 2000 steps of velocity
    /// Verlet's single-contact limit on the scene)
    #[arg(long, value_name = "T")]
    pub stability_time: Option<f64>,
    /// Override a top-level constant of the scene's script (repeatable), e.g. --set n=2000
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = super::parse_assignment)]
    pub set: Vec<(String, String)>,
    /// Where developed states are cached (as `dem bench --cache`)
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Worker threads for the force loop (default: all cores)
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Redraw scene.png / scene.svg in --out from its scene_summary.csv (no runs); --scene names
    /// the scene in the title
    #[arg(long)]
    pub redraw: bool,
}

/// A scene loaded from a script: its callbacks run in every step, its functions are observables.
pub struct ScriptScene {
    pub host: ScriptHost,
}

impl Scene for ScriptScene {
    fn simulation(&self) -> &RefCell<Simulation> {
        self.host.simulation()
    }
    fn advance(&mut self, steps: u64) -> DemResult<()> {
        let sim = self.host.simulation().clone();
        scene::advance_with(&sim, &mut self.host.hooks(), steps)
    }
    fn function(&mut self, name: &str) -> Result<f64, String> {
        self.host.call_number(name).map_err(|e| e.to_string())
    }
}

impl ScriptScene {
    /// Load `scene` (a path or a `dem bench` scene name) with `--set` overrides, its initial
    /// conditions set up (and developed, see [`super::bench`]); output files go nowhere.
    pub fn load(scene: &str, set: &[(String, String)], cache: Option<&Path>) -> Result<ScriptScene, String> {
        let script = super::bench::scene_script(scene)?.with_overrides(set);
        let out = std::env::temp_dir().join(format!("dem-study-{}", std::process::id()));
        std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let loaded = script.load(&out, &super::bench::default_cache(cache));
        let _ = std::fs::remove_dir_all(&out);
        Ok(ScriptScene { host: loaded?.0 })
    }
}

/// The scene sweep's settings from the command line; `remaining` is the script's time_max − time.
pub fn scene_sweep(args: &StudyArgs, remaining: f64) -> Result<SceneSweep, String> {
    let mut sw = SceneSweep::new(args.time.unwrap_or(remaining));
    if args.reduced {
        sw.steps_per_tc = vec![5.0, 10.0, 20.0, 50.0, 100.0, 200.0];
    }
    if !args.steps_per_tc.is_empty() {
        sw.steps_per_tc = args.steps_per_tc.clone();
    }
    if !args.integrators.is_empty() {
        sw.integrators = args.integrators.iter().map(|s| s.parse()).collect::<Result<_, String>>()?;
    }
    sw.reference = args.reference.parse().map_err(|e| format!("--reference: {e}"))?;
    if !args.observable.is_empty() {
        sw.observables = args.observable.iter().map(|o| Observable::parse(o)).collect();
    }
    sw.ensemble = args.ensemble;
    sw.window = args.window;
    sw.check().map_err(|e| format!("dem study --scene: {e}"))?;
    Ok(sw)
}

pub fn main(args: StudyArgs) -> i32 {
    match execute(&args) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{e}");
            e.code()
        }
    }
}

fn execute(args: &StudyArgs) -> Result<(), Failure> {
    if args.redraw {
        let name = args.scene.clone().unwrap_or_else(|| args.out.display().to_string());
        let files =
            study::scene_chart::draw(&args.out, &args.out.join("scene_summary.csv"), &name).map_err(Failure::run)?;
        let names: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
        eprintln!("wrote {}", names.join(", "));
        return Ok(());
    }
    if let Some(scene) = &args.scene {
        return super::run::in_pool(args.threads, || execute_scene(args, scene))?;
    }
    let sw = if args.reduced { Sweep::reduced() } else { Sweep::full() };
    let (cases, stability, model) = match args.case.as_deref() {
        None | Some("all") => (Case::ALL.to_vec(), true, true),
        Some("stability") => (vec![], true, false),
        Some("model") => (vec![], false, true),
        Some(name) => match Case::from_name(name) {
            Some(c) => (vec![c], false, false),
            None => {
                let names: Vec<&str> = Case::ALL.iter().map(|c| c.name()).chain(["stability", "model"]).collect();
                return Err(Failure::script(format!("unknown case '{name}' (available: {})", names.join(", "))));
            }
        },
    };
    let report = study::run_study(&cases, &sw, stability, model, &args.out).map_err(Failure::run)?;
    if !report.summary.is_empty() {
        eprintln!("worst error over onset phases at t_c/dt = 50 (CPU µs per contact):");
        for s in report
            .summary
            .iter()
            .filter(|s| s.steps_per_tc == 50.0 || (sw.steps_per_tc.len() < 10 && s.steps_per_tc == 30.0))
        {
            eprintln!(
                "  {:<11} {:<29} {:<17} {:>10.3e}  ({:.3} µs)",
                s.case,
                s.quantity,
                s.integrator.as_str(),
                s.worst,
                s.cpu_per_tc * 1e6
            );
        }
    }
    if !report.limits.is_empty() {
        eprintln!("largest stable omega*dt (numerical vs theory):");
        for r in &report.limits {
            eprintln!(
                "  {:<17} zeta = {:<6} measured {:.5}  theory {:.5}  deviation {:.1e}",
                r.integrator.as_str(),
                r.zeta,
                r.measured,
                r.theory,
                r.deviation()
            );
        }
        eprintln!("explicit Euler, undamped: energy factor per step (measured vs 1 + (omega*dt)^2):");
        for g in &report.growth {
            eprintln!("  omega*dt = {:<5}  {:.12}  {:.12}", g.h, g.measured, g.theory);
        }
    }
    if let Some(m) = &report.model {
        eprintln!(
            "scene-minimal model ({}) vs full, {} particles x {} steps: {:.3} s vs {:.3} s ({:.2}x), results {}",
            m.minimal,
            m.particles,
            m.steps,
            m.minimal_seconds,
            m.full_seconds,
            m.speedup(),
            if m.identical { "identical" } else { "different" }
        );
    }
    let names: Vec<String> = report.files.iter().map(|p| p.display().to_string()).collect();
    eprintln!("wrote {}", names.join(", "));
    Ok(())
}

/// `dem study --scene`: the sweep, its files and chart, and the stability bisection.
fn execute_scene(args: &StudyArgs, name: &str) -> Result<(), Failure> {
    let mut sc = ScriptScene::load(name, &args.set, args.cache.as_deref()).map_err(Failure::script)?;
    let remaining = {
        let s = sc.simulation().borrow();
        s.time_max - s.time
    };
    let sw = scene_sweep(args, remaining).map_err(Failure::script)?;
    for o in &sw.observables {
        if let Observable::Function(f) = o
            && !sc.host.has_callback(f)
        {
            return Err(Failure::script(format!(
                "--observable {f}: not a default observable ({}), not a .ene column ({}), and the script defines no function {f}(sim)",
                Observable::DEFAULTS.map(|o| o.name()).join(", "),
                crate::io::ene::COLUMNS.join(", ")
            )));
        }
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::run(format!("cannot create {}: {e}", args.out.display())))?;
    eprintln!(
        "{name}: {} runs of {} s simulated ({} t_c/dt values, {} integrators, {} members)",
        sw.steps_per_tc.len() * sw.integrators.len() * sw.ensemble,
        sw.duration,
        sw.steps_per_tc.len(),
        sw.integrators.len(),
        sw.ensemble
    );
    let report = scene::sweep(&mut sc, &sw, |line| eprintln!("{line}")).map_err(Failure::run)?;
    let mut files = scene::write(&args.out, &sw, &report).map_err(Failure::run)?;
    files.extend(study::scene_chart::draw(&args.out, &files[1], name).map_err(Failure::run)?);
    eprintln!(
        "t_c,min = {:.4e} s, {:.2} contacts per particle; error against {} at t_c/dt = {} (ensemble mean; chaos floor):",
        report.tc_min,
        report.coordination,
        sw.reference,
        sw.finest()
    );
    for s in report.summary.iter().filter(|s| s.steps_per_tc == 50.0 || s.steps_per_tc == 10.0) {
        eprintln!(
            "  {:<16} {:<17} t_c/dt = {:<4} {:>10.3e}  (floor {:.1e}, {:.3} s a run{})",
            s.observable,
            s.integrator.as_str(),
            s.steps_per_tc,
            s.error,
            s.floor,
            s.wall_seconds,
            if s.blown_up > 0 { ", blew up" } else { "" }
        );
    }
    if args.stability {
        let mut rows = Vec::new();
        let duration = match args.stability_time {
            Some(t) if t > 0.0 && t.is_finite() => t,
            Some(t) => return Err(Failure::script(format!("--stability-time must be positive, got {t}"))),
            None => {
                let mut s = sc.simulation().borrow().clone();
                s.integrator = Integrator::VelocityVerlet;
                2000.0 * crate::advisor::stable_dt(&s).unwrap_or(s.time_step)
            }
        };
        eprintln!(
            "largest stable dt over {duration:.4e} s simulated (against the advisor's single-contact limit), {:.2} contacts per particle:",
            report.coordination
        );
        for it in &sw.integrators {
            let r = scene::largest_stable(&mut sc, *it, duration, 0.01).map_err(Failure::run)?;
            eprintln!(
                "  {:<17} measured {}{:.4e} s, single contact {:.4e} s: {:.3} of it",
                it.as_str(),
                if r.at_least { ">= " } else { "" },
                r.measured,
                r.single_contact,
                r.measured / r.single_contact
            );
            rows.push(r);
        }
        files.push(scene::write_stability(&args.out, &rows, report.coordination).map_err(Failure::run)?);
    }
    let names: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
    eprintln!("wrote {}", names.join(", "));
    Ok(())
}
