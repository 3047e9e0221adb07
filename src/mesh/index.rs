//! The spatial index behind every projection.
//!
//! All rays of a projection are parallel, so "which triangle does the ray through plane point q
//! meet first" is a 2-D question: which projected triangles contain q, and of those, which lies
//! least deep. The index is a uniform grid over the triangles projected onto the frame's plane.
//!
//! Containment is decided with Shewchuk's exact orientation predicates (the `robust` crate) on
//! closed triangles. Shared vertices project to identical plane points (the projection is a pure
//! function of the f32 vertex), so the projected mesh has no cracks, and a point exactly on an
//! edge or a vertex lies in every triangle around it: no ray slips between facets, which is what
//! BVH ray tracers with floating-point slab and edge tests get wrong on grid-aligned patterns.

use super::{Frame, Mesh};
use glam::{DVec2, DVec3};
use robust::{orient2d, Coord};

/// Where a ray met the mesh: a small named struct rather than a tuple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// On the triangle, in the mesh's coordinates (barycentric in f64, so within rounding of it).
    pub point: DVec3,
    /// The face's unit normal, turned to face the incoming ray (so it points out of a top surface
    /// whatever the STL's winding). Not interpolated: a facet mesh has no other true normal.
    pub normal: DVec3,
    /// The triangle's index in [`Mesh::triangles`].
    pub triangle: u32,
}

pub struct PlanarIndex<'m> {
    mesh: &'m Mesh,
    frame: Frame,
    /// Each triangle's corners in the plane.
    flat: Vec<[DVec2; 3]>,
    /// The sign of each projected triangle's area; 0 for facets seen edge-on, which rays never
    /// enter (their edges belong to neighbours too) but which still count for distance queries.
    winding: Vec<i8>,
    grid: Grid,
}

