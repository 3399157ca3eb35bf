//! Species: material and contact parameters, and the table of mixed pairs
//! (`SpeciesHandler`, `LinearViscoelasticNormalSpecies`, `SlidingFrictionSpecies`, `FrictionSpecies`).
//!
//! A contact between species a and b uses the parameters of a if a = b, otherwise the mixed entry
//! (a, b). Unless a script overrides it, a mixed entry is the harmonic mean 2/(1/x_a + 1/x_b) of each
//! parameter (0 if either is 0), as MercuryDPM initialises it when a species is added; the first write
//! to a mixed entry freezes it at the current means and then changes the chosen parameter.

use std::f64::consts::PI;

/// MercuryDPM's harmonic-mean mass of a collision of masses m₁ and m₂: M = 2 m₁m₂/(m₁+m₂), or
/// M = 2m₁ against a wall or a fixed particle (m₂ = 0).
pub fn collision_mass(m1: f64, m2: f64) -> f64 {
    if m2 > 0.0 { 2.0 * m1 * m2 / (m1 + m2) } else { 2.0 * m1 }
}

/// The contact-law family of a species, as MercuryDPM names its classes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SpeciesKind {
    /// Linear spring-dashpot normal force only (`LinearViscoelasticSpecies`).
    LinearViscoelastic,
    /// Normal force plus sliding friction (`LinearViscoelasticSlidingFrictionSpecies`).
    LinearViscoelasticSlidingFriction,
    /// Normal force plus sliding, rolling and torsion friction (`LinearViscoelasticFrictionSpecies`).
    LinearViscoelasticFriction,
}

impl SpeciesKind {
    /// Class name in MercuryDPM restart files (without the `Species` suffix).
    pub fn base_name(self) -> &'static str {
        match self {
            SpeciesKind::LinearViscoelastic => "LinearViscoelastic",
            SpeciesKind::LinearViscoelasticSlidingFriction => "LinearViscoelasticSlidingFriction",
            SpeciesKind::LinearViscoelasticFriction => "LinearViscoelasticFriction",
        }
    }

    pub fn from_base_name(s: &str) -> Option<Self> {
        [
            SpeciesKind::LinearViscoelastic,
            SpeciesKind::LinearViscoelasticSlidingFriction,
            SpeciesKind::LinearViscoelasticFriction,
        ]
        .into_iter()
        .find(|k| k.base_name() == s)
    }

    /// MercuryDPM switches particle rotation on for every friction class, even with μ = 0.
    pub fn uses_rotation(self) -> bool {
        self != SpeciesKind::LinearViscoelastic
    }

    pub fn has_sliding(self) -> bool {
        self != SpeciesKind::LinearViscoelastic
    }

    pub fn has_rolling_and_torsion(self) -> bool {
        self == SpeciesKind::LinearViscoelasticFriction
    }
}

/// Parameters of the contact law between two species (SI: N/m, kg/s, dimensionless μ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    pub kind: SpeciesKind,
    /// Normal spring stiffness k (N/m).
    pub stiffness: f64,
    /// Normal dashpot coefficient γ (kg/s).
    pub dissipation: f64,
    /// If set, k and γ are per unit mass: forces are multiplied by M = 2 m_eff.
    pub constant_restitution: bool,
    pub sliding_stiffness: f64,
    pub sliding_dissipation: f64,
    /// Dynamic sliding friction coefficient μ.
    pub sliding_friction: f64,
    /// Static sliding friction coefficient μ_s.
    pub sliding_friction_static: f64,
    pub rolling_stiffness: f64,
    pub rolling_dissipation: f64,
    pub rolling_friction: f64,
    pub rolling_friction_static: f64,
    pub torsion_stiffness: f64,
    pub torsion_dissipation: f64,
    pub torsion_friction: f64,
    pub torsion_friction_static: f64,
}

impl ContactParams {
    pub fn new(kind: SpeciesKind) -> Self {
        ContactParams {
            kind,
            stiffness: 0.0,
            dissipation: 0.0,
            constant_restitution: false,
            sliding_stiffness: 0.0,
            sliding_dissipation: 0.0,
            sliding_friction: 0.0,
            sliding_friction_static: 0.0,
            rolling_stiffness: 0.0,
            rolling_dissipation: 0.0,
            rolling_friction: 0.0,
            rolling_friction_static: 0.0,
            torsion_stiffness: 0.0,
            torsion_dissipation: 0.0,
            torsion_friction: 0.0,
            torsion_friction_static: 0.0,
        }
    }

