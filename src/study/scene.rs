//! `dem study --scene`: speed against accuracy on a user's own scene, where no closed form exists.
//!
//! The scene runs from one initial state for a simulated time T at dt = t_c,min/N for every N of
//! the sweep and every integrator (t_c,min: the shortest collision time of the scene, as the
//! advisor computes it). Each observable is compared with a **reference run**: the reference
//! integrator (velocity Verlet unless chosen) at the finest dt of the sweep. The reference has its
//! own error, so errors below it are not resolved (on a single damped impact velocity Verlet's
//! restitution is off by ~5·10⁻⁴ at t_c/dt = 500, see ACCURACY.md).
//!
//! **Chaos is not error.** A dense flow is chaotic: a change of 10⁻⁹ r in one position changes the
//! trajectories of every particle after a few collision times, so a trajectory comparison measures
//! the Lyapunov growth, not the integrator. Two things keep the measurement honest:
//!
//! * every observable except the final positions is a **window average**: the mean of its values
//!   at K + 1 evenly spaced steps over the last fraction `window` of the run (`window` = 0: the
//!   final value);
//! * an **ensemble** of M initial states, member m > 0 with every free particle displaced by up
//!   to 10⁻⁹ r per axis (a deterministic generator seeded with m). The error of an observable O
//!   at (integrator, N) is |⟨O⟩ − ⟨O_ref⟩|/scale, ⟨·⟩ the ensemble mean; the **spread** is the
//!   lowest and highest member error |O_m − O_m,ref|/scale; the **chaos floor** is the standard
//!   deviation of O_m,ref over the members, divided by the scale: how much the observable changes
//!   for a perturbation of 10⁻⁹ r alone. An error near the floor is not an integrator's error.
//!
//! Observables ([`Observable`]) and their scales: the total kinetic energy K + E_rot (relative);
//! the mass-weighted mean velocity (|Δv| over the reference's root-mean-square speed); the centre
//! of mass without its periodic components (wrapped positions; |Δx| over the mean diameter d);
//! the final positions' RMS difference from the member's reference run (minimum image, over d);
//! any `.ene` column and any script function `name(sim)` returning a number (relative, absolute
//! where the reference is 0). A vector's `value` in the CSV is its Euclidean norm.
//!
//! A run that blows up (the time loop's blow-up check) is kept with an infinite error; the time
//! step guard is off (`allow_unstable`), so the sweep shows where a scene really fails against the
//! single-contact limit the advisor computes. [`largest_stable`] bisects that dt.

use crate::advisor::{self, BLOW_UP};
use crate::boundary::MinImage;
use crate::error::Error;
use crate::integrator::Integrator;
use crate::math::Vec3;
use crate::observables::Partner;
use crate::run::{NoHooks, RunControl, run};
use crate::simulation::Simulation;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Relative size of the ensemble's position perturbation (of the particle radius).
pub const PERTURBATION: f64 = 1e-9;

/// What a scene is to the sweep: a simulation shared with the scene's callbacks.
pub trait Scene {
    fn simulation(&self) -> &RefCell<Simulation>;
    /// Step `steps` steps with the scene's callbacks, without output files.
    fn advance(&mut self, steps: u64) -> crate::error::Result<()>;
    /// The value of the scene's function `name(sim)`.
    fn function(&mut self, name: &str) -> Result<f64, String>;
}

/// A scene without callbacks (built in Rust).
pub struct PlainScene(pub RefCell<Simulation>);

impl Scene for PlainScene {
    fn simulation(&self) -> &RefCell<Simulation> {
        &self.0
    }
    fn advance(&mut self, steps: u64) -> crate::error::Result<()> {
        advance_with(&self.0, &mut NoHooks, steps)
    }
    fn function(&mut self, name: &str) -> Result<f64, String> {
        Err(format!("a scene built in Rust has no function {name}(sim)"))
    }
}

