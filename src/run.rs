//! The time loop (`DPMBase::solve`): outputs at the start of each step, the step phases of
//! [`pipeline`](crate::pipeline) with the callbacks between them, `while t < tmax` with
//! `t += dt`, and a final write of every output.
//!
//! The simulation sits in a `RefCell` so callbacks (Rhai scripts, Rust closures) can borrow it
//! between phases; the loop never holds a borrow while a callback runs. Hooks that are not
//! wanted cost nothing.
//!
//! Before the first step the time-step guard ([`advisor::check_time_step`]) refuses a dt beyond
//! the stability limit (unless `allow_unstable`); during the run [`BlowUpCheck`] stops a run that
//! explodes, with a diagnostic naming the step, the particle, its contacts and a stable dt.

use crate::advisor::{self, BlowUp};
use crate::error::{Error, Result};
use crate::io::OutputWriter;
use crate::math::Vec3;
use crate::pipeline::{Records, SpeedStats};
use crate::simulation::Simulation;
use std::cell::RefCell;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Callbacks between the phases of a step.
pub trait StepHooks {
    /// Whether [`StepHooks::before_step`] must be called (`actionsBeforeTimeStep`).
    fn wants_before_step(&self) -> bool {
        false
    }
    /// After the drift, before the force evaluation.
    fn before_step(&mut self, _sim: &RefCell<Simulation>) -> Result<()> {
        Ok(())
    }
    /// Whether [`StepHooks::after_step`] must be called (`actionsAfterTimeStep`).
    fn wants_after_step(&self) -> bool {
        false
    }
    /// After the force evaluation, before the final kick; `sim.time` is still t_n.
    fn after_step(&mut self, _sim: &RefCell<Simulation>) -> Result<()> {
        Ok(())
    }
}

/// No callbacks.
pub struct NoHooks;
impl StepHooks for NoHooks {}

/// How far to run and what to do on the way.
pub struct RunControl<'a> {
    /// Stop when t ≥ until (default: the simulation's time_max).
    pub until: Option<f64>,
    /// Stop after this many steps.
    pub max_steps: Option<u64>,
    /// Write every output once more at the end (MercuryDPM's `finaliseSolve`); only when the run
    /// reached time_max.
    pub final_write: bool,
    /// Set from outside (Ctrl-C, SIGTERM) to stop after the current step.
    pub stop: Option<Arc<AtomicBool>>,
    /// Write a restart file when the stop flag stops the run (`dem run`); the REPL keeps the
    /// state in memory instead.
    pub restart_on_stop: bool,
    /// Called about every 1/10 s of wall time with the current simulated time.
    pub progress: Option<&'a mut dyn FnMut(f64)>,
    /// Stop with a diagnostic when the run blows up ([`BlowUpCheck`]); on by default. Turn it
    /// off for hooks that put energy in without going through [`Simulation::touch`].
    pub blow_up_check: bool,
}

impl Default for RunControl<'_> {
    fn default() -> Self {
        RunControl {
            until: None,
            max_steps: None,
            final_write: true,
            stop: None,
            restart_on_stop: true,
            progress: None,
            blow_up_check: true,
        }
    }
}

/// Steps between the checks of a decomposed run for a stop signal that any rank saw (each an
/// all-reduce, whose latency a check every step would add to every step).
const STOP_POLL: u64 = 64;

/// Detects a blow-up cheaply. Every step: a scan of the velocities for NaN/∞ and for a runaway
/// speed, faster than 100 × the largest speed the scene can produce (the initial speeds, the
/// walls, free fall over the domain, and r ω of the stiffest contact, the speed that makes the
/// overlap as large as the radius). Every [`BlowUpCheck::ENERGY_EVERY`] steps, if nothing feeds
/// energy in (no moving wall, no moving fixed particle, no negative drag, no periodic boundary
/// along gravity; a script change through [`Simulation::touch`] resets the reference): the total
/// energy E may not exceed E_ref + S (1 + 1/(1 − q²)), where S = K + E_rot + E_el + Σ m|g| 2r_max
/// at the reference and q = min(ω_max dt/2, 0.99) allows for the bounded energy oscillation of
/// a symplectic scheme near its limit (factor 1/(1 − (ω dt)²/4) for velocity Verlet).
pub struct BlowUpCheck {
    epoch: u64,
    closed: bool,
    e_ref: f64,
    allowed: f64,
    ref_step: u64,
    speed_limit2: f64,
    /// Speeds that do not depend on the state: walls, gravity, contact stiffness.
    base_speed: f64,
    factor: f64,
}

impl BlowUpCheck {
    /// Steps between energy checks.
    pub const ENERGY_EVERY: u64 = 128;

