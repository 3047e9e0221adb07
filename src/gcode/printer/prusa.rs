//! A PrusaSlicer configuration (`.ini`, as its Export Config writes one, or `--save`) as a
//! printer, and the frame PrusaSlicer writes around a print.

use super::frame::{FramePlaces, PrintFrame};
use super::{Printer, PrinterError, Slicer};
use crate::gcode::Dialect;
use serde_json::Value;
use std::collections::HashMap;

/// The settings PrusaSlicer keeps one of for each extruder (or its filament), as a list.
const PER_EXTRUDER: [&str; 22] = [
    "nozzle_diameter",
    "temperature",
    "first_layer_temperature",
    "bed_temperature",
    "first_layer_bed_temperature",
    "filament_diameter",
    "extrusion_multiplier",
    "retract_length",
    "retract_speed",
    "deretract_speed",
    "retract_lift",
    "retract_before_travel",
    "retract_restart_extra",
    "retract_length_toolchange",
    "retract_restart_extra_toolchange",
    "extruder_offset",
    "wipe",
    "start_filament_gcode",
    "end_filament_gcode",
    "filament_type",
    "filament_settings_id",
    "min_fan_speed",
];

/// A configuration value as the file stores it: C-style escapes, and a list of strings quoted,
/// `;` between.
fn unescape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        match (c, c == '\\') {
            (_, true) => match chars.next() {
                Some('n') => out.push('\n'),
                Some('r') => out.push('\r'),
                Some('t') => out.push('\t'),
                Some(other) => out.push(other),
                None => out.push('\\'),
            },
            (c, false) => out.push(c),
        }
    }
    out
}

/// A list option's items: quoted strings, `;` between, or plain values, `,` between.
fn items(key: &str, raw: &str) -> Vec<String> {
    let raw = raw.trim();
    if raw.starts_with('"') {
        let mut items = Vec::new();
        let mut rest = raw;
        while let Some(open) = rest.find('"') {
            let body = &rest[open + 1..];
            // The closing quote is the first not escaped.
            let mut end = None;
            let mut escaped = false;
            for (i, c) in body.char_indices() {
                match (c, escaped) {
                    ('\\', false) => escaped = true,
                    ('"', false) => {
                        end = Some(i);
                        break;
                    }
                    _ => escaped = false,
                }
            }
            let Some(end) = end else { break };
            items.push(unescape(&body[..end]));
            rest = &body[end + 1..];
        }
        items
    } else if key == "extruder_offset" || PER_EXTRUDER.contains(&key) {
        raw.split(',').map(|v| v.trim().to_string()).collect()
    } else {
        vec![unescape(raw)]
    }
}

