//! The advisor and the time-step guard: what the contacts of a scene need from dt.
//!
//! For every species pair and every species-wall pair, at the real particle masses (the
//! smallest and the largest of each species: the contact types of [`crate::timestep`]), the
//! advisor evaluates the linear contact with MercuryDPM's mass convention M = 2 m₁m₂/(m₁+m₂)
//! (M = 2m against a wall or a fixed particle):
//!
//! * collision time t_c = π/√(k/(M/2) − (γ/M)²) and restitution e = exp(−(γ/M) t_c);
//! * the oscillator of the contact, ω = √(k/m_eff) and ζ = γ/(2√(k m_eff)) with m_eff = M/2,
//!   and the largest stable dt = h_c(ζ)/ω of the chosen integrator
//!   ([`Integrator::stability_limit`]; velocity Verlet: h_c = 2(√(1+ζ²) − ζ));
//! * with friction, the sliding spring too: ω_t = √(k_t c), ζ_t = γ_t √c/(2√k_t) with the
//!   compliance c = 1/m₁ + 1/m₂ + r₁²/I₁ + r₂²/I₂ (the terms of a wall are 0; the r²/I terms only
//!   when rotation is integrated).
//!
//! Everything here is a pure function of a [`Simulation`]; the command line prints
//! [`Advice::lines`]. [`check_time_step`] is the guard: it refuses a dt beyond the stability
//! limit unless [`Simulation::allow_unstable`] is set. The limit is for one contact at a time:
//! a particle pressed by Z contacts at once is up to √Z stiffer, which the blow-up check of the
//! time loop catches ([`blow_up_report`] says what to do).

use crate::error::{Error, Result};
use crate::integrator::Integrator;
use crate::math::Vec3;
use crate::simulation::{Model, Simulation};
use crate::species::{ContactParams, collision_mass};
use crate::study::accuracy;
use crate::timestep::{Collision, tc_min};
use std::fmt::Write;

/// A spring of one contact type at one mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spring {
    /// ω = √(k/m_eff) (rad/s).
    pub omega: f64,
    /// Damping ratio ζ = γ/(2√(k m_eff)).
    pub zeta: f64,
    /// Largest stable ω·dt for the integrator.
    pub h_limit: f64,
    /// Largest stable dt = h_limit/ω (s); 0: unstable at any dt, ∞: no spring.
    pub dt_limit: f64,
}

/// One contact type evaluated at one harmonic-mean mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassCase {
    /// The particle masses (m₂ = 0 against a wall or a fixed particle).
    pub m1: f64,
    pub m2: f64,
    /// MercuryDPM's harmonic-mean mass M = 2 m₁m₂/(m₁+m₂), or 2m₁ against a wall.
    pub mass: f64,
    /// Collision time and restitution; `None` when the contact is overdamped (or has no spring).
    pub tc: Option<f64>,
    pub restitution: Option<f64>,
    pub normal: Spring,
    /// The sliding spring, where friction acts.
    pub tangential: Option<Spring>,
}

impl MassCase {
    /// The smaller stable dt of the normal and the tangential spring.
    pub fn dt_limit(&self) -> (f64, &'static str, Spring) {
        match self.tangential {
            Some(t) if t.dt_limit < self.normal.dt_limit => (t.dt_limit, "sliding spring", t),
            _ => (self.normal.dt_limit, "normal spring", self.normal),
        }
    }
}

/// A contact type of the scene ([`Collision`]), evaluated at its smallest and largest masses.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactType {
    pub collision: Collision,
    pub smallest: MassCase,
    pub largest: MassCase,
}

impl ContactType {
    /// "species 0 – species 1", "species 0 – wall (species 2)", "species 0 – fixed species 1".
    pub fn label(&self) -> String {
        self.collision.label()
    }

    fn cases(&self) -> [&MassCase; 2] {
        [&self.smallest, &self.largest]
    }
}

/// The stability limit of a scene: its stiffest contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Largest stable dt (s).
    pub dt: f64,
    /// Index into [`Advice::contacts`].
    pub contact: usize,
    /// "normal spring" or "sliding spring".
    pub spring: &'static str,
    pub omega: f64,
    pub zeta: f64,
    pub h_limit: f64,
}