/// Step `steps` steps of `sim` with `hooks`, no output, no final write (for [`Scene::advance`]).
pub fn advance_with(
    sim: &RefCell<Simulation>,
    hooks: &mut dyn crate::run::StepHooks,
    steps: u64,
) -> crate::error::Result<()> {
    let mut ctl = RunControl { max_steps: Some(steps), final_write: false, ..Default::default() };
    run(sim, &mut crate::io::OutputWriter::disabled(), hooks, &mut ctl).map(|_| ())
}

/// A measured quantity of the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Observable {
    KineticEnergy,
    MeanVelocity,
    CenterOfMass,
    Positions,
    /// A `.ene` column (index into [`crate::io::ene::COLUMNS`]).
    Ene(usize),
    /// A script function `name(sim)`.
    Function(String),
}

impl Observable {
    pub const DEFAULTS: [Observable; 4] =
        [Observable::KineticEnergy, Observable::MeanVelocity, Observable::CenterOfMass, Observable::Positions];

    /// An `.ene` column (name or gnuplot number), one of the default names, or else a function.
    pub fn parse(name: &str) -> Observable {
        match name {
            "kinetic_energy" => Observable::KineticEnergy,
            "mean_velocity" => Observable::MeanVelocity,
            "center_of_mass" => Observable::CenterOfMass,
            "positions" => Observable::Positions,
            _ => crate::io::ene::column_index(name)
                .map_or_else(|| Observable::Function(name.to_string()), Observable::Ene),
        }
    }

    pub fn name(&self) -> String {
        match self {
            Observable::KineticEnergy => "kinetic_energy".into(),
            Observable::MeanVelocity => "mean_velocity".into(),
            Observable::CenterOfMass => "center_of_mass".into(),
            Observable::Positions => "positions".into(),
            Observable::Ene(k) => crate::io::ene::COLUMNS[*k].into(),
            Observable::Function(f) => f.clone(),
        }
    }

    /// What the chart's panel says the error is.
    pub fn error_label(&self) -> &'static str {
        match self {
            Observable::MeanVelocity => "|Δv| / v_rms",
            Observable::CenterOfMass => "|Δx_cm| / d",
            Observable::Positions => "RMS |Δx_i| / d (final)",
            _ => "relative error",
        }
    }
}

/// The settings of a scene sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSweep {
    /// t_c,min/dt values.
    pub steps_per_tc: Vec<f64>,
    pub integrators: Vec<Integrator>,
    /// The reference run's integrator (at the largest t_c/dt).
    pub reference: Integrator,
    /// Simulated time of every run (s).
    pub duration: f64,
    /// The observables' window: the last `window` of the run (0: the final state only).
    pub window: f64,
    /// Samples in the window: `samples` + 1.
    pub samples: usize,
    /// Ensemble members (≥ 1).
    pub ensemble: usize,
    pub observables: Vec<Observable>,
}

impl SceneSweep {
    /// t_c/dt from 5 to 500 (13 values), the four integrators, the default observables over the
    /// last half of the run, 3 members.
    pub fn new(duration: f64) -> Self {
        SceneSweep {
            steps_per_tc: vec![5.0, 7.0, 10.0, 14.0, 20.0, 30.0, 50.0, 70.0, 100.0, 140.0, 200.0, 300.0, 500.0],
            integrators: Integrator::ALL.to_vec(),
            reference: Integrator::VelocityVerlet,
            duration,
            window: 0.5,
            samples: 20,
            ensemble: 3,
            observables: Observable::DEFAULTS.to_vec(),
        }
    }

    /// The finest t_c/dt (the reference's).
    pub fn finest(&self) -> f64 {
        self.steps_per_tc.iter().copied().fold(0.0, f64::max)
    }

    /// An error naming the setting that is out of range.
    pub fn check(&self) -> Result<(), String> {
        if self.steps_per_tc.is_empty() || self.steps_per_tc.iter().any(|&n| !(n > 0.0 && n.is_finite())) {
            return Err(format!("the t_c/dt values must be positive numbers, got {:?}", self.steps_per_tc));
        }
        if !(self.duration > 0.0 && self.duration.is_finite()) {
            return Err(format!("the simulated time must be positive, got {}", self.duration));
        }
        if !(0.0..=1.0).contains(&self.window) {
            return Err(format!("the window must be a fraction of the run in [0, 1], got {}", self.window));
        }
        if self.ensemble == 0 || self.integrators.is_empty() || self.observables.is_empty() {
            return Err("the sweep needs at least one ensemble member, integrator and observable".into());
        }
        Ok(())
    }

