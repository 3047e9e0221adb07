//! The mandrel's G-code: reading what matters of it, placing the mesh on its bed, emitting the
//! conformal layers, and splicing them into the file.

pub mod assemble;
pub mod binary;
mod cura_settings;
pub mod emit;
pub mod extruders;
pub mod klipper;
pub mod machine;
pub mod mandrel;
pub mod placement;
mod plain_move;
mod plain_run;
pub mod printed;
pub mod printer;
pub mod probe_plan;
mod progress;
pub mod scan;
pub mod tool_switch;
pub mod walls;

pub use mandrel::{Dialect, GcodeError, Mandrel};
