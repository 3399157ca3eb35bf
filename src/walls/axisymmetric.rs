//! `AxisymmetricIntersectionOfWalls`: a solid of revolution about an axis a through the wall
//! position o. Its profile is an [`Polytope`] given in the (r, 0, z) half-plane, e.g. the face
//! (normal (1,0,0), point (R,0,0)) is a cylinder of radius R that is solid for r > R.
//!
//! For a particle at x: p = x − o, z = p·a, ρ = p − z a, r = |ρ|; the profile gives distance d and
//! normal (n_r, ·, n_z) at (r, 0, z), mapped back as n = n_r ρ/r + n_z a. For a cylinder (one
//! face, normal (1, 0, 0), at R) that is d = R − r and n = ρ/r, computed so: the same contacts
//! and distances for finite positions, and the normal to rounding, with fewer operations.

use super::Gap;
use super::intersection::Polytope;
use crate::math::Vec3;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Axisymmetric {
    /// The profile in (r, 0, z) coordinates.
    pub profile: Polytope,
    /// Axial intervals [z0, z1, z2, z3, ...] (pairs) drawn in VTK output; empty = everything.
    pub displayed_segments: Vec<f64>,
}

/// The axis of revolution a: splits p into z = p·a and ρ = p − z a.
pub trait Axis: Copy {
    fn vector(&self) -> Vec3;
    fn split(&self, p: &Vec3) -> (f64, Vec3);
}

impl Axis for Vec3 {
    #[inline(always)]
    fn vector(&self) -> Vec3 {
        *self
    }
    #[inline(always)]
    fn split(&self, p: &Vec3) -> (f64, Vec3) {
        let z = p.dot(self);
        (z, p - self * z)
    }
}

/// The z axis: z = p_z and ρ = (p_x, p_y, 0), what the general split gives for a = (0, 0, 1),
/// without its products.
#[derive(Clone, Copy, Debug)]
pub struct AboutZ;

impl Axis for AboutZ {
    #[inline(always)]
    fn vector(&self) -> Vec3 {
        Vec3::z()
    }
    #[inline(always)]
    fn split(&self, p: &Vec3) -> (f64, Vec3) {
        (p.z, Vec3::new(p.x, p.y, 0.0))
    }
}

/// Whether an axis is the z axis up to the rounding of an orientation quaternion (the axis of
/// a wall set to (0, 0, 1) comes back as (2.2·10⁻¹⁶, 0, 1 − 2.2·10⁻¹⁶)).
pub fn is_z(axis: &Vec3) -> bool {
    (axis - Vec3::z()).norm_squared() < 1e-28
}

impl Axisymmetric {
    /// Distance and normal of a particle at x with interaction radius r.
    pub fn distance(&self, origin: &Vec3, axis: &Vec3, x: &Vec3, r: f64) -> Option<(f64, Vec3)> {
        self.gap(origin, axis, x, r).map(|g| (g.distance, g.normal()))
    }

    /// [`Axisymmetric::distance`] as a [`Gap`]: a cylinder's is ρ and 1/|ρ|.
    #[inline(always)]
    pub fn gap(&self, origin: &Vec3, axis: &impl Axis, x: &Vec3, r: f64) -> Option<Gap> {
        let (z, rho) = axis.split(&(x - origin));
        let rho2 = rho.norm_squared();
        if let [face] = &self.profile.faces[..]
            && face.normal == Vec3::x()
        {
            // a cylinder of radius R = point.x, solid beyond it: d = R − |ρ| ≥ r when
            // |ρ|² < (R − r)², known with a margin for rounding before the square root (a
            // cylinder's candidates are most of a silo's or an hourglass's wall candidates)
            let radius = face.point.x;
            let inner = radius - r;
            if inner > 0.0 && rho2 < inner * inner * (1.0 - 1e-12) {
                return None;
            }
            // 1/|ρ| = |ρ| · 1/|ρ|²: the square root and the division run side by side
            let (rn, inv_rho2) = (rho2.sqrt(), 1.0 / rho2);
            let d = radius - rn;
            return (d < r).then(|| {
                if rn > 0.0 {
                    Gap { distance: d, along: rho, scale: rn * inv_rho2 }
                } else {
                    Gap::unit(d, any_perpendicular(&axis.vector()))
                }
            });
        }
        let rn = rho2.sqrt();
        let (d, n) = self.profile.distance(&Vec3::new(rn, 0.0, z), r)?;
        let radial = if rn > 0.0 { rho / rn } else { any_perpendicular(&axis.vector()) };
        Some(Gap::unit(d, radial * n.x + axis.vector() * n.z))
    }
}

