//! `dem study`: speed against accuracy of every integrator on cases with closed forms.
//!
//! Each case (one file each) builds a small scene in Rust, runs it at dt = t_c/N for N from 2 to
//! 1000 (t_c = [`TC`], the collision time of its contact) and compares what it measures with the
//! closed form:
//!
//! * [`normal_wall`]: a particle hits a wall head-on: restitution e and contact time t_c;
//! * [`pair`]: two particles of different size collide head-on: e and t_c at M = 2 m₁m₂/(m₁+m₂);
//! * [`oblique`]: a sphere hits a wall obliquely with Coulomb friction: tangential restitution
//!   β = 1 when it sticks (tan θ < 7/2 μ) and β = 7μ/tan θ − 1 when it slides (tan θ > 7μ);
//! * [`incline`]: a sphere on an incline: rolling a = g sin θ/(1 + I/(m r_c²)) and sliding
//!   a = g (sin θ − μ cos θ);
//! * [`free_fall`]: z(t) = z₀ − g t²/2;
//! * [`oscillator`]: a persistent linear spring-dashpot (no contact onset), the damped
//!   oscillator's closed form.
//!
//! Impacts depend on where in a step the contact starts: each impact runs at several onset
//! phases φ (the contact begins at (2 + φ) dt), and the summary keeps the worst and the mean
//! error over φ. Cost is CPU time per simulated t_c. [`stability`] finds the largest stable ω·dt
//! of every integrator numerically and compares it with [`Integrator::stability_limit`];
//! [`model`] times the scene-minimal model against the full one. [`chart`] draws it all.

pub mod accuracy;
pub mod chart;
pub mod free_fall;
pub mod incline;
pub mod model;
pub mod normal_wall;
pub mod oblique;
pub mod oscillator;
pub mod pair;
pub mod scene;
pub mod scene_chart;
pub mod stability;

use crate::integrator::Integrator;
use crate::math::Vec3;
use crate::particles::{ParticleData, mass_of};
use crate::simulation::Simulation;
use crate::species::{Species, SpeciesKind};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Radius of the study's particles (m): MercuryDPM's tutorial particle.
pub const RADIUS: f64 = 0.005;
/// Density (kg/m³).
pub const DENSITY: f64 = 2500.0;
/// Collision time of every contact in the study (s).
pub const TC: f64 = 0.005;

/// Mass of a study particle of radius r.
pub fn mass(r: f64) -> f64 {
    mass_of(DENSITY, r, 3)
}

/// One measured quantity against its closed form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    pub quantity: &'static str,
    pub value: f64,
    pub exact: f64,
    /// Relative error |value − exact|/|exact| (absolute where the closed form can be near 0,
    /// see the case).
    pub error: f64,
}

impl Measurement {
    fn relative(quantity: &'static str, value: f64, exact: f64) -> Self {
        Measurement { quantity, value, exact, error: ((value - exact) / exact).abs() }
    }

    fn absolute(quantity: &'static str, value: f64, exact: f64) -> Self {
        Measurement { quantity, value, exact, error: (value - exact).abs() }
    }
}

/// What one run of a case produced.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    pub measurements: Vec<Measurement>,
    /// CPU time of the stepping (s).
    pub cpu_seconds: f64,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated: f64,
}

/// The cases of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    NormalWall,
    Pair,
    Oblique,
    Incline,
    FreeFall,
    Oscillator,
}

impl Case {
    pub const ALL: [Case; 6] =
        [Case::NormalWall, Case::Pair, Case::Oblique, Case::Incline, Case::FreeFall, Case::Oscillator];

