//! Walls (`WallHandler`): each type answers one question — the signed distance d from a particle
//! centre to the wall and the unit normal pointing from the particle into the wall — and the
//! contact law does the rest (contact iff d < r, overlap δ = r − d, no upper limit).
//!
//! * [`infinite`]: a plane (`InfiniteWall`).
//! * [`intersection`]: a convex solid, the intersection of half-spaces (`IntersectionOfWalls`),
//!   with face, edge and vertex contacts; prisms.
//! * [`axisymmetric`]: a solid of revolution, an intersection evaluated in the (r, z) half-plane
//!   (`AxisymmetricIntersectionOfWalls`).
//!
//! Every wall has a position, an orientation, a velocity and an angular velocity (about its own
//! position); the velocity of the wall at a contact point c is v + ω × (c − position).

pub mod axisymmetric;
pub mod infinite;
pub mod intersection;

use crate::math::{Quat, Vec3};
pub use axisymmetric::Axisymmetric;
pub use intersection::Polytope;
use rayon::prelude::*;

/// Where a wall is from a particle centre: the signed distance d and the unit normal n from the
/// particle into the wall, given as n = m s with m along n and s > 0. A cylinder gives m = ρ and
/// s = 1/|ρ|, so that the products with m in n·v and f n wait for neither the square root nor the
/// division; other walls m = n, s = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gap {
    pub distance: f64,
    pub along: Vec3,
    pub scale: f64,
}

impl Gap {
    /// A gap with the unit normal itself.
    #[inline(always)]
    pub fn unit(distance: f64, normal: Vec3) -> Self {
        Gap { distance, along: normal, scale: 1.0 }
    }

    /// The unit normal n = m s.
    #[inline(always)]
    pub fn normal(&self) -> Vec3 {
        self.along * self.scale
    }
}

/// Work that needs a wall's distance function x, r → the [`Gap`] where d < r (see
/// [`Wall::with_distance`]).
pub trait WithDistance {
    type Out;
    fn run(self, distance: impl Fn(&Vec3, f64) -> Option<Gap> + Sync) -> Self::Out;
}

/// The geometry of a wall.
#[derive(Clone, Debug, PartialEq)]
pub enum WallShape {
    /// Plane through the wall position with outward normal = orientation axis (cached here).
    Infinite { normal: Vec3 },
    /// Convex solid; faces in the wall's own frame.
    Intersection(Polytope),
    /// Solid of revolution about the orientation axis through the wall position.
    Axisymmetric(Axisymmetric),
}

/// A wall with its species and motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Wall {
    pub shape: WallShape,
    pub species: usize,
    pub position: Vec3,
    pub orientation: Quat,
    pub velocity: Vec3,
    pub angular_velocity: Vec3,
    /// Total force and torque (about the wall position) exerted by the particles in the last
    /// force evaluation: a sum over its contact records, so current once they are recorded
    /// ([`crate::simulation::Simulation::record_contacts`]).
    pub force: Vec3,
    pub torque: Vec3,
}

impl Wall {
    fn with_shape(shape: WallShape) -> Self {
        Wall {
            shape,
            species: 0,
            position: Vec3::zeros(),
            orientation: Quat::IDENTITY,
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
        }
    }

    /// An `InfiniteWall` through `point` whose normal points out of the particle region (into the wall).
    pub fn infinite(normal: Vec3, point: Vec3) -> Result<Self, String> {
        let mut w = Wall::with_shape(WallShape::Infinite { normal: Vec3::x() });
        w.set_infinite(normal, point)?;
        Ok(w)
    }

    /// Re-set an infinite wall (`InfiniteWall::set`); error for other wall types.
    pub fn set_infinite(&mut self, normal: Vec3, point: Vec3) -> Result<(), String> {
        let n = infinite::unit_normal(normal)?;
        if !crate::math::is_finite(&point) {
            return Err(format!("wall point must be finite, got ({}, {}, {})", point.x, point.y, point.z));
        }
        match &mut self.shape {
            WallShape::Infinite { normal } => {
                *normal = n;
                self.orientation = Quat::from_normal(n);
                self.position = point;
                Ok(())
            }
            _ => Err("set(normal, point) applies to an InfiniteWall only".into()),
        }
    }

    pub fn intersection(p: Polytope) -> Self {
        Wall::with_shape(WallShape::Intersection(p))
    }

    pub fn axisymmetric(a: Axisymmetric) -> Self {
        let mut w = Wall::with_shape(WallShape::Axisymmetric(a));
        w.orientation = Quat::from_normal(Vec3::z());
        w
    }

