//! From 2-D paths to nozzle positions: subdivide, cast onto the mesh, split at misses, stack layers.

mod layers;
mod project;
mod subdivide;

pub use layers::{Layer, stack_layers};
pub use project::{MAX_POINTS, Projection, ProjectionError, project};
pub use subdivide::subdivide;
