//! A whole print file less its pattern: the header, the heating and start code, and the end code,
//! as CuraEngine writes them around a print, for a part that is already on the bed.

use super::placeholders::names_any;
pub use super::placeholders::{Clock, Unexpanded, expand};
use super::{Printer, PrinterError};
use crate::gcode::Mandrel;
use glam::DVec3;

/// The print file around the pattern's layers, and the mandrel the job sees in it: one with
/// nothing printed, whose new layers go at `insertion`, numbered from 0.
#[derive(Debug, Clone)]
pub struct PrintFrame {
    pub text: String,
    /// The header's opening lines end here: the print's figures (time, filament, extent) are
    /// written in their place once the layers are known.
    pub header_end: usize,
    pub insertion: usize,
    pub mandrel: Mandrel,
    pub flavor: String,
    pub layer_height: f64,
    /// The slicer's conventions the frame is written with, and the new layers are marked by.
    pub dialect: crate::gcode::Dialect,
}

/// `value` as CuraEngine prints a figure to at most `decimals` places: trailing zeros dropped.
fn trimmed(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
    if text == "-0" { "0".into() } else { text.to_string() }
}

/// CuraEngine's `;FLAVOR:` name for a Cura `machine_gcode_flavor`, for the flavours this tool writes.
fn flavor_name(setting: &str) -> Option<&'static str> {
    Some(match setting {
        "RepRap (Marlin/Sprinter)" => "Marlin",
        "RepRap (Volumetric)" => "Marlin(Volumetric)",
        "RepRap (RepRap)" => "RepRap",
        "Repetier" => "Repetier",
        _ => return None,
    })
}

/// The settings that, named in the start code, keep Cura from heating the bed before it.
const BED_TEMPERATURES: [&str; 2] = ["material_bed_temperature", "material_bed_temperature_layer_0"];
/// The settings that, named in the start code, keep Cura from heating the nozzles before it.
const PRINT_TEMPERATURES: [&str; 7] = [
    "material_print_temperature",
    "material_print_temperature_layer_0",
    "default_material_print_temperature",
    "material_initial_print_temperature",
    "material_final_print_temperature",
    "material_standby_temperature",
    "print_temperature",
];

impl Printer {
    /// The frame of a print by extruder `tool`: what CuraEngine writes before a print's first
    /// layer and after its last, with Cura's front end's expansion of the start and end code.
    ///
    /// ```
    /// # use conformal::gcode::printer::{Definition, Printer, frame::Clock};
    /// # let files = [("fdmprinter", r#"{"name": "FFF", "settings": {"m": {"children": {
    /// #     "machine_extruder_count": {"default_value": 1}, "machine_gcode_flavor": {"default_value": "RepRap (Marlin/Sprinter)"},
    /// #     "machine_heated_bed": {"default_value": true}, "material_bed_temperature_layer_0": {"default_value": 60},
    /// #     "material_print_temperature_layer_0": {"default_value": 215}, "layer_height": {"default_value": 0.2},
    /// #     "retraction_enable": {"default_value": false},
    /// #     "machine_start_gcode": {"default_value": "G28"}, "machine_end_gcode": {"default_value": "M84"}}}},
    /// #     "metadata": {"machine_extruder_trains": {"0": "fdmextruder"}}}"#), ("fdmextruder", r#"{"name": "E"}"#)];
    /// # let lookup = |id: &str| files.iter().find(|f| f.0 == id).map(|f| Definition { origin: id.into(), text: f.1.into() });
    /// let printer = Printer::from_cura("fdmprinter", &lookup).unwrap();
    /// let frame = printer.frame(0, &Clock::default()).unwrap();
    /// let start = &frame.text[..frame.insertion];
    /// assert!(start.contains("M140 S60\nM105\nM190 S60\nM104 S215\nM105\nM109 S215\nM82 ;absolute extrusion mode\nG28\n"));
    /// assert!(frame.text[frame.insertion..].contains("M84\n"));
    /// assert_eq!(frame.mandrel.last_layer, -1);
    /// ```
    pub fn frame(&self, tool: u8, clock: &Clock) -> Result<PrintFrame, PrinterError> {
        let count = self.extruder_count();
        if tool as usize >= count {
            return Err(PrinterError::NoSuchTool { printer: self.id.clone(), count, tool });
        }
        if self.slicer == super::Slicer::PrusaSlicer {
            return self.prusa_frame(tool);
        }
        let t = Some(tool);
        let flavor_setting = self.text(None, "machine_gcode_flavor");
        let flavor = flavor_name(&flavor_setting)
            .ok_or_else(|| PrinterError::Flavor { printer: self.id.clone(), flavor: flavor_setting.clone() })?;
        let marlin = flavor.starts_with("Marlin");
        let layer_height = self.number(None, "layer_height")?;
        let expanded = |key: &str, code: &str| {
            expand(code, self, tool, clock).map_err(|source| PrinterError::Placeholder {
                printer: self.id.clone(),
                key: key.to_string(),
                source,
            })
        };
        let start_code = self.text(None, "machine_start_gcode");
        let mut text = format!(";FLAVOR:{flavor}\n;Layer height: {}\n", trimmed(layer_height, 3));
        let header_end = text.len();
        text.push_str(&format!(";Generated with conformal {} for {}\n", env!("CARGO_PKG_VERSION"), self.name));
        let line = |text: &mut String, line: &str| {
            text.push_str(line);
            text.push('\n');
        };
        // CuraEngine's processInitialLayerTemperature: the starting extruder named on a machine
        // of several (or in RepRap's flavour), the bed, then the nozzle, unless the start code
        // sets them itself.
        if count > 1 || flavor == "RepRap" {
            line(&mut text, &format!("T{tool}"));
        }
        let bed = self.number(None, "material_bed_temperature_layer_0")?;
        if !names_any(&start_code, &BED_TEMPERATURES) && self.flag(None, "machine_heated_bed")? && bed != 0.0 {
            let bed = trimmed(bed, 1);
            if self.flag(None, "material_bed_temp_wait").unwrap_or(true) {
                if marlin {
                    line(&mut text, &format!("M140 S{bed}\nM105"));
                }
                line(&mut text, &format!("M190 S{bed}"));
            } else {
                line(&mut text, &format!("M140 S{bed}"));
            }
        }
        let first = self.number(t, "material_print_temperature_layer_0")?;
        let print_temperature = if first != 0.0 { first } else { self.number(t, "material_print_temperature")? };
        if !names_any(&start_code, &PRINT_TEMPERATURES) {
            let celsius = trimmed(print_temperature, 1);
            line(&mut text, &format!("M104 S{celsius}"));
            if self.flag(None, "material_print_temp_wait").unwrap_or(true) {
                if marlin {
                    line(&mut text, "M105");
                }
                line(&mut text, &format!("M109 S{celsius}"));
            }
        }
        line(&mut text, "M82 ;absolute extrusion mode");
        line(&mut text, &expanded("machine_start_gcode", &start_code)?);
        // CuraEngine's startExtruder, of the extruder it starts with (so no T): E zeroed, the
        // extruder's own start code.
        let relative = self.flag(None, "relative_extrusion").unwrap_or(false);
        if !relative {
            line(&mut text, "G92 E0");
        }
        let extruder_start = self.text(t, "machine_extruder_start_code");
        if !extruder_start.is_empty() {
            line(&mut text, &expanded("machine_extruder_start_code", &extruder_start)?);
        }
        if relative {
            line(&mut text, "M83 ;relative extrusion mode");
        } else {
            line(&mut text, "G92 E0");
        }
        // The retraction before the first travel.
        if self.flag(t, "retraction_enable").unwrap_or(true) {
            if self.flag(None, "machine_firmware_retract").unwrap_or(false) {
                line(&mut text, "G10");
            } else {
                let amount = self.number(t, "retraction_amount")?;
                let speed =
                    self.number(t, "retraction_retract_speed").or_else(|_| self.number(t, "retraction_speed"))?;
                line(&mut text, &format!("G1 F{} E{}", trimmed(speed * 60.0, 1), trimmed(-amount, 5)));
            }
        }
        line(&mut text, ";LAYER_COUNT:0");
        let insertion = text.len();
        // CuraEngine's finalize: the bed and fan off, the end code, every nozzle off.
        if self.flag(None, "machine_heated_bed")? {
            line(&mut text, "M140 S0");
        }
        if relative {
            line(&mut text, "M82 ;absolute extrusion mode");
        }
        line(&mut text, "M107");
        line(&mut text, &expanded("machine_end_gcode", &self.text(None, "machine_end_gcode"))?);
        line(&mut text, "M82 ;absolute extrusion mode");
        line(&mut text, "M104 S0");
        line(&mut text, ";End of Gcode");
        let places = FramePlaces { header_end, insertion, layer_height, dialect: crate::gcode::Dialect::Cura };
        PrintFrame::read(self, text, flavor.to_string(), places)
    }
}

