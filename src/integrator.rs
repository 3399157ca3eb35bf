//! Time integration schemes. The default is MercuryDPM's velocity Verlet:
//!
//!   v_{n+½} = v_n + F_n/m dt/2;  x_{n+1} = x_n + v_{n+½} dt;  F_{n+1} = F(x_{n+1}, v_{n+½});
//!   v_{n+1} = v_{n+½} + F_{n+1}/m dt/2
//!
//! (forces see the half-step velocities, so the dashpot acts on v_{n+½}). Each scheme is split in
//! the part before and the part after the force evaluation, so callbacks and outputs sit where
//! MercuryDPM puts them.
//!
//! # Stability on a linear contact
//!
//! A linear spring-dashpot contact is the damped oscillator x'' + 2ζω x' + ω² x = 0 with
//! ω = √(k/m_eff), ζ = γ/(2√(k m_eff)). With h = ω dt each scheme, *as implemented* (the force
//! sees the velocity that is current when it is evaluated), is a linear map of the state per step;
//! it is stable while the spectral radius of that map is ≤ 1. [`Integrator::stability_limit`]
//! gives the largest stable h:
//!
//! * velocity Verlet: in (x_n, v_{n−½}) the map is leapfrog, trace 2 − 2ζh − h², determinant
//!   1 − 2ζh; |trace| ≤ 1 + det gives h² + 4ζh − 4 ≤ 0, i.e. **h < 2(√(1+ζ²) − ζ)**;
//! * symplectic Euler: v_{n+1} = v_n + a(x_n, v_n) dt, x_{n+1} = x_n + v_{n+1} dt is the same map
//!   (shifted by half a step), so the same limit **2(√(1+ζ²) − ζ)**;
//! * explicit Euler: trace 2 − 2ζh, determinant 1 − 2ζh + h²: stable only if **h < 2ζ**
//!   (ζ ≤ 1; 2(ζ − √(ζ²−1)) for ζ > 1). Without damping |λ|² = 1 + h²: the energy grows by the
//!   factor 1 + (ω dt)² every step, at any dt;
//! * Gear (5th order predictor-corrector): the 6×6 map [`gear_amplification`] has no closed-form
//!   limit; it is found from its eigenvalues.

use crate::math::Vec3;
use crate::particles::Particles;
use nalgebra::Matrix6;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Velocity Verlet (kick–drift–force–kick), MercuryDPM-exact. Second order, symplectic.
    #[default]
    VelocityVerlet,
    /// Semi-implicit (symplectic) Euler: v_{n+1} = v_n + F_n/m dt, x_{n+1} = x_n + v_{n+1} dt.
    SymplecticEuler,
    /// Explicit (forward) Euler: x_{n+1} = x_n + v_n dt, v_{n+1} = v_n + F_n/m dt. Gains energy in
    /// any undamped oscillation; kept to show where methods fail.
    ExplicitEuler,
    /// Gear's 5th-order predictor-corrector (6 values per coordinate; one force evaluation per
    /// step). Its derivative arrays live in [`Gear`], allocated only when it runs.
    Gear5,
}