    /// Harmonic-mean mix of two species' contact parameters (`BaseSpecies::average`), with
    /// `averageInf` for the rolling and torsion friction coefficients.
    pub fn mix(a: &ContactParams, b: &ContactParams) -> ContactParams {
        let m = average;
        let mi = average_inf;
        ContactParams {
            kind: a.kind.max(b.kind),
            stiffness: m(a.stiffness, b.stiffness),
            dissipation: m(a.dissipation, b.dissipation),
            constant_restitution: a.constant_restitution && b.constant_restitution,
            sliding_stiffness: m(a.sliding_stiffness, b.sliding_stiffness),
            sliding_dissipation: m(a.sliding_dissipation, b.sliding_dissipation),
            sliding_friction: m(a.sliding_friction, b.sliding_friction),
            sliding_friction_static: m(a.sliding_friction_static, b.sliding_friction_static),
            rolling_stiffness: m(a.rolling_stiffness, b.rolling_stiffness),
            rolling_dissipation: m(a.rolling_dissipation, b.rolling_dissipation),
            rolling_friction: mi(a.rolling_friction, b.rolling_friction),
            rolling_friction_static: mi(a.rolling_friction_static, b.rolling_friction_static),
            torsion_stiffness: m(a.torsion_stiffness, b.torsion_stiffness),
            torsion_dissipation: m(a.torsion_dissipation, b.torsion_dissipation),
            torsion_friction: mi(a.torsion_friction, b.torsion_friction),
            torsion_friction_static: mi(a.torsion_friction_static, b.torsion_friction_static),
        }
    }

    /// True if any friction (sliding, rolling or torsion) acts: then tangential springs and
    /// torques are needed.
    pub fn has_friction(&self) -> bool {
        self.kind.has_sliding()
            && (self.sliding_friction != 0.0 || self.rolling_friction != 0.0 || self.torsion_friction != 0.0)
    }

    /// Whether rolling or torsion friction acts (springs beyond the sliding one).
    pub fn has_rolling_or_torsion(&self) -> bool {
        self.kind.has_rolling_and_torsion() && (self.rolling_friction != 0.0 || self.torsion_friction != 0.0)
    }

    /// The sliding friction coefficients.
    pub fn sliding_law(&self) -> crate::contact::friction::Sliding {
        crate::contact::friction::Sliding {
            friction: self.sliding_friction,
            friction_static: self.sliding_friction_static,
            stiffness: self.sliding_stiffness,
            dissipation: self.sliding_dissipation,
        }
    }

    /// Stiffness and dissipation acting for a collision of harmonic mean mass M (kg):
    /// (k M, γ M) under constant restitution, else (k, γ).
    pub fn effective_normal(&self, mass: f64) -> (f64, f64) {
        if self.constant_restitution {
            (self.stiffness * mass, self.dissipation * mass)
        } else {
            (self.stiffness, self.dissipation)
        }
    }

    /// Collision time t_c = π / √(k/(M/2) − (γ/M)²) for harmonic-mean mass M = 2 m₁m₂/(m₁+m₂)
    /// (M = m for two equal particles, 2m for a particle on a wall). Error when overdamped.
    pub fn collision_time(&self, mass: f64) -> Result<f64, String> {
        check_positive("mass", mass)?;
        let (k, g) = self.effective_normal(mass);
        if k <= 0.0 {
            return Err(format!("collision time needs a positive stiffness, got {k}"));
        }
        let arg = k / (0.5 * mass) - (g / mass).powi(2);
        if arg <= 0.0 {
            return Err(format!("overdamped contact (stiffness {k}, dissipation {g}, mass {mass}): no collision time"));
        }
        Ok(PI / arg.sqrt())
    }

    /// Smallest t_c over M ∈ [lo, hi]: t_c = π/√(2k/M − γ²/M²) is smallest where 2k/M − γ²/M² is
    /// largest, at M* = γ²/k if that lies inside (constant restitution: the same for every M).
    /// Also why t_c is missing at an end or at M*, if it is (overdamped).
    pub fn min_collision_time(&self, lo: f64, hi: f64) -> (Option<f64>, Option<String>) {
        let mut candidates = vec![lo, hi];
        if !self.constant_restitution && self.stiffness > 0.0 {
            let m_star = self.dissipation * self.dissipation / self.stiffness;
            if m_star > lo && m_star < hi {
                candidates.push(m_star);
            }
        }
        let mut best: Option<f64> = None;
        let mut problem = None;
        for m in candidates {
            match self.collision_time(m) {
                Ok(t) => best = Some(best.map_or(t, |b: f64| b.min(t))),
                Err(e) => problem = Some(e),
            }
        }
        (best, problem)
    }

