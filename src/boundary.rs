//! `PeriodicBoundary`: a pair of periodic planes. `set(n, left, right)` normalises n (scaling the
//! distances with it); a particle whose coordinate u = x·n leaves [left, right] after the drift is
//! shifted by ∓(right − left) n, once per step.
//!
//! Contacts across the boundary use the minimum image of the separation along n, computed from the
//! current positions at every force evaluation, so they act on the real particles, keep their
//! tangential history when a particle crosses, and never create extra particles. dem supports
//! normals along a coordinate axis (any number of axes at once, corners included).

use crate::math::Vec3;

#[derive(Clone, Debug, PartialEq)]
pub struct PeriodicBoundary {
    /// Unit normal as given (after normalisation).
    pub normal: Vec3,
    /// Scale applied to the user's distances (1/|n| of the normal the user gave).
    pub scale_factor: f64,
    pub left: f64,
    pub right: f64,
    /// Coordinate axis of the normal (0, 1, 2).
    pub axis: usize,
    /// Lab-frame interval [lo, hi) along that axis.
    pub lo: f64,
    pub hi: f64,
}

impl PeriodicBoundary {
    /// `PeriodicBoundary::set(normal, distanceLeft, distanceRight)`.
    pub fn new(normal: Vec3, left: f64, right: f64) -> Result<Self, String> {
        let len = normal.norm();
        if !(len > 0.0 && len.is_finite()) {
            return Err(format!(
                "periodic boundary normal must be non-zero and finite, got ({}, {}, {})",
                normal.x, normal.y, normal.z
            ));
        }
        if !(left.is_finite() && right.is_finite()) {
            return Err(format!("periodic boundary positions must be finite, got left {left}, right {right}"));
        }
        let n = normal / len;
        let axis = (0..3).find(|&k| (n[k].abs() - 1.0).abs() < 1e-12).ok_or_else(|| {
            format!("dem supports periodic boundaries with a normal along x, y or z; got ({}, {}, {})", n.x, n.y, n.z)
        })?;
        let (l, r) = (left / len, right / len);
        if r <= l {
            return Err(format!("periodic boundary needs right > left, got left {left}, right {right}"));
        }
        let s = n[axis].signum();
        let (a, b) = (s * l, s * r);
        Ok(PeriodicBoundary { normal: n, scale_factor: 1.0 / len, left: l, right: r, axis, lo: a.min(b), hi: a.max(b) })
    }

    /// Period length L = right − left.
    pub fn length(&self) -> f64 {
        self.hi - self.lo
    }

    /// The shift vector n (right − left).
    pub fn shift(&self) -> Vec3 {
        self.normal * (self.right - self.left)
    }

    /// Move a position back into [lo, hi) if it left (MercuryDPM's rule: shift towards the
    /// nearer plane's partner). Returns true if it moved.
    #[inline]
    pub fn wrap(&self, x: &mut Vec3) -> bool {
        let u = x[self.axis];
        if u < self.lo {
            x[self.axis] = u + self.length();
            true
        } else if u >= self.hi {
            x[self.axis] = u - self.length();
            true
        } else {
            false
        }
    }
}

/// The periodic box as the hot loops use it: wrapping positions and the minimum-image
/// convention along the periodic axes (|L| ≥ twice the interaction range is checked when the
/// simulation starts). A non-periodic axis has bounds ∓∞, so every test on it is false and the
/// same straight-line code serves every box: three compares per axis with fixed components,
/// nothing indexed at run time (which would push the vector through memory), and branches that
/// predict well because wrapping is rare.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinImage {
    /// Period per axis, 0 when not periodic.
    period: [f64; 3],
    /// Wrap bounds [lo, hi) per axis; −∞, +∞ when not periodic.
    lo: [f64; 3],
    hi: [f64; 3],
    /// L/2 per axis (exact: a multiplication by 0.5); +∞ when not periodic.
    half: [f64; 3],
}