/// A unit vector normal to the unit vector a.
pub fn any_perpendicular(a: &Vec3) -> Vec3 {
    let t = if a.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    a.cross(&t).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_z_axis_of_a_quaternion_counts_as_z() {
        let axis = crate::math::Quat::from_normal(Vec3::z()).axis();
        assert!(is_z(&axis), "{axis:?}");
        assert!(!is_z(&Vec3::new(1e-9, 0.0, 1.0).normalize()) && !is_z(&Vec3::x()));
    }

    #[test]
    fn cylinder_pushes_inwards() {
        let mut profile = Polytope::default();
        profile.add_plane(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.05, 0.0, 0.0)).unwrap();
        let cyl = Axisymmetric { profile, displayed_segments: vec![] };
        let o = Vec3::new(0.05, 0.05, 0.0);
        let x = Vec3::new(0.05, 0.05 + 0.047, 0.3);
        let (d, n) = cyl.distance(&o, &Vec3::z(), &x, 0.006).unwrap();
        assert!((d - 0.003).abs() < 1e-12);
        assert!((n - Vec3::y()).norm() < 1e-12);
        assert!(cyl.distance(&o, &Vec3::z(), &Vec3::new(0.05, 0.05, 0.3), 0.006).is_none());
    }

    /// The general formula of the module documentation, step by step (the reference).
    fn general(a: &Axisymmetric, o: &Vec3, axis: &Vec3, x: &Vec3, r: f64) -> Option<(f64, Vec3)> {
        let p = x - o;
        let z = p.dot(axis);
        let rho = p - axis * z;
        let rn = rho.norm();
        let (d, n) = a.profile.distance(&Vec3::new(rn, 0.0, z), r)?;
        Some((d, rho / rn * n.x + axis * n.z))
    }

    /// For a cylinder (with its test on |ρ|² before the square root) the shortcut finds the
    /// contacts and distances the general formula finds, right at the edge of reach (R − r) too,
    /// and the normal to rounding, about the z axis and about a tilted one; a cone takes the
    /// general path. About the z axis, [`AboutZ`] gives what the general split gives, bit for
    /// bit.
    #[test]
    fn the_shortcut_of_a_cylinder_gives_the_general_formula() {
        let mut cylinder = Polytope::default();
        cylinder.add_plane(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.05, 0.0, 0.0)).unwrap();
        let cone = Polytope::create_open_prism(&[
            Vec3::new(0.05, 0.0, 0.35),
            Vec3::new(0.025, 0.0, 0.3),
            Vec3::new(0.05, 0.0, 0.25),
        ])
        .unwrap();
        let (o, r) = (Vec3::new(0.05, 0.05, 0.0), 0.006);
        let tilted = Vec3::new(0.1, 0.2, 1.0).normalize();
        let mut seen = [0; 2];
        for profile in [cylinder, cone] {
            let a = Axisymmetric { profile, displayed_segments: vec![] };
            for axis in [Vec3::z(), tilted] {
                for k in -2000..=2000 {
                    // every other point with |ρ| (about z) within 10⁻¹³ m of R − r, the others
                    // spread over R − r ± 1 cm; directions all round, heights over the neck's
                    // lower cone (z from 0.24 to 0.28 m)
                    let spread = if k % 2 == 0 { 1e-16 } else { 1e-5 };
                    let rn = 0.05 - r + (k / 2) as f64 * spread;
                    let phi = k as f64 * 0.7;
                    let x = o + Vec3::new(rn * phi.cos(), rn * phi.sin(), 0.26 + k as f64 * 1e-5);
                    let got = a.distance(&o, &axis, &x, r);
                    let want = general(&a, &o, &axis, &x, r);
                    if axis == Vec3::z() {
                        assert_eq!(a.gap(&o, &AboutZ, &x, r), a.gap(&o, &axis, &x, r), "|ρ| = {rn}");
                    }
                    assert_eq!(got.map(|g| g.0), want.map(|w| w.0), "|ρ| = {rn}, axis {axis:?}");
                    if let (Some((_, n)), Some((_, m))) = (got, want) {
                        assert!((n - m).norm() < 1e-15, "|ρ| = {rn}, axis {axis:?}: {n:?} against {m:?}");
                    }
                    seen[usize::from(got.is_some())] += 1;
                }
            }
        }
        assert!(seen[0] > 1000 && seen[1] > 1000, "{seen:?}");
    }
}