/// Where a frame's text has its parts, and what it was written with.
pub(super) struct FramePlaces {
    pub header_end: usize,
    pub insertion: usize,
    pub layer_height: f64,
    pub dialect: crate::gcode::Dialect,
}

impl PrintFrame {
    /// The frame `text` that `printer` gives, read as a mandrel with nothing printed, which holds
    /// the printer's settings as a mandrel's file would.
    pub(super) fn read(printer: &Printer, text: String, flavor: String, at: FramePlaces) -> Result<Self, PrinterError> {
        let FramePlaces { header_end, insertion, layer_height, dialect } = at;
        let mut mandrel = Mandrel::read_frame(text.as_bytes(), insertion, dialect)
            .map_err(|source| PrinterError::Frame { printer: printer.id.clone(), source: Box::new(source) })?;
        (mandrel.settings, mandrel.extruder_settings) = printer.settings_text();
        mandrel.flavor = flavor.clone();
        mandrel.extruder_settings_told_by = super::TOLD_BY;
        Ok(PrintFrame { text, header_end, insertion, mandrel, flavor, layer_height, dialect })
    }

    /// The header CuraEngine writes, with the print's figures: its time in seconds, the filament
    /// it uses in mm, and the extent of its moves.
    pub fn header(&self, seconds: f64, filament_mm: f64, extent: Option<(DVec3, DVec3)>) -> String {
        // PrusaSlicer's figures close the file, where the new layers count them up.
        if self.dialect == crate::gcode::Dialect::PrusaSlicer {
            return String::new();
        }
        let mut header = format!(
            ";FLAVOR:{}\n;TIME:{}\n;Filament used: {}m\n;Layer height: {}\n",
            self.flavor,
            seconds.round() as i64,
            trimmed(filament_mm / 1000.0, 5),
            trimmed(self.layer_height, 3)
        );
        if let Some((lo, hi)) = extent {
            for (name, value) in
                [("MINX", lo.x), ("MINY", lo.y), ("MINZ", lo.z), ("MAXX", hi.x), ("MAXY", hi.y), ("MAXZ", hi.z)]
            {
                header.push_str(&format!(";{name}:{}\n", trimmed(value, 3)));
            }
        }
        header.push('\n');
        header
    }
}
