//! The comments that carry the slicers' structure: Cura's `;LAYER:`, `;TYPE:`, `;TIME_ELAPSED:`
//! and `;SETTING_3`, PrusaSlicer's `;LAYER_CHANGE`, `;Z:`, end code, statistics and config block,
//! and Bambu Studio's spellings of the same (`; CHANGE_LAYER`, `; Z_HEIGHT:`, `; FEATURE:`,
//! its header's figures and `; CONFIG_BLOCK_START`).

use super::Reader;
use super::header::{duration_field, field, list_fields};
use crate::gcode::scan::{self, Line};

/// `;TYPE:` of the outermost wall: Cura, PrusaSlicer, OrcaSlicer and Bambu Studio.
pub(super) const OUTER_WALLS: [&[u8]; 3] = [b"WALL-OUTER", b"External perimeter", b"Outer wall"];

/// Bambu Studio's and OrcaSlicer's names for the PrusaSlicer settings the reader uses.
const FORK_NAMES: [(&str, &str); 9] = [
    ("printable_area", "bed_shape"),
    ("printable_height", "max_print_height"),
    ("retraction_length", "retract_length"),
    ("retraction_speed", "retract_speed"),
    ("deretraction_speed", "deretract_speed"),
    ("outer_wall_line_width", "external_perimeter_extrusion_width"),
    ("initial_layer_print_height", "first_layer_height"),
    ("nozzle_temperature", "temperature"),
    ("nozzle_temperature_initial_layer", "first_layer_temperature"),
];

impl Reader<'_> {
    /// PrusaSlicer's markers: `None` if the line is none of them.
    pub(super) fn prusa_comment(&mut self, line: &Line, file: &[u8]) -> Option<()> {
        let text = line.text;
        // Each file's layers by one spelling: Bambu Studio's, or PrusaSlicer's (OrcaSlicer's).
        let bambu_layer = text.starts_with(b"; CHANGE_LAYER") && (self.bambu || !self.prusa);
        if text.starts_with(b";LAYER_CHANGE") && !self.bambu || bambu_layer {
            self.open_layer(line.start);
            self.prusa = true;
            self.bambu = bambu_layer;
            self.last_layer = Some(self.layers as i64);
            self.want_first_z = self.layers == 0;
            self.layers += 1;
            self.layer_end = None;
        } else if let Some(z) =
            scan::meta(line, b"Z:").or_else(|| scan::meta(line, b" Z_HEIGHT:")).filter(|_| self.prusa)
        {
            if self.want_first_z {
                self.first_layer_z = scan::parse_f64(z);
                self.want_first_z = false;
            }
        } else if (text == b";TYPE:Custom" || text == b"; FEATURE: Custom")
            && self.prusa
            && self.last_layer.is_some()
            && self.layer_end.is_none()
        {
            let at = self.fan_off_at.unwrap_or(line.start);
            self.layer_end_at(at, line.ending(file).to_vec(), 0.0);
        } else if let Some(value) = scan::meta(line, b" filament used [mm] =") {
            self.prusa_stats.filament_mm.push(list_fields(line, value));
            if self.last_layer.is_some() && self.layer_end.is_none() {
                self.layer_end_at(line.start, line.ending(file).to_vec(), 0.0);
            }
        } else if let Some(value) = scan::meta(line, b" filament used [cm3] =") {
            self.prusa_stats.filament_cm3.push(list_fields(line, value));
        } else if let Some(value) = scan::meta(line, b" total filament length [mm] :") {
            self.prusa_stats.filament_mm.push(list_fields(line, value));
        } else if let Some(value) = scan::meta(line, b" total filament volume [cm^3] :") {
            // Bambu Studio's figure is in mm³, whatever its label says (a 1.75 mm filament's
            // 1257.61 mm is 3024.90 of it).
            self.prusa_stats.volume_mm3.push(list_fields(line, value));
        } else if let Some(value) = scan::meta(line, b" total layer number:").filter(|_| self.last_layer.is_none()) {
            self.layer_counts.extend(field(line, value));
        } else if let Some(value) = scan::meta(line, b" total layers count =").filter(|_| self.last_layer.is_some()) {
            self.layer_counts.extend(field(line, value));
        } else if let Some(value) = scan::meta(line, b" model printing time:") {
            // `; model printing time: 4m 48s; total estimated time: 11m 36s`
            let (model, total) = value.split_at(value.iter().position(|&b| b == b';').unwrap_or(value.len()));
            self.prusa_stats.times.extend(duration_field(line, model));
            if let Some(total) = total.strip_prefix(b"; total estimated time:") {
                self.prusa_stats.times.extend(duration_field(line, total));
            }
        } else if let Some(value) = scan::meta(line, b" estimated printing time (normal mode) =")
            .or_else(|| scan::meta(line, b" estimated printing time (silent mode) ="))
        {
            self.prusa_stats.times.extend(duration_field(line, value));
        } else if let Some(value) = scan::meta(line, b" external perimeters extrusion width =") {
            self.external_perimeter_width = scan::parse_f64(value.trim_ascii().strip_suffix(b"mm").unwrap_or(value));
        } else if text.starts_with(b"; prusaslicer_config = begin") || text.starts_with(b"; CONFIG_BLOCK_START") {
            self.in_prusa_config = true;
        } else if text.starts_with(b"; prusaslicer_config = end") || text.starts_with(b"; CONFIG_BLOCK_END") {
            self.in_prusa_config = false;
        } else if self.in_prusa_config {
            let entry = String::from_utf8_lossy(&text[1..]);
            let (key, value) = entry.split_once(" = ")?;
            let (key, value) = (key.trim(), value.trim());
            if let Some((_, prusa)) = FORK_NAMES.iter().find(|(fork, _)| *fork == key) {
                self.prusa_settings.entry(prusa.to_string()).or_insert_with(|| value.to_string());
            }
            self.prusa_settings.insert(key.to_string(), value.to_string());
        } else {
            return None;
        }
        Some(())
    }

    pub(super) fn comment(&mut self, line: &Line, file: &[u8]) {
        let in_header = self.last_layer.is_none();
        if self.prusa_comment(line, file).is_some() {
            return;
        }
        if let Some(value) = scan::meta(line, b"LAYER:") {
            if let Some(n) = std::str::from_utf8(value).ok().and_then(|v| v.trim().parse::<i64>().ok()) {
                self.open_layer(line.start);
                self.last_layer = Some(n);
                self.layers += 1;
                self.raft |= n < 0;
                self.want_first_z = n == 0;
                self.layer_end = None;
            }
        } else if let Some(value) = scan::meta(line, b"TYPE:").or_else(|| scan::meta(line, b" FEATURE:")) {
            let feature = value.trim_ascii();
            self.outer_wall = OUTER_WALLS.contains(&feature);
            self.bambu_feature_names |= feature == b"Outer wall";
        } else if let Some(value) = scan::meta(line, b"TIME_ELAPSED:") {
            if self.last_layer.is_some() && self.layer_end.is_none() {
                let elapsed = scan::parse_f64(value).unwrap_or(0.0);
                self.layer_end_at(line.end, line.ending(file).to_vec(), elapsed);
            }
        } else if let Some(value) = scan::meta(line, b"SETTING_3 ") {
            self.settings_text.push_str(&String::from_utf8_lossy(value));
        } else if in_header {
            self.header(line, line.end);
        }
    }
}
