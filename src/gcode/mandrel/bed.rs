//! The volume the head may move in, from what the file says of its printer.

use super::Mandrel;
use glam::DVec3;

/// The volume the head may move in, and what said so.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bed {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub source: &'static str,
}

impl Bed {
    /// A bed of `size` from the origin, or centred on it.
    pub fn new(size: [f64; 3], centred: bool, source: &'static str) -> Self {
        let min = if centred { [-size[0] / 2.0, -size[1] / 2.0, 0.0] } else { [0.0; 3] };
        Bed { min, max: [min[0] + size[0], min[1] + size[1], size[2]], source }
    }

    pub fn contains(&self, p: DVec3) -> bool {
        // Positions are written to 3 decimals: half a unit of slack.
        (0..3).all(|i| p[i] >= self.min[i] - 5e-4 && p[i] <= self.max[i] + 5e-4)
    }
}

/// Ultimaker's printers, whose Griffin files name the machine but not its size (build volumes
/// from Cura's definitions: machine_width, machine_depth, machine_height).
const GRIFFIN_MACHINES: &[(&str, [f64; 3])] = &[
    ("Ultimaker S5", [330.0, 240.0, 300.0]),
    ("Ultimaker S7", [330.0, 240.0, 300.0]),
    ("Ultimaker S3", [230.0, 190.0, 200.0]),
    ("Ultimaker 3", [215.0, 215.0, 200.0]),
    ("Ultimaker 3 Extended", [215.0, 215.0, 300.0]),
];

impl Mandrel {
    /// The build volume, where the file says it: PrusaSlicer's `bed_shape` and `max_print_height`,
    /// Cura's saved machine settings, or a Griffin file's named machine.
    pub fn bed(&self) -> Option<Bed> {
        if let (Some(shape), Some(height)) = (self.settings.get("bed_shape"), self.setting("max_print_height")) {
            let corners: Option<Vec<(f64, f64)>> = shape
                .split(',')
                .map(|c| {
                    let (x, y) = c.split_once('x')?;
                    Some((x.trim().parse().ok()?, y.trim().parse().ok()?))
                })
                .collect();
            let corners = corners.filter(|c| !c.is_empty())?;
            let fold =
                |pick: fn(&(f64, f64)) -> f64, f: fn(f64, f64) -> f64, start| corners.iter().map(pick).fold(start, f);
            let min = [fold(|c| c.0, f64::min, f64::INFINITY), fold(|c| c.1, f64::min, f64::INFINITY), 0.0];
            let max = [fold(|c| c.0, f64::max, f64::NEG_INFINITY), fold(|c| c.1, f64::max, f64::NEG_INFINITY), height];
            return Some(Bed { min, max, source: "the G-code's bed_shape and max_print_height" });
        }
        let size = ["machine_width", "machine_depth", "machine_height"].map(|k| self.setting(k));
        if let [Some(w), Some(d), Some(h)] = size {
            let centred = self.settings.get("machine_center_is_zero").is_some_and(|v| v == "True" || v == "true");
            let source = match self.extruder_settings_told_by {
                crate::gcode::printer::TOLD_BY => "the printer's definition",
                _ => "the G-code's machine settings",
            };
            return Some(Bed::new([w, d, h], centred, source));
        }
        let name = self.target_machine.as_deref()?;
        let (_, size) = GRIFFIN_MACHINES.iter().find(|(n, _)| *n == name)?;
        Some(Bed::new(*size, false, "the Griffin header's target machine"))
    }
}