/// How dt compares with what the contacts need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// dt ≤ t_c,min/10 and within the stability limit.
    Fine,
    /// Stable, but dt > t_c,min/10 (fewer than 10 steps per collision).
    Coarse,
    /// Beyond the stability limit of the stiffest contact.
    Unstable,
}

/// What the scene-minimal model leaves out, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelReport {
    pub model: Model,
    pub forced_full: bool,
    /// One entry per part switched off, e.g. "rotation (no friction)".
    pub off: Vec<String>,
}

impl ModelReport {
    /// The one line `dem run` prints.
    pub fn line(&self) -> String {
        if self.forced_full {
            return "model: full (forced): friction kernel with tangential history, rotation, orientations, periodic images"
                .to_string();
        }
        if self.off.is_empty() {
            "model: full (friction with rolling and torsion, rotation, orientations and periodic images all needed)"
                .to_string()
        } else {
            format!("model: switched off {}", self.off.join(", "))
        }
    }
}

/// Everything the advisor found.
#[derive(Clone, Debug, PartialEq)]
pub struct Advice {
    pub integrator: Integrator,
    /// The time step it was judged for (resolved if `"auto"`; 0 if that failed).
    pub time_step: f64,
    pub contacts: Vec<ContactType>,
    /// Smallest collision time and the index of its contact type.
    pub tc_min: Option<(f64, usize)>,
    pub limit: Option<Limit>,
    /// The time step `sim.accuracy` chose, when it is set and could be met.
    pub accuracy: Option<accuracy::Choice>,
    pub model: ModelReport,
}

/// r²/I for the particle dimension (I = 2/5 m r² for spheres, 1/2 m r² for discs), kg⁻¹.
fn r2_over_i(sim: &Simulation, m: f64) -> f64 {
    let kappa = if sim.particle_dimensions == 3 { 0.4 } else { 0.5 };
    1.0 / (kappa * m)
}

fn spring(it_limit: impl Fn(f64) -> f64, k: f64, g: f64, m_eff: f64) -> Spring {
    if k <= 0.0 || m_eff <= 0.0 || !m_eff.is_finite() {
        return Spring { omega: 0.0, zeta: 0.0, h_limit: f64::INFINITY, dt_limit: f64::INFINITY };
    }
    let omega = (k / m_eff).sqrt();
    let zeta = g / (2.0 * (k * m_eff).sqrt());
    let h_limit = it_limit(zeta);
    Spring { omega, zeta, h_limit, dt_limit: h_limit / omega }
}

/// Evaluate a contact of law `law` between masses m₁ and m₂ (m₂ = 0: a wall) for the integrator,
/// particle dimension and rotation of `sim`.
pub fn mass_case(sim: &Simulation, law: &ContactParams, m1: f64, m2: f64) -> MassCase {
    let it = sim.integrator;
    let mass = collision_mass(m1, m2);
    let (k, g) = law.effective_normal(mass);
    let normal = spring(|z| it.stability_limit(z), k, g, 0.5 * mass);
    let tangential = (law.has_friction() && law.sliding_friction != 0.0 && law.sliding_stiffness > 0.0).then(|| {
        let rotation = sim.species.uses_rotation();
        let mut c = 1.0 / m1;
        if rotation {
            c += r2_over_i(sim, m1);
        }
        if m2 > 0.0 {
            c += 1.0 / m2;
            if rotation {
                c += r2_over_i(sim, m2);
            }
        }
        spring(|z| it.tangential_stability_limit(z), law.sliding_stiffness, law.sliding_dissipation, 1.0 / c)
    });
    MassCase {
        m1,
        m2,
        mass,
        tc: law.collision_time(mass).ok(),
        restitution: law.restitution(mass).ok(),
        normal,
        tangential,
    }
}

/// Evaluate every contact type of the scene and the model.
pub fn advise(sim: &Simulation) -> Advice {
    let contacts = contact_types(sim);
    let tc_min = tc_min(contacts.iter().map(|c| &c.collision));
    let limit = stability_limit(&contacts);
    let accuracy = if sim.time_step_auto { sim.accuracy.and_then(|a| accuracy::choose(sim, a).ok()) } else { None };
    let time_step = match (&accuracy, sim.time_step_auto) {
        (Some(c), _) => c.dt,
        (None, true) if sim.accuracy.is_none() => tc_min.map_or(0.0, |(t, _)| t / 50.0),
        (None, true) => 0.0,
        (None, false) => sim.time_step,
    };
    Advice { integrator: sim.integrator, time_step, contacts, tc_min, limit, accuracy, model: model_report(sim) }
}