    pub fn name(self) -> &'static str {
        match self {
            Case::NormalWall => "normal_wall",
            Case::Pair => "pair",
            Case::Oblique => "oblique",
            Case::Incline => "incline",
            Case::FreeFall => "free_fall",
            Case::Oscillator => "oscillator",
        }
    }

    /// Whether the result depends on where in a step the contact starts (impacts).
    pub fn has_onset(self) -> bool {
        matches!(self, Case::NormalWall | Case::Pair | Case::Oblique)
    }

    /// Run at dt = t_c/`steps_per_tc` with the contact starting at phase `phase` ∈ [0, 1).
    pub fn run(self, it: Integrator, steps_per_tc: f64, phase: f64) -> Outcome {
        match self {
            Case::NormalWall => normal_wall::run(it, steps_per_tc, phase),
            Case::Pair => pair::run(it, steps_per_tc, phase),
            Case::Oblique => oblique::run(it, steps_per_tc, phase),
            Case::Incline => incline::run(it, steps_per_tc),
            Case::FreeFall => free_fall::run(it, steps_per_tc),
            Case::Oscillator => oscillator::run(it, steps_per_tc),
        }
    }

    /// The t_c/dt below which `it` is unstable on this case's stiffest spring (None: no contact).
    pub fn stability_steps_per_tc(self, it: Integrator) -> Option<f64> {
        let dt = match self {
            Case::NormalWall => normal_wall::dt_limit(it),
            Case::Pair => pair::dt_limit(it),
            Case::Oblique => oblique::dt_limit(it),
            Case::Incline => incline::dt_limit(it),
            Case::FreeFall => return None,
            Case::Oscillator => oscillator::dt_limit(it),
        };
        Some(if dt > 0.0 { TC / dt } else { f64::INFINITY })
    }

    pub fn from_name(s: &str) -> Option<Case> {
        Case::ALL.into_iter().find(|c| c.name() == s)
    }
}

/// The dt values and onset phases of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// t_c/dt values.
    pub steps_per_tc: Vec<f64>,
    /// Onset phases per impact: φ = (k + ½)/phases.
    pub phases: usize,
    /// Steps of each numerical stability search run.
    pub stability_steps: u64,
    /// Particles per side of the model-gain lattice (0: skip).
    pub model_lattice: usize,
}

impl Sweep {
    /// 18 values of t_c/dt from 2 to 1000, 16 phases.
    pub fn full() -> Self {
        Sweep {
            steps_per_tc: vec![
                2.0, 3.0, 4.0, 5.0, 7.0, 10.0, 14.0, 20.0, 30.0, 50.0, 70.0, 100.0, 140.0, 200.0, 300.0, 500.0, 700.0,
                1000.0,
            ],
            phases: 16,
            stability_steps: 40_000,
            model_lattice: 16,
        }
    }

    /// The CI sweep: 7 values, 4 phases (a few seconds).
    pub fn reduced() -> Self {
        Sweep {
            steps_per_tc: vec![2.0, 5.0, 10.0, 30.0, 100.0, 300.0, 1000.0],
            phases: 4,
            stability_steps: 10_000,
            model_lattice: 8,
        }
    }

    pub fn phase(&self, k: usize) -> f64 {
        (k as f64 + 0.5) / self.phases as f64
    }
}

/// One run: a quantity of a case at one dt and phase.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub case: &'static str,
    pub quantity: &'static str,
    pub integrator: Integrator,
    pub steps_per_tc: f64,
    pub phase: f64,
    pub value: f64,
    pub exact: f64,
    pub error: f64,
    /// CPU seconds per simulated t_c.
    pub cpu_per_tc: f64,
    /// Inside the theoretical stability limit of the case's stiffest spring.
    pub stable: bool,
}

/// A quantity at one dt: worst and mean error over the onset phases.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub case: &'static str,
    pub quantity: &'static str,
    pub integrator: Integrator,
    pub steps_per_tc: f64,
    pub worst: f64,
    pub mean: f64,
    pub cpu_per_tc: f64,
    pub stable: bool,
}

/// Run a case and time it: the fastest of several repetitions (at least 3, and enough to cover
/// 20 000 steps), which is robust against other work on the machine; returns the first outcome
/// with that CPU time.
pub fn measure(case: Case, it: Integrator, steps_per_tc: f64, phase: f64) -> Outcome {
    let mut first = case.run(it, steps_per_tc, phase);
    let reps = (20_000 / first.steps.max(1)).clamp(3, 200);
    for _ in 1..reps {
        first.cpu_seconds = first.cpu_seconds.min(case.run(it, steps_per_tc, phase).cpu_seconds);
    }
    first
}