    /// Normal restitution coefficient e = exp(−(γ/M) t_c) for harmonic-mean mass M.
    pub fn restitution(&self, mass: f64) -> Result<f64, String> {
        let tc = self.collision_time(mass)?;
        let (_, g) = self.effective_normal(mass);
        Ok((-(g / mass) * tc).exp())
    }

    /// Set k and γ so that a collision of harmonic-mean mass M lasts t_c with restitution e:
    /// γ = −(M/t_c) ln e, k = (M/2)((π/t_c)² + (γ/M)²); e = 0 gives k = (M/2)(π/t_c)², γ = √(2Mk).
    pub fn set_collision_time_and_restitution(&mut self, tc: f64, e: f64, mass: f64) -> Result<(), String> {
        check_positive("collision time", tc)?;
        check_positive("mass", mass)?;
        check_restitution(e)?;
        let (k, g) = if e == 0.0 {
            let k = 0.5 * mass * (PI / tc).powi(2);
            (k, (2.0 * mass * k).sqrt())
        } else {
            let g = -mass / tc * e.ln();
            (0.5 * mass * ((PI / tc).powi(2) + (g / mass).powi(2)), g)
        };
        self.set_normal_for_mass(k, g, mass);
        Ok(())
    }

    /// Keep k, set γ for restitution e at harmonic-mean mass M:
    /// γ = −ln(e) √(2 M k / (π² + ln² e)); e = 0 gives γ = √(2 M k).
    pub fn set_stiffness_and_restitution(&mut self, k: f64, e: f64, mass: f64) -> Result<(), String> {
        check_positive("stiffness", k)?;
        check_positive("mass", mass)?;
        check_restitution(e)?;
        let g = if e == 0.0 {
            (2.0 * mass * k).sqrt()
        } else {
            -e.ln() * (2.0 * mass * k / (PI * PI + e.ln().powi(2))).sqrt()
        };
        self.set_normal_for_mass(k, g, mass);
        Ok(())
    }

    fn set_normal_for_mass(&mut self, k: f64, g: f64, mass: f64) {
        if self.constant_restitution {
            self.stiffness = k / mass;
            self.dissipation = g / mass;
        } else {
            self.stiffness = k;
            self.dissipation = g;
        }
    }

    /// As [`Self::set_collision_time_and_restitution`], plus the sliding spring and dashpot for a
    /// tangential restitution β: k_t = 2/7 k (π² + ln²β)/(π² + ln²e),
    /// γ_t = −2 ln β √(M k_t / 7 / (π² + ln²β)).
    pub fn set_collision_time_and_normal_and_tangential_restitution(
        &mut self,
        tc: f64,
        e: f64,
        beta: f64,
        mass: f64,
    ) -> Result<(), String> {
        self.set_collision_time_and_restitution(tc, e, mass)?;
        if !(0.0..=1.0).contains(&beta) || beta == 0.0 {
            return Err(format!("tangential restitution must be in (0, 1], got {beta}"));
        }
        let (k, _) = self.effective_normal(mass);
        let lb = beta.ln();
        let le = if e > 0.0 { e.ln() } else { 0.0 };
        let kt = 2.0 / 7.0 * k * (PI * PI + lb * lb) / (PI * PI + le * le);
        self.sliding_stiffness = kt;
        self.sliding_dissipation = -2.0 * lb * (mass * kt / 7.0 / (PI * PI + lb * lb)).sqrt();
        Ok(())
    }

    /// Speed that gives an overlap equal to the radius r: r √(k/(M/2)).
    pub fn max_velocity(&self, radius: f64, mass: f64) -> f64 {
        let (k, _) = self.effective_normal(mass);
        radius * (k / (0.5 * mass)).sqrt()
    }

