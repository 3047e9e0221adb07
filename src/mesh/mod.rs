//! The mandrel's surface: reading it from STL, and the index that answers "where does a ray along
//! the projection direction first meet it".

pub mod frame;
pub mod index;
pub mod register;
pub mod stl;
pub mod threemf;
mod triangle;

pub use frame::Frame;
pub use index::{Hit, Nearest, PlanarIndex, plane_box};
pub use stl::{StlError, read_stl};
pub use threemf::{Plate, PlateObject, ThreeMfError, read_3mf};
pub use triangle::{Triangle, closest_weights};

use glam::DVec3;

/// A triangle soup in the STL's own coordinates.
///
/// Vertices stay f32, as binary STL stores them: every f32 converts to f64 exactly, so nothing is
/// lost, and the mesh takes half the memory of an f64 copy.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub triangles: Vec<Triangle>,
    /// Triangles dropped on reading because their three corners are collinear.
    pub degenerate_dropped: usize,
}

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: DVec3,
    pub max: DVec3,
}

impl Bounds {
    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }
}

impl Mesh {
    /// The box around every vertex; `None` for an empty mesh.
    ///
    /// The corners' own f32, compared as they are stored: the same box, without widening twelve
    /// million corners on a fine mesh.
    pub fn bounds(&self) -> Option<Bounds> {
        let first = self.triangles.first()?.0[0];
        let (min, max) = self.triangles.iter().fold((first, first), |(lo, hi), t| {
            let [a, b, c] = t.0;
            (lo.min(a).min(b).min(c), hi.max(a).max(b).max(c))
        });
        Some(Bounds { min: min.as_dvec3(), max: max.as_dvec3() })
    }
}