impl Integrator {
    pub const ALL: [Integrator; 4] =
        [Integrator::VelocityVerlet, Integrator::SymplecticEuler, Integrator::ExplicitEuler, Integrator::Gear5];

    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::VelocityVerlet => "velocity_verlet",
            Integrator::SymplecticEuler => "symplectic_euler",
            Integrator::ExplicitEuler => "explicit_euler",
            Integrator::Gear5 => "gear5",
        }
    }

    /// For the kick-drift schemes: the velocity increment fraction (of F/m dt) applied before the
    /// drift, whether the drift uses the velocity before that increment (explicit Euler), and the
    /// fraction applied after the force evaluation. `None` for the predictor-corrector.
    pub(crate) fn split(self) -> Option<(f64, bool, f64)> {
        match self {
            Integrator::VelocityVerlet => Some((0.5, false, 0.5)),
            Integrator::SymplecticEuler => Some((1.0, false, 0.0)),
            Integrator::ExplicitEuler => Some((1.0, true, 0.0)),
            Integrator::Gear5 => None,
        }
    }

    /// Largest stable h = ω dt for the damped linear contact with damping ratio ζ ≥ 0 (module
    /// doc): 2(√(1+ζ²) − ζ) for velocity Verlet and symplectic Euler, 2ζ (ζ ≤ 1) or
    /// 2(ζ − √(ζ²−1)) for explicit Euler, and the edge of |λ| ≤ 1 of [`gear_amplification`] for
    /// Gear. 0 means unstable at any dt.
    pub fn stability_limit(self, zeta: f64) -> f64 {
        let z = zeta.max(0.0);
        match self {
            Integrator::VelocityVerlet | Integrator::SymplecticEuler => 2.0 * ((1.0 + z * z).sqrt() - z),
            Integrator::ExplicitEuler => {
                if z <= 1.0 {
                    2.0 * z
                } else {
                    2.0 * (z - (z * z - 1.0).sqrt())
                }
            }
            Integrator::Gear5 => gear_stability_limit(z),
        }
    }

    /// Largest stable h for a tangential (sliding) spring. The spring is integrated by the force
    /// routine, ξ_{n+1} = ξ_n + v dt with the velocity current at the force evaluation, so under
    /// explicit Euler it follows the symplectic-Euler recurrence; otherwise as the normal spring.
    pub fn tangential_stability_limit(self, zeta: f64) -> f64 {
        match self {
            Integrator::ExplicitEuler => Integrator::SymplecticEuler.stability_limit(zeta),
            other => other.stability_limit(zeta),
        }
    }

    /// Spectral radius of the one-step map of this scheme on the damped linear oscillator at
    /// h = ω dt (> 1: unstable).
    pub fn spectral_radius(self, h: f64, zeta: f64) -> f64 {
        let c = 2.0 * zeta * h;
        let radius2 = |a: f64, b: f64, cc: f64, d: f64| {
            // eigenvalues of [[a, b], [cc, d]]
            let (tr, det) = (a + d, a * d - b * cc);
            let disc = tr * tr / 4.0 - det;
            if disc >= 0.0 { (tr / 2.0).abs() + disc.sqrt() } else { det.max(0.0).sqrt() }
        };
        match self {
            // (v_{n+½}, ωx_{n+1}) = [[1−c, −h], [h(1−c), 1−h²]] (v_{n−½}, ωx_n)
            Integrator::VelocityVerlet | Integrator::SymplecticEuler => {
                radius2(1.0 - c, -h, h * (1.0 - c), 1.0 - h * h)
            }
            // (ωx_{n+1}, v_{n+1}) = [[1, h], [−h, 1−c]] (ωx_n, v_n)
            Integrator::ExplicitEuler => radius2(1.0, h, -h, 1.0 - c),
            Integrator::Gear5 => {
                gear_amplification(h, zeta).complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max)
            }
        }
    }
}

impl fmt::Display for Integrator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Integrator::ALL.into_iter().find(|i| i.as_str() == s).ok_or_else(|| {
            let names: Vec<_> = Integrator::ALL.iter().map(|i| i.as_str()).collect();
            format!("unknown integrator '{s}' (available: {})", names.join(", "))
        })
    }
}

/// Corrector coefficients of Gear's 6-value scheme for second-order equations with
/// velocity-dependent forces (Allen & Tildesley, App. E; 3/20 becomes 3/16 when F depends on v).
pub const GEAR_ALPHA: [f64; 6] = [3.0 / 16.0, 251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0];

/// Corrector coefficients of Gear's 5-value scheme for first-order equations (the angular
/// velocity, ω' = τ/I).
pub const GEAR_ALPHA_FIRST: [f64; 5] = [251.0 / 720.0, 1.0, 11.0 / 12.0, 1.0 / 3.0, 1.0 / 24.0];

