//! The volume the head may move in, from what the file says of its printer.

use super::Mandrel;
use glam::DVec3;
use std::collections::HashMap;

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
        self.contains_within(p, 5e-4)
    }

    /// Whether `p` lies inside, or no more than `slack` outside.
    pub fn contains_within(&self, p: DVec3, slack: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - slack && p[i] <= self.max[i] + slack)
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

impl Bed {
    /// The build volume as a slicer's settings state it: PrusaSlicer's `bed_shape` and
    /// `max_print_height`, or Cura's machine settings; `whose` says whose settings they are.
    ///
    /// ```
    /// use conformal::gcode::mandrel::{Bed, Whose};
    /// let settings = [("bed_shape", "0x0,250x0,250x210,0x210"), ("max_print_height", "200")];
    /// let settings = settings.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    /// let bed = Bed::from_settings(&settings, Whose::Printer).unwrap();
    /// assert_eq!((bed.max, bed.source), ([250.0, 210.0, 200.0], "the printer's bed_shape and max_print_height"));
    /// ```
    pub fn from_settings(settings: &HashMap<String, String>, whose: Whose) -> Option<Bed> {
        let number = |key: &str| super::first_number(settings, key);
        if let (Some(shape), Some(height)) = (settings.get("bed_shape"), number("max_print_height")) {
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
            let source = match whose {
                Whose::File => "the G-code's bed_shape and max_print_height",
                Whose::Printer => "the printer's bed_shape and max_print_height",
            };
            return Some(Bed { min, max, source });
        }
        let size = ["machine_width", "machine_depth", "machine_height"].map(number);
        let [Some(w), Some(d), Some(h)] = size else { return None };
        let centred = settings.get("machine_center_is_zero").is_some_and(|v| v == "True" || v == "true");
        let source = match whose {
            Whose::File => "the G-code's machine settings",
            Whose::Printer => "the printer's definition",
        };
        Some(Bed::new([w, d, h], centred, source))
    }
}

/// Whose settings a bed is read from, for what it says gave it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Whose {
    /// A mandrel's G-code's.
    File,
    /// A printer's definition (and a print's frame, which holds them).
    Printer,
}

impl Mandrel {
    /// The build volume, where the file says it: PrusaSlicer's `bed_shape` and `max_print_height`,
    /// Cura's saved machine settings, or a Griffin file's named machine.
    pub fn bed(&self) -> Option<Bed> {
        let whose = match self.extruder_settings_told_by {
            crate::gcode::printer::TOLD_BY => Whose::Printer,
            _ => Whose::File,
        };
        Bed::from_settings(&self.settings, whose).or_else(|| {
            let name = self.target_machine.as_deref()?;
            let (_, size) = GRIFFIN_MACHINES.iter().find(|(n, _)| *n == name)?;
            Some(Bed::new(*size, false, "the Griffin header's target machine"))
        })
    }
}