/// The largest stable dt of the scene's stiffest contact for its integrator (s), if it has one.
pub fn stable_dt(sim: &Simulation) -> Option<f64> {
    stability_limit(&contact_types(sim)).map(|l| l.dt)
}

/// Every contact type of the scene, evaluated at its smallest and largest masses.
fn contact_types(sim: &Simulation) -> Vec<ContactType> {
    sim.collisions()
        .into_iter()
        .map(|c| ContactType {
            smallest: mass_case(sim, &c.law, c.smallest.0, c.smallest.1),
            largest: mass_case(sim, &c.law, c.largest.0, c.largest.1),
            collision: c,
        })
        .collect()
}

/// The stiffest spring of `contacts`: the smallest stable dt.
fn stability_limit(contacts: &[ContactType]) -> Option<Limit> {
    let mut limit: Option<Limit> = None;
    for (i, c) in contacts.iter().enumerate() {
        for case in c.cases() {
            let (dt, spring, s) = case.dt_limit();
            if dt.is_finite() && limit.is_none_or(|l| dt < l.dt) {
                limit = Some(Limit { dt, contact: i, spring, omega: s.omega, zeta: s.zeta, h_limit: s.h_limit });
            }
        }
    }
    limit
}

impl Advice {
    pub fn verdict(&self) -> Verdict {
        let dt = self.time_step;
        if self.limit.is_some_and(|l| dt > l.dt) {
            Verdict::Unstable
        } else if self.tc_min.is_some_and(|(t, _)| dt > t / 10.0 * (1.0 + 1e-12)) {
            Verdict::Coarse
        } else {
            Verdict::Fine
        }
    }

    /// The report `dem run` prints before a run.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !self.contacts.is_empty() {
            out.push("contacts (real masses; M = 2 m1 m2/(m1+m2), 2m on a wall):".to_string());
        }
        for c in &self.contacts {
            let mut l = format!("  {}: ", c.label());
            let one = |m: &MassCase| match (m.tc, m.restitution) {
                (Some(t), Some(e)) => format!("tc = {}, e = {e:.5}", fmt_time(t)),
                _ => "overdamped (no collision time)".to_string(),
            };
            if c.smallest.mass == c.largest.mass {
                let _ = write!(l, "{} (M = {:.4e} kg)", one(&c.smallest), c.smallest.mass);
            } else {
                let _ = write!(
                    l,
                    "{} at the smallest masses (M = {:.4e} kg), {} at the largest (M = {:.4e} kg)",
                    one(&c.smallest),
                    c.smallest.mass,
                    one(&c.largest),
                    c.largest.mass
                );
            }
            out.push(l);
        }
        let dt = self.time_step;
        let mut l = format!("time step: dt = {dt:e} s");
        if let Some((t, i)) = self.tc_min {
            let _ = write!(l, " = tc_min/{:.4} (tc_min = {}, {})", t / dt, fmt_time(t), self.contacts[i].label());
        }
        out.push(l);
        if let Some(c) = &self.accuracy {
            out.push(c.line());
        }
        if let Some(lim) = self.limit {
            out.push(format!(
                "stability ({}): dt < {} for the stiffest contact, {} ({}): omega*dt = {:.4} of {:.4} (zeta = {:.4})",
                self.integrator,
                if lim.dt > 0.0 { format!("{:.4e} s", lim.dt) } else { "0 (unstable at any dt)".to_string() },
                self.contacts[lim.contact].label(),
                lim.spring,
                lim.omega * dt,
                lim.h_limit,
                lim.zeta
            ));
        }
        out.push(self.model.line());
        out
    }

    /// The warning for [`Verdict::Coarse`] (and a reminder for [`Verdict::Unstable`]).
    pub fn warning(&self) -> Option<String> {
        let (t, i) = self.tc_min?;
        match self.verdict() {
            Verdict::Fine => None,
            Verdict::Coarse => Some(format!(
                "warning: dt = {:e} s is more than tc/10 = {:e} s of {}: fewer than 10 steps per collision \
                 (dem advises tc/50 = {:e} s, sim.time_step = \"auto\")",
                self.time_step,
                t / 10.0,
                self.contacts[i].label(),
                t / 50.0
            )),
            Verdict::Unstable => Some(format!("warning: {}", self.unstable_message())),
        }
    }

    /// Why dt is beyond the stability limit, and what would be stable.
    pub fn unstable_message(&self) -> String {
        let Some(lim) = self.limit else { return String::new() };
        let c = &self.contacts[lim.contact];
        let mut m = format!(
            "time_step {:e} s is beyond the stability limit of {} for the stiffest contact, {} ({}): ",
            self.time_step,
            self.integrator,
            c.label(),
            lim.spring
        );
        if lim.dt == 0.0 {
            let _ = write!(
                m,
                "{} is unstable at any dt for an undamped contact (zeta = {:.3}; its energy grows by 1 + (omega*dt)^2 per step)",
                self.integrator, lim.zeta
            );
        } else {
            let _ = write!(
                m,
                "omega*dt = {:.4} > {:.4} (omega = {:.4e} rad/s, zeta = {:.4}), so dt must be below {:.4e} s",
                lim.omega * self.time_step,
                lim.h_limit,
                lim.omega,
                lim.zeta,
                lim.dt
            );
        }
        if let Some((t, _)) = self.tc_min {
            let _ = write!(m, "; dem advises dt = tc_min/50 = {:.4e} s (sim.time_step = \"auto\")", t / 50.0);
        }
        m
    }
}

