//! PrusaSlicer (and SuperSlicer, OrcaSlicer) run post-processing commands with every setting in
//! the environment as `SLIC3R_<KEY>`: the defaults of `--in-place` runs, before the file's own.

use crate::gcode::mandrel::SlicerDefaults;

fn number(key: &str) -> Option<f64> {
    let value = std::env::var(format!("SLIC3R_{key}")).ok()?;
    value.split(',').next()?.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0)
}

/// An extrusion width: mm, or a percentage of the nozzle diameter; 0 means PrusaSlicer's automatic
/// width, which the file's header states once resolved.
fn width(key: &str) -> Option<f64> {
    let value = std::env::var(format!("SLIC3R_{key}")).ok()?;
    let value = value.split(',').next()?.trim();
    let width = match value.strip_suffix('%') {
        Some(percent) => percent.trim().parse::<f64>().ok()? / 100.0 * number("NOZZLE_DIAMETER")?,
        None => value.parse::<f64>().ok()?,
    };
    (width.is_finite() && width > 0.0).then_some(width)
}

pub fn defaults() -> SlicerDefaults {
    SlicerDefaults {
        layer_height: number("LAYER_HEIGHT"),
        line_width: width("EXTERNAL_PERIMETER_EXTRUSION_WIDTH").or_else(|| width("EXTRUSION_WIDTH")),
        filament_diameter: number("FILAMENT_DIAMETER"),
        initial_layer_height: number("FIRST_LAYER_HEIGHT"),
    }
}
