//! Friction: sliding, rolling and torsion (`SlidingFrictionInteraction`, `FrictionInteraction`).
//! Each acts only if its coefficient μ ≠ 0 and only while |f_n| ≠ 0.
//!
//! Sliding, with tangential velocity v_t = v_rel − v_n n:
//!   ξ_t += v_s dt, v_s = v_t (wall) or v_t − (ξ_t·(v_P − v_I)) n / |x_P − x_I| (pair: rotates ξ_t);
//!   F_t = −k_t ξ_t − γ_t v_t; if |F_t| > μ_s |f_n| (slip): F_t ← μ |f_n| F_t/|F_t| and
//!   ξ_t ← −(F_t + γ_t v_t)/k_t. With k_t = 0: F_t = −γ_t v_t capped at μ |f_n|.
//! Rolling, with R_eff = r_P r_I/(r_P + r_I) (= r_P on a wall):
//!   v_r = −2 R_eff n × (ω_P − ω_I); ξ_r integrated like ξ_t; F_r = −k_r ξ_r − γ_r v_r capped at
//!   μ_r |f_n| (static μ_r,s); torque on P: 2 R_eff n × F_r (no force).
//! Torsion: v_o = 2 R_eff ((ω_P − ω_I)·n) n; ξ_o = ((ξ_o + v_o dt)·n) n; F_o = −k_o ξ_o − γ_o v_o
//!   capped at μ_o |f_n|; torque on P: 2 R_eff F_o.
//! Stored energy ½ k_t |ξ_t|² + ½ k_r |ξ_r|² + ½ k_o |ξ_o|².

use super::History;
use crate::math::Vec3;
use crate::species::ContactParams;

/// Kinematics of one contact needed by the friction laws.
pub struct Kinematics {
    /// Unit normal from I to P.
    pub normal: Vec3,
    /// Relative velocity of P to I at the contact point.
    pub v_rel: Vec3,
    /// Normal component v_rel·n.
    pub v_n: f64,
    /// ω_P − ω_I.
    pub w_rel: Vec3,
    /// Centre velocity difference v_P − v_I (rotates the springs of a pair).
    pub v_centres: Vec3,
    /// Centre distance |x_P − x_I|, or 0 for a particle-wall contact.
    pub distance: f64,
    /// Effective radius R_eff.
    pub r_eff: f64,
}

/// The springs a contact keeps: the sliding spring alone (a [`Vec3`], where no species has rolling
/// or torsion friction) or all three ([`History`]). With the sliding spring alone the rolling and
/// torsion laws are compiled out of [`apply`], and a contact stores 24 bytes, not 72.
pub trait Springs: Copy + Default + PartialEq + Send + Sync {
    /// Whether the rolling and torsion springs are kept.
    const ROLLING: bool;
    /// The springs as a [`History`] (rolling and torsion zero where not kept).
    fn history(&self) -> History;
    /// The kept springs of `h`.
    fn from_history(h: &History) -> Self;
    fn sliding(&mut self) -> &mut Vec3;
    /// The rolling and torsion springs; only called where [`Springs::ROLLING`].
    fn rolling_torsion(&mut self) -> (&mut Vec3, &mut Vec3);
    /// Every spring is +0 to the bit (the default; a −0 is not).
    fn is_unset(&self) -> bool;
    /// `springs` as sliding springs alone, or back as they are where they keep more.
    fn sliding_only(springs: &mut [Self]) -> Result<&mut [Vec3], &mut [Self]>;
}

impl Springs for Vec3 {
    const ROLLING: bool = false;
    fn history(&self) -> History {
        History { sliding: *self, ..History::ZERO }
    }
    fn from_history(h: &History) -> Self {
        h.sliding
    }
    #[inline(always)]
    fn sliding(&mut self) -> &mut Vec3 {
        self
    }
    fn rolling_torsion(&mut self) -> (&mut Vec3, &mut Vec3) {
        unreachable!("a sliding spring alone has no rolling or torsion springs")
    }
    #[inline(always)]
    fn is_unset(&self) -> bool {
        (self.x.to_bits() | self.y.to_bits() | self.z.to_bits()) == 0
    }
    fn sliding_only(springs: &mut [Self]) -> Result<&mut [Vec3], &mut [Self]> {
        Ok(springs)
    }
}

