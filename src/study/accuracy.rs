//! A time step chosen by accuracy: `sim.accuracy = 1e-3` (or `dem run --accuracy 1e-3`).
//!
//! The error model is the study's single contact, measured: for an integrator and a contact of
//! damping ratio ζ, the head-on wall impact of [`super::normal_wall`] with the same ζ (restitution
//! e = exp(−πζ/√(1 − ζ²)); every linear spring-dashpot impact with the same ζ and the same
//! t_c/dt is the same dimensionless problem) gives the relative errors of the restitution and of
//! the contact time, the worst over [`PHASES`] contact-onset and [`EXITS`] contact-exit phases
//! (times an allowance for the phases between the samples, [`ALLOWANCE`]). For a contact with sliding
//! friction the absolute error of the tangential restitution of the study's sticking oblique
//! impact ([`super::oblique::stick_error`], k_t = 2/7 k, e = 1: the first-order sliding spring
//! that limits Gear) is added to the prediction, at the same t_c/dt.
//!
//! For every contact type of the scene (at its smallest and largest masses) the smallest t_c/dt =
//! N whose predicted errors all stay at or below the target is found (doubling from N = 4, then a
//! geometric bisection to 1 %, then N is raised by 5 % until the errors at N, 1.05 N and 1.1 N all
//! meet the target, since the worst-phase error is not strictly monotonic in N), and dt = t_c/N;
//! the scene's dt is the smallest over the contact types, capped at 0.9 × the single-contact
//! stability limit. The measurements are memoised per (integrator, ζ, friction, target).

use super::{normal_wall, oblique};
use crate::advisor::mass_case;
use crate::error::{Error, Result};
use crate::integrator::Integrator;
use crate::simulation::Simulation;
use std::sync::Mutex;

/// Onset phases of the model: φ = (k + ½)/PHASES.
pub const PHASES: usize = 8;
/// Exit phases of the model (see [`predict`]).
pub const EXITS: usize = 8;
/// The sampled worst errors are multiplied by this. Between its jumps an impact's error is close
/// to linear in each phase, so the largest of samples 1/P apart can fall short of the true worst
/// by up to half a spacing's change: 1/(2P) of the range for the onset, 1/(2E) for the exit.
pub const ALLOWANCE: f64 = 1.0 + 0.5 / PHASES as f64 + 0.5 / EXITS as f64;
/// The largest t_c/dt the chooser considers.
pub const MAX_STEPS_PER_TC: f64 = 20_000.0;

/// Predicted worst errors at one t_c/dt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    pub steps_per_tc: f64,
    /// Relative error of the restitution coefficient.
    pub restitution: f64,
    /// Relative error of the contact time.
    pub contact_time: f64,
    /// Absolute error of the sticking tangential restitution (frictional contacts).
    pub tangential: Option<f64>,
}

impl Prediction {
    pub fn worst(&self) -> f64 {
        self.restitution.max(self.contact_time).max(self.tangential.unwrap_or(0.0))
    }
}

/// The predicted errors of `it` at t_c/dt = `n` for a contact of damping ratio ζ < 1: the worst
/// over [`PHASES`] onset phases and [`EXITS`] exit phases times [`ALLOWANCE`] (a NaN, an impact that did not end,
/// counts as infinitely wrong). The exit phase is where in its step the contact ends: at t_c/dt
/// = n it follows from the onset phase and the fractional part of n, so it is varied by
/// measuring at n − j/EXITS, j = 0 … EXITS − 1 (a coarser dt by less than one step per contact).
/// Varying the onset alone at a whole n ties the exit to the onset and can miss the worst case
/// by orders of magnitude (Gear: restitution error 4.4·10⁻⁴ at t_c/dt = 10, 3.2·10⁻² at 9.5).
pub fn predict(it: Integrator, zeta: f64, friction: bool, n: f64) -> Prediction {
    let e = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    let worst = |a: f64, b: f64| if b.is_nan() { f64::INFINITY } else { a.max(b) };
    let (mut re, mut tc, mut beta) = (0.0f64, 0.0f64, 0.0f64);
    for j in 0..EXITS {
        let nj = n - j as f64 / EXITS as f64;
        for k in 0..PHASES {
            let phase = (k as f64 + 0.5) / PHASES as f64;
            let out = normal_wall::run_with(it, nj, phase, e);
            re = worst(re, out.measurements[0].error);
            tc = worst(tc, out.measurements[1].error);
            if friction {
                beta = worst(beta, oblique::stick_error(it, nj, phase));
            }
        }
    }
    let a = ALLOWANCE;
    Prediction { steps_per_tc: n, restitution: re * a, contact_time: tc * a, tangential: friction.then_some(beta * a) }
}