    /// Reject stiffness/dissipation/coefficient values that make no sense.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("stiffness", self.stiffness),
            ("dissipation", self.dissipation),
            ("sliding_stiffness", self.sliding_stiffness),
            ("sliding_dissipation", self.sliding_dissipation),
            ("sliding_friction_coefficient", self.sliding_friction),
            ("sliding_friction_coefficient_static", self.sliding_friction_static),
            ("rolling_stiffness", self.rolling_stiffness),
            ("rolling_dissipation", self.rolling_dissipation),
            ("rolling_friction_coefficient", self.rolling_friction),
            ("rolling_friction_coefficient_static", self.rolling_friction_static),
            ("torsion_stiffness", self.torsion_stiffness),
            ("torsion_dissipation", self.torsion_dissipation),
            ("torsion_friction_coefficient", self.torsion_friction),
            ("torsion_friction_coefficient_static", self.torsion_friction_static),
        ];
        for (name, v) in fields {
            if v.is_nan() || v < 0.0 || v == f64::NEG_INFINITY {
                return Err(format!("{name} must be a non-negative number, got {v}"));
            }
        }
        if self.stiffness.is_infinite() {
            return Err("stiffness must be finite".into());
        }
        if self.kind.has_sliding()
            && self.sliding_friction != 0.0
            && self.sliding_stiffness == 0.0
            && self.sliding_dissipation == 0.0
        {
            return Err(format!(
                "sliding_friction_coefficient is {} but sliding_stiffness and sliding_dissipation are 0: no tangential force can act",
                self.sliding_friction
            ));
        }
        if self.rolling_friction != 0.0 && self.rolling_stiffness == 0.0 {
            return Err(format!(
                "rolling_friction_coefficient is {} but rolling_stiffness is 0 (MercuryDPM needs a rolling spring)",
                self.rolling_friction
            ));
        }
        if self.torsion_friction != 0.0 && self.torsion_stiffness == 0.0 {
            return Err(format!(
                "torsion_friction_coefficient is {} but torsion_stiffness is 0",
                self.torsion_friction
            ));
        }
        Ok(())
    }
}

/// Harmonic mean 2/(1/a + 1/b), 0 if either is 0 (`BaseSpecies::average`).
pub fn average(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 { 0.0 } else { 2.0 / (1.0 / a + 1.0 / b) }
}

/// As [`average`] but ∞ if either is ∞ (`BaseSpecies::averageInf`).
pub fn average_inf(a: f64, b: f64) -> f64 {
    if a.is_infinite() || b.is_infinite() { f64::INFINITY } else { average(a, b) }
}

fn check_positive(name: &str, v: f64) -> Result<(), String> {
    if v > 0.0 && v.is_finite() { Ok(()) } else { Err(format!("{name} must be positive and finite, got {v}")) }
}

fn check_restitution(e: f64) -> Result<(), String> {
    if (0.0..=1.0).contains(&e) { Ok(()) } else { Err(format!("restitution coefficient must be in [0, 1], got {e}")) }
}

/// A particle species: density plus its own contact parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Species {
    /// Density ρ (kg/m³; kg/m² for particle dimension 2).
    pub density: f64,
    pub contact: ContactParams,
}

impl Species {
    pub fn new(kind: SpeciesKind) -> Self {
        Species { density: 0.0, contact: ContactParams::new(kind) }
    }

    pub fn kind(&self) -> SpeciesKind {
        self.contact.kind
    }
}

/// All species and their mixed pairs, indexed as MercuryDPM does (species ids 0, 1, 2, ...).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpeciesTable {
    list: Vec<Species>,
    /// Overridden mixed entries, lower triangle (a > b) at a(a−1)/2 + b.
    mixed: Vec<Option<ContactParams>>,
    /// Incremented at every change, so cached pair tables know when to rebuild.
    version: u64,
}

fn tri(a: usize, b: usize) -> usize {
    let (hi, lo) = if a > b { (a, b) } else { (b, a) };
    hi * (hi - 1) / 2 + lo
}

impl SpeciesTable {
    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    /// Add a species; returns its index.
    pub fn push(&mut self, s: Species) -> usize {
        self.list.push(s);
        let n = self.list.len();
        self.mixed.resize(n * (n - 1) / 2, None);
        self.version += 1;
        n - 1
    }

    pub fn get(&self, i: usize) -> Option<&Species> {
        self.list.get(i)
    }

    /// Mutable access; marks the table changed.
    pub fn get_mut(&mut self, i: usize) -> Option<&mut Species> {
        self.version += 1;
        self.list.get_mut(i)
    }

    pub fn iter(&self) -> impl Iterator<Item = &Species> {
        self.list.iter()
    }

    /// Contact parameters for species a against b (own parameters if a = b).
    pub fn contact(&self, a: usize, b: usize) -> ContactParams {
        if a == b {
            return self.list[a].contact;
        }
        self.mixed[tri(a, b)].unwrap_or_else(|| ContactParams::mix(&self.list[a].contact, &self.list[b].contact))
    }