impl Default for MinImage {
    /// No periodic axis.
    fn default() -> Self {
        MinImage { period: [0.0; 3], lo: [f64::NEG_INFINITY; 3], hi: [f64::INFINITY; 3], half: [f64::INFINITY; 3] }
    }
}

/// One axis of [`MinImage::wrap`].
#[inline(always)]
fn wrap_axis(x: &mut f64, lo: f64, hi: f64, period: f64) -> bool {
    if *x < lo {
        *x += period;
        true
    } else if *x >= hi {
        *x -= period;
        true
    } else {
        false
    }
}

/// One axis of [`MinImage::apply`].
#[inline(always)]
fn nearest_axis(d: &mut f64, half: f64, period: f64) {
    if *d > half {
        *d -= period;
    } else if *d < -half {
        *d += period;
    }
}

impl MinImage {
    pub fn from_boundaries(b: &[PeriodicBoundary]) -> Self {
        let mut m = MinImage::default();
        for pb in b {
            let k = pb.axis;
            m.period[k] = pb.length();
            m.lo[k] = pb.lo;
            m.hi[k] = pb.hi;
            m.half[k] = 0.5 * m.period[k];
        }
        m
    }

    /// Some axis is periodic.
    pub fn any(&self) -> bool {
        self.period.iter().any(|&p| p != 0.0)
    }

    /// [`PeriodicBoundary::wrap`] for every periodic axis: x ± L when x left [lo, hi); true if
    /// x moved.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vec3) -> bool {
        let (lo, hi, p) = (&self.lo, &self.hi, &self.period);
        // `|` not `||`: all three axes are always visited
        wrap_axis(&mut x.x, lo[0], hi[0], p[0])
            | wrap_axis(&mut x.y, lo[1], hi[1], p[1])
            | wrap_axis(&mut x.z, lo[2], hi[2], p[2])
    }

    /// Whether |d| > L/2 − margin on some periodic axis (where [`MinImage::apply`] changes d, or
    /// may after each end moves by margin/2).
    pub fn near_half_period(&self, d: &Vec3, margin: f64) -> bool {
        (0..3).any(|k| self.period[k] != 0.0 && d[k].abs() > self.half[k] - margin)
    }

    /// Reduce a separation vector to its nearest image: d ∓ L where |d| > L/2.
    #[inline(always)]
    pub fn apply(&self, d: &mut Vec3) {
        let (h, p) = (&self.half, &self.period);
        nearest_axis(&mut d.x, h[0], p[0]);
        nearest_axis(&mut d.y, h[1], p[1]);
        nearest_axis(&mut d.z, h[2], p[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_and_min_images() {
        let b = PeriodicBoundary::new(Vec3::x(), 0.0, 0.5).unwrap();
        let mut x = Vec3::new(0.51, 0.1, 0.2);
        assert!(b.wrap(&mut x));
        assert!((x.x - 0.01).abs() < 1e-15);
        let mut y = Vec3::new(-0.02, 0.0, 0.0);
        b.wrap(&mut y);
        assert!((y.x - 0.48).abs() < 1e-15);
        let m = MinImage::from_boundaries(std::slice::from_ref(&b));
        let mut z = Vec3::new(0.51, 0.1, 0.2);
        assert!(m.wrap(&mut z));
        assert_eq!(z, x, "the same arithmetic as PeriodicBoundary::wrap");
        let mut d = Vec3::new(0.47, 0.0, 0.0);
        m.apply(&mut d);
        assert!((d.x + 0.03).abs() < 1e-15);
        assert!(PeriodicBoundary::new(Vec3::new(1.0, 1.0, 0.0), 0.0, 1.0).is_err());
        let neg = PeriodicBoundary::new(Vec3::new(-2.0, 0.0, 0.0), -1.0, 0.0).unwrap();
        assert_eq!((neg.lo, neg.hi), (0.0, 0.5));
    }
}