/// A time with 4 decimals, in ms (µs below 1 ms).
fn fmt_time(t: f64) -> String {
    if t >= 1e-3 { format!("{:.4} ms", t * 1e3) } else { format!("{:.4} µs", t * 1e6) }
}

/// The guard: an error if dt is beyond the stability limit of the stiffest contact, unless
/// [`Simulation::allow_unstable`] is set. Returns the advice either way.
pub fn check_time_step(sim: &Simulation) -> Result<Advice> {
    let advice = advise(sim);
    if advice.verdict() == Verdict::Unstable && !sim.allow_unstable {
        return Err(Error::Run(format!(
            "{}. Run with --allow-unstable (or sim.allow_unstable = true) to go ahead anyway.",
            advice.unstable_message()
        )));
    }
    Ok(advice)
}

/// What the scene-minimal model switches off, compared with the full model.
pub fn model_report(sim: &Simulation) -> ModelReport {
    let model = sim.decide_model();
    let mut off = Vec::new();
    if sim.force_full_model {
        return ModelReport { model, forced_full: true, off };
    }
    if !model.friction {
        off.push("tangential springs and their history (mu = 0 for every species pair)".to_string());
    } else if !model.rolling {
        off.push("rolling and torsion springs (no species pair has rolling or torsion friction)".to_string());
    }
    if !model.rotation {
        off.push(
            if sim.species.uses_rotation() {
                "rotation (no friction and no particle spins)"
            } else {
                "rotation (no friction species)"
            }
            .to_string(),
        );
    }
    if model.rotation && !model.orientation {
        off.push("orientations (no output file writes them and no callback can read them)".to_string());
    }
    if !model.periodic {
        off.push("periodic images (no periodic boundary)".to_string());
    }
    let p = &sim.particles;
    if p.len() < 2 {
        off.push(format!("the pair search ({} particle{})", p.len(), if p.len() == 1 { "" } else { "s" }));
    } else if p.pos.iter().all(|x| x.z == p.pos[0].z) {
        off.push("the third dimension of the cell grid (all particles at one z: 9-cell 2D stencil)".to_string());
    }
    ModelReport { model, forced_full: false, off }
}

/// Why the blow-up check stopped a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BlowUp {
    /// A position or velocity is NaN or infinite.
    NotFinite,
    /// Faster than any speed the scene can produce (m/s).
    Runaway { speed: f64, limit: f64 },
    /// The total energy grew by more than the scene could release, with nothing feeding energy
    /// in (J).
    EnergyGrowth { from: f64, to: f64, allowed: f64, since_step: u64 },
}