    pub fn new(sim: &Simulation) -> Self {
        let advice = advisor::advise(sim);
        let (_, r_max) = sim.radius_range();
        let diag = (sim.domain_max - sim.domain_min).norm();
        let mut base_speed = (2.0 * sim.gravity.norm() * (diag + 4.0 * r_max)).sqrt();
        for w in &sim.walls {
            base_speed = base_speed.max(w.velocity.norm() + w.angular_velocity.norm() * diag);
        }
        let omega = advice.limit.map_or(0.0, |l| l.omega);
        base_speed = base_speed.max(r_max * omega);
        let q = (0.5 * omega * sim.time_step).min(0.99);
        let mut c = BlowUpCheck {
            epoch: sim.external_changes,
            closed: false,
            e_ref: 0.0,
            allowed: 0.0,
            ref_step: sim.steps,
            speed_limit2: 0.0,
            base_speed,
            factor: 1.0 + 1.0 / (1.0 - q * q),
        };
        c.reset(sim);
        c
    }

    /// Take the current state as the reference.
    fn reset(&mut self, sim: &Simulation) {
        self.epoch = sim.external_changes;
        self.ref_step = sim.steps;
        let p = &sim.particles;
        // the particles of this rank (all of a serial run's)
        let own = || (0..p.len()).filter(|&i| !sim.is_ghost(i));
        let v0 = sim.max_over_ranks(own().map(|i| p.vel[i].norm()).fold(0.0, f64::max));
        let v = 100.0 * self.base_speed.max(v0);
        self.speed_limit2 = if v > 0.0 { v * v } else { f64::INFINITY };
        let g = sim.gravity;
        let fixed_moving = sim.any_rank(
            own().any(|i| p.is_fixed(i) && (p.vel[i] != Vec3::zeros() || p.angular_velocity_of(i) != Vec3::zeros())),
        );
        self.closed = !fixed_moving
            && sim.background_drag >= 0.0
            && !sim.walls.iter().any(|w| w.is_moving())
            && !sim.boundaries.iter().any(|b| g[b.axis] != 0.0);
        if self.closed {
            let en = sim.energies_unordered();
            let m_total = sim.sum_over_ranks(own().filter(|&i| !p.is_fixed(i)).map(|i| p.mass[i]).sum());
            let (_, r_max) = sim.radius_range();
            let s = en.kinetic + en.rotational + en.elastic + m_total * g.norm() * 2.0 * r_max;
            self.e_ref = en.total();
            self.allowed = s * self.factor + 1e-9 * en.gravitational.abs() + f64::MIN_POSITIVE;
        }
    }

    /// Whether the energy is checked after the step that ends at `step` (it needs full-step
    /// velocities then).
    pub fn energy_due(&self, step: u64) -> bool {
        self.closed && step.is_multiple_of(Self::ENERGY_EVERY)
    }

    /// Check the state after a step; an error with the diagnostic if it blew up.
    pub fn check(&mut self, sim: &mut Simulation) -> Result<()> {
        if sim.external_changes != self.epoch {
            self.reset(sim);
            return Ok(());
        }
        let p = &sim.particles;
        // the drift pass measured the speeds on its way (half-step velocities); otherwise scan.
        // Only when something is wrong is the particle looked for.
        let speeds = sim.speed_stats().unwrap_or_else(|| SpeedStats {
            max2: p.vel.iter().map(|v| v.norm_squared()).fold(0.0, f64::max),
            sum2: p.vel.iter().map(|v| v.norm_squared()).sum(),
        });
        if !speeds.sum2.is_finite() {
            let i = p.vel.iter().position(|v| !v.norm_squared().is_finite()).unwrap_or(0);
            return Err(report(sim, BlowUp::NotFinite, i));
        }
        if speeds.max2 > self.speed_limit2 {
            let fastest =
                (0..p.len()).max_by(|&a, &b| p.vel[a].norm_squared().total_cmp(&p.vel[b].norm_squared())).unwrap_or(0);
            let what = BlowUp::Runaway { speed: speeds.max2.sqrt(), limit: self.speed_limit2.sqrt() };
            return Err(report(sim, what, fastest));
        }
        if !sim.steps.is_multiple_of(Self::ENERGY_EVERY) {
            return Ok(());
        }
        if let Some(i) = p.pos.iter().position(|x| !crate::math::is_finite(x)) {
            return Err(report(sim, BlowUp::NotFinite, i));
        }
        if self.closed {
            let e = sim.energies_unordered().total();
            if e.is_nan() || e - self.e_ref > self.allowed {
                let slot = (0..p.len())
                    .max_by(|&a, &b| {
                        let ka = p.mass[a] * p.vel[a].norm_squared();
                        let kb = p.mass[b] * p.vel[b].norm_squared();
                        ka.total_cmp(&kb)
                    })
                    .unwrap_or(0);
                let what =
                    BlowUp::EnergyGrowth { from: self.e_ref, to: e, allowed: self.allowed, since_step: self.ref_step };
                return Err(report(sim, what, slot));
            }
        }
        Ok(())
    }
}