    /// The steps at which a run of `n` steps is sampled.
    fn sample_steps(&self, n: u64) -> Vec<u64> {
        if self.window == 0.0 || self.samples == 0 {
            return vec![n];
        }
        let mut s: Vec<u64> = (0..=self.samples)
            .map(|k| {
                let f = 1.0 - self.window * (1.0 - k as f64 / self.samples as f64);
                (f * n as f64).round() as u64
            })
            .collect();
        s.dedup();
        s
    }
}

/// One run: an integrator, a dt and an ensemble member.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneRun {
    pub integrator: Integrator,
    pub steps_per_tc: f64,
    pub dt: f64,
    pub member: usize,
    pub steps: u64,
    /// Wall seconds of the stepping.
    pub wall_seconds: f64,
    /// The blow-up diagnostic, if the run blew up.
    pub blew_up: Option<String>,
    /// Per observable: its window mean (a vector of 1–3 components; empty for the positions).
    pub values: Vec<Vec<f64>>,
    /// Window mean of the root-mean-square speed (m/s).
    pub rms_speed: f64,
    /// Final positions in id order (free particles).
    pub positions: Vec<Vec3>,
}

/// An observable at one (integrator, t_c/dt) over the ensemble.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSummary {
    pub observable: String,
    pub integrator: Integrator,
    pub steps_per_tc: f64,
    pub dt: f64,
    /// Error of the ensemble mean (∞ if a member blew up).
    pub error: f64,
    /// Lowest and highest member error.
    pub spread: (f64, f64),
    /// The chaos floor (NaN with one member).
    pub floor: f64,
    /// Mean wall seconds of a run.
    pub wall_seconds: f64,
    /// The single-contact stability limit of the integrator, as t_c,min/dt.
    pub limit_steps_per_tc: f64,
    /// Members that blew up.
    pub blown_up: usize,
    /// The single-contact model's predicted worst error (restitution, contact time, sticking
    /// tangential restitution) of the shortest contact at this t_c/dt ([`super::accuracy::predict`]).
    pub predicted: f64,
}

/// What [`sweep`] measured.
#[derive(Clone, Debug)]
pub struct SceneReport {
    pub tc_min: f64,
    /// Contacts per free particle at the start.
    pub coordination: f64,
    pub runs: Vec<SceneRun>,
    pub summary: Vec<SceneSummary>,
}

/// Contacts per free particle in the last force evaluation: a contact of two free particles
/// counts for both, one with a fixed particle for the free one; walls do not count.
pub fn contacts_per_particle(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    let free = |id: u32| !p.is_fixed(p.index_of[id as usize] as usize);
    let movers = (0..p.len()).filter(|&i| !p.is_fixed(i)).count();
    let ends: usize = sim
        .contact_records()
        .iter()
        .filter_map(|r| match r.partner {
            Partner::Particle(q) => Some(free(r.p) as usize + free(q) as usize),
            Partner::Wall(_) => None,
        })
        .sum();
    ends as f64 / movers.max(1) as f64
}

/// SplitMix64: a small deterministic generator for the ensemble's perturbations.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// `initial` with integrator `it`, dt, and member `member`'s perturbation (none for member 0).
fn member_state(initial: &Simulation, member: usize, it: Integrator, dt: f64, duration: f64) -> Simulation {
    let mut s = initial.clone();
    s.integrator = it;
    s.time_step = dt;
    s.time_step_auto = false;
    s.allow_unstable = true;
    s.time_max = s.time + 2.0 * duration + 1.0;
    if member > 0 {
        let mut state = member as u64;
        let p = &mut s.particles;
        for i in p.in_id_order().collect::<Vec<_>>() {
            if p.is_fixed(i) {
                continue;
            }
            let a = PERTURBATION * p.radius[i];
            let mut d = || a * (2.0 * splitmix(&mut state) - 1.0);
            p.pos[i] += Vec3::new(d(), d(), d());
        }
    }
    s.touch();
    s
}

