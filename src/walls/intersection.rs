//! `IntersectionOfWalls`: a convex solid, the intersection of half-spaces. Face i is the plane
//! through p_i with unit normal n_i pointing from the particle region into the solid; the solid is
//! {y : n_i·(y − p_i) ≥ 0 for all i}. The signed distance of x to face i is d_i = n_i·(p_i − x).
//!
//! Distance to the solid (MercuryDPM's `getDistanceAndNormal`): if some d_i ≥ r there is no
//! contact. Otherwise take the face a with the largest d (least overlap) and the next two, b and c.
//! Project x onto face a; if the projection lies outside face b (and d_b > −r) the contact is with
//! the edge a∩b: distance and normal from the nearest point of that line; if that point also lies
//! outside face c, with the vertex a∩b∩c. Otherwise it is a face contact with distance d_a and
//! normal n_a.

use crate::math::Vec3;

/// One bounding plane, in the wall's own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    pub normal: Vec3,
    pub point: Vec3,
}

impl Face {
    #[inline(always)]
    fn distance(&self, x: &Vec3) -> f64 {
        self.normal.dot(&(self.point - x))
    }
}

/// A convex solid given by its faces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polytope {
    pub faces: Vec<Face>,
}

impl Polytope {
    /// Add the half-space behind the plane through `point` with normal `normal` (pointing into
    /// the solid) — `IntersectionOfWalls::addObject`.
    pub fn add_plane(&mut self, normal: Vec3, point: Vec3) -> Result<(), String> {
        let n = super::infinite::unit_normal(normal)?;
        self.faces.push(Face { normal: n, point });
        Ok(())
    }

    /// Closed prism through `points` listed clockwise about the prism axis
    /// a = unit(p1 − p0) × unit(p2 − p0): face i through p_i with normal (p_i − p_{i+1}) × a,
    /// including the face from the last point back to the first (`createPrism`).
    pub fn create_prism(points: &[Vec3]) -> Result<Self, String> {
        Self::prism(points, true)
    }

    /// As [`Polytope::create_prism`] without the closing face (`createOpenPrism`).
    pub fn create_open_prism(points: &[Vec3]) -> Result<Self, String> {
        Self::prism(points, false)
    }

    fn prism(points: &[Vec3], closed: bool) -> Result<Self, String> {
        if points.len() < 3 {
            return Err(format!("a prism needs at least 3 points, got {}", points.len()));
        }
        let u = (points[1] - points[0]).try_normalize(0.0);
        let v = (points[2] - points[0]).try_normalize(0.0);
        let axis = match (u, v) {
            (Some(u), Some(v)) => u.cross(&v).try_normalize(1e-12),
            _ => None,
        }
        .ok_or("prism points must not coincide or be collinear (the first three define the axis)")?;
        let n = points.len();
        let count = if closed { n } else { n - 1 };
        let mut p = Polytope::default();
        for i in 0..count {
            let (a, b) = (points[i], points[(i + 1) % n]);
            p.add_plane((a - b).cross(&axis), a)
                .map_err(|_| format!("prism points {i} and {} coincide", (i + 1) % n))?;
        }
        Ok(p)
    }

    /// Signed distance and normal (from the particle into the solid) of a particle at `x` (wall
    /// frame) with interaction radius r, or `None` if not in contact.
    #[inline(always)]
    pub fn distance(&self, x: &Vec3, r: f64) -> Option<(f64, Vec3)> {
        let [face] = &self.faces[..] else { return self.distance_of_many(x, r) };
        // one face: a plane (the generic search below ends in this face contact too)
        let d = face.distance(x);
        (d < r).then_some((d, face.normal))
    }