    /// Whether the mixed entry (a, b) was set explicitly.
    pub fn is_mixed_overridden(&self, a: usize, b: usize) -> bool {
        a != b && self.mixed[tri(a, b)].is_some()
    }

    /// Writable mixed entry (a ≠ b), frozen at the current harmonic means on first write.
    pub fn mixed_mut(&mut self, a: usize, b: usize) -> &mut ContactParams {
        assert!(a != b && a < self.list.len() && b < self.list.len());
        let current = self.contact(a, b);
        self.version += 1;
        self.mixed[tri(a, b)].get_or_insert(current)
    }

    /// Replace the mixed entry (a, b) (from a restart file).
    pub fn set_mixed(&mut self, a: usize, b: usize, p: ContactParams) {
        *self.mixed_mut(a, b) = p;
    }

    /// True if any species belongs to a friction class (MercuryDPM then integrates rotation).
    pub fn uses_rotation(&self) -> bool {
        self.list.iter().any(|s| s.kind().uses_rotation())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tutorial_species(dissipation: f64) -> ContactParams {
        let mut c = ContactParams::new(SpeciesKind::LinearViscoelastic);
        c.stiffness = 258.5;
        c.dissipation = dissipation;
        c
    }

    const M5MM: f64 = 2500.0 * 4.0 / 3.0 * PI * 0.005 * 0.005 * 0.005;

    #[test]
    fn tc_min_finds_the_interior_minimum() {
        let mut law = ContactParams::new(SpeciesKind::LinearViscoelastic);
        law.stiffness = 100.0;
        law.dissipation = 1.0;
        // M* = γ²/k = 0.01: 2k/M − γ²/M² is largest there
        let (t, _) = law.min_collision_time(0.006, 0.1);
        let at = |m: f64| law.collision_time(m).unwrap();
        assert!((t.unwrap() - at(0.01)).abs() < 1e-15);
        assert!(at(0.01) < at(0.006) && at(0.01) < at(0.1));
    }

    #[test]
    fn collision_time_and_restitution_table() {
        let el = tutorial_species(0.0);
        assert!((el.collision_time(M5MM).unwrap() - 4.99889e-3).abs() < 1e-8);
        assert!((el.collision_time(2.0 * M5MM).unwrap() - 7.06950e-3).abs() < 1e-8);
        let t4 = tutorial_species(0.0334);
        assert!((t4.collision_time(M5MM).unwrap() - 5.00302e-3).abs() < 1e-8);
        assert!((t4.restitution(M5MM).unwrap() - 0.88016).abs() < 1e-5);
        assert!((t4.collision_time(2.0 * M5MM).unwrap() - 7.07242e-3).abs() < 1e-8);
        assert!((t4.restitution(2.0 * M5MM).unwrap() - 0.91372).abs() < 1e-5);
    }

    #[test]
    fn setters_invert_getters() {
        let mut c = ContactParams::new(SpeciesKind::LinearViscoelastic);
        c.set_collision_time_and_restitution(0.005, 0.88, M5MM).unwrap();
        assert!((c.collision_time(M5MM).unwrap() - 0.005).abs() < 1e-15);
        assert!((c.restitution(M5MM).unwrap() - 0.88).abs() < 1e-12);
        c.set_stiffness_and_restitution(300.0, 0.5, M5MM).unwrap();
        assert!((c.restitution(M5MM).unwrap() - 0.5).abs() < 1e-12);
        assert!(c.set_collision_time_and_restitution(-1.0, 0.5, M5MM).is_err());
        assert!(c.set_collision_time_and_restitution(0.005, 1.5, M5MM).is_err());
    }

    #[test]
    fn mixing_is_harmonic_and_overridable() {
        let mut t = SpeciesTable::default();
        let mut a = Species::new(SpeciesKind::LinearViscoelasticFriction);
        a.density = 2500.0;
        a.contact.stiffness = 100.0;
        a.contact.sliding_friction = 0.5;
        let mut b = a.clone();
        b.contact.stiffness = 300.0;
        b.contact.sliding_friction = 0.0;
        t.push(a);
        t.push(b);
        let m = t.contact(0, 1);
        assert_eq!(m.stiffness, 150.0);
        assert_eq!(m.sliding_friction, 0.0);
        t.mixed_mut(1, 0).sliding_friction = 0.5;
        assert_eq!(t.contact(0, 1).sliding_friction, 0.5);
        assert_eq!(t.contact(0, 1).stiffness, 150.0);
    }
}
