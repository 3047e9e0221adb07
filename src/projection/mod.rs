//! From 2-D paths to nozzle positions: subdivide, cast onto the mesh, split at misses, choose
//! what each layer prints, order the paths, stack the layers.

pub mod head;
mod layers;
mod order;
mod project;
mod split;
mod strategy;
mod subdivide;

pub use layers::{Layer, Stack, Stacking, Travel, joins, stack_layers};
pub use order::{PathOrder, Step};
pub use project::{MAX_POINTS, Projection, ProjectionError, Span, project};
pub use split::pieces;
pub use strategy::{Course, LayerPlan, LayerStrategy, Source};
pub use subdivide::subdivide;