    /// [`Polytope::distance`] of a solid with no face or with several.
    #[inline(always)]
    fn distance_of_many(&self, x: &Vec3, r: f64) -> Option<(f64, Vec3)> {
        if self.faces.is_empty() {
            return None;
        }
        // The three largest distances, largest first.
        let mut best = [(f64::NEG_INFINITY, usize::MAX); 3];
        for (i, f) in self.faces.iter().enumerate() {
            let d = f.distance(x);
            if d >= r {
                return None;
            }
            if d > best[2].0 {
                if d > best[0].0 {
                    best = [(d, i), best[0], best[1]];
                } else if d > best[1].0 {
                    best = [best[0], (d, i), best[1]];
                } else {
                    best[2] = (d, i);
                }
            }
        }
        let (da, a) = best[0];
        // no face gave a distance (all NaN or -inf: a position out of floating-point range)
        let fa = self.faces.get(a)?;
        let (db, b) = best[1];
        if b != usize::MAX && db > -r {
            let fb = &self.faces[b];
            let projected = x + fa.normal * da;
            if fb.distance(&projected) > 0.0
                && let Some(edge) = nearest_on_edge(fa, fb, x, da, db)
            {
                let (dc, c) = best[2];
                if c != usize::MAX && dc > -r {
                    let fc = &self.faces[c];
                    if fc.distance(&edge) > 0.0
                        && let Some(v) = vertex(fa, fb, fc)
                    {
                        return towards(x, &v, r);
                    }
                }
                return towards(x, &edge, r);
            }
        }
        Some((da, fa.normal))
    }

    /// The polygon of each face clipped by the other faces and by the box [lo, hi] (for display).
    pub fn face_polygons(&self, lo: &Vec3, hi: &Vec3) -> Vec<Vec<Vec3>> {
        let mut out = Vec::new();
        for (i, f) in self.faces.iter().enumerate() {
            let mut poly = plane_in_box(&f.normal, &f.point, lo, hi);
            for (j, g) in self.faces.iter().enumerate() {
                if i != j && poly.len() >= 3 {
                    // keep the solid side of face j: n_j·(y − p_j) ≥ 0
                    poly = clip(&poly, &g.normal, g.normal.dot(&g.point));
                }
            }
            if poly.len() >= 3 {
                out.push(poly);
            }
        }
        out
    }
}

/// Nearest point to x on the line where faces a and b meet: y = x + α n_a + β n_b with
/// α + β c = d_a, α c + β = d_b, c = n_a·n_b.
fn nearest_on_edge(fa: &Face, fb: &Face, x: &Vec3, da: f64, db: f64) -> Option<Vec3> {
    let c = fa.normal.dot(&fb.normal);
    let det = 1.0 - c * c;
    if det <= 1e-14 {
        return None; // parallel faces: no edge
    }
    let alpha = (da - c * db) / det;
    let beta = (db - c * da) / det;
    Some(x + fa.normal * alpha + fb.normal * beta)
}

/// Intersection point of three planes (None if they do not meet in a point).
fn vertex(a: &Face, b: &Face, c: &Face) -> Option<Vec3> {
    let m = nalgebra::Matrix3::from_rows(&[a.normal.transpose(), b.normal.transpose(), c.normal.transpose()]);
    let rhs = Vec3::new(a.normal.dot(&a.point), b.normal.dot(&b.point), c.normal.dot(&c.point));
    m.lu().solve(&rhs)
}

/// Contact with a point q of the solid (edge or vertex): distance |q − x| and normal towards q.
fn towards(x: &Vec3, q: &Vec3, r: f64) -> Option<(f64, Vec3)> {
    let d = q - x;
    let dist = d.norm();
    if dist >= r || dist == 0.0 {
        return None;
    }
    Some((dist, d / dist))
}

/// Polygon of the plane n·y = n·p inside the axis-aligned box [lo, hi].
pub fn plane_in_box(n: &Vec3, p: &Vec3, lo: &Vec3, hi: &Vec3) -> Vec<Vec3> {
    // A large square in the plane, then clipped to the six box faces.
    let t1 = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let u = n.cross(&t1).normalize();
    let v = n.cross(&u);
    // the box centre projected onto the plane
    let c = (lo + hi) * 0.5;
    let centre = c - n * n.dot(&(c - p));
    let size = (hi - lo).norm().max(1.0) * 4.0;
    let mut poly =
        vec![centre + (u + v) * size, centre + (u - v) * size, centre - (u + v) * size, centre + (v - u) * size];
    for k in 0..3 {
        let mut e = Vec3::zeros();
        e[k] = 1.0;
        poly = clip(&poly, &e, lo[k]);
        poly = clip(&poly, &(-e), -hi[k]);
    }
    poly
}

