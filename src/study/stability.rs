//! The largest stable ω·dt of every integrator, found numerically with the engine and compared
//! with [`Integrator::stability_limit`]; and the energy growth of explicit Euler.
//!
//! Test bed: the [`oscillator`] scene, a particle between two walls that
//! touch it, so the contact force −k x − γ v is linear for every displacement and never opens.
//! At a given h = ω dt the growth factor per step ρ is measured from the largest displacement in
//! two windows of the run ([`growth_factor`]); h is unstable when ρ > 1 + 10⁻⁸ (or the run
//! overflows). The limit is bisected between a stable and an unstable h. A weakly unstable scheme
//! (Gear without damping: ρ − 1 ≈ 10⁻⁷ just past the edge) is resolved by that threshold, not by
//! waiting for the amplitude to explode.

use super::oscillator;
use crate::integrator::Integrator;
use std::path::{Path, PathBuf};

/// ω of the test bed (rad/s).
pub const OMEGA: f64 = 1000.0;
/// Damping ratios of the comparison (0.0407 is e = 0.88).
pub const ZETAS: [f64; 5] = [0.0, 0.02, 0.0407, 0.2, 0.5];

/// A measured limit next to theory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitRow {
    pub integrator: Integrator,
    pub zeta: f64,
    pub measured: f64,
    pub theory: f64,
}

impl LimitRow {
    /// |measured − theory|/theory (absolute where theory is 0).
    pub fn deviation(&self) -> f64 {
        if self.theory > 0.0 { ((self.measured - self.theory) / self.theory).abs() } else { self.measured.abs() }
    }
}

/// Explicit Euler's energy growth per step without damping, measured and 1 + h².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrowthRow {
    pub h: f64,
    pub measured: f64,
    pub theory: f64,
}

/// Growth factor per step of the oscillation at h = ω dt and damping ζ, over `steps` steps: the
/// ratio of the largest |x| in the windows [0.2, 0.4) and [0.8, 1) of the run, to the power
/// 1/(0.6 steps). (The maximum over many periods misses the envelope by only O((π/W)²) for a
/// window of W steps, where a mean square would be off by O(1/W).)
pub fn growth_factor(it: Integrator, h: f64, zeta: f64, steps: u64) -> f64 {
    let mut sim = oscillator::scene(it, OMEGA, zeta, h / OMEGA, 1e-6);
    sim.prepare().expect("valid scene");
    let (w1, w2) = (steps / 5..2 * steps / 5, 4 * steps / 5..steps);
    let (mut a1, mut a2) = (0.0f64, 0.0f64);
    for n in 0..steps {
        sim.step();
        let x = sim.particles.pos[0].x;
        if !x.is_finite() || x.abs() > 1e100 {
            return f64::INFINITY;
        }
        if w1.contains(&n) {
            a1 = a1.max(x.abs());
        } else if w2.contains(&n) {
            a2 = a2.max(x.abs());
        }
    }
    if a1 == 0.0 || a2 == 0.0 {
        return 0.0;
    }
    (a2 / a1).powf(1.0 / (w2.start - w1.start) as f64)
}

/// The largest stable h, bisected on [0, 4] to a relative 10⁻⁶.
pub fn measured_limit(it: Integrator, zeta: f64, steps: u64) -> f64 {
    let unstable = |h: f64| growth_factor(it, h, zeta, steps) > 1.0 + 1e-8;
    let (mut lo, mut hi) = (0.0, 4.0);
    // start near the answer, so the bisection needs fewer long runs
    let guess = it.stability_limit(zeta);
    if guess > 0.0 && guess < 4.0 {
        let (a, b) = (0.9 * guess, 1.1 * guess);
        if !unstable(a) {
            lo = a;
        }
        if unstable(b) {
            hi = b;
        }
    }
    while hi - lo > 1e-6 * hi.max(1e-3) {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Measured limits next to theory for every integrator and every ζ of [`ZETAS`] (explicit
/// Euler without damping is unstable at any h: its row is skipped, see [`explicit_euler_growth`]).
pub fn limits(steps: u64) -> Vec<LimitRow> {
    let mut rows = Vec::new();
    for it in Integrator::ALL {
        for zeta in ZETAS {
            if it == Integrator::ExplicitEuler && zeta == 0.0 {
                continue;
            }
            rows.push(LimitRow {
                integrator: it,
                zeta,
                measured: measured_limit(it, zeta, steps),
                theory: it.stability_limit(zeta),
            });
        }
    }
    rows
}

/// Energy E = ½ m v² + ½ k x² of the undamped oscillator under explicit Euler: the growth factor
/// per step over 1000 steps at h = 0.001, 0.01, 0.1, 0.5, against 1 + h².
pub fn explicit_euler_growth() -> Vec<GrowthRow> {
    [0.001, 0.01, 0.1, 0.5]
        .into_iter()
        .map(|h| {
            let steps = 1000;
            let mut sim = oscillator::scene(Integrator::ExplicitEuler, OMEGA, 0.0, h / OMEGA, 1e-6);
            sim.prepare().expect("valid scene");
            let k = sim.species.contact(0, 0).stiffness;
            let m = sim.particles.mass[0];
            let energy = |s: &crate::simulation::Simulation| {
                0.5 * m * s.particles.vel[0].norm_squared() + 0.5 * k * s.particles.pos[0].x.powi(2)
            };
            let e0 = energy(&sim);
            for _ in 0..steps {
                sim.step();
            }
            GrowthRow { h, measured: (energy(&sim) / e0).powf(1.0 / steps as f64), theory: 1.0 + h * h }
        })
        .collect()
}

pub fn write_limits(out: &Path, rows: &[LimitRow]) -> Result<PathBuf, String> {
    let header = ["integrator", "zeta", "measured_omega_dt", "theory_omega_dt", "relative_deviation"];
    super::write_csv(
        out,
        "stability.csv",
        &header,
        rows.iter().map(|r| {
            vec![
                r.integrator.to_string(),
                r.zeta.to_string(),
                format!("{:.6}", r.measured),
                format!("{:.6}", r.theory),
                format!("{:.3e}", r.deviation()),
            ]
        }),
    )
}

pub fn write_growth(out: &Path, rows: &[GrowthRow]) -> Result<PathBuf, String> {
    let header = ["omega_dt", "measured_factor_per_step", "theory_1_plus_h2"];
    super::write_csv(
        out,
        "explicit_euler_growth.csv",
        &header,
        rows.iter().map(|r| vec![r.h.to_string(), format!("{:.15}", r.measured), format!("{:.15}", r.theory)]),
    )
}