/// The smallest t_c/dt whose predicted errors stay at or below `target` (see the module doc).
pub fn steps_per_tc(it: Integrator, zeta: f64, friction: bool, target: f64) -> Result<Prediction> {
    type Key = (Integrator, u64, bool, u64);
    static MEMO: Mutex<Vec<(Key, Prediction)>> = Mutex::new(Vec::new());
    let key = (it, zeta.to_bits(), friction, target.to_bits());
    if let Some((_, p)) =
        MEMO.lock().map_err(|_| Error::Run("accuracy model: lock poisoned".into()))?.iter().find(|(k, _)| *k == key)
    {
        return Ok(*p);
    }
    let ok = |n: f64| predict(it, zeta, friction, n).worst() <= target;
    let mut hi = 4.0;
    while !ok(hi) {
        hi *= 2.0;
        if hi > MAX_STEPS_PER_TC {
            let p = predict(it, zeta, friction, MAX_STEPS_PER_TC);
            return Err(Error::invalid(
                "accuracy",
                format!(
                    "{target:e} is not reached by {it} within t_c/dt = {MAX_STEPS_PER_TC} (zeta = {zeta:.4}): predicted worst \
                     errors there: restitution {:.2e}, contact time {:.2e}{}; choose a larger target or another integrator",
                    p.restitution,
                    p.contact_time,
                    p.tangential.map_or(String::new(), |b| format!(", sticking tangential restitution {b:.2e}"))
                ),
            ));
        }
    }
    let mut lo = hi / 2.0;
    if hi > 4.0 {
        while hi / lo > 1.01 {
            let mid = (lo * hi).sqrt();
            if ok(mid) { hi = mid } else { lo = mid }
        }
    }
    while !(ok(hi) && ok(hi * 1.05) && ok(hi * 1.1)) && hi < MAX_STEPS_PER_TC {
        hi *= 1.05;
    }
    let p = predict(it, zeta, friction, hi);
    MEMO.lock().map_err(|_| Error::Run("accuracy model: lock poisoned".into()))?.push((key, p));
    Ok(p)
}

/// The time step an accuracy target chooses for a scene, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    pub target: f64,
    pub integrator: Integrator,
    pub dt: f64,
    /// The contact type that sets dt, its collision time and damping ratio.
    pub contact: String,
    pub tc: f64,
    pub zeta: f64,
    /// The prediction at that contact's t_c/dt.
    pub prediction: Prediction,
    /// dt was lowered to 0.9 × the single-contact stability limit.
    pub stability_capped: bool,
}

impl Choice {
    /// What `dem run` prints: the prediction, its basis and dt.
    pub fn line(&self) -> String {
        let p = &self.prediction;
        format!(
            "accuracy {:e}: dt = {:.4e} s = tc/{:.1} of {} (tc = {:.4e} s, zeta = {:.4}); predicted worst errors over \
             {PHASES} x {EXITS} onset and exit phases (x {ALLOWANCE}): restitution {:.2e}, contact time {:.2e}{} (basis: {}'s measured single-contact \
             impact at this zeta{}){}",
            self.target,
            self.dt,
            self.tc / self.dt,
            self.contact,
            self.tc,
            self.zeta,
            p.restitution,
            p.contact_time,
            p.tangential.map_or(String::new(), |b| format!(", sticking tangential restitution {b:.2e}")),
            self.integrator,
            if p.tangential.is_some() { " and the study's sticking oblique impact" } else { "" },
            if self.stability_capped { "; lowered to 0.9 x the single-contact stability limit" } else { "" }
        )
    }
}

/// The dt of `sim.accuracy = target`: every contact type of the scene at its smallest and
/// largest masses, the smallest dt; an error for a target that is not a positive number, a scene
/// without contacts, an overdamped contact, or a target the model cannot reach.
pub fn choose(sim: &Simulation, target: f64) -> Result<Choice> {
    if !(target > 0.0 && target < 1.0) {
        return Err(Error::invalid("accuracy", format!("must be a relative error in (0, 1), got {target}")));
    }
    let it = sim.integrator;
    let mut best: Option<Choice> = None;
    for c in sim.collisions() {
        for (m1, m2) in [c.smallest, c.largest] {
            let case = mass_case(sim, &c.law, m1, m2);
            let Some(tc) = case.tc else {
                return Err(Error::invalid(
                    "accuracy",
                    format!(
                        "cannot predict the errors of {}: overdamped (no collision time); set a time step instead",
                        c.label()
                    ),
                ));
            };
            let friction = case.tangential.is_some();
            let zeta = case.normal.zeta;
            let p = steps_per_tc(it, zeta, friction, target)?;
            let dt = tc / p.steps_per_tc;
            if best.as_ref().is_none_or(|b| dt < b.dt) {
                best = Some(Choice {
                    target,
                    integrator: it,
                    dt,
                    contact: c.label(),
                    tc,
                    zeta,
                    prediction: p,
                    stability_capped: false,
                });
            }
        }
    }
    let mut choice = best.ok_or_else(|| {
        Error::invalid(
            "accuracy",
            "needs particles (with a species of positive density): the errors follow from their contacts",
        )
    })?;
    if let Some(limit) = crate::advisor::stable_dt(sim)
        && limit > 0.0
        && choice.dt > 0.9 * limit
    {
        choice.dt = 0.9 * limit;
        choice.stability_capped = true;
    }
    Ok(choice)
}
