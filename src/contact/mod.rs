//! Contact laws. One file per law, each readable next to its formula:
//!
//! * [`normal`]: linear spring-dashpot `LinearViscoelasticNormalSpecies`, f_n = k δ − γ v_n.
//! * [`friction`]: sliding, rolling and torsion springs with dashpots and Coulomb caps
//!   (`SlidingFrictionSpecies`, `FrictionSpecies`).
//!
//! Conventions (MercuryDPM): for a pair, P is the particle with the lower id and I the other; the
//! unit normal n points from I to P; v_rel is the velocity of P relative to I at the contact point
//! c; v_n = v_rel·n < 0 while approaching; the force F acts on P and −F on I.

pub mod friction;
pub mod normal;

use crate::math::Vec3;

/// Spring history of one contact (m): sliding ξ_t, rolling ξ_r and torsion ξ_o springs.
/// It exists while the contact lasts and is lost when it opens.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct History {
    pub sliding: Vec3,
    pub rolling: Vec3,
    pub torsion: Vec3,
}

impl History {
    /// No spring stretched (the default).
    pub const ZERO: History = History {
        sliding: Vec3::new(0.0, 0.0, 0.0),
        rolling: Vec3::new(0.0, 0.0, 0.0),
        torsion: Vec3::new(0.0, 0.0, 0.0),
    };

    pub fn is_zero(&self) -> bool {
        *self == History::ZERO
    }

    /// Every spring +0 to the bit ([`History::ZERO`], not a −0 left by a negation).
    pub fn is_default_bits(&self) -> bool {
        [self.sliding, self.rolling, self.torsion].iter().all(|v| v.iter().all(|x| x.to_bits() == 0))
    }
}

impl Default for History {
    fn default() -> Self {
        History::ZERO
    }
}
