use glam::{DVec3, Vec3};

/// One facet, kept as the STL stored it (f32). Its normal is recomputed from the winding when it is
/// needed: STL files' stored normals are often zero or stale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle(pub [Vec3; 3]);

impl Triangle {
    #[inline]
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

    /// The point of this triangle nearest to `p`.
    pub fn closest_point(&self, p: DVec3) -> DVec3 {
        let corners = self.corners();
        let [u, v, w] = closest_weights(corners, p);
        corners[0] * u + corners[1] * v + corners[2] * w
    }
}

/// What the nearest-point search needs of a vector: the same search serves space and the plane.
pub trait Dot: Copy + std::ops::Sub<Output = Self> {
    fn dot(self, other: Self) -> f64;
}

impl Dot for DVec3 {
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
}

impl Dot for glam::DVec2 {
    fn dot(self, other: Self) -> f64 {
        glam::DVec2::dot(self, other)
    }
}

/// The barycentric weights of the point of triangle `[a, b, c]` nearest to `p`, by Ericson's
/// region test (Real-Time Collision Detection, 5.1.5). As weights, a nearest point found in one
/// space (the plane seen along the rays) can be placed on the corners of another (the facet).
pub fn closest_weights<V: Dot>([a, b, c]: [V; 3], p: V) -> [f64; 3] {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return [1.0 - t, t, 0.0];
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return [1.0 - t, 0.0, t];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - t, t];
    }
    let sum = va + vb + vc;
    if sum <= 0.0 || sum.is_nan() {
        // Collinear corners (a facet seen edge-on, in the plane): its nearest corner will do.
        let d = [ap.dot(ap), bp.dot(bp), cp.dot(cp)];
        let nearest = (0..3).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap();
        return std::array::from_fn(|i| if i == nearest { 1.0 } else { 0.0 });
    }
    let (v, w) = (vb / sum, vc / sum);
    [1.0 - v - w, v, w]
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
    fn the_same_search_serves_the_plane_and_a_facet_seen_edge_on() {
        use glam::DVec2;
        let plane = [DVec2::ZERO, DVec2::X, DVec2::Y];
        assert_eq!(closest_weights(plane, DVec2::new(0.25, 0.5)), [0.25, 0.25, 0.5]);
        assert_eq!(closest_weights(plane, DVec2::new(2.0, -1.0)), [0.0, 1.0, 0.0]);
        let edge_on = [DVec2::ZERO, DVec2::X, DVec2::X * 2.0];
        let w = closest_weights(edge_on, DVec2::new(1.9, 1.0));
        assert!(w.iter().all(|x| x.is_finite()) && (w.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn collinear_corners_are_degenerate() {
        assert!(Triangle([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]).is_degenerate());
        assert!(!tri().is_degenerate());
    }
}
