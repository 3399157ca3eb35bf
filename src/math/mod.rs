//! Math at the bottom of the stack: vectors, quaternions with MercuryDPM's conventions,
//! the MercuryDPM random number generator and number formatting as C++ streams print it.

pub mod format;
pub mod quat;
pub mod rng;
pub mod wide;

/// A 3-vector of f64 (SI units wherever it is used).
pub type Vec3 = nalgebra::Vector3<f64>;

pub use quat::Quat;
pub use rng::MercuryRng;

/// Shorthand constructor.
#[inline(always)]
pub fn vec3(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

/// True if every component is finite.
pub fn is_finite(v: &Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}
