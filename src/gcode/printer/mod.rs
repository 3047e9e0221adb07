//! The printer a pattern is printed on when there is no mandrel G-code to take it from: its
//! slicer's own definition, resolved into settings, and the start and end code the slicer would
//! write around a print (see [`frame`]).

mod cura;
pub mod frame;
mod placeholders;
mod prusa;

pub use cura::{Definition, Listing, listing};
pub use frame::PrintFrame;

use std::collections::HashMap;

/// What a frame's mandrel says gave its settings, for messages.
pub const TOLD_BY: &str = "the printer's definition";

/// A machine as its definition resolves: the global settings, and each extruder's (the global
/// ones under its own), as CuraEngine reads them from `-j`: the `default_value`s down the
/// inheritance, the child's over the parent's, and no formulas.
#[derive(Debug, Clone, PartialEq)]
pub struct Printer {
    /// The definition's id (its file name less `.def.json`).
    pub id: String,
    /// What Cura's printer list calls it.
    pub name: String,
    /// Whose definition it is: it decides the start and end the frame writes, and their dialect.
    pub slicer: Slicer,
    global: HashMap<String, serde_json::Value>,
    extruders: Vec<HashMap<String, serde_json::Value>>,
}

/// The slicer a printer's definition is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slicer {
    Cura,
    PrusaSlicer,
}

/// What is wrong with a printer's definition, or with what was asked of it.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PrinterError {
    #[error("{origin}: not a Cura definition: {detail}")]
    Malformed { origin: String, detail: String },
    #[error("{origin} inherits `{parent}`, which is in none of the definition folders")]
    MissingParent { origin: String, parent: String },
    #[error("{origin}: its inheritance comes back to `{id}`")]
    Cycle { origin: String, id: String },
    #[error("{origin} names extruder {position} `{id}`, which is in none of the definition folders")]
    MissingExtruder { origin: String, position: usize, id: String },
    #[error("printer {printer}: setting {key} is {value}, not {wanted}")]
    Setting { printer: String, key: String, value: String, wanted: &'static str },
    #[error(
        "printer {printer}: its G-code flavour `{flavor}` is not one this tool writes (Cura's Marlin, Marlin volumetric, RepRap and Repetier; PrusaSlicer's RepRap, Marlin, Klipper, Teacup, Repetier and Smoothie)"
    )]
    Flavor { printer: String, flavor: String },
    #[error("printer {printer} has {count} extruder(s), so there is no extruder {tool} (extruders count from 0)")]
    NoSuchTool { printer: String, count: usize, tool: u8 },
    #[error("printer {printer}: its {key}: {source}")]
    Placeholder { printer: String, key: String, source: placeholders::Unexpanded },
    #[error("printer {printer}: its start or end code: {source}")]
    Frame { printer: String, source: Box<crate::gcode::GcodeError> },
}

impl Printer {
    /// A setting of extruder `tool` (falling back to the global one), or a global setting for
    /// `None`.
    pub fn value(&self, tool: Option<u8>, key: &str) -> Option<&serde_json::Value> {
        let own = tool.and_then(|t| self.extruders.get(t as usize)).and_then(|e| e.get(key));
        own.or_else(|| self.global.get(key))
    }

    /// A setting as a number; a string that holds one (as `-s` values do) counts.
    pub fn number(&self, tool: Option<u8>, key: &str) -> Result<f64, PrinterError> {
        let value = self.value(tool, key);
        let parsed = match value {
            Some(serde_json::Value::Number(n)) => n.as_f64(),
            Some(serde_json::Value::String(s)) => s.trim().parse::<f64>().ok(),
            _ => None,
        };
        parsed.filter(|v| v.is_finite()).ok_or_else(|| self.wrong(key, value, "a number"))
    }

    /// A setting as a yes or no (`true`, or the text `True` / `true` of a `-s` value).
    pub fn flag(&self, tool: Option<u8>, key: &str) -> Result<bool, PrinterError> {
        let value = self.value(tool, key);
        match value {
            Some(serde_json::Value::Bool(b)) => Ok(*b),
            Some(serde_json::Value::String(s)) if s.eq_ignore_ascii_case("true") => Ok(true),
            Some(serde_json::Value::String(s)) if s.eq_ignore_ascii_case("false") => Ok(false),
            _ => Err(self.wrong(key, value, "true or false")),
        }
    }

    /// A setting as text, G-code for one (an absent one is empty, as CuraEngine takes it).
    pub fn text(&self, tool: Option<u8>, key: &str) -> String {
        self.value(tool, key).map(python_text).unwrap_or_default()
    }

    fn wrong(&self, key: &str, value: Option<&serde_json::Value>, wanted: &'static str) -> PrinterError {
        PrinterError::Setting {
            printer: self.id.clone(),
            key: key.to_string(),
            value: value.map_or_else(|| "missing".to_string(), |v| format!("`{v}`")),
            wanted,
        }
    }

