//! The print's figures, settled once: the options' where given, else the mandrel's G-code's.

use super::Options;
use crate::Error;
use crate::gcode::Mandrel;
use crate::gcode::placement::Layering;

/// The figures the new layers are printed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Print {
    pub layer_height: f64,
    pub initial_layer_height: f64,
    pub line_width: f64,
    pub filament_diameter: f64,
    /// After `--max-flow`.
    pub speed_mm_s: f64,
    pub max_flow_mm3_s: f64,
    pub min_gap: f64,
}

fn positive(name: &str, value: f64) -> Result<f64, Error> {
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        Err(Error::Usage(format!("--{name} must be a positive number, not {value}")))
    }
}

impl Print {
    /// The options first, then what the file says, then the defaults.
    pub fn settle(options: &Options, mandrel: &Mandrel) -> Result<Self, Error> {
        let file_says = mandrel.defaults();
        let layer_height = match options.layer_height.or(file_says.layer_height) {
            Some(h) => positive("layer-height", h)?,
            None => {
                return Err(Error::Usage(format!(
                    "G-code {} does not say its layer height: give --layer-height",
                    options.names.gcode
                )));
            }
        };
        let line_width = positive("line-width", options.line_width.or(file_says.line_width).unwrap_or(0.4))?;
        // The pattern's extruder may hold another filament than the mandrel's.
        let tool_says = options.tool.and_then(|tool| mandrel.extruder(tool).filament_diameter);
        let filament = options.filament_diameter.or(tool_says).or(file_says.filament_diameter);
        let filament_diameter = positive("filament-diameter", filament.unwrap_or(1.75))?;
        // The hotend melts so much a second: past it, the pattern is printed slower.
        let max_flow = positive("max-flow", options.max_flow)?;
        let speed = positive("speed", options.speed)?.min(max_flow / (line_width * layer_height));
        let initial_layer_height =
            options.initial_layer_height.or(file_says.initial_layer_height).unwrap_or(layer_height);
        Ok(Print {
            layer_height,
            initial_layer_height,
            line_width,
            filament_diameter,
            speed_mm_s: speed,
            max_flow_mm3_s: max_flow,
            min_gap: options.min_gap.unwrap_or(layer_height / 2.0),
        })
    }

    pub fn layering(&self) -> Layering {
        Layering {
            layer_height: self.layer_height,
            initial_layer_height: self.initial_layer_height,
            line_width: self.line_width,
        }
    }
}
