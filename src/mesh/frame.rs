//! The projection's frame: the direction every ray travels, and the plane across it in which
//! patterns are drawn and the mesh is indexed.

use glam::{DVec2, DVec3};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrameError {
    #[error("the projection direction must be a non-zero, finite vector, not {0:?}")]
    BadDirection([f64; 3]),
}

/// Rays travel along `dir`; `u` and `v` span the plane across it.
///
/// For the usual `0,0,-1`, `u` is +X and `v` is +Y, so pattern coordinates are bed coordinates.
/// Otherwise `u` is +X with its part along `dir` removed (+Y when `dir` is nearly along X), and
/// `v = -dir × u`: looking along the rays, `u` points right and `v` up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub dir: DVec3,
    pub u: DVec3,
    pub v: DVec3,
}

impl Frame {
    /// The frame of rays along `direction`, of any length but zero.
    ///
    /// ```
    /// use conformal::mesh::Frame;
    /// use glam::DVec3;
    /// let down = Frame::new(DVec3::new(0.0, 0.0, -2.0)).unwrap();
    /// assert_eq!((down.dir, down.u, down.v), (DVec3::NEG_Z, DVec3::X, DVec3::Y));
    /// // A point's place across the rays, and how far along them it lies.
    /// assert_eq!(down.to_plane(DVec3::new(3.0, 4.0, 5.0)), glam::DVec2::new(3.0, 4.0));
    /// assert_eq!(down.depth(DVec3::new(3.0, 4.0, 5.0)), -5.0);
    /// assert!(Frame::new(DVec3::ZERO).is_err());
    /// ```
    pub fn new(direction: DVec3) -> Result<Self, FrameError> {
        let length = direction.length();
        if !length.is_finite() || length == 0.0 {
            return Err(FrameError::BadDirection(direction.to_array()));
        }
        let dir = direction / length;
        // Exact for axis directions: the projected coordinates of a vertex are then its own
        // coordinates, with no rounding at all.
        let reference = if dir.x.abs() > 0.9 { DVec3::Y } else { DVec3::X };
        let u = (reference - dir * reference.dot(dir)).normalize();
        let v = (-dir).cross(u);
        Ok(Self { dir, u, v })
    }

    /// Where `p` falls in the plane across the rays. A pure function of `p`, so a vertex shared
    /// by two triangles lands on the same plane point for both, keeping the projected mesh watertight.
    pub fn to_plane(&self, p: DVec3) -> DVec2 {
        DVec2::new(p.dot(self.u), p.dot(self.v))
    }

    /// How far along the rays `p` lies: a smaller depth is met first.
    pub fn depth(&self, p: DVec3) -> f64 {
        p.dot(self.dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_down_keeps_bed_coordinates() {
        let f = Frame::new(DVec3::new(0.0, 0.0, -3.0)).unwrap();
        assert_eq!((f.u, f.v, f.dir), (DVec3::X, DVec3::Y, DVec3::NEG_Z));
        assert_eq!(f.to_plane(DVec3::new(1.5, -2.0, 9.0)), DVec2::new(1.5, -2.0));
    }

    #[test]
    fn any_direction_gets_an_orthonormal_frame() {
        for d in [DVec3::X, DVec3::new(1.0, 2.0, -3.0), DVec3::new(-0.2, 0.0, -1.0)] {
            let f = Frame::new(d).unwrap();
            for (a, b) in [(f.u, f.v), (f.u, f.dir), (f.v, f.dir)] {
                assert!(a.dot(b).abs() < 1e-12);
            }
            assert!((f.u.length() - 1.0).abs() < 1e-12 && (f.v.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_and_nan_directions_are_refused() {
        assert!(Frame::new(DVec3::ZERO).is_err());
        assert!(Frame::new(DVec3::new(f64::NAN, 0.0, 1.0)).is_err());
    }
}