/// How the diagnostic of a blow-up ([`blow_up_report`]) begins.
pub const BLOW_UP: &str = "blow-up at step";

/// The diagnostic of a blow-up at particle storage slot `slot`: the step, the particle, its
/// contacts in the last force evaluation, and the dt that would be stable.
pub fn blow_up_report(sim: &Simulation, what: BlowUp, slot: usize) -> String {
    let p = &sim.particles;
    let mut m = format!("{BLOW_UP} {} (t = {:e} s): ", sim.steps, sim.time);
    let id = p.id.get(slot).copied().unwrap_or(0);
    match what {
        BlowUp::NotFinite => {
            let _ = write!(m, "particle {id} has a non-finite position or velocity");
        }
        BlowUp::Runaway { speed, limit } => {
            let _ = write!(
                m,
                "particle {id} moves at {speed:.4e} m/s, beyond any speed this scene can produce ({limit:.4e} m/s)"
            );
        }
        BlowUp::EnergyGrowth { from, to, allowed, since_step } => {
            let _ = write!(
                m,
                "the total energy grew from {from:.6e} J (step {since_step}) to {to:.6e} J, more than the {allowed:.4e} J \
                 the scene can hold, with nothing feeding energy in; particle {id} has the largest kinetic energy"
            );
        }
    }
    if slot < p.len() {
        let v = p.vel[slot];
        let x = p.pos[slot];
        let _ = write!(m, ". Particle {id}: position ({:e}, {:e}, {:e}), speed {:e} m/s", x.x, x.y, x.z, v.norm());
    }
    let contacts = contacts_of(sim, slot);
    if contacts.is_empty() {
        m.push_str("; no contact in the last force evaluation");
    } else {
        let _ = write!(m, "; its contacts: {}", contacts.join(", "));
    }
    let advice = advise(sim);
    let z = contacts.len().max(1) as f64;
    if let Some(lim) = advice.limit {
        let c = advice.contacts[lim.contact].label();
        if sim.time_step > lim.dt {
            let _ = write!(
                m,
                ". dt = {:e} s is beyond the stability limit {:.4e} s of {} for {c} ({})",
                sim.time_step, lim.dt, sim.integrator, lim.spring
            );
        } else {
            let _ = write!(
                m,
                ". dt = {:e} s is within the single-contact limit {:.4e} s of {} ({c}), but {} simultaneous contacts \
                 stiffen a particle up to sqrt({}) times: try dt < {:.4e} s",
                sim.time_step,
                lim.dt,
                sim.integrator,
                contacts.len(),
                contacts.len(),
                lim.dt / z.sqrt()
            );
        }
    }
    if let Some((t, _)) = advice.tc_min {
        let _ = write!(m, "; a stable choice: dt = tc_min/50 = {:.4e} s (sim.time_step = \"auto\")", t / 50.0);
    }
    m
}

/// The contacts of storage slot `slot` in the last force evaluation, described.
fn contacts_of(sim: &Simulation, slot: usize) -> Vec<String> {
    let p = &sim.particles;
    let c = &sim.contacts;
    let mut out = Vec::new();
    let r = p.radius.get(slot).copied().unwrap_or(0.0);
    let mi = crate::boundary::MinImage::from_boundaries(&sim.boundaries);
    for (k, pr) in c.neighbors.pairs.iter().enumerate() {
        let (a, b) = (pr[0] as usize, pr[1] as usize);
        if !(c.pair_touch.get(k).copied().unwrap_or(false) && (a == slot || b == slot)) || a >= p.len() || b >= p.len()
        {
            continue;
        }
        let other = if a == slot { b } else { a };
        let mut d: Vec3 = p.pos[a] - p.pos[b];
        mi.apply(&mut d);
        let overlap = p.radius[a] + p.radius[b] - d.norm();
        out.push(format!("particle {} (overlap {overlap:.4e} m = {:.3} r)", p.id[other], overlap / r));
    }
    for wc in c.wall_contacts.iter().filter(|w| w.particle as usize == slot) {
        out.push(format!("wall {} (overlap {:.4e} m = {:.3} r)", wc.wall, wc.overlap, wc.overlap / r));
    }
    out
}