struct Grid {
    origin: DVec2,
    far: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Cell c holds `ids[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    ids: Vec<u32>,
}

fn coord(p: DVec2) -> Coord<f64> {
    Coord { x: p.x, y: p.y }
}

impl<'m> PlanarIndex<'m> {
    pub fn build(mesh: &'m Mesh, frame: Frame) -> Self {
        let flat: Vec<[DVec2; 3]> =
            mesh.triangles.iter().map(|t| t.corners().map(|p| frame.to_plane(p))).collect();
        let winding = flat
            .iter()
            .map(|[a, b, c]| {
                let area = orient2d(coord(*a), coord(*b), coord(*c));
                if area > 0.0 { 1 } else if area < 0.0 { -1 } else { 0 }
            })
            .collect();
        let grid = Grid::build(&flat);
        Self { mesh, frame, flat, winding, grid }
    }

    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    pub fn mesh(&self) -> &'m Mesh {
        self.mesh
    }

    /// The box around the projected mesh: its outline as seen along the rays.
    pub fn footprint(&self) -> (DVec2, DVec2) {
        (self.grid.origin, self.grid.far)
    }

    /// The first surface met by the ray through plane point `q`, or `None` where it misses.
    pub fn first_hit(&self, q: DVec2) -> Option<Hit> {
        let mut best: Option<(f64, u32, DVec3)> = None;
        for &id in self.grid.cell_at(q)? {
            let Some(point) = self.point_on(id as usize, q) else { continue };
            let depth = self.frame.depth(point);
            if best.is_none_or(|(d, i, _)| depth < d || (depth == d && id < i)) {
                best = Some((depth, id, point));
            }
        }
        best.map(|(_, triangle, point)| {
            let mut normal = self.mesh.triangles[triangle as usize].area_vector().normalize();
            if normal.dot(self.frame.dir) > 0.0 {
                normal = -normal;
            }
            Hit { point, normal, triangle }
        })
    }

    /// The point of triangle `id` on the ray through `q`, if the closed projected triangle holds `q`.
    fn point_on(&self, id: usize, q: DVec2) -> Option<DVec3> {
        let s = self.winding[id] as f64;
        if s == 0.0 {
            return None;
        }
        let [a, b, c] = self.flat[id];
        let wa = s * orient2d(coord(b), coord(c), coord(q));
        let wb = s * orient2d(coord(c), coord(a), coord(q));
        let wc = s * orient2d(coord(a), coord(b), coord(q));
        if wa < 0.0 || wb < 0.0 || wc < 0.0 {
            return None;
        }
        let [pa, pb, pc] = self.mesh.triangles[id].corners();
        let sum = wa + wb + wc;
        Some((pa * wa + pb * wb + pc * wc) / sum)
    }

    /// The distance from `p` to the nearest facet, if one lies within `radius`.
    pub fn distance_within(&self, p: DVec3, radius: f64) -> Option<f64> {
        let q = self.frame.to_plane(p);
        let reach = DVec2::splat(radius);
        let mut nearest: Option<f64> = None;
        for &id in self.grid.cells_in(q - reach, q + reach) {
            let triangle = &self.mesh.triangles[id as usize];
            let d = triangle.closest_point(p).distance(p);
            if d <= radius && nearest.is_none_or(|n| d < n) {
                nearest = Some(d);
            }
        }
        nearest
    }
}

impl Grid {
    fn build(flat: &[[DVec2; 3]]) -> Self {
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for p in flat.iter().flatten() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let extent = (hi - lo).max(DVec2::splat(1e-9));
        // About one triangle per cell: each point query then tests a handful of triangles.
        let cell = (extent.x * extent.y / flat.len().max(1) as f64).sqrt().max(extent.max_element() / 4096.0);
        let nx = ((extent.x / cell).ceil() as usize).clamp(1, 4096);
        let ny = ((extent.y / cell).ceil() as usize).clamp(1, 4096);
        let mut grid = Grid { origin: lo, far: hi, cell, nx, ny, starts: vec![0; nx * ny + 1], ids: Vec::new() };
        let ranges: Vec<_> = flat.iter().map(|t| grid.span(tri_min(t), tri_max(t))).collect();
        for (x, y) in &ranges {
            for cy in y.clone() {
                for cx in x.clone() {
                    grid.starts[cy * nx + cx + 1] += 1;
                }
            }
        }
        for c in 1..grid.starts.len() {
            grid.starts[c] += grid.starts[c - 1];
        }
        let mut fill = grid.starts.clone();
        grid.ids = vec![0; *grid.starts.last().unwrap() as usize];
        for (id, (x, y)) in ranges.into_iter().enumerate() {
            for cy in y {
                for cx in x.clone() {
                    let slot = &mut fill[cy * nx + cx];
                    grid.ids[*slot as usize] = id as u32;
                    *slot += 1;
                }
            }
        }
        grid
    }

    /// Cell coordinates are clamped, and computed the same way for boxes and points, so a point
    /// inside a triangle's box always falls in a cell the triangle was filed in.
    fn axis(&self, value: f64, origin: f64, n: usize) -> usize {
        (((value - origin) / self.cell).floor().max(0.0) as usize).min(n - 1)
    }

    fn span(&self, lo: DVec2, hi: DVec2) -> (std::ops::RangeInclusive<usize>, std::ops::RangeInclusive<usize>) {
        let x = self.axis(lo.x, self.origin.x, self.nx)..=self.axis(hi.x, self.origin.x, self.nx);
        let y = self.axis(lo.y, self.origin.y, self.ny)..=self.axis(hi.y, self.origin.y, self.ny);
        (x, y)
    }

    fn contains(&self, q: DVec2) -> bool {
        q.cmpge(self.origin).all() && q.cmple(self.far).all()
    }

    fn cell(&self, cx: usize, cy: usize) -> &[u32] {
        let c = cy * self.nx + cx;
        &self.ids[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    fn cell_at(&self, q: DVec2) -> Option<&[u32]> {
        if !self.contains(q) {
            return None;
        }
        let (x, y) = self.span(q, q);
        Some(self.cell(*x.start(), *y.start()))
    }

    /// Every id filed in the cells that the box `lo..hi` touches (an id may repeat).
    fn cells_in(&self, lo: DVec2, hi: DVec2) -> impl Iterator<Item = &u32> {
        let (x, y) = self.span(lo, hi);
        y.flat_map(move |cy| x.clone().flat_map(move |cx| self.cell(cx, cy)))
    }
}

fn tri_min(t: &[DVec2; 3]) -> DVec2 {
    t[0].min(t[1]).min(t[2])
}

fn tri_max(t: &[DVec2; 3]) -> DVec2 {
    t[0].max(t[1]).max(t[2])
}