/// Every run of a sweep over `cases` and every integrator.
pub fn sweep(cases: &[Case], sw: &Sweep) -> Vec<Row> {
    let mut rows = Vec::new();
    for &case in cases {
        for it in Integrator::ALL {
            let limit = case.stability_steps_per_tc(it);
            for &n in &sw.steps_per_tc {
                let phases = if case.has_onset() { sw.phases } else { 1 };
                for k in 0..phases {
                    let phase = if case.has_onset() { sw.phase(k) } else { 0.0 };
                    let out = measure(case, it, n, phase);
                    let per_tc = if out.simulated > 0.0 { out.cpu_seconds * TC / out.simulated } else { f64::NAN };
                    for m in out.measurements {
                        rows.push(Row {
                            case: case.name(),
                            quantity: m.quantity,
                            integrator: it,
                            steps_per_tc: n,
                            phase,
                            value: m.value,
                            exact: m.exact,
                            error: m.error,
                            cpu_per_tc: per_tc,
                            stable: limit.is_none_or(|l| n > l),
                        });
                    }
                }
            }
        }
    }
    rows
}

/// Worst and mean over the phases of each (case, quantity, integrator, dt); a NaN error (a run
/// that blew up) counts as infinitely wrong.
pub fn summarize(rows: &[Row]) -> Vec<Summary> {
    let mut out: Vec<Summary> = Vec::new();
    let mut counts: Vec<usize> = Vec::new();
    for r in rows {
        let e = if r.error.is_nan() { f64::INFINITY } else { r.error };
        match out.iter().position(|s| {
            s.case == r.case
                && s.quantity == r.quantity
                && s.integrator == r.integrator
                && s.steps_per_tc == r.steps_per_tc
        }) {
            Some(i) => {
                let s = &mut out[i];
                s.worst = s.worst.max(e);
                s.mean += e;
                s.cpu_per_tc += r.cpu_per_tc;
                counts[i] += 1;
            }
            None => {
                out.push(Summary {
                    case: r.case,
                    quantity: r.quantity,
                    integrator: r.integrator,
                    steps_per_tc: r.steps_per_tc,
                    worst: e,
                    mean: e,
                    cpu_per_tc: r.cpu_per_tc,
                    stable: r.stable,
                });
                counts.push(1);
            }
        }
    }
    for (s, &c) in out.iter_mut().zip(&counts) {
        s.mean /= c as f64;
        s.cpu_per_tc /= c as f64;
    }
    out
}

/// What `dem study` ran and wrote.
#[derive(Clone, Debug)]
pub struct StudyReport {
    pub rows: Vec<Row>,
    pub summary: Vec<Summary>,
    pub limits: Vec<stability::LimitRow>,
    pub growth: Vec<stability::GrowthRow>,
    pub model: Option<model::ModelTiming>,
    pub files: Vec<PathBuf>,
}

/// Run the study (the chosen cases; the stability search and the model timing when
/// `with_stability` / `with_model`), write CSV files and the chart into `out`.
pub fn run_study(
    cases: &[Case],
    sw: &Sweep,
    with_stability: bool,
    with_model: bool,
    out: &Path,
) -> Result<StudyReport, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let rows = sweep(cases, sw);
    let summary = summarize(&rows);
    let (limits, growth) = if with_stability {
        (stability::limits(sw.stability_steps), stability::explicit_euler_growth())
    } else {
        (vec![], vec![])
    };
    let model = if with_model && sw.model_lattice > 0 {
        Some(model::compare(&model::lattice(sw.model_lattice), 200).map_err(|e| e.to_string())?)
    } else {
        None
    };
    let mut files = Vec::new();
    if !rows.is_empty() {
        files.push(write_rows(out, &rows)?);
        files.push(write_summary(out, &summary)?);
    }
    if !limits.is_empty() {
        files.push(stability::write_limits(out, &limits)?);
        files.push(stability::write_growth(out, &growth)?);
    }
    if let Some(m) = &model {
        files.push(model::write(out, m)?);
    }
    if !summary.is_empty() {
        files.extend(chart::draw(out, &summary, cases)?);
    }
    Ok(StudyReport { rows, summary, limits, growth, model, files })
}

