//! The nearest point of the mesh to a point in space, within a radius.

use super::PlanarIndex;
use glam::{DVec2, DVec3};

/// Far more than the rounding of a box's distance to a point (mm): a facet is passed
/// over only when it is surely farther than the nearest found.
const GAP_SLACK: f64 = 1e-9;

impl PlanarIndex {
    /// The distance from `p` to the nearest facet, if one lies within `radius`.
    pub fn distance_within(&self, p: DVec3, radius: f64) -> Option<f64> {
        self.nearest_within(p, radius).map(|n| n.distance)
    }

    /// The point of the mesh nearest to `p`, if one lies within `radius`, with its facet.
    ///
    /// The search box grows from a quarter of a cell each way, doubling until it holds a facet
    /// nearer than its half-width (a facet within distance h of `p` has a point within h of it in
    /// the plane, so it is in the box) or reaches `radius`: on a fine mesh the whole radius can
    /// hold millions of triangles, while the nearest is usually a cell or two away. The fit's wall
    /// points lie half a line width from the mesh, well within a cell of a coarse mesh.
    ///
    /// ```
    /// use conformal::mesh::{Frame, Mesh, PlanarIndex, Triangle};
    /// use glam::{DVec3, Vec3};
    /// let floor = Triangle([Vec3::new(0.0, 0.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0)]);
    /// let mesh = Mesh { triangles: vec![floor], degenerate_dropped: 0 };
    /// let index = PlanarIndex::build(&mesh, Frame::new(DVec3::NEG_Z).unwrap());
    /// let near = index.nearest_within(DVec3::new(1.0, 1.0, 0.5), 2.0).unwrap();
    /// assert_eq!((near.point, near.distance, near.triangle), (DVec3::new(1.0, 1.0, 0.0), 0.5, 0));
    /// assert!(index.nearest_within(DVec3::new(1.0, 1.0, 3.0), 2.0).is_none());
    /// ```
    pub fn nearest_within(&self, p: DVec3, radius: f64) -> Option<Nearest> {
        let q = self.frame.to_plane(p);
        let mut reach = (self.grid.cell * 0.25).min(radius);
        loop {
            let mut nearest: Option<Nearest> = None;
            let box_reach = DVec2::splat(reach);
            for &id in self.grid.cells_in(q - box_reach, q + box_reach) {
                let flat = &self.flat[id as usize];
                // A facet is no nearer than its box: most candidates, and the ones met again in
                // the next cell, end there. The box in space rather than in the plane, since the
                // facets behind and in front of a wall point (a part's top and bottom) share its
                // cells but lie far off in depth, and it takes no projection.
                let [a, b, c] = flat.facet.0;
                let (lo, hi) = (a.min(b).min(c).as_dvec3(), a.max(b).max(c).as_dvec3());
                let gap = (lo - p).max(p - hi).max(DVec3::ZERO).length();
                if gap - GAP_SLACK > nearest.map_or(radius, |n| n.distance.min(radius)) {
                    continue;
                }
                let point = flat.facet.closest_point(p);
                let distance = point.distance(p);
                if distance <= radius && nearest.is_none_or(|n| distance < n.distance) {
                    nearest = Some(Nearest { point, distance, triangle: flat.triangle });
                }
            }
            match nearest {
                Some(n) if n.distance <= reach => return Some(n),
                _ if reach >= radius => return nearest,
                _ => reach = (reach * 2.0).min(radius),
            }
        }
    }
}

/// The point of the mesh nearest to a query point, as [`PlanarIndex::nearest_within`] finds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub point: DVec3,
    pub distance: f64,
    /// The facet it lies on, its index in [`Mesh::triangles`](crate::mesh::Mesh::triangles).
    pub triangle: u32,
}