    /// The speed (mm/s) and line width (mm) the slicer prints with by default, where the
    /// definition gives them: Cura's `speed_print` and `line_width`; PrusaSlicer's
    /// `perimeter_speed` and its automatic perimeter width, 1.125 nozzles.
    ///
    /// ```
    /// let ini = "nozzle_diameter = 0.6\nperimeter_speed = 45\n";
    /// let printer = conformal::gcode::printer::Printer::from_prusa_ini("mine", ini).unwrap();
    /// let (speed, width) = printer.print_speed_and_width(0);
    /// assert_eq!(speed, Some(45.0));
    /// assert!((width.unwrap() - 0.675).abs() < 1e-12);
    /// ```
    pub fn print_speed_and_width(&self, tool: u8) -> (Option<f64>, Option<f64>) {
        let t = Some(tool);
        let positive = |v: Result<f64, PrinterError>| v.ok().filter(|v| *v > 0.0);
        match self.slicer {
            Slicer::Cura => (positive(self.number(t, "speed_print")), positive(self.number(t, "line_width"))),
            Slicer::PrusaSlicer => {
                // A width is in mm, or a percentage of the nozzle; 0 is PrusaSlicer's automatic one.
                let nozzle = positive(self.number(t, "nozzle_diameter"));
                let width = match self.text(t, "external_perimeter_extrusion_width").trim() {
                    w if w.ends_with('%') => {
                        w.trim_end_matches('%').parse::<f64>().ok().zip(nozzle).map(|(p, n)| p / 100.0 * n)
                    }
                    w => w.parse::<f64>().ok(),
                };
                let width = width.filter(|w| *w > 0.0).or(nozzle.map(|n| 1.125 * n));
                (positive(self.number(t, "perimeter_speed")), width)
            }
        }
    }

    /// How many extruders the machine has.
    pub fn extruder_count(&self) -> usize {
        self.extruders.len()
    }

    /// Sets a global setting, as CuraEngine's `-s KEY=VALUE` before any mesh does (an extruder's
    /// own value of it still stands).
    pub fn set(&mut self, key: &str, value: &str) {
        self.global.insert(key.to_string(), serde_json::Value::String(value.to_string()));
    }

    /// Sets a setting of extruder `tool`, as CuraEngine's `-e N -s KEY=VALUE` does.
    pub fn set_for(&mut self, tool: u8, key: &str, value: &str) -> Result<(), PrinterError> {
        let count = self.extruders.len();
        let extruder = self.extruders.get_mut(tool as usize);
        let extruder = extruder.ok_or_else(|| PrinterError::NoSuchTool { printer: self.id.clone(), count, tool })?;
        extruder.insert(key.to_string(), serde_json::Value::String(value.to_string()));
        Ok(())
    }

    /// Every setting as text, as a slicer's G-code says them of its machine, for the job's
    /// reading of figures it would take from a mandrel's file: Cura's global stack and each
    /// extruder's; PrusaSlicer's one configuration, whose lists hold the extruders'.
    pub fn settings_text(&self) -> (HashMap<String, String>, Vec<HashMap<String, String>>) {
        let text =
            |m: &HashMap<String, serde_json::Value>| m.iter().map(|(k, v)| (k.clone(), python_text(v))).collect();
        let extruders = match self.slicer {
            Slicer::Cura => self.extruders.iter().map(text).collect(),
            Slicer::PrusaSlicer => Vec::new(),
        };
        (text(&self.global), extruders)
    }

    /// The build volume, where the definition gives it.
    pub fn bed(&self) -> Option<crate::gcode::mandrel::Bed> {
        crate::gcode::mandrel::Bed::from_settings(&self.settings_text().0, crate::gcode::mandrel::Whose::Printer)
    }
}

/// A setting's value as Cura's start-code placeholders print it: Python's `str()` of it.
fn python_text(value: &serde_json::Value) -> String {
    use serde_json::Value;
    match value {
        Value::String(s) => s.clone(),
        Value::Bool(true) => "True".into(),
        Value::Bool(false) => "False".into(),
        Value::Null => "None".into(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            // Python's repr of a float: the shortest that reads back, with `.0` on a whole one.
            (None, Some(f)) => format!("{f:?}"),
            _ => n.to_string(),
        },
        Value::Array(items) => format!("[{}]", items.iter().map(python_repr).collect::<Vec<_>>().join(", ")),
        Value::Object(map) => {
            let entries: Vec<String> = map.iter().map(|(k, v)| format!("'{k}': {}", python_repr(v))).collect();
            format!("{{{}}}", entries.join(", "))
        }
    }
}

/// Inside a list, Python quotes its strings.
fn python_repr(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::String(s) => format!("'{s}'"),
        other => python_text(other),
    }
}