impl Printer {
    /// A printer from a PrusaSlicer configuration's text: its machine's settings as PrusaSlicer
    /// names them, one list item for each extruder.
    ///
    /// ```
    /// let ini = "bed_shape = 0x0,250x0,250x210,0x210\nnozzle_diameter = 0.4,0.6\ngcode_flavor = marlin2\n";
    /// let printer = conformal::gcode::printer::Printer::from_prusa_ini("mk3", ini).unwrap();
    /// assert_eq!((printer.extruder_count(), printer.number(Some(1), "nozzle_diameter").unwrap()), (2, 0.6));
    /// ```
    pub fn from_prusa_ini(id: &str, text: &str) -> Result<Printer, PrinterError> {
        let mut raw = HashMap::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with(';') || line.starts_with('[') {
                continue;
            }
            let (key, value) = line.split_once('=').ok_or_else(|| PrinterError::Malformed {
                origin: id.to_string(),
                detail: format!("line {}: expected KEY = VALUE, not `{line}`", n + 1),
            })?;
            raw.insert(key.trim().to_string(), value.trim().to_string());
        }
        if !raw.contains_key("nozzle_diameter") {
            let detail =
                "it has no nozzle_diameter: export the printer's whole configuration (File ▸ Export ▸ Export Config)"
                    .into();
            return Err(PrinterError::Malformed { origin: id.to_string(), detail });
        }
        let count = items("nozzle_diameter", &raw["nozzle_diameter"]).len();
        let mut extruders = vec![HashMap::new(); count];
        let mut global = HashMap::new();
        for (key, value) in &raw {
            let list = items(key, value);
            if PER_EXTRUDER.contains(&key.as_str()) || value.starts_with('"') {
                for (t, extruder) in extruders.iter_mut().enumerate() {
                    // A list shorter than the extruders repeats its last, as PrusaSlicer reads it.
                    if let Some(item) = list.get(t).or(list.last()) {
                        extruder.insert(key.clone(), Value::String(item.clone()));
                    }
                }
            }
            // A list as the file writes it, as a mandrel's config block gives it; anything else
            // as its text reads.
            let text = if list.len() > 1 || value.starts_with('"') { value.clone() } else { unescape(value) };
            global.insert(key.clone(), Value::String(text));
        }
        let name = raw.get("printer_settings_id").filter(|v| !v.is_empty()).cloned().unwrap_or_else(|| id.to_string());
        Ok(Printer { id: id.to_string(), name, slicer: Slicer::PrusaSlicer, global, extruders })
    }

    /// The frame PrusaSlicer writes around a print by extruder `tool`.
    pub(super) fn prusa_frame(&self, tool: u8) -> Result<PrintFrame, PrinterError> {
        let t = Some(tool);
        let flavor = self.text(None, "gcode_flavor");
        let preamble_flavors =
            ["reprap", "reprapfirmware", "marlin", "marlin2", "klipper", "teacup", "repetier", "smoothie"];
        if !preamble_flavors.contains(&flavor.as_str()) {
            return Err(PrinterError::Flavor { printer: self.id.clone(), flavor });
        }
        let layer_height = self.number(None, "layer_height")?;
        let expanded = |key: &str| {
            let code = self.text(t, key);
            expand(&code, self, tool).map_err(|source| PrinterError::Placeholder {
                printer: self.id.clone(),
                key: key.to_string(),
                source,
            })
        };
        let start = expanded("start_gcode")?;
        let sets = |codes: [&str; 2]| {
            start.lines().any(|l| {
                let code = l.split(';').next().unwrap_or_default().trim_start();
                codes
                    .iter()
                    .any(|c| code.starts_with(c) && !code[c.len()..].starts_with(|ch: char| ch.is_ascii_digit()))
            })
        };
        let mut text =
            format!("; generated by conformal {} from PrusaSlicer config {}\n\n", env!("CARGO_PKG_VERSION"), self.name);
        // PrusaSlicer's writeln: a line ending where the text has none.
        let line = |text: &mut String, l: &str| {
            text.push_str(l);
            if !l.ends_with('\n') {
                text.push('\n');
            }
        };
        line(&mut text, "M107");
        let bed = self.number(t, "first_layer_bed_temperature").unwrap_or(0.0);
        if bed > 0.0 && !sets(["M140", "M190"]) {
            line(&mut text, &format!("M190 S{bed} ; set bed temperature and wait for it to be reached"));
        }
        let nozzle = self.number(t, "first_layer_temperature")?;
        let heats = !sets(["M104", "M109"]);
        if heats && nozzle > 0.0 {
            line(&mut text, &format!("M104 S{nozzle} ; set temperature"));
        }
        line(&mut text, ";TYPE:Custom");
        line(&mut text, &start);
        if heats && nozzle > 0.0 {
            line(&mut text, &format!("M109 S{nozzle} ; set temperature and wait for it to be reached"));
        }
        let relative = self.text(None, "use_relative_e_distances") == "1";
        line(&mut text, "G21 ; set units to millimeters");
        line(&mut text, "G90 ; use absolute coordinates");
        line(
            &mut text,
            if relative {
                "M83 ; use relative distances for extrusion"
            } else {
                "M82 ; use absolute distances for extrusion"
            },
        );
        if !relative {
            line(&mut text, "G92 E0");
        }
        if self.extruder_count() > 1 {
            line(&mut text, &format!("T{tool}"));
        }
        line(&mut text, &expanded("start_filament_gcode")?);
        let insertion = text.len();
        line(&mut text, "M107");
        line(&mut text, ";TYPE:Custom");
        line(&mut text, &expanded("end_filament_gcode")?);
        line(&mut text, &expanded("end_gcode")?);
        // The statistics PrusaSlicer closes with, counted up from nothing by the new layers.
        line(&mut text, "; filament used [mm] = 0.00");
        line(&mut text, "; filament used [cm3] = 0.00");
        line(&mut text, "; estimated printing time (normal mode) = 0s");
        let places = FramePlaces { header_end: 0, insertion, layer_height, dialect: Dialect::PrusaSlicer };
        PrintFrame::read(self, text, flavor, places)
    }
}

/// A PrusaSlicer custom G-code's placeholders: `[key]`, `[key_N]`, `{key}` and `{key[N]}` (N a
/// number, or `initial_extruder`, `initial_tool` or `current_extruder`), each list option taking
/// the extruder's item where no index is given. The macro language's conditions and arithmetic
/// are refused rather than guessed at.
fn expand(code: &str, printer: &Printer, tool: u8) -> Result<String, super::placeholders::Unexpanded> {
    let unexpanded = |p: &str| super::placeholders::Unexpanded { placeholder: p.to_string() };
    let value = |key: &str, index: Option<&str>| -> Option<String> {
        let index = match index.map(str::trim) {
            None | Some("initial_extruder" | "initial_tool" | "current_extruder") => tool as usize,
            Some(n) => n.parse::<usize>().ok()?,
        };
        let text = printer.global.get(key)?.as_str()?;
        let list_valued = PER_EXTRUDER.contains(&key) || text.starts_with('"');
        match list_valued {
            true => items(key, text).get(index).or(items(key, text).last()).cloned(),
            false => Some(text.to_string()),
        }
    };
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find(['[', '{']) {
        out.push_str(&rest[..at]);
        let close = if rest.as_bytes()[at] == b'[' { ']' } else { '}' };
        let body_end = rest[at + 1..].find(close).map(|e| at + 1 + e);
        let Some(end) = body_end else {
            out.push_str(&rest[at..]);
            return Ok(out);
        };
        let body = &rest[at + 1..end];
        let simple = body.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '[' || c == ']');
        let found = if close == ']' && simple {
            // Legacy `[key]`, or `[key_N]` for a list's item N.
            value(body, None).or_else(|| {
                let (key, n) = body.rsplit_once('_')?;
                n.parse::<usize>().ok().and_then(|_| value(key, Some(n)))
            })
        } else if close == '}' && simple {
            match body.split_once('[') {
                Some((key, index)) => value(key, Some(index.trim_end_matches(']'))),
                None => value(body, None),
            }
        } else if close == ']' {
            // Not a placeholder: G-code text in brackets is PrusaSlicer's too.
            out.push_str(&rest[at..=end]);
            rest = &rest[end + 1..];
            continue;
        } else {
            return Err(unexpanded(&rest[at..=end]));
        };
        match found {
            Some(v) => out.push_str(&v),
            None if close == ']' => out.push_str(&rest[at..=end]),
            None => return Err(unexpanded(&rest[at..=end])),
        }
        rest = &rest[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}
