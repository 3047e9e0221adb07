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

mod above;
mod build;
mod distance;
mod front;
mod grid;
mod order;
mod rays;

pub use distance::Nearest;
use grid::{Grid, Level, TILE};
pub use rays::CHUNK;

use super::{Frame, Triangle};
use glam::{DVec2, DVec3, Vec3};
use robust::Coord;

/// Where a ray met the mesh: a small named struct rather than a tuple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// On the triangle, in the mesh's coordinates (barycentric in f64, so within rounding of it;
    /// straight down, its x and y are the ray's own).
    pub point: DVec3,
    /// The face's unit normal, turned to face the incoming ray (so it points out of a top surface
    /// whatever the STL's winding). Not interpolated: a facet mesh has no other true normal.
    /// Worked out in f64 and kept in f32, within 6e-8 of it: a direction, not a coordinate, and a
    /// hit of 40 bytes rather than 56 is less memory to fill (a million hits: 16 MB).
    pub normal: Vec3,
    /// The triangle's index in [`Mesh::triangles`](crate::mesh::Mesh::triangles).
    pub triangle: u32,
}

impl Hit {
    /// What [`PlanarIndex::cast_onto`] puts in a missed point's slot: no hit at all (no point,
    /// no triangle).
    pub const UNSET: Hit = Hit { point: DVec3::NAN, normal: Vec3::NAN, triangle: u32::MAX };
}

pub struct PlanarIndex {
    frame: Frame,
    /// What a point query reads of each triangle, one cache line each, in the order of the grid's
    /// cells: a path's neighbouring points read neighbouring records.
    flat: Vec<Flat>,
    grid: Grid,
}

/// A triangle as a point query needs it, in one cache line, so that a query never reads the mesh.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Flat {
    /// The facet's corners as the STL stores them: projected at query time by the same pure
    /// function as everywhere else, so shared vertices still land on the same plane point. Their
    /// box there is worked out from them too, rather than kept: it took the room of the normal.
    facet: Triangle,
    /// The unit normal, turned to face the incoming ray: worked out in f64 at the build and kept
    /// in f32 (a direction, within 6e-8 of it), for working it out at every hit was a tenth of a
    /// ray's time.
    normal: Vec3,
    /// Below the least depth of any point of it a query works out (its corners' least, less their
    /// rounding), in f32 rounded down: a cell's records are sorted by it, so a query stops at the
    /// first one that lies wholly behind a hit already found.
    min_depth: f32,
    /// Its index in [`Mesh::triangles`](crate::mesh::Mesh::triangles).
    triangle: u32,
    /// The sign of the projected area; 0 for facets seen edge-on, which rays never enter (their
    /// edges belong to neighbours too) but which still count for distance queries.
    winding: i8,
    /// Nothing else may hide it where it is: see [`front`].
    front: bool,
}

/// How a point query, and the build, find a corner's plane point. Straight down, the usual
/// direction, the plane point is the corner's own x and y: picking them rather than working them
/// out from the frame takes a third of the arithmetic out of a containment test.
trait ToPlane: Copy {
    fn to_plane(self, p: DVec3) -> DVec2;

    /// The point of the facet with `corners` weighted `w` (summing to `sum`), the ray through
    /// plane point `q` meeting it.
    fn lift(self, _q: DVec2, corners: [DVec3; 3], w: DVec3, sum: f64) -> DVec3 {
        (corners[0] * w.x + corners[1] * w.y + corners[2] * w.z) / sum
    }
}

impl ToPlane for Frame {
    fn to_plane(self, p: DVec3) -> DVec2 {
        Frame::to_plane(&self, p)
    }
}

/// The frame of `0,0,-1`, whose `u` and `v` are +X and +Y: [`Frame::to_plane`] gives the same
/// numbers (x·1 + y·0 + z·0 is x, but for the sign of a zero, which no test tells apart).
#[derive(Clone, Copy)]
struct StraightDown;

