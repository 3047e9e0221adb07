//! Where the mesh sits on the bed: the options' offset, checked, or the one the walls show.

use super::print::Print;
use super::report::{OffsetSource, Report};
use super::{Options, Warning};
use crate::Error;
use crate::gcode::Mandrel;
use crate::gcode::placement::{PlacementError, check_fit, check_z, detect_offset};
use crate::mesh::{Mesh, PlanarIndex};
use glam::DVec3;

/// The offset (STL + offset = G-code), with the fit recorded in `report`. `index` is the
/// projection's, `vertical` one along Z (the same where the projection is straight down).
#[allow(clippy::too_many_arguments)]
pub fn place(
    mandrel: &Mandrel,
    mesh: &Mesh,
    index: &PlanarIndex,
    vertical: &PlanarIndex,
    options: &Options,
    print: &Print,
    report: &mut Report,
    warnings: &mut Vec<Warning>,
) -> Result<DVec3, Error> {
    let names = &options.names;
    let placement_error =
        |source| Error::Placement { path: names.gcode.clone(), mesh: names.mesh.clone(), source: Box::new(source) };
    let layering = print.layering();
    let (line_width, layer_height) = (print.line_width, print.layer_height);
    // A mesh in the bed's coordinates is where the nozzle goes; the slicers write its
    // coordinates less its offset (Bambu Lab's printers state 0x2).
    let on_bed = || DVec3::ZERO - mandrel.extruder(mandrel.state.tool).nozzle_offset.extend(0.0);
    let given = options.offset.or(options.mesh_on_bed.then(on_bed));
    let offset = match given {
        Some(offset) => {
            report.offset_source = if options.offset.is_some() { OffsetSource::Given } else { OffsetSource::ThreeMf };
            if report.offset_source == OffsetSource::ThreeMf {
                // The walls' own verdict, beside the file's.
                let placed = detect_offset(mandrel, vertical, mesh, &layering).ok();
                report.walls_offset = placed.map(|p| p.offset.to_array());
            }
            // A height the walls contradict is refused; otherwise the user's word stands, and a
            // poor fit is only reported.
            report.fit_z = check_z(mandrel, vertical, mesh, offset, &layering).map_err(placement_error)?;
            match check_fit(mandrel, index, offset, line_width, layer_height) {
                Ok(fit) => report.record_fit(fit.residual_mm, fit.samples, fit.misfit),
                Err(PlacementError::Mismatch { misfit, samples, residual, .. }) => {
                    warnings.push(Warning::GivenOffsetMisfits { misfit, samples });
                    report.record_fit(residual, samples, misfit);
                }
                Err(_) => {}
            }
            offset
        }
        None => {
            report.offset_source = OffsetSource::Detected;
            let placed = detect_offset(mandrel, vertical, mesh, &layering).map_err(placement_error)?;
            report.fit_z = placed.z;
            let fit = check_fit(mandrel, index, placed.offset, line_width, layer_height).map_err(placement_error)?;
            report.record_fit(fit.residual_mm, fit.samples, fit.misfit);
            placed.offset
        }
    };
    report.offset = offset.to_array();
    Ok(offset)
}
