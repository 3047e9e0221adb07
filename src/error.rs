//! The library's one error type: each variant names the input it concerns.

use crate::gcode::GcodeError;
use crate::gcode::mandrel::Bed;
use crate::gcode::placement::PlacementError;
use crate::mesh::frame::FrameError;
use crate::mesh::{StlError, ThreeMfError};
use crate::pattern::PatternError;
use crate::projection::ProjectionError;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("mesh {path}: {source}")]
    Mesh { path: String, source: StlError },
    #[error("mesh {path}: {source}")]
    ThreeMf { path: String, source: ThreeMfError },
    #[error("G-code {path}: {source}")]
    Gcode { path: String, source: GcodeError },
    #[error("pattern `{spec}`: {source}")]
    Pattern { spec: String, source: PatternError },
    #[error("pattern `{spec}`: {source}")]
    Projection { spec: String, source: Box<ProjectionError> },
    #[error("G-code {path} with mesh {mesh}: {source}")]
    Placement { path: String, mesh: String, source: Box<PlacementError> },
    #[error(
        "the new layers would move the head to X{:.3} Y{:.3} Z{:.3}, outside the build volume \
         {:.1}..{:.1} × {:.1}..{:.1} × {:.1}..{:.1} mm (from {}); move or shrink the pattern, or give --bed W,D,H",
        position[0], position[1], position[2], bed.min[0], bed.max[0], bed.min[1], bed.max[1], bed.min[2], bed.max[2], bed.source
    )]
    OutsideBed { position: [f64; 3], bed: Bed },
    #[error(
        "the part, placed, spans X{:.3}..{:.3} Y{:.3}..{:.3} Z{:.3}..{:.3}, outside the build volume \
         {:.1}..{:.1} × {:.1}..{:.1} × {:.1}..{:.1} mm (from {}); check its --offset, or give --bed W,D,H",
        lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], bed.min[0], bed.max[0], bed.min[1], bed.max[1], bed.min[2], bed.max[2], bed.source
    )]
    PartOutsideBed { lo: [f64; 3], hi: [f64; 3], bed: Bed },
    #[error("{0}")]
    Collision(String),
    #[error("G-code {path}: {source}")]
    Tool { path: String, source: crate::gcode::tool_switch::SwitchError },
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error(transparent)]
    Printer(#[from] crate::gcode::printer::PrinterError),
    #[error("probes {path}: {source}")]
    Register { path: String, source: crate::mesh::register::RegisterError },
    #[error("{0}")]
    Usage(String),
}