impl ToPlane for StraightDown {
    fn to_plane(self, p: DVec3) -> DVec2 {
        p.truncate()
    }

    /// The ray's own x and y, and the weighted height: the height as the general form gives it,
    /// with x and y exact rather than within rounding of the ray.
    fn lift(self, q: DVec2, corners: [DVec3; 3], w: DVec3, sum: f64) -> DVec3 {
        q.extend((corners[0].z * w.x + corners[1].z * w.y + corners[2].z * w.z) / sum)
    }
}

impl PlanarIndex {
    /// The frame the index sees the mesh in: its rays' direction and the plane across them.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The box around the projected mesh: its outline as seen along the rays.
    pub fn footprint(&self) -> (DVec2, DVec2) {
        (self.grid.origin, self.grid.far)
    }
}

/// Whether the rays run along −Z, whose plane points [`StraightDown`] picks.
fn straight_down(frame: &Frame) -> bool {
    (frame.u, frame.v) == (DVec3::X, DVec3::Y)
}

/// The nearest f32 no greater than `v`.
fn at_or_below(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) > v { f.next_down() } else { f }
}

/// The nearest f32 no less than `v`.
fn at_or_above(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) < v { f.next_up() } else { f }
}

fn coord(p: DVec2) -> Coord<f64> {
    Coord { x: p.x, y: p.y }
}

/// The box around a triangle's corners as the plane sees them, low corner first.
pub fn plane_box(corners: &[DVec2; 3]) -> (DVec2, DVec2) {
    (corners[0].min(corners[1]).min(corners[2]), corners[0].max(corners[1]).max(corners[2]))
}