/// Mean velocity (mass-weighted), RMS speed, centre of mass without periodic components.
fn kinematics(s: &Simulation) -> (Vec3, f64, Vec<f64>) {
    let p = &s.particles;
    let (mut m, mut mv, mut v2, mut n) = (0.0, Vec3::zeros(), 0.0, 0usize);
    for i in (0..p.len()).filter(|&i| !p.is_fixed(i)) {
        m += p.mass[i];
        mv += p.vel[i] * p.mass[i];
        v2 += p.vel[i].norm_squared();
        n += 1;
    }
    let com = s.energies().center_of_mass;
    let periodic = |axis: usize| s.boundaries.iter().any(|b| b.axis == axis);
    let com: Vec<f64> = (0..3).filter(|&a| !periodic(a)).map(|a| com[a]).collect();
    (mv / m, (v2 / n.max(1) as f64).sqrt(), com)
}

/// Sample every observable of the current state (the positions are taken at the end).
fn sample(scene: &mut dyn Scene, observables: &[Observable]) -> Result<(Vec<Vec<f64>>, f64), String> {
    let (v, rms, com, ene) = {
        let s = scene.simulation().borrow();
        let (v, rms, com) = kinematics(&s);
        (v, rms, com, crate::io::ene::values(&s))
    };
    let mut out = Vec::with_capacity(observables.len());
    for o in observables {
        out.push(match o {
            Observable::KineticEnergy => vec![ene[2] + ene[3]],
            Observable::MeanVelocity => vec![v.x, v.y, v.z],
            Observable::CenterOfMass => com.clone(),
            Observable::Positions => vec![],
            Observable::Ene(k) => vec![ene[*k]],
            Observable::Function(name) => vec![scene.function(name)?],
        });
    }
    Ok((out, rms))
}

/// One run of the sweep.
fn one_run(
    scene: &mut dyn Scene,
    initial: &Simulation,
    sw: &SceneSweep,
    it: Integrator,
    n_per_tc: f64,
    member: usize,
    tc_min: f64,
) -> Result<SceneRun, String> {
    let dt = tc_min / n_per_tc;
    *scene.simulation().borrow_mut() = member_state(initial, member, it, dt, sw.duration);
    let steps = (sw.duration / dt).round().max(1.0) as u64;
    let mut run = SceneRun {
        integrator: it,
        steps_per_tc: n_per_tc,
        dt,
        member,
        steps,
        wall_seconds: 0.0,
        blew_up: None,
        values: vec![vec![]; sw.observables.len()],
        rms_speed: 0.0,
        positions: vec![],
    };
    let at = sw.sample_steps(steps);
    let mut done = 0;
    for &k in &at {
        let t = Instant::now();
        let stepped = scene.advance(k - done);
        run.wall_seconds += t.elapsed().as_secs_f64();
        done = k;
        match stepped {
            Ok(()) => {}
            Err(Error::Run(m)) if m.starts_with(BLOW_UP) => {
                run.blew_up = Some(m);
                return Ok(run);
            }
            Err(e) => return Err(e.to_string()),
        }
        let (values, rms) = sample(scene, &sw.observables)?;
        for (sum, v) in run.values.iter_mut().zip(values) {
            if sum.is_empty() {
                *sum = vec![0.0; v.len()];
            }
            for (a, b) in sum.iter_mut().zip(v) {
                *a += b / at.len() as f64;
            }
        }
        run.rms_speed += rms / at.len() as f64;
    }
    let s = scene.simulation().borrow();
    let p = &s.particles;
    run.positions = p.in_id_order().filter(|&i| !p.is_fixed(i)).map(|i| p.pos[i]).collect();
    Ok(run)
}

/// RMS of the minimum-image differences of two position lists (m).
fn rms_difference(mi: &MinImage, a: &[Vec3], b: &[Vec3]) -> f64 {
    if a.len() != b.len() || a.is_empty() {
        return f64::NAN;
    }
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            let mut d = x - y;
            mi.apply(&mut d);
            d.norm_squared()
        })
        .sum();
    (sum / a.len() as f64).sqrt()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