/// One step of Gear's scheme on x'' = −ω²x − 2ζωx' in the scaled variables
/// r_k = dt^k/k! x^(k) (ω = 1, dt = h): predictor P (Pascal's triangle, a Taylor step), force at
/// the predicted (r₀, r₁), correction Δ = h²/2 a(r₀ᵖ, r₁ᵖ/h) − r₂ᵖ, r_k += α_k Δ:
/// M = (I + α eᵀ) P with e = (−h²/2, −ζh, −1, 0, 0, 0).
pub fn gear_amplification(h: f64, zeta: f64) -> Matrix6<f64> {
    let mut p = Matrix6::<f64>::zeros();
    for i in 0..6 {
        for j in i..6 {
            p[(i, j)] = binomial(j, i);
        }
    }
    let mut corr = Matrix6::<f64>::identity();
    let e = [-0.5 * h * h, -zeta * h, -1.0, 0.0, 0.0, 0.0];
    for i in 0..6 {
        for j in 0..6 {
            corr[(i, j)] += GEAR_ALPHA[i] * e[j];
        }
    }
    corr * p
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// The first h where Gear's spectral radius exceeds 1: a scan in steps of 0.005, then bisection.
fn gear_stability_limit(zeta: f64) -> f64 {
    let unstable = |h: f64| Integrator::Gear5.spectral_radius(h, zeta) > 1.0 + 1e-12;
    let step = 0.005;
    let mut lo = 0.0;
    let mut hi = step;
    while !unstable(hi) {
        lo = hi;
        hi += step;
        if hi > 8.0 {
            return f64::INFINITY;
        }
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Per-particle derivative arrays of [`Integrator::Gear5`], indexed by storage slot: for the
/// translation a, ȧ, ä, a⃛ (position and velocity are the particle's own), for the rotation
/// α, α̇, α̈, α⃛ (ω is the particle's own). Missing slots (new particles) start from the stored
/// force with zero higher derivatives.
///
/// Predictor, a Taylor step: x ← x + v dt + a dt²/2 + ȧ dt³/6 + ä dt⁴/24 + a⃛ dt⁵/120, and so on
/// down to a⃛ ← a⃛. Corrector, with Δ = F(xᵖ, vᵖ)/m − aᵖ: x += α₀ Δ dt²/2, v += α₁ Δ dt/2,
/// a += Δ, ȧ += 3α₃ Δ/dt, ä += 12α₄ Δ/dt², a⃛ += 60α₅ Δ/dt³ ([`GEAR_ALPHA`]). The angular
/// velocity uses the first-order coefficients [`GEAR_ALPHA_FIRST`] with Δ = τ/I − αᵖ; the
/// orientation turns by the mean of the old and the predicted ω over dt.
#[derive(Clone, Debug, Default)]
pub struct Gear {
    translation: Vec<[Vec3; 4]>,
    rotation: Vec<[Vec3; 4]>,
}

impl Gear {
    /// Follow a reordering of the particles (new slot k holds old slot `order[k]`).
    pub(crate) fn permute(&mut self, order: &[u32]) {
        for v in [&mut self.translation, &mut self.rotation] {
            if v.len() == order.len() {
                let old = std::mem::take(v);
                v.extend(order.iter().map(|&o| old[o as usize]));
            }
        }
    }
}

impl Gear {
    /// Make room for every particle (new slots start at the current acceleration).
    fn fit(&mut self, p: &Particles) {
        let n = p.len();
        self.translation.truncate(n);
        self.rotation.truncate(n);
        for i in self.translation.len()..n {
            self.translation.push([p.force[i] * p.inv_mass[i], Vec3::zeros(), Vec3::zeros(), Vec3::zeros()]);
        }
        for i in self.rotation.len()..n {
            self.rotation.push([p.torque_of(i) * p.inv_inertia[i], Vec3::zeros(), Vec3::zeros(), Vec3::zeros()]);
        }
    }

    /// The predictor: positions, velocities and derivatives advanced by a Taylor step.
    /// On several threads with `parallel` (the result does not depend on it).
    pub fn predict(&mut self, p: &mut Particles, dt: f64, rotation: bool, parallel: bool) {
        self.fit(p);
        let (d2, d3, d4, d5) = (dt * dt / 2.0, dt.powi(3) / 6.0, dt.powi(4) / 24.0, dt.powi(5) / 120.0);
        let one = |x: &mut Vec3, v: &mut Vec3, d: &mut [Vec3; 4]| {
            let [a, j, s, c] = *d;
            *x += *v * dt + a * d2 + j * d3 + s * d4 + c * d5;
            *v += a * dt + j * d2 + s * d3 + c * d4;
            *d = [a + j * dt + s * d2 + c * d3, j + s * dt + c * d2, s + c * dt, c];
        };
        if parallel {
            p.pos
                .par_iter_mut()
                .zip(p.vel.par_iter_mut())
                .zip(self.translation.par_iter_mut())
                .for_each(|((x, v), d)| one(x, v, d));
        } else {
            for ((x, v), d) in p.pos.iter_mut().zip(p.vel.iter_mut()).zip(self.translation.iter_mut()) {
                one(x, v, d);
            }
        }
        if rotation {
            for (i, d) in self.rotation.iter_mut().enumerate() {
                let [a, j, s, c] = *d;
                let w0 = p.ang_vel[i];
                p.ang_vel[i] += a * dt + j * d2 + s * d3 + c * d4;
                *d = [a + j * dt + s * d2 + c * d3, j + s * dt + c * d2, s + c * dt, c];
                p.orientation[i].update_angular_displacement((w0 + p.ang_vel[i]) * (0.5 * dt));
            }
        }
    }

    /// The corrector, from the forces evaluated at the predicted state.
    pub fn correct(&mut self, p: &mut Particles, dt: f64, rotation: bool, parallel: bool) {
        self.fit(p);
        let a = GEAR_ALPHA;
        let k = [
            a[0] * dt * dt / 2.0,
            a[1] * dt / 2.0,
            1.0,
            3.0 * a[3] / dt,
            12.0 * a[4] / (dt * dt),
            60.0 * a[5] / dt.powi(3),
        ];
        let one = |x: &mut Vec3, v: &mut Vec3, d: &mut [Vec3; 4], f: &Vec3, inv_m: f64| {
            let delta = f * inv_m - d[0];
            *x += delta * k[0];
            *v += delta * k[1];
            for (m, dk) in d.iter_mut().enumerate() {
                *dk += delta * k[m + 2];
                flush_subnormal(dk);
            }
        };
        if parallel {
            p.pos
                .par_iter_mut()
                .zip(p.vel.par_iter_mut())
                .zip(self.translation.par_iter_mut())
                .zip(p.force.par_iter().zip(p.inv_mass.par_iter()))
                .for_each(|(((x, v), d), (f, &im))| one(x, v, d, f, im));
        } else {
            for (((x, v), d), (f, &im)) in p
                .pos
                .iter_mut()
                .zip(p.vel.iter_mut())
                .zip(self.translation.iter_mut())
                .zip(p.force.iter().zip(&p.inv_mass))
            {
                one(x, v, d, f, im);
            }
        }
        if rotation {
            let b = GEAR_ALPHA_FIRST;
            let k = [b[0] * dt, 1.0, 2.0 * b[2] / dt, 6.0 * b[3] / (dt * dt), 24.0 * b[4] / dt.powi(3)];
            for (i, d) in self.rotation.iter_mut().enumerate() {
                let delta = p.torque[i] * p.inv_inertia[i] - d[0];
                p.ang_vel[i] += delta * k[0];
                for (m, dk) in d.iter_mut().enumerate() {
                    *dk += delta * k[m + 1];
                    flush_subnormal(dk);
                }
            }
        }
    }
}

/// Derivatives that decay after a contact end up subnormal, where arithmetic is ~10× slower:
/// set components below 10⁻²⁸⁰ to zero.
#[inline(always)]
fn flush_subnormal(v: &mut Vec3) {
    for c in v.iter_mut() {
        if c.abs() < 1e-280 {
            *c = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed forms are the edges of the spectral radius of the maps as implemented.
    #[test]
    fn closed_form_limits_match_the_maps() {
        for it in [Integrator::VelocityVerlet, Integrator::SymplecticEuler, Integrator::ExplicitEuler] {
            for zeta in [0.0, 0.05, 0.3, 0.9, 1.5] {
                let hc = it.stability_limit(zeta);
                if hc == 0.0 {
                    assert!(it.spectral_radius(1e-3, zeta) > 1.0);
                    continue;
                }
                assert!(it.spectral_radius(hc * 0.999, zeta) <= 1.0 + 1e-12, "{it} ζ={zeta}");
                assert!(it.spectral_radius(hc * 1.001, zeta) > 1.0, "{it} ζ={zeta}");
            }
        }
        // explicit Euler without damping: |λ|² = 1 + h²
        let r = Integrator::ExplicitEuler.spectral_radius(0.01, 0.0);
        assert!((r * r - 1.0001).abs() < 1e-15);
    }

    #[test]
    fn gear_matrix_is_a_taylor_step_plus_correction() {
        // one step of x = cos t, in scaled variables r_k = h^k/k! x^(k): local error O(h⁶)
        let h: f64 = 0.01;
        let s = |t: f64| {
            let d = [t.cos(), -t.sin(), -t.cos(), t.sin(), t.cos(), -t.sin()];
            nalgebra::Vector6::from_fn(|k, _| h.powi(k as i32) / (1..=k).product::<usize>() as f64 * d[k])
        };
        let next = gear_amplification(h, 0.0) * s(0.0);
        assert!((next[0] - h.cos()).abs() < 1e-12 && (next[1] - s(h)[1]).abs() < 1e-12, "{next:?}");
        let hc = Integrator::Gear5.stability_limit(0.0);
        assert!(hc > 0.1 && hc < 2.0, "gear limit {hc}");
    }
}