/// Sutherland–Hodgman: keep the part of a convex polygon with m·y ≥ c.
pub fn clip(poly: &[Vec3], m: &Vec3, c: f64) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let (sa, sb) = (m.dot(&a) - c, m.dot(&b) - c);
        if sa >= 0.0 {
            out.push(a);
        }
        if (sa >= 0.0) != (sb >= 0.0) {
            out.push(a + (b - a) * (sa / (sa - sb)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The obstacle of T8: [0.125, 0.375] × [0.125, 0.375], infinite in z.
    fn square() -> Polytope {
        let mut p = Polytope::default();
        p.add_plane(Vec3::new(-1.0, 0.0, 0.0), Vec3::new(0.375, 0.0, 0.0)).unwrap();
        p.add_plane(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.125, 0.0, 0.0)).unwrap();
        p.add_plane(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 0.375, 0.0)).unwrap();
        p.add_plane(Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.125, 0.0)).unwrap();
        p
    }

    #[test]
    fn face_edge_and_no_contact() {
        let p = square();
        let (d, n) = p.distance(&Vec3::new(0.378, 0.25, 0.0), 0.005).unwrap();
        assert!((d - 0.003).abs() < 1e-12 && (n - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        // near the corner (0.375, 0.375), outside both faces
        let x = Vec3::new(0.378, 0.379, 0.0);
        let (d, n) = p.distance(&x, 0.006).unwrap();
        assert!((d - (0.003f64.hypot(0.004))).abs() < 1e-12);
        assert!((n - Vec3::new(-0.6, -0.8, 0.0)).norm() < 1e-9);
        // diagonal distance 0.005 exceeds r = 0.0045 although each face distance is below it
        assert!(p.distance(&x, 0.0045).is_none());
        assert!(p.distance(&Vec3::new(0.25, 0.39, 0.0), 0.005).is_none());
    }

    #[test]
    fn prism_faces_point_into_the_solid() {
        let pts = [
            Vec3::new(0.125, -0.125, 0.0),
            Vec3::new(-0.125, -0.125, 0.0),
            Vec3::new(-0.125, 0.125, 0.0),
            Vec3::new(0.125, 0.125, 0.0),
        ];
        let p = Polytope::create_prism(&pts).unwrap();
        assert_eq!(p.faces.len(), 4);
        assert!((p.faces[0].normal - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        let (d, n) = p.distance(&Vec3::new(0.0, -0.128, 0.0), 0.005).unwrap();
        assert!((d - 0.003).abs() < 1e-12 && (n - Vec3::y()).norm() < 1e-12);
        assert_eq!(Polytope::create_open_prism(&pts).unwrap().faces.len(), 3);
        assert!(Polytope::create_prism(&pts[..2]).is_err());
    }

    #[test]
    fn vertex_contact_of_a_cube() {
        let mut p = Polytope::default();
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = 1.0;
            p.add_plane(e, Vec3::zeros()).unwrap();
            p.add_plane(-e, e).unwrap();
        }
        let x = Vec3::new(1.002, 1.002, 1.001);
        let (d, n) = p.distance(&x, 0.01).unwrap();
        assert!((d - (x - Vec3::new(1.0, 1.0, 1.0)).norm()).abs() < 1e-12);
        assert!((n + (x - Vec3::new(1.0, 1.0, 1.0)).normalize()).norm() < 1e-9);
        let polys = p.face_polygons(&Vec3::new(-1.0, -1.0, -1.0), &Vec3::new(2.0, 2.0, 2.0));
        assert_eq!(polys.len(), 6);
        assert!(polys.iter().all(|q| q.len() == 4));
        // each polygon is the unit square of its face: in the face plane, inside the unit cube
        for (q, f) in polys.iter().zip(&p.faces) {
            for v in q {
                assert!(f.normal.dot(&(v - f.point)).abs() < 1e-12, "{v:?} is off its face");
                assert!(v.iter().all(|&c| (-1e-12..=1.0 + 1e-12).contains(&c)), "{v:?} is outside the cube");
            }
        }
    }
}