/// The diagnostic of a blow-up, with the contacts of the last evaluation.
fn report(sim: &mut Simulation, what: BlowUp, slot: usize) -> Error {
    sim.record_contacts();
    Error::Run(advisor::blow_up_report(sim, what, slot))
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    pub steps: u64,
    pub wall_seconds: f64,
    /// Σ over steps of the number of particles.
    pub particle_steps: f64,
    /// Stopped by the stop flag.
    pub stopped: bool,
    /// The restart file written when the stop flag stopped the run (if `restart_on_stop`).
    pub interrupted: Option<PathBuf>,
    pub reached_end: bool,
}

impl RunSummary {
    pub fn particle_steps_per_second(&self) -> f64 {
        if self.wall_seconds > 0.0 { self.particle_steps / self.wall_seconds } else { 0.0 }
    }
}

/// Run the loop. Errors from callbacks or outputs stop the run; the outputs written so far stay.
pub fn run(
    sim: &RefCell<Simulation>,
    writer: &mut OutputWriter,
    hooks: &mut dyn StepHooks,
    ctl: &mut RunControl,
) -> Result<RunSummary> {
    let start = Instant::now();
    let mut last_report = start;
    {
        let mut s = sim.borrow_mut();
        s.prepare()?;
        if s.steps == 0 {
            s.check_initial_placement()?;
        }
    }
    advisor::check_time_step(&sim.borrow())?;
    let mut watch = ctl.blow_up_check.then(|| BlowUpCheck::new(&sim.borrow()));
    let (before, after) = (hooks.wants_before_step(), hooks.wants_after_step());
    let mut summary = RunSummary::default();
    let t_end = {
        let s = sim.borrow();
        ctl.until.map_or(s.time_max, |u| u.min(s.time_max))
    };
    // without a before_step callback nothing can move between the drift and the force
    // evaluation, so the body and wall forces are computed in the drift's pass
    let fuse = !before;
    // the other threads stay awake until the run returns, unless the output writer's thread
    // needs a core
    let mut keep_awake = {
        let s = sim.borrow();
        s.parallel.over_particles(s.particles.len())
    };
    let mut awake: Option<KeepAwake> = None;
    let result = (|| -> Result<()> {
        let mut stopping;
        loop {
            {
                let mut s = sim.borrow_mut();
                if s.time >= t_end || ctl.max_steps.is_some_and(|m| summary.steps >= m) {
                    summary.reached_end = s.time >= s.time_max;
                    return Ok(());
                }
                writer.write_due(&mut s)?;
                // a run whose saves are written on the writer's thread leaves it the core
                keep_awake &= !writer.writes_in_background();
                if !keep_awake {
                    awake = None;
                } else if awake.is_none() {
                    awake = KeepAwake::start();
                    keep_awake = awake.is_some();
                }
                summary.particle_steps += s.whole_len() as f64;
                s.integrate_before_forces_with(fuse);
            }
            if before {
                hooks.before_step(sim)?;
            }
            {
                // who reads this evaluation's contact records: an output or the energy check
                // after this step, or a before_step callback after the next drift; maybe the
                // after_step callback, a restart file after a stop, or whoever looks at the
                // state the run leaves (frictionless records are then made only if asked,
                // frictional ones now: that evaluation cannot be repeated); else nobody
                let mut s = sim.borrow_mut();
                let next = s.steps + 1;
                // the ranks of a decomposed run stop at the same step, whichever saw the signal:
                // they agree every STOP_POLL steps (a collective each time)
                let signalled = ctl.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed));
                stopping =
                    if s.is_decomposed() { next.is_multiple_of(STOP_POLL) && s.any_rank(signalled) } else { signalled };
                let last = s.time + s.time_step >= t_end || ctl.max_steps.is_some_and(|m| summary.steps + 1 >= m);
                let records = if before || writer.is_due(&s, next) || watch.as_ref().is_some_and(|w| w.energy_due(next))
                {
                    Records::Read
                } else if after || stopping || last {
                    // a restart file after a stop, the state a run leaves, or the callback
                    Records::Maybe
                } else {
                    Records::Unread
                };
                s.compute_forces_with(records);
            }
            if after {
                hooks.after_step(sim)?;
            }
            {
                // the final kick waits for the next drift unless an output needs full-step velocities
                let mut s = sim.borrow_mut();
                let next = s.steps + 1;
                let defer = !writer.is_due(&s, next) && !watch.as_ref().is_some_and(|w| w.energy_due(next));
                s.integrate_after_forces_with(defer);
            }
            summary.steps += 1;
            if let Some(w) = watch.as_mut() {
                w.check(&mut sim.borrow_mut())?;
            }
            // a stop asked for after this step's evaluation is taken at the next step
            if stopping {
                let mut s = sim.borrow_mut();
                s.record_contacts();
                s.sync_velocities();
                summary.stopped = true;
                if ctl.restart_on_stop {
                    summary.interrupted = Some(writer.write_restart_now(&mut s)?);
                }
                return Ok(());
            }
            if summary.steps % 256 == 0
                && let Some(p) = ctl.progress.as_mut()
            {
                let now = Instant::now();
                if now.duration_since(last_report).as_secs_f64() > 0.1 {
                    last_report = now;
                    p(sim.borrow().time);
                }
            }
        }
    })();
    // the steps are over: the other threads leave (and are idle when the run returns)
    if let Some(k) = awake.take() {
        k.finish();
    }
    // whatever happened, leave full-step velocities behind and the outputs complete
    let synced = match sim.try_borrow_mut() {
        Ok(mut s) => {
            s.record_contacts();
            s.sync_velocities();
            writer.sync(&mut s)
        }
        Err(_) => Ok(()),
    };
    result?;
    synced?;
    if summary.reached_end && ctl.final_write {
        writer.write_final(&mut sim.borrow_mut())?;
    }
    summary.wall_seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// Keeps the pool's other threads looking for work during a run's steps, so the parallel passes