/// A hit's depth is worked out in f64 from weighted corners, so it may come out a few roundings
/// beyond its corners' range: bounds on it are set this much further out, or a query could stop
/// before a facet that ties with its hit (and the tie would not go to the lower number).
fn depth_slack(corners: &[DVec3; 3]) -> f64 {
    64.0 * f64::EPSILON * corners.iter().map(|p| p.abs().max_element()).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::rays::point_on;
    use super::*;
    use crate::mesh::Mesh;
    use crate::mesh::Triangle;
    use glam::Vec3;
    use proptest::prelude::*;

    #[test]
    fn a_cell_number_gives_back_its_cell() {
        let grid = Grid::frame(DVec2::ZERO, DVec2::new(30.0, 17.0), 5000);
        assert!(grid.nx > TILE && grid.ny > TILE && grid.nx != grid.ny);
        for cy in 0..grid.ny {
            for cx in 0..grid.nx {
                assert_eq!(grid.position(grid.index(cx, cy)), (cx, cy));
            }
        }
    }

    /// An n × n grid of unit squares at height z(x, y), each split along its diagonal.
    fn grid(n: usize, z: impl Fn(f32, f32) -> f32) -> Mesh {
        let at = |i: usize, j: usize| Vec3::new(i as f32, j as f32, z(i as f32, j as f32));
        let mut triangles = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                triangles.push(Triangle([a, b, c]));
                triangles.push(Triangle([a, c, d]));
            }
        }
        Mesh { triangles, degenerate_dropped: 0 }
    }

    fn down() -> Frame {
        Frame::new(DVec3::NEG_Z).unwrap()
    }

    proptest::proptest! {
        #[test]
        fn rounding_to_f32_goes_the_safe_way(v in -1e6f64..1e6) {
            let f = at_or_below(v);
            proptest::prop_assert!(f64::from(f) <= v && f64::from(f.next_up()) > v);
            let f = at_or_above(v);
            proptest::prop_assert!(f64::from(f) >= v && f64::from(f.next_down()) < v);
        }
    }

    /// A facet filed in many cells is visited once, every facet that may reach above the envelope
    /// is visited, and the next call, whose marks were cleared, finds them all again.
    #[test]
    fn each_facet_that_may_reach_the_head_is_visited_once() {
        let mut mesh = grid(16, |x, y| 0.1 * x + 0.05 * y);
        // A roof over the whole grid, in every cell of the index.
        let (a, b, c) = (Vec3::new(-1.0, -1.0, 5.0), Vec3::new(40.0, -1.0, 5.0), Vec3::new(-1.0, 40.0, 5.0));
        mesh.triangles.push(Triangle([a, b, c]));
        let index = PlanarIndex::build(&mesh, down());
        let visits = |q: DVec2, reach: f64, tip_depth: f64| {
            let mut seen = Vec::new();
            index.triangles_above(q, tip_depth, reach, |_| 0.0, |id| seen.push(id));
            seen
        };
        for _ in 0..2 {
            let mut all = visits(DVec2::splat(8.0), 100.0, 10.0);
            let found = all.len();
            all.sort_unstable();
            all.dedup();
            assert_eq!(found, all.len(), "a facet visited twice");
            assert_eq!(all, (0..mesh.triangles.len() as u32).collect::<Vec<_>>(), "every facet rises above the tip");
        }
        // Within a millimetre of the tip, the roof among the few nearby.
        let some = visits(DVec2::splat(8.0), 1.0, 10.0);
        assert!(some.contains(&(mesh.triangles.len() as u32 - 1)) && some.len() < 50, "{}", some.len());
    }

    #[test]
    fn points_on_edges_and_vertices_hit_at_the_right_height() {
        let mesh = grid(8, |x, y| 0.25 * x + 0.5 * y);
        let index = PlanarIndex::build(&mesh, down());
        // Every vertex, every edge midpoint, every diagonal point of the grid.
        for i in 0..=16 {
            for j in 0..=16 {
                let q = DVec2::new(i as f64 * 0.5, j as f64 * 0.5);
                let hit = index.first_hit(q).unwrap_or_else(|| panic!("{q} slipped through"));
                assert_eq!(hit.point.z, 0.25 * q.x + 0.5 * q.y, "at {q}");
                // The normal is kept in f32: within half its last place of the f64 one.
                assert!((f64::from(hit.normal.z) - (1.0 / (1.0 + 0.0625 + 0.25f64).sqrt())).abs() < 6e-8);
            }
        }
        assert_eq!(index.first_hit(DVec2::new(8.0 + 1e-12, 3.0)), None);
        assert_eq!(index.first_hit(DVec2::new(-1e-300, 3.0)), None);
    }

    #[test]
    fn casting_a_path_with_memory_asked_ahead_gives_each_points_hit() {
        let mesh = grid(16, |x, y| (x * 0.4).sin() + 0.1 * y);
        let index = PlanarIndex::build(&mesh, down());
        // A path in and out of the grid, longer than the look-ahead.
        let path: Vec<DVec2> =
            (0..200).map(|i| DVec2::new(-2.0 + 0.1 * i as f64, 8.0 + (i as f64 * 0.3).sin() * 9.0)).collect();
        // Each way, and with the corners' plane points picked as well as worked out from the frame
        // (which then place the hit's x and y within rounding of the ray, not on it).
        for (ask_ahead, picked) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut hits = Vec::new();
            let missed = index.cast_into_spare(&path, &mut hits, |points, slots| match picked {
                true => index.cast_path(points, slots, ask_ahead, StraightDown),
                false => index.cast_path(points, slots, ask_ahead, index.frame),
            });
            assert!(!missed.is_empty() && missed.len() < path.len());
            for (i, (q, hit)) in path.iter().zip(&hits).enumerate() {
                match index.first_hit(*q) {
                    Some(expected) if picked => {
                        assert!(*hit == expected && !missed.contains(&i), "{ask_ahead}");
                        assert_eq!(hit.point.truncate(), *q, "straight down, a hit lies on its ray");
                    }
                    Some(expected) => {
                        let off = (hit.point - expected.point).abs().max_element();
                        assert!(off < 1e-12 && hit.normal == expected.normal && hit.triangle == expected.triangle);
                        assert!(!missed.contains(&i), "{ask_ahead}");
                    }
                    None => assert!(hit.triangle == u32::MAX && missed.contains(&i), "{ask_ahead} {picked}"),
                }
            }
        }
    }

    #[test]
    fn a_tie_goes_to_the_lower_triangle_whatever_the_rounding() {
        // Two facets meeting along the diagonal at z = 10: on it, either may work out a height a
        // rounding above 10, below the 10 of its least deep corner. The second, rising to 12,
        // is filed first; the first must still be asked whenever it may tie.
        let flat = Triangle([Vec3::new(0.0, 0.0, 10.0), Vec3::new(1.0, 0.0, 10.0), Vec3::new(1.0, 1.0, 10.0)]);
        let rising = Triangle([Vec3::new(0.0, 0.0, 10.0), Vec3::new(1.0, 1.0, 10.0), Vec3::new(0.0, 1.0, 12.0)]);
        let mesh = Mesh { triangles: vec![flat, rising], degenerate_dropped: 0 };
        let index = PlanarIndex::build(&mesh, down());
        let mut ties = 0;
        for i in 1..2000 {
            let t = i as f64 / 2000.0 * 0.987654321;
            let q = DVec2::new(t, t);
            // Both facets, each asked alone: the least deep, and on a tie the lower number.
            let each: Vec<(f64, u32)> = index
                .flat
                .iter()
                .filter_map(|f| point_on(f, q, StraightDown).map(|m| (index.frame.depth(m.point), f.triangle)))
                .collect();
            let expected = each.iter().copied().min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))).unwrap();
            ties += usize::from(each.len() == 2 && each[0].0 == each[1].0);
            assert_eq!(index.first_hit(q).unwrap().triangle, expected.1, "at {q}: {each:?}");
        }
        assert!(ties > 0);
    }

    #[test]
    fn the_first_surface_along_the_direction_wins() {
        let mut mesh = grid(4, |_, _| 1.0);
        mesh.triangles.extend(grid(4, |_, _| 3.0).triangles);
        let q = DVec2::new(1.5, 2.5);
        assert_eq!(PlanarIndex::build(&mesh, down()).first_hit(q).unwrap().point.z, 3.0);
        let up = Frame::new(DVec3::Z).unwrap();
        let from_below = PlanarIndex::build(&mesh, up).first_hit(up.to_plane(DVec3::new(1.5, 2.5, 0.0))).unwrap();
        assert_eq!(from_below.point.z, 1.0);
        assert!(from_below.normal.z < 0.0, "the normal faces the incoming ray");
    }

    #[test]
    fn distance_queries_see_walls_that_rays_cannot_enter() {
        let wall = Mesh {
            triangles: vec![Triangle([Vec3::ZERO, Vec3::X * 4.0, Vec3::new(0.0, 0.0, 4.0)])],
            degenerate_dropped: 0,
        };
        let index = PlanarIndex::build(&wall, down());
        assert_eq!(index.first_hit(DVec2::new(1.0, 0.0)), None);
        let d = index.distance_within(DVec3::new(1.0, 0.2, 1.0), 1.0).unwrap();
        assert!((d - 0.2).abs() < 1e-12);
        assert_eq!(index.distance_within(DVec3::new(1.0, 2.0, 1.0), 1.0), None);
    }

    /// A bumpy grid crossed by a tilted sliver, under a roof over part of it and beside a fold,
    /// indexed from straight down when `dx` and `dy` are small, else aslant: some of its records
    /// are in front and some are not.
    fn overlapping(dx: f64, dy: f64) -> (PlanarIndex, Frame) {
        let mut mesh = grid(6, |x, y| (x * 1.3).sin() + (y * 0.7).cos());
        mesh.triangles.extend(
            [
                [[0.5, 2.3, -2.0], [5.5, 3.9, 3.0], [5.5, 4.1, 3.0]],
                [[1.0, 1.0, 4.0], [3.0, 1.0, 4.5], [1.0, 3.0, 4.0]],
                [[4.0, 0.0, 2.5], [5.0, 1.0, 2.5], [4.0, 1.0, 2.6]],
                [[4.0, 0.0, 2.5], [5.0, 1.0, 2.5], [4.8, 0.5, 2.4]],
            ]
            .map(|t| Triangle(t.map(Vec3::from))),
        );
        let straight = dx.abs() < 0.1 && dy.abs() < 0.1;
        let frame = if straight { down() } else { Frame::new(DVec3::new(dx, dy, -1.0)).unwrap() };
        let index = PlanarIndex::build(&mesh, frame);
        let fronts = index.flat.iter().filter(|r| r.front).count();
        // Aslant by some directions, only ten records are in front: both kinds are there still.
        assert!(fronts > 5 && fronts < mesh.triangles.len() - 20, "{fronts}");
        (index, frame)
    }

    /// The hit at `q` found by trying every record: the least deep, ties to the lower triangle.
    fn least_deep_of_all(index: &PlanarIndex, q: DVec2) -> Option<(u32, DVec3)> {
        let met = |f: &Flat| match index.straight_down() {
            true => point_on(f, q, StraightDown),
            false => point_on(f, q, index.frame),
        };
        let all = index.flat.iter().filter_map(|f| met(f).map(|m| (index.frame.depth(m.point), f.triangle, m.point)));
        all.min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))).map(|(_, t, p)| (t, p))
    }

    /// What a query relies on: each cell lists its records in front first, nearest its middle
    /// first, and then the rest least deep first (here on a mesh where some cells hold records
    /// that are hidden, and some records are hidden in one cell by what lies over them in another).
    #[test]
    fn a_cell_lists_its_records_in_front_first_and_the_rest_least_deep_first() {
        for (dx, dy) in [(0.0, 0.0), (0.3, -0.2)] {
            let (index, _) = overlapping(dx, dy);
            assert!(index.flat.iter().filter(|r| r.front).count() > 10);
            let g = &index.grid;
            let (mut mixed, mut sorted_fronts) = (0, 0);
            for c in 0..g.nx * g.ny {
                let records: Vec<&Flat> = g.list(c).iter().map(|&id| &index.flat[id as usize]).collect();
                let fronts = records.iter().take_while(|r| r.front).count();
                assert!(
                    records[fronts..].iter().all(|r| !r.front),
                    "cell {c}: a record in front after one that is not"
                );
                let rest: Vec<(u32, u32)> =
                    g.list(c)[fronts..].iter().map(|&id| (index.flat[id as usize].depth_bits(), id)).collect();
                assert!(rest.is_sorted(), "cell {c}: the records not in front are not least deep first");
                let middle = g.middle(g.position(c));
                let away: Vec<f64> = records[..fronts]
                    .iter()
                    .map(|r| {
                        let [a, b, c] = r.facet.corners().map(|p| index.frame.to_plane(p));
                        (a + b + c).distance(middle * 3.0)
                    })
                    .collect();
                assert!(away.windows(2).all(|w| w[0] <= w[1] * (1.0 + 1e-5)), "cell {c}: {away:?}");
                mixed += usize::from(fronts > 0 && fronts < records.len());
                sorted_fronts += usize::from(fronts > 1);
            }
            assert!(mixed > 10 && sorted_fronts > 10, "{mixed} {sorted_fronts}");
        }
    }

    proptest! {
        /// The growing search finds what a search of every triangle finds.
        #[test]
        fn distance_is_the_nearest_facets(x in -1.0f64..7.0, y in -1.0f64..7.0, z in -2.0f64..3.0, r in 0.01f64..3.0) {
            let mesh = grid(24, |x, y| 0.3 * (x * 0.9).sin() + 0.2 * y);
            let index = PlanarIndex::build(&mesh, down());
            let p = DVec3::new(x * 4.0, y * 4.0, z);
            let all = mesh.triangles.iter().map(|t| t.closest_point(p).distance(p)).fold(f64::INFINITY, f64::min);
            let expected = (all <= r).then_some(all);
            prop_assert_eq!(index.distance_within(p, r), expected);
        }

        /// Stopping at a hit inside a facet in front finds what searching every facet finds: on a
        /// bumpy grid crossed by a tilted sliver, under a roof over part of it and beside a fold,
        /// from straight down and from aslant, at points anywhere and on the grid's edges.
        #[test]
        fn the_first_hit_is_the_least_deep_of_all(
            x in -0.5f64..6.5, y in -0.5f64..6.5, on_edges in proptest::bool::ANY, dx in -0.3f64..0.3, dy in -0.3f64..0.3
        ) {
            let (index, frame) = overlapping(dx, dy);
            // On edges: on a grid line y = j, at a quarter step along it (corners among them).
            let (x, y) = if on_edges { (x.round() + (y * 4.0).round() / 4.0 % 1.0, y.round()) } else { (x, y) };
            let q = frame.to_plane(DVec3::new(x, y, 0.0));
            let found = index.first_hit(q);
            prop_assert_eq!(found.map(|h| (h.triangle, h.point)), least_deep_of_all(&index, q));
        }

        /// Along a path, where each point is tried first against the facet in front that the one
        /// before it hit, each point's hit is still the least deep of all: steps short enough that
        /// most stay in the last facet, over the same mesh, in and out of the roof's shadow.
        #[test]
        fn a_paths_hits_are_the_least_deep_of_all(
            x in 0.0f64..6.0, y in 0.0f64..6.0, angle in 0.0f64..6.3, step in 0.02f64..0.3,
            ask_ahead in proptest::bool::ANY, dx in -0.3f64..0.3, dy in -0.3f64..0.3
        ) {
            let (index, frame) = overlapping(dx, dy);
            let path: Vec<DVec2> = (0..60)
                .map(|i| {
                    let turn = angle + (i as f64 * 0.2).sin();
                    frame.to_plane(DVec3::new(x + step * i as f64 * turn.cos(), y + step * i as f64 * turn.sin(), 0.0))
                })
                .collect();
            let mut hits = Vec::new();
            let missed = index.cast_into_spare(&path, &mut hits, |points, slots| match index.straight_down() {
                true => index.cast_path(points, slots, ask_ahead, StraightDown),
                false => index.cast_path(points, slots, ask_ahead, frame),
            });
            for (i, (q, hit)) in path.iter().zip(&hits).enumerate() {
                let found = (!missed.contains(&i)).then_some((hit.triangle, hit.point));
                prop_assert_eq!(found, least_deep_of_all(&index, *q), "point {}", i);
            }
        }

        /// On a bumpy grid, a hit always lies on the triangle it names, at the plane point asked,
        /// to within 1e-6 mm; and nothing inside the grid's square misses.
        #[test]
        fn hits_lie_on_their_triangle(x in 0.0f64..6.0, y in 0.0f64..6.0, dx in -0.5f64..0.5, dy in -0.5f64..0.5) {
            let mesh = grid(6, |x, y| (x * 1.3).sin() + (y * 0.7).cos());
            let frame = Frame::new(DVec3::new(dx, dy, -1.0)).unwrap();
            let index = PlanarIndex::build(&mesh, frame);
            let surface = DVec3::new(x, y, 0.0);
            let q = frame.to_plane(surface);
            if let Some(hit) = index.first_hit(q) {
                prop_assert!((frame.to_plane(hit.point) - q).length() < 1e-9);
                let t = &mesh.triangles[hit.triangle as usize];
                prop_assert!(t.closest_point(hit.point).distance(hit.point) < 1e-6);
            } else {
                // A slanted ray through an interior point may leave the grid's footprint only
                // near its border.
                prop_assert!(x < 1.0 || y < 1.0 || x > 5.0 || y > 5.0);
            }
        }
    }
}
