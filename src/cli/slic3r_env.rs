//! PrusaSlicer (and SuperSlicer, OrcaSlicer) run post-processing commands with every setting in
//! the environment as `SLIC3R_<KEY>`: the defaults of `--in-place` runs, before the file's own.

use crate::gcode::mandrel::SlicerDefaults;

/// Extruder `tool`'s value of a per-extruder list (a scalar setting is its own first value), as
/// PrusaSlicer reads it: the first where the list is shorter.
fn nth(key: &str, tool: u8) -> Option<String> {
    let value = std::env::var(format!("SLIC3R_{key}")).ok()?;
    let values: Vec<&str> = value.split(',').collect();
    Some(values.get(tool as usize).or(values.first())?.trim().to_string())
}

fn number(key: &str, tool: u8) -> Option<f64> {
    nth(key, tool)?.parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0)
}

/// An extrusion width: mm, or a percentage of the nozzle diameter; 0 means PrusaSlicer's automatic
/// width, which the file's header states once resolved.
fn width(key: &str, tool: u8) -> Option<f64> {
    let value = nth(key, tool)?;
    let width = match value.strip_suffix('%') {
        Some(percent) => percent.trim().parse::<f64>().ok()? / 100.0 * number("NOZZLE_DIAMETER", tool)?,
        None => value.parse::<f64>().ok()?,
    };
    (width.is_finite() && width > 0.0).then_some(width)
}

/// The defaults for printing with extruder `tool`: its filament and nozzle where they are lists.
pub fn defaults(tool: u8) -> SlicerDefaults {
    SlicerDefaults {
        layer_height: number("LAYER_HEIGHT", tool),
        line_width: width("EXTERNAL_PERIMETER_EXTRUSION_WIDTH", tool).or_else(|| width("EXTRUSION_WIDTH", tool)),
        filament_diameter: number("FILAMENT_DIAMETER", tool),
        initial_layer_height: number("FIRST_LAYER_HEIGHT", tool),
    }
}
