//! From 2-D paths to nozzle positions: subdivide, cast onto the mesh, split at misses, stack layers.

mod layers;
mod project;
mod subdivide;

pub use layers::{stack_layers, Layer};
pub use project::{project, Projection, ProjectionError, MAX_POINTS};
pub use subdivide::subdivide;