fn mean_vector(vs: &[&Vec<f64>]) -> Vec<f64> {
    let mut m = vec![0.0; vs.first().map_or(0, |v| v.len())];
    for v in vs {
        for (a, b) in m.iter_mut().zip(v.iter()) {
            *a += b / vs.len() as f64;
        }
    }
    m
}

/// The scale of observable `k`'s error, from the reference runs.
fn scale(o: &Observable, k: usize, refs: &[&SceneRun], diameter: f64) -> f64 {
    match o {
        Observable::MeanVelocity => refs.iter().map(|r| r.rms_speed).sum::<f64>() / refs.len() as f64,
        Observable::CenterOfMass | Observable::Positions => diameter,
        _ => {
            let m = mean_vector(&refs.iter().map(|r| &r.values[k]).collect::<Vec<_>>());
            let v = m.iter().map(|x| x * x).sum::<f64>().sqrt();
            if v > 0.0 { v } else { 1.0 }
        }
    }
}

/// Run the sweep of `sw` on `scene`, whose current state is the initial state.
pub fn sweep(scene: &mut dyn Scene, sw: &SceneSweep, mut progress: impl FnMut(&str)) -> Result<SceneReport, String> {
    sw.check()?;
    let initial = {
        let mut s = scene.simulation().borrow_mut();
        s.prepare().map_err(|e| e.to_string())?;
        s.sync_velocities();
        s.clone()
    };
    let advice = advisor::advise(&initial);
    let (tc_min, _) = advice.tc_min.ok_or("the scene has no collision time (no particles, or overdamped contacts)")?;
    let coordination = contacts_per_particle(&initial);
    let limits: Vec<(Integrator, f64)> = sw
        .integrators
        .iter()
        .map(|&it| {
            let mut s = initial.clone();
            s.integrator = it;
            let dt = advisor::stable_dt(&s).unwrap_or(f64::INFINITY);
            (it, if dt > 0.0 { tc_min / dt } else { f64::INFINITY })
        })
        .collect();
    let limit = |it: Integrator| limits.iter().find(|l| l.0 == it).map_or(0.0, |l| l.1);
    // the shortest contact's damping and friction, for the single-contact model's prediction
    let (zeta, friction) = advice.tc_min.map_or((0.0, false), |(_, i)| {
        let c = &advice.contacts[i];
        let case = if c.smallest.tc <= c.largest.tc { &c.smallest } else { &c.largest };
        (case.normal.zeta, case.tangential.is_some())
    });
    let predicted = |it: Integrator, n: f64| super::accuracy::predict(it, zeta, friction, n).worst();
    let finest = sw.finest();
    let mut runs = Vec::new();
    let mut its = vec![sw.reference];
    its.extend(sw.integrators.iter().filter(|&&it| it != sw.reference));
    for it in its {
        for &n in &sw.steps_per_tc {
            if !sw.integrators.contains(&it) && n != finest {
                continue;
            }
            for m in 0..sw.ensemble {
                let r = one_run(scene, &initial, sw, it, n, m, tc_min)?;
                progress(&format!(
                    "  {it} t_c/dt = {n} member {m}: {} steps, {:.3} s{}",
                    r.steps,
                    r.wall_seconds,
                    if r.blew_up.is_some() { ", blew up" } else { "" }
                ));
                runs.push(r);
            }
        }
    }
    let refs: Vec<&SceneRun> =
        (0..sw.ensemble).filter_map(|m| find(&runs, sw.reference, finest, m)).filter(|r| r.blew_up.is_none()).collect();
    if refs.len() != sw.ensemble {
        return Err(format!("the reference run ({} at t_c/dt = {finest}) blew up", sw.reference));
    }
    let diameter = {
        let p = &initial.particles;
        let free: Vec<f64> = (0..p.len()).filter(|&i| !p.is_fixed(i)).map(|i| 2.0 * p.radius[i]).collect();
        free.iter().sum::<f64>() / free.len().max(1) as f64
    };
    let mi = MinImage::from_boundaries(&initial.boundaries);
    let mut predictions = Vec::new();
    for &it in &sw.integrators {
        for &n in &sw.steps_per_tc {
            predictions.push((it, n, predicted(it, n)));
        }
    }
    let prediction =
        |it: Integrator, n: f64| predictions.iter().find(|p| p.0 == it && p.1 == n).map_or(f64::NAN, |p| p.2);
    let mut summary = Vec::new();
    for (k, o) in sw.observables.iter().enumerate() {
        let scale = scale(o, k, &refs, diameter);
        let ref_mean = mean_vector(&refs.iter().map(|r| &r.values[k]).collect::<Vec<_>>());
        let floor = if refs.len() < 2 {
            f64::NAN
        } else if *o == Observable::Positions {
            refs[1..].iter().map(|r| rms_difference(&mi, &r.positions, &refs[0].positions)).sum::<f64>()
                / (refs.len() - 1) as f64
                / scale
        } else {
            let var: f64 = refs.iter().map(|r| distance(&r.values[k], &ref_mean).powi(2)).sum::<f64>();
            (var / (refs.len() - 1) as f64).sqrt() / scale
        };
        for &it in &sw.integrators {
            for &n in &sw.steps_per_tc {
                let members: Vec<&SceneRun> = (0..sw.ensemble).filter_map(|m| find(&runs, it, n, m)).collect();
                let blown = members.iter().filter(|r| r.blew_up.is_some()).count();
                let member_error = |r: &SceneRun| {
                    if r.blew_up.is_some() {
                        f64::INFINITY
                    } else if *o == Observable::Positions {
                        rms_difference(&mi, &r.positions, &refs[r.member].positions) / scale
                    } else {
                        distance(&r.values[k], &refs[r.member].values[k]) / scale
                    }
                };
                let errors: Vec<f64> = members.iter().map(|r| member_error(r)).collect();
                let error = if blown > 0 {
                    f64::INFINITY
                } else if *o == Observable::Positions {
                    errors.iter().sum::<f64>() / errors.len() as f64
                } else {
                    distance(&mean_vector(&members.iter().map(|r| &r.values[k]).collect::<Vec<_>>()), &ref_mean) / scale
                };
                summary.push(SceneSummary {
                    observable: o.name(),
                    integrator: it,
                    steps_per_tc: n,
                    dt: tc_min / n,
                    error,
                    spread: (
                        errors.iter().copied().fold(f64::INFINITY, f64::min),
                        errors.iter().copied().fold(0.0, f64::max),
                    ),
                    floor,
                    wall_seconds: members.iter().map(|r| r.wall_seconds).sum::<f64>() / members.len() as f64,
                    limit_steps_per_tc: limit(it),
                    blown_up: blown,
                    predicted: prediction(it, n),
                });
            }
        }
    }
    *scene.simulation().borrow_mut() = initial;
    Ok(SceneReport { tc_min, coordination, runs, summary })
}