    /// MercuryDPM class name, as written to restart files.
    pub fn type_name(&self) -> &'static str {
        match self.shape {
            WallShape::Infinite { .. } => "InfiniteWall",
            WallShape::Intersection(_) => "IntersectionOfWalls",
            WallShape::Axisymmetric(_) => "AxisymmetricIntersectionOfWalls",
        }
    }

    /// Signed distance d and unit normal n (from the particle into the wall) for a particle at x
    /// with interaction radius r; `None` when d ≥ r (no contact).
    #[inline]
    pub fn contact(&self, x: &Vec3, r: f64) -> Option<(f64, Vec3)> {
        self.gap(x, r).map(|g| (g.distance, g.normal()))
    }

    /// [`Wall::contact`] as a [`Gap`].
    #[inline]
    pub fn gap(&self, x: &Vec3, r: f64) -> Option<Gap> {
        struct At<'a>(&'a Vec3, f64);
        impl WithDistance for At<'_> {
            type Out = Option<Gap>;
            fn run(self, distance: impl Fn(&Vec3, f64) -> Option<Gap> + Sync) -> Self::Out {
                distance(self.0, self.1)
            }
        }
        self.with_distance(At(x, r))
    }

    /// Append to `out`, in increasing order, the particles (positions `pos`, radii `radius`)
    /// this wall reaches within their `reach`: d < r_i + reach_i. On rayon's threads with
    /// `parallel`.
    pub fn near_particles(&self, pos: &[Vec3], radius: &[f64], reach: &[f64], parallel: bool, out: &mut Vec<u32>) {
        struct Near<'a> {
            pos: &'a [Vec3],
            radius: &'a [f64],
            reach: &'a [f64],
            parallel: bool,
            out: &'a mut Vec<u32>,
        }
        impl WithDistance for Near<'_> {
            type Out = ();
            fn run(self, distance: impl Fn(&Vec3, f64) -> Option<Gap> + Sync) {
                let Near { pos, radius, reach, parallel, out } = self;
                let (radius, reach) = (&radius[..pos.len()], &reach[..pos.len()]);
                let near = |i: &u32| distance(&pos[*i as usize], radius[*i as usize] + reach[*i as usize]).is_some();
                let all = 0..pos.len() as u32;
                if parallel {
                    // rayon's extend keeps the order
                    out.par_extend(all.into_par_iter().filter(near));
                } else {
                    out.extend(all.filter(near));
                }
            }
        }
        self.with_distance(Near { pos, radius, reach, parallel, out })
    }

    /// Run `job` with this wall's distance function (as in [`Wall::contact`]) compiled for its
    /// shape: a loop over many particles matches the shape once, not per particle.
    #[inline]
    pub fn with_distance<J: WithDistance>(&self, job: J) -> J::Out {
        let o = &self.position;
        // inlined into the job's loop (left to itself, the compiler calls them)
        match &self.shape {
            WallShape::Infinite { normal } => job.run(
                #[inline(always)]
                |x, r| infinite::distance(normal, o, x, r).map(|(d, n)| Gap::unit(d, n)),
            ),
            WallShape::Intersection(p) => {
                let q = &self.orientation;
                job.run(
                    #[inline(always)]
                    |x, r| p.distance(&q.rotate_back(x - o), r).map(|(d, n)| Gap::unit(d, q.rotate(n))),
                )
            }
            WallShape::Axisymmetric(a) => {
                let axis = self.orientation.axis();
                if axisymmetric::is_z(&axis) {
                    revolve(job, a, o, axisymmetric::AboutZ)
                } else {
                    revolve(job, a, o, axis)
                }
            }
        }
    }

    /// Velocity of the wall material at point c: v + ω × (c − position).
    #[inline]
    pub fn velocity_at(&self, c: &Vec3) -> Vec3 {
        self.velocity + self.angular_velocity.cross(&(c - self.position))
    }

    /// Whether the wall moves or rotates (then it is integrated every step).
    pub fn is_moving(&self) -> bool {
        self.velocity != Vec3::zeros() || self.angular_velocity != Vec3::zeros()
    }

    /// Advance position and orientation by one step: x += v dt, q updated with ω dt.
    pub fn integrate(&mut self, dt: f64) {
        if self.velocity != Vec3::zeros() {
            self.position += self.velocity * dt;
        }
        if self.angular_velocity != Vec3::zeros() {
            self.orientation.update_angular_displacement(self.angular_velocity * dt);
            if let WallShape::Infinite { normal } = &mut self.shape {
                *normal = self.orientation.axis();
            }
        }
    }

    /// Set the orientation (keeps an infinite wall's cached normal in step).
    pub fn set_orientation(&mut self, q: Quat) {
        self.orientation = q.normalized();
        if let WallShape::Infinite { normal } = &mut self.shape {
            *normal = self.orientation.axis();
        }
    }
}

/// `job` with the distance function of the solid of revolution `a` about `axis` through `o`.
#[inline(always)]
fn revolve<J: WithDistance>(job: J, a: &Axisymmetric, o: &Vec3, axis: impl axisymmetric::Axis + Sync) -> J::Out {
    job.run(
        #[inline(always)]
        |x, r| a.gap(o, &axis, x, r),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_particles_are_those_in_reach_in_order_serial_or_parallel() {
        // a floor at z = 0 (normal −z) and a cylinder of radius 1 about the z axis, against
        // particles of radius 0.1 spread over [−1.5, 1.5]² × [−0.5, 2.5]
        let floor = Wall::infinite(Vec3::new(0.0, 0.0, -1.0), Vec3::zeros()).unwrap();
        let mut profile = Polytope::default();
        profile.add_plane(Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0)).unwrap();
        let cylinder = Wall::axisymmetric(Axisymmetric { profile, displayed_segments: vec![] });
        let mut rng = crate::math::MercuryRng::with_seed(7);
        let pos: Vec<Vec3> = (0..5000)
            .map(|_| Vec3::new(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-0.5, 2.5)))
            .collect();
        let radius = vec![0.1; pos.len()];
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        for wall in [&floor, &cylinder] {
            let expect: Vec<u32> =
                (0..pos.len() as u32).filter(|&i| wall.contact(&pos[i as usize], 0.1 + 0.05).is_some()).collect();
            assert!(expect.len() > 100 && expect.len() < pos.len() - 100);
            for parallel in [false, true] {
                let mut got = vec![];
                two.install(|| wall.near_particles(&pos, &radius, &vec![0.05; pos.len()], parallel, &mut got));
                assert_eq!(got, expect, "{} parallel={parallel}", wall.type_name());
            }
        }
    }
}