impl Springs for History {
    const ROLLING: bool = true;
    fn history(&self) -> History {
        *self
    }
    fn from_history(h: &History) -> Self {
        *h
    }
    #[inline(always)]
    fn sliding(&mut self) -> &mut Vec3 {
        &mut self.sliding
    }
    #[inline(always)]
    fn rolling_torsion(&mut self) -> (&mut Vec3, &mut Vec3) {
        (&mut self.rolling, &mut self.torsion)
    }
    fn is_unset(&self) -> bool {
        self.is_default_bits()
    }
    fn sliding_only(springs: &mut [Self]) -> Result<&mut [Vec3], &mut [Self]> {
        Err(springs)
    }
}

/// Tangential force on P and contact torque τ_c on P (−τ_c on I); updates the springs. Rolling
/// and torsion act only where the springs `h` keep them ([`Springs::ROLLING`]).
// inlined into the pair and wall kernels: the kinematics stay in registers
#[inline(always)]
pub fn apply<H: Springs>(p: &ContactParams, h: &mut H, k: &Kinematics, normal_force_abs: f64, dt: f64) -> (Vec3, Vec3) {
    let mut torque = Vec3::zeros();
    if normal_force_abs == 0.0 {
        return (Vec3::zeros(), torque);
    }
    let n = k.normal;
    let force = sliding(&p.sliding_law(), h.sliding(), k, normal_force_abs, dt);
    if H::ROLLING && p.kind.has_rolling_and_torsion() {
        let (rolling, torsion) = h.rolling_torsion();
        let diameter = 2.0 * k.r_eff;
        if p.rolling_friction != 0.0 {
            let vr = -n.cross(&k.w_rel) * diameter;
            let sv = spring_velocity(&vr, rolling, k);
            *rolling += sv * dt;
            let (kr, gr) = (p.rolling_stiffness, p.rolling_dissipation);
            let mut fr = -*rolling * kr - vr * gr;
            let f2 = fr.norm_squared();
            if f2 > (p.rolling_friction_static * normal_force_abs).powi(2) {
                fr *= p.rolling_friction * normal_force_abs / f2.sqrt();
                *rolling = -(fr + vr * gr) / kr;
            }
            torque += n.cross(&fr) * diameter;
        }
        if p.torsion_friction != 0.0 {
            let vo = n * (diameter * k.w_rel.dot(&n));
            *torsion = n * (*torsion + vo * dt).dot(&n);
            let (ko, go) = (p.torsion_stiffness, p.torsion_dissipation);
            let mut fo = -*torsion * ko - vo * go;
            let f2 = fo.norm_squared();
            if f2 > (p.torsion_friction_static * normal_force_abs).powi(2) {
                fo *= p.torsion_friction * normal_force_abs / f2.sqrt();
                *torsion = -(fo + vo * go) / ko;
            }
            torque += fo * diameter;
        }
    }
    (force, torque)
}

/// The coefficients of sliding friction between two species.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sliding {
    /// Dynamic coefficient μ.
    pub friction: f64,
    /// Static coefficient μ_s.
    pub friction_static: f64,
    /// Spring stiffness k_t (N/m); 0: a dashpot alone.
    pub stiffness: f64,
    /// Dashpot coefficient γ_t (kg/s).
    pub dissipation: f64,
}