/// Write `name` into `out`: a CSV header and one record per row.
pub(crate) fn write_csv(
    out: &Path,
    name: &str,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> Result<PathBuf, String> {
    let path = out.join(name);
    let failed = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    let mut w = csv::Writer::from_path(&path).map_err(|e| failed(&e))?;
    w.write_record(header).map_err(|e| failed(&e))?;
    for r in rows {
        w.write_record(&r).map_err(|e| failed(&e))?;
    }
    w.flush().map_err(|e| failed(&e))?;
    Ok(path)
}

fn write_rows(out: &Path, rows: &[Row]) -> Result<PathBuf, String> {
    let header = [
        "case",
        "quantity",
        "integrator",
        "tc_over_dt",
        "phase",
        "value",
        "exact",
        "error",
        "cpu_s_per_contact",
        "stable",
    ];
    write_csv(
        out,
        "study.csv",
        &header,
        rows.iter().map(|r| {
            vec![
                r.case.to_string(),
                r.quantity.to_string(),
                r.integrator.to_string(),
                r.steps_per_tc.to_string(),
                r.phase.to_string(),
                format!("{:e}", r.value),
                format!("{:e}", r.exact),
                format!("{:e}", r.error),
                format!("{:e}", r.cpu_per_tc),
                r.stable.to_string(),
            ]
        }),
    )
}

fn write_summary(out: &Path, s: &[Summary]) -> Result<PathBuf, String> {
    let header =
        ["case", "quantity", "integrator", "tc_over_dt", "worst_error", "mean_error", "cpu_s_per_contact", "stable"];
    write_csv(
        out,
        "study_summary.csv",
        &header,
        s.iter().map(|r| {
            vec![
                r.case.to_string(),
                r.quantity.to_string(),
                r.integrator.to_string(),
                r.steps_per_tc.to_string(),
                format!("{:e}", r.worst),
                format!("{:e}", r.mean),
                format!("{:e}", r.cpu_per_tc),
                r.stable.to_string(),
            ]
        }),
    )
}

/// A linear viscoelastic species of the study's density.
pub(crate) fn species(kind: SpeciesKind) -> Species {
    let mut s = Species::new(kind);
    s.density = DENSITY;
    s
}

/// A free particle.
pub(crate) fn particle(position: Vec3, velocity: Vec3, radius: f64) -> ParticleData {
    ParticleData { position, velocity, radius, ..Default::default() }
}

/// An empty simulation for the study with integrator `it` and dt.
pub(crate) fn simulation(name: &str, it: Integrator, dt: f64) -> Simulation {
    let mut sim = Simulation::new(name);
    sim.integrator = it;
    sim.time_step = dt;
    sim.domain_min = Vec3::new(-1.0, -1.0, -1.0);
    sim.domain_max = Vec3::new(1.0, 1.0, 1.0);
    sim
}

/// Step `sim` until `done` says so or `max_steps` pass; returns the CPU seconds.
pub(crate) fn step_until(sim: &mut Simulation, max_steps: u64, mut done: impl FnMut(&Simulation) -> bool) -> f64 {
    let t = Instant::now();
    for _ in 0..max_steps {
        sim.step();
        if done(sim) {
            break;
        }
    }
    t.elapsed().as_secs_f64()
}

/// Steps after a contact ends before the exit state is read (Gear's higher derivatives die out).
pub(crate) const FREE_STEPS: u64 = 20;

/// Step an impact until its contact has started, ended and [`FREE_STEPS`] free steps passed
/// (or `max_steps`); returns the CPU seconds and whether the contact ended.
pub(crate) fn run_impact(sim: &mut Simulation, max_steps: u64, touching: impl Fn(&Simulation) -> bool) -> (f64, bool) {
    let mut started = false;
    let mut free = 0;
    let cpu = step_until(sim, max_steps, |s| {
        if touching(s) {
            started = true;
            free = 0;
        } else if started {
            free += 1;
        }
        free >= FREE_STEPS
    });
    (cpu, free >= FREE_STEPS)
}
