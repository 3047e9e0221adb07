//! Where the slicer put the mesh on its bed, found from the G-code itself, then checked.
//!
//! CuraEngine shifts a mesh in XY (bed centre, `mesh_position_x/y`, the GUI's moves) and drops it
//! so its lowest point sits on the bed, or on the raft. The outer walls show where it ended up:
//! their box has the same centre as the mesh's box (they lie half a line width inside it all
//! round). The check then asks every sampled wall point how far the placed mesh's surface is; a
//! wrong, rotated or scaled STL leaves many points far from any facet.

use super::Mandrel;
use crate::mesh::{Bounds, PlanarIndex};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlacementError {
    #[error(
        "the G-code has no outer-wall moves (`;TYPE:WALL-OUTER`, or PrusaSlicer's `External perimeter`) \
         to find the mesh's placement from; give it with --offset DX,DY,DZ"
    )]
    NoWalls,
    #[error(
        "the mesh does not match the G-code: {misfit} of {samples} outer-wall points lie more than \
         {tolerance:.2} mm from the placed mesh's surface (expected about {expected:.2} mm; RMS \
         deviation {residual:.2} mm) at the detected offset {offset:?}. Is it the STL that was \
         sliced, unrotated and unscaled? If it sits elsewhere on the bed, give --offset DX,DY,DZ"
    )]
    Mismatch { misfit: usize, samples: usize, tolerance: f64, expected: f64, residual: f64, offset: [f64; 3] },
}

/// How well the placed mesh explains the mandrel's outer walls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    pub samples: usize,
    /// Wall points farther from the surface than the tolerance.
    pub misfit: usize,
    /// RMS of (distance to the surface − half a line width), in mm.
    pub residual_mm: f64,
}

/// STL + offset = G-code coordinates.
pub fn detect_offset(mandrel: &Mandrel, mesh: Bounds, initial_layer_height: f64) -> Result<DVec3, PlacementError> {
    let (lo, hi) = mandrel.outer_walls.bounds.ok_or(PlacementError::NoWalls)?;
    let walls_center = (lo.truncate() + hi.truncate()) * 0.5;
    let xy = walls_center - mesh.center().truncate();
    // On a raft the model starts one initial layer below its first layer's nozzle height.
    let bed = match (mandrel.raft, mandrel.first_layer_z) {
        (true, Some(z)) => z - initial_layer_height,
        _ => 0.0,
    };
    Ok(DVec3::new(xy.x, xy.y, bed - mesh.min.z))
}

/// At most this many wall points are checked: enough to see a mismatch, cheap on any file.
const FIT_SAMPLES: usize = 4000;
/// Points farther than this from every facet are simply far.
const FIT_RADIUS: f64 = 2.0;
/// Refuse when more than this share of wall points misfit.
const MISFIT_SHARE: f64 = 0.05;

pub fn check_fit(
    mandrel: &Mandrel,
    index: &PlanarIndex,
    offset: DVec3,
    line_width: f64,
    layer_height: f64,
) -> Result<Fit, PlacementError> {
    let candidates: Vec<DVec3> = mandrel.outer_walls.sample.iter().flat_map(|[a, b]| [*a, a.lerp(*b, 0.5)]).collect();
    if candidates.is_empty() {
        return Err(PlacementError::NoWalls);
    }
    let stride = candidates.len().div_ceil(FIT_SAMPLES);
    let expected = line_width / 2.0;
    // The slicer cuts each layer at its middle but the wall's nozzle runs at its top: on a slope
    // that moves the wall by up to a layer height from the surface.
    let tolerance = expected + layer_height + 0.3;
    let sampled: Vec<DVec3> = candidates.into_iter().step_by(stride).collect();
    let distances: Vec<f64> =
        sampled.par_iter().map(|p| index.distance_within(*p - offset, FIT_RADIUS).unwrap_or(FIT_RADIUS)).collect();
    let mut fit = Fit { samples: distances.len(), misfit: 0, residual_mm: 0.0 };
    let mut squares = 0.0;
    for d in distances {
        fit.misfit += (d > tolerance) as usize;
        squares += (d - expected).powi(2);
    }
    fit.residual_mm = (squares / fit.samples as f64).sqrt();
    if fit.misfit as f64 > MISFIT_SHARE * fit.samples as f64 {
        return Err(PlacementError::Mismatch {
            misfit: fit.misfit,
            samples: fit.samples,
            tolerance,
            expected,
            residual: fit.residual_mm,
            offset: offset.to_array(),
        });
    }
    Ok(fit)
}