/// Sliding friction of one contact (see the module doc): the tangential force on P, with the
/// `spring` ξ_t stretched and, on slip, reset to the cap. Nothing acts (and ξ_t stays) where
/// μ = 0 or f_n = 0. Written without branches, each case a selection: the pair kernel runs it
/// for several contacts at once ([`crate::pipeline`]'s lanes), with the same bits as one by one.
#[inline(always)]
pub fn sliding(law: &Sliding, spring: &mut Vec3, k: &Kinematics, normal_force_abs: f64, dt: f64) -> Vec3 {
    let (kt, gt) = (law.stiffness, law.dissipation);
    let vt = k.v_rel - k.normal * k.v_n;
    let stretched = *spring + spring_velocity(&vt, spring, k) * dt;
    let damping = vt * gt;
    let with_spring = kt != 0.0;
    let trial = if with_spring { -stretched * kt - damping } else { -damping };
    let f2 = trial.norm_squared();
    let limit = if with_spring { law.friction_static } else { law.friction } * normal_force_abs;
    let slip = f2 > limit * limit;
    let capped = trial * (law.friction * normal_force_abs / f2.sqrt());
    let force = if slip { capped } else { trial };
    let kept = if !with_spring {
        *spring
    } else if slip {
        -(capped + damping) / kt
    } else {
        stretched
    };
    let acts = law.friction != 0.0 && normal_force_abs != 0.0;
    *spring = if acts { kept } else { *spring };
    if acts { force } else { Vec3::zeros() }
}

/// Spring velocity: v for a wall; v − (ξ·(v_P − v_I)) n / |x_P − x_I| for a pair.
#[inline(always)]
fn spring_velocity(v: &Vec3, spring: &Vec3, k: &Kinematics) -> Vec3 {
    if k.distance > 0.0 { v - k.normal * (spring.dot(&k.v_centres) / k.distance) } else { *v }
}

