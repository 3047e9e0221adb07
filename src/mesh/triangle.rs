use glam::{DVec3, Vec3};

/// One facet, kept as the STL stored it (f32). Its normal is recomputed from the winding when it is
/// needed: STL files' stored normals are often zero or stale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle(pub [Vec3; 3]);

impl Triangle {
    pub fn corners(&self) -> [DVec3; 3] {
        self.0.map(|v| v.as_dvec3())
    }

    /// Twice the area vector (cross product of two edges), in f64.
    pub fn area_vector(&self) -> DVec3 {
        let [a, b, c] = self.corners();
        (b - a).cross(c - a)
    }

    /// Collinear or repeated corners: such a facet has no normal and covers nothing.
    pub fn is_degenerate(&self) -> bool {
        self.area_vector() == DVec3::ZERO
    }

    /// The point of this triangle nearest to `p`, by Ericson's region test (Real-Time Collision
    /// Detection, 5.1.5).
    pub fn closest_point(&self, p: DVec3) -> DVec3 {
        let [a, b, c] = self.corners();
        let ab = b - a;
        let ac = c - a;
        let ap = p - a;
        let d1 = ab.dot(ap);
        let d2 = ac.dot(ap);
        if d1 <= 0.0 && d2 <= 0.0 {
            return a;
        }
        let bp = p - b;
        let d3 = ab.dot(bp);
        let d4 = ac.dot(bp);
        if d3 >= 0.0 && d4 <= d3 {
            return b;
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            return a + ab * (d1 / (d1 - d3));
        }
        let cp = p - c;
        let d5 = ab.dot(cp);
        let d6 = ac.dot(cp);
        if d6 >= 0.0 && d5 <= d6 {
            return c;
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            return a + ac * (d2 / (d2 - d6));
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
        }
        let denom = 1.0 / (va + vb + vc);
        a + ab * (vb * denom) + ac * (vc * denom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Triangle {
        Triangle([Vec3::ZERO, Vec3::X, Vec3::Y])
    }

    #[test]
    fn closest_point_covers_face_edge_and_vertex_regions() {
        let t = tri();
        assert_eq!(t.closest_point(DVec3::new(0.25, 0.25, 3.0)), DVec3::new(0.25, 0.25, 0.0));
        assert_eq!(t.closest_point(DVec3::new(0.5, -2.0, 0.0)), DVec3::new(0.5, 0.0, 0.0));
        assert_eq!(t.closest_point(DVec3::new(-1.0, -1.0, 1.0)), DVec3::ZERO);
        assert_eq!(t.closest_point(DVec3::new(1.0, 1.0, 0.0)), DVec3::new(0.5, 0.5, 0.0));
    }

    #[test]
    fn collinear_corners_are_degenerate() {
        assert!(Triangle([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]).is_degenerate());
        assert!(!tri().is_degenerate());
    }
}