fn find(runs: &[SceneRun], it: Integrator, n: f64, member: usize) -> Option<&SceneRun> {
    runs.iter().find(|r| r.integrator == it && r.steps_per_tc == n && r.member == member)
}

/// Write `scene.csv` (every run and observable) and `scene_summary.csv` into `out`.
pub fn write(out: &Path, sw: &SceneSweep, report: &SceneReport) -> Result<Vec<PathBuf>, String> {
    let header = ["observable", "integrator", "tc_over_dt", "dt_s", "member", "steps", "value", "wall_s", "blown_up"];
    let mut rows = Vec::new();
    for r in &report.runs {
        for (k, o) in sw.observables.iter().enumerate() {
            let value = if *o == Observable::Positions {
                f64::NAN
            } else {
                r.values[k].iter().map(|x| x * x).sum::<f64>().sqrt()
            };
            rows.push(vec![
                o.name(),
                r.integrator.to_string(),
                r.steps_per_tc.to_string(),
                format!("{:e}", r.dt),
                r.member.to_string(),
                r.steps.to_string(),
                format!("{value:e}"),
                format!("{:e}", r.wall_seconds),
                r.blew_up.is_some().to_string(),
            ]);
        }
    }
    let runs = super::write_csv(out, "scene.csv", &header, rows)?;
    // the chart's columns (in its order), then the time step
    let header: Vec<&str> = super::scene_chart::COLUMNS.into_iter().chain(["dt_s"]).collect();
    let summary = super::write_csv(
        out,
        "scene_summary.csv",
        &header,
        report.summary.iter().map(|s| {
            vec![
                s.observable.clone(),
                s.integrator.to_string(),
                s.steps_per_tc.to_string(),
                format!("{:e}", s.error),
                format!("{:e}", s.spread.0),
                format!("{:e}", s.spread.1),
                format!("{:e}", s.floor),
                format!("{:e}", s.wall_seconds),
                format!("{:e}", s.limit_steps_per_tc),
                (s.steps_per_tc < s.limit_steps_per_tc).to_string(),
                s.blown_up.to_string(),
                format!("{:e}", s.predicted),
                format!("{:e}", s.dt),
            ]
        }),
    )?;
    Ok(vec![runs, summary])
}