/// Energy stored in the friction springs.
pub fn elastic_energy(p: &ContactParams, h: &History) -> f64 {
    0.5 * (p.sliding_stiffness * h.sliding.norm_squared()
        + p.rolling_stiffness * h.rolling.norm_squared()
        + p.torsion_stiffness * h.torsion.norm_squared())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::species::SpeciesKind;

    #[test]
    fn coulomb_cap_and_spring_reset() {
        let mut p = ContactParams::new(SpeciesKind::LinearViscoelasticSlidingFriction);
        p.sliding_stiffness = 100.0;
        p.sliding_friction = 0.5;
        p.sliding_friction_static = 0.5;
        let mut h = History::default();
        let kin = Kinematics {
            normal: Vec3::z(),
            v_rel: Vec3::new(1.0, 0.0, 0.0),
            v_n: 0.0,
            w_rel: Vec3::zeros(),
            v_centres: Vec3::zeros(),
            distance: 0.0,
            r_eff: 0.005,
        };
        // stick: |k ξ| = 100 * 1e-3 = 0.1 < 0.5 * 1
        let (f, _) = apply::<History>(&p, &mut h, &kin, 1.0, 1e-3);
        assert!((f.x + 0.1).abs() < 1e-12);
        // slip after enough steps: force capped at μ f_n, spring consistent with the cap
        for _ in 0..10 {
            apply::<History>(&p, &mut h, &kin, 1.0, 1e-3);
        }
        let (f, _) = apply::<History>(&p, &mut h, &kin, 1.0, 1e-3);
        assert!((f.norm() - 0.5).abs() < 1e-12);
        assert!((h.sliding.x * 100.0 - 0.5).abs() < 1e-12);
    }

    /// Sliding friction case by case, as the module doc states it (with branches).
    fn sliding_by_cases(p: &Sliding, spring: &mut Vec3, k: &Kinematics, fn_abs: f64, dt: f64) -> Vec3 {
        if p.friction == 0.0 || fn_abs == 0.0 {
            return Vec3::zeros();
        }
        let vt = k.v_rel - k.normal * k.v_n;
        let (kt, gt) = (p.stiffness, p.dissipation);
        if kt == 0.0 {
            let ft = -vt * gt;
            let cap = p.friction * fn_abs;
            return if ft.norm_squared() > cap * cap { ft * (cap / ft.norm_squared().sqrt()) } else { ft };
        }
        *spring += spring_velocity(&vt, spring, k) * dt;
        let mut ft = -*spring * kt - vt * gt;
        let f2 = ft.norm_squared();
        if f2 > (p.friction_static * fn_abs).powi(2) {
            ft *= p.friction * fn_abs / f2.sqrt();
            *spring = -(ft + vt * gt) / kt;
        }
        ft
    }

    #[test]
    fn the_sliding_law_without_branches_is_the_law_case_by_case() {
        let mut rng = crate::math::rng::MercuryRng::with_seed(7);
        let mut u = |a: f64, b: f64| rng.uniform(a, b);
        let mut seen = [0usize; 4]; // stick, slip, dashpot alone, nothing acting
        for i in 0..4000 {
            let normal = Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize();
            let v_rel = Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
            let kin = Kinematics {
                normal,
                v_rel,
                v_n: v_rel.dot(&normal),
                w_rel: Vec3::zeros(),
                v_centres: Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)),
                // every tenth a wall contact
                distance: if i % 10 == 0 { 0.0 } else { u(0.009, 0.01) },
                r_eff: 0.0025,
            };
            let law = Sliding {
                friction: if i % 13 == 0 { 0.0 } else { u(0.1, 0.6) },
                friction_static: u(0.1, 0.8),
                stiffness: if i % 7 == 0 { 0.0 } else { u(10.0, 1000.0) },
                dissipation: u(0.0, 0.05),
            };
            let fn_abs = if i % 17 == 0 { 0.0 } else { u(0.0, 2.0) };
            let spring = Vec3::new(u(-1e-3, 1e-3), u(-1e-3, 1e-3), u(-1e-3, 1e-3));
            let (mut a, mut b) = (spring, spring);
            let fa = sliding(&law, &mut a, &kin, fn_abs, 1e-3);
            let fb = sliding_by_cases(&law, &mut b, &kin, fn_abs, 1e-3);
            assert_eq!((fa, a), (fb, b), "case {i}");
            let case = match () {
                _ if law.friction == 0.0 || fn_abs == 0.0 => 3,
                _ if law.stiffness == 0.0 => 2,
                // slip: the force at the cap, the spring set back to it
                _ if (fa.norm() - law.friction * fn_abs).abs() <= 1e-12 * fn_abs => 1,
                _ => 0,
            };
            seen[case] += 1;
        }
        assert!(seen.iter().all(|&c| c > 100), "every case drawn often: {seen:?}");
    }

    #[test]
    fn the_sliding_spring_alone_gives_the_same_bits_as_all_three() {
        let mut p = ContactParams::new(SpeciesKind::LinearViscoelasticFriction);
        p.sliding_stiffness = 100.0;
        p.sliding_dissipation = 0.01;
        p.sliding_friction = 0.3;
        p.sliding_friction_static = 0.4;
        let kin = Kinematics {
            normal: Vec3::new(0.6, 0.0, 0.8),
            v_rel: Vec3::new(1.0, -0.5, 0.2),
            v_n: 0.76,
            w_rel: Vec3::new(0.0, 3.0, 1.0),
            v_centres: Vec3::new(0.3, 0.1, -0.2),
            distance: 0.0099,
            r_eff: 0.0025,
        };
        let (mut full, mut alone) = (History::default(), Vec3::zeros());
        for step in 0..40 {
            let fa = apply::<History>(&p, &mut full, &kin, 0.5 + 0.01 * step as f64, 1e-3);
            let fb = apply::<Vec3>(&p, &mut alone, &kin, 0.5 + 0.01 * step as f64, 1e-3);
            assert_eq!(fa, fb);
            assert_eq!(full.sliding, alone);
        }
        // with rolling friction only all three springs turn the particle
        p.rolling_friction = 0.1;
        p.rolling_friction_static = 0.1;
        p.rolling_stiffness = 40.0;
        let (_, torque) = apply::<History>(&p, &mut full, &kin, 0.5, 1e-3);
        assert!(torque != Vec3::zeros() && full.rolling != Vec3::zeros());
        assert!(p.has_rolling_or_torsion());
    }
}