/// of a step find them awake. A rayon worker without work yields 34 times (~8 µs here) and then
/// sleeps until a new job wakes it; a step of settle-64000 has serial stretches longer than
/// that between its passes (the wall pass, the neighbour build's bookkeeping, a pass's uneven
/// end), and the woken worker joins the next pass late: over 10000 steps on two threads the
/// pair pass took 2.19 s with the workers kept awake against 2.47–2.57 s without, the particle
/// pass 1.69 s against 1.75–1.94 s. On every thread but the loop's, a job runs whatever work it
/// can steal (`rayon::yield_now`) until it is stopped, yielding its core when there is none
/// (inside a pass, [`crate::parallel::join`] keeps the waiting side awake the same way).
/// Only for scenes large enough for the parallel passes
/// ([`crate::simulation::Parallelism::min_particles`]), and not in a run whose saves are written
/// on the output writer's thread, which needs the core: with .data and VTU saves every 200 steps
/// of settle-8000 the run took 1.55–1.59 s with it against 1.29–1.32 s without.
struct KeepAwake {
    done: Arc<AtomicBool>,
    /// Threads inside the loop.
    live: Arc<AtomicUsize>,
}

impl KeepAwake {
    /// Start where the loop runs in a pool of several threads; stops when dropped.
    fn start() -> Option<Self> {
        let here = rayon::current_thread_index()?;
        if rayon::current_num_threads() < 2 {
            return None;
        }
        let (done, live) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicUsize::new(0)));
        let (stop, count) = (done.clone(), live.clone());
        rayon::spawn_broadcast(move |ctx| {
            // the loop's own thread must not stay here: the run could never end
            if ctx.index() == here {
                return;
            }
            count.fetch_add(1, Ordering::AcqRel);
            while !stop.load(Ordering::Acquire) {
                crate::parallel::stay_awake();
            }
            count.fetch_sub(1, Ordering::AcqRel);
        });
        Some(KeepAwake { done, live })
    }

    /// Stop, and return once every thread has left the loop: the pool is idle after a run.
    fn finish(self) {
        self.done.store(true, Ordering::Release);
        while self.live.load(Ordering::Acquire) > 0 {
            std::thread::yield_now();
        }
    }
}

impl Drop for KeepAwake {
    /// Stop without waiting: a thread whose core the output writer has taken leaves the loop
    /// when it runs again (waiting for it could take a scheduler's time slice).
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_other_threads_run_stolen_work_while_kept_awake_and_are_free_after() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let keep = KeepAwake::start().expect("two threads in a pool");
            let t0 = Instant::now();
            while keep.live.load(Ordering::Acquire) == 0 {
                assert!(t0.elapsed().as_secs() < 10, "the other thread never started keeping awake");
                std::thread::yield_now();
            }
            // a half that waits for the other: the kept thread must take the other
            let go = AtomicBool::new(false);
            rayon::join(
                || {
                    while !go.load(Ordering::Acquire) {
                        assert!(t0.elapsed().as_secs() < 20, "the kept thread took no work");
                        std::thread::yield_now();
                    }
                },
                || go.store(true, Ordering::Release),
            );
            // finishing returns only once the other thread has left
            let live = keep.live.clone();
            keep.finish();
            assert_eq!(live.load(Ordering::Acquire), 0);
        });
        // nothing to keep awake on one thread
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert!(one.install(KeepAwake::start).is_none());
        // outside a pool, no loop thread to leave out
        assert!(KeepAwake::start().is_none());
    }
}