/// The largest stable dt of one integrator on a scene, measured against the single-contact limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StableDt {
    pub integrator: Integrator,
    /// The advisor's single-contact limit (s).
    pub single_contact: f64,
    /// The largest stable dt found (s); at least this when `at_least` (the top of the bracket).
    pub measured: f64,
    pub at_least: bool,
    /// Simulated time of every probe (s).
    pub duration: f64,
}

/// Translational and rotational kinetic energy (J).
fn kinetic(s: &Simulation) -> f64 {
    let e = s.energies();
    e.kinetic + e.rotational
}

/// Bisect the largest dt at which `it` runs the scene's initial state for the simulated time
/// `duration` without blowing up, to a relative `tolerance`, between 0.25 and 4 times the
/// single-contact limit dt₁. A probe is unstable when the blow-up check stops it or when its final
/// kinetic energy exceeds 10 × the larger of the initial one and that of the probe at 0.25 dt₁
/// (the time loop's blow-up check alone allows speeds up to 100 × r ω, far beyond a granular
/// flow's). An instability too slow to grow tenfold within `duration` counts as stable: the
/// answer is an upper bound, sharp when the instability grows fast.
pub fn largest_stable(
    scene: &mut dyn Scene,
    it: Integrator,
    duration: f64,
    tolerance: f64,
) -> Result<StableDt, String> {
    let initial = {
        let mut s = scene.simulation().borrow_mut();
        s.prepare().map_err(|e| e.to_string())?;
        s.sync_velocities();
        s.clone()
    };
    let single = {
        let mut s = initial.clone();
        s.integrator = it;
        advisor::stable_dt(&s).ok_or("the scene has no contact to limit dt")?
    };
    let reference = if single > 0.0 { single } else { initial.time_step };
    // the final kinetic energy of a probe at dt, or None if it blew up
    let mut probe = |dt: f64| -> Result<Option<f64>, String> {
        *scene.simulation().borrow_mut() = member_state(&initial, 0, it, dt, duration);
        match scene.advance((duration / dt).ceil() as u64) {
            Ok(()) => Ok(Some(kinetic(&scene.simulation().borrow()))),
            Err(Error::Run(m)) if m.starts_with(BLOW_UP) => Ok(None),
            Err(e) => Err(e.to_string()),
        }
    };
    let (mut lo, mut hi) = (0.25 * reference, 4.0 * reference);
    let base =
        probe(lo)?.ok_or_else(|| format!("{it} blows up even at dt = {lo:e} s (1/4 of the single-contact limit)"))?;
    let allowed = 10.0 * base.max(kinetic(&initial));
    let mut stable = |dt: f64| probe(dt).map(|k| k.is_some_and(|k| k <= allowed));
    let at_least = stable(hi)?;
    if at_least {
        lo = hi;
    } else {
        while hi - lo > tolerance * lo {
            let mid = (lo * hi).sqrt();
            if stable(mid)? {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    *scene.simulation().borrow_mut() = initial;
    Ok(StableDt { integrator: it, single_contact: single, measured: lo, at_least, duration })
}

pub fn write_stability(out: &Path, rows: &[StableDt], coordination: f64) -> Result<PathBuf, String> {
    let header = [
        "integrator",
        "single_contact_dt_s",
        "measured_dt_s",
        "at_least",
        "measured_over_single",
        "simulated_s",
        "coordination",
    ];
    super::write_csv(
        out,
        "scene_stability.csv",
        &header,
        rows.iter().map(|r| {
            vec![
                r.integrator.to_string(),
                format!("{:e}", r.single_contact),
                format!("{:e}", r.measured),
                r.at_least.to_string(),
                format!("{:.4}", r.measured / r.single_contact),
                format!("{:e}", r.duration),
                format!("{coordination:.3}"),
            ]
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observables_are_defaults_ene_columns_or_functions() {
        assert_eq!(Observable::parse("kinetic_energy"), Observable::KineticEnergy);
        assert_eq!(Observable::parse("traKineticEnergy"), Observable::Ene(2));
        assert_eq!(Observable::parse("8"), Observable::Ene(7), "gnuplot's column numbers count from 1");
        assert_eq!(Observable::parse("flow_rate"), Observable::Function("flow_rate".into()));
        for o in Observable::DEFAULTS {
            assert_eq!(Observable::parse(&o.name()), o);
        }
    }

    #[test]
    fn the_window_samples_the_end_of_the_run() {
        let mut sw = SceneSweep::new(1.0);
        sw.samples = 4;
        sw.window = 0.5;
        assert_eq!(sw.sample_steps(100), vec![50, 63, 75, 88, 100]);
        sw.window = 0.0;
        assert_eq!(sw.sample_steps(100), vec![100]);
        sw.window = 1.5;
        assert!(sw.check().unwrap_err().contains("window"));
    }

    #[test]
    fn a_scene_built_in_rust_sweeps_like_the_study() {
        let sim = super::super::free_fall::scene(Integrator::VelocityVerlet, 50.0);
        let mut scene = PlainScene(RefCell::new(sim));
        let mut sw = SceneSweep::new(super::super::free_fall::DURATION * super::super::TC);
        sw.steps_per_tc = vec![10.0, 100.0];
        sw.integrators = vec![Integrator::ExplicitEuler];
        (sw.window, sw.ensemble, sw.observables) = (0.0, 1, vec![Observable::CenterOfMass]);
        let report = sweep(&mut scene, &sw, |_| {}).unwrap();
        // the scene's t_c,min is its species' (258.5 N/m: 4.9988 ms), not the study's 5 ms
        let n = super::super::TC / report.tc_min * 10.0;
        let study = super::super::free_fall::run(Integrator::ExplicitEuler, n).measurements[0].value;
        let run = report.runs.iter().find(|r| r.integrator == Integrator::ExplicitEuler && r.steps_per_tc == 10.0);
        let fall = -run.unwrap().values[0][2];
        assert!((fall / study - 1.0).abs() < 1e-12, "{fall} vs {study}");
        assert!(scene.function("f").unwrap_err().contains("no function f(sim)"));
    }

    #[test]
    fn ensemble_members_differ_by_the_perturbation_only() {
        let mut sim = super::super::free_fall::scene(Integrator::VelocityVerlet, 50.0);
        sim.add_particle(&super::super::particle(Vec3::new(0.1, 0.0, 0.0), Vec3::zeros(), 0.005)).unwrap();
        let a = member_state(&sim, 0, Integrator::Gear5, 1e-4, 1.0);
        let b = member_state(&sim, 1, Integrator::Gear5, 1e-4, 1.0);
        let c = member_state(&sim, 1, Integrator::Gear5, 1e-4, 1.0);
        assert_eq!(a.particles.pos, sim.particles.pos, "member 0 is the initial state");
        assert_eq!(b.particles.pos, c.particles.pos, "a member is reproducible");
        for (x, y) in b.particles.pos.iter().zip(&sim.particles.pos) {
            let d = x - y;
            assert!(d.norm() > 0.0 && d.amax() <= PERTURBATION * 0.005, "{d:?}");
        }
        assert_eq!((a.integrator, a.time_step, a.allow_unstable), (Integrator::Gear5, 1e-4, true));
    }
}
