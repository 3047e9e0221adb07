//! Building the combined file: the conformal block emitted at the insertion point, the few header
//! values that must change rewritten in place, and every other mandrel byte copied as it is.

use super::emit::{ExtruderSetup, GcodeWriter};
use super::mandrel::{Dialect, HeaderField, Mandrel};
use super::tool_switch::ToolSwitch;
use crate::projection::{Layer, joins};
use glam::DVec3;
use std::io::{self, Write};
use std::ops::Range;

/// What the G-code cannot say about printing the pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrintSettings {
    pub layer_height: f64,
    pub line_width: f64,
    pub filament_diameter: f64,
    pub speed_mm_s: f64,
    /// The height every travel between paths runs at: above the mandrel and everything printed.
    pub travel_z: f64,
    /// No segment is fed faster than this many mm³ of plastic a second.
    pub max_flow_mm3_s: f64,
}

/// A replacement of `range` of the mandrel's bytes.
#[derive(Debug, Clone, PartialEq)]
struct Splice {
    range: Range<usize>,
    bytes: Vec<u8>,
}

/// The combined file, as the mandrel's bytes plus splices; nothing is written until asked.
#[derive(Debug, Clone, PartialEq)]
pub struct Combined {
    splices: Vec<Splice>,
    pub layers: usize,
    pub extrusions: usize,
    pub seconds: f64,
    pub filament_mm: f64,
}

/// A stretch of the combined file: the mandrel's own bytes, or new ones.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece<'a> {
    Mandrel(Range<usize>),
    New(&'a [u8]),
}

impl Combined {
    /// The combined file of a mandrel `len` bytes long, in order.
    pub fn pieces(&self, len: usize) -> impl Iterator<Item = Piece<'_>> {
        let mut at = 0;
        let mut pieces = Vec::with_capacity(2 * self.splices.len() + 1);
        for splice in &self.splices {
            pieces.push(Piece::Mandrel(at..splice.range.start));
            pieces.push(Piece::New(&splice.bytes));
            at = splice.range.end;
        }
        pieces.push(Piece::Mandrel(at..len));
        pieces.into_iter()
    }

    /// Each replacement of a stretch of the mandrel's bytes, in order.
    pub fn changes(&self) -> impl Iterator<Item = (Range<usize>, &[u8])> {
        self.splices.iter().map(|s| (s.range.clone(), s.bytes.as_slice()))
    }

    pub fn write_to(&self, file: &[u8], out: &mut (impl Write + ?Sized)) -> io::Result<()> {
        for piece in self.pieces(file.len()) {
            match piece {
                Piece::Mandrel(range) => out.write_all(&file[range])?,
                Piece::New(bytes) => out.write_all(bytes)?,
            }
        }
        Ok(())
    }
}

/// Emits `layers` after the mandrel's last layer, with `switch` to the pattern's extruder and back
/// where there is one, and rewrites its header to count them.
pub fn combine(
    mandrel: &Mandrel,
    layers: &[Layer],
    settings: &PrintSettings,
    note: &str,
    switch: Option<&ToolSwitch>,
) -> Combined {
    // Where the slicer offsets each extruder's coordinates, the pattern's nozzle lands on its
    // points at these.
    let shift = switch.map_or(DVec3::ZERO, |s| s.shift.extend(0.0));
    let filament_area = std::f64::consts::PI * (settings.filament_diameter / 2.0).powi(2);
    // Volumetric flavours count E in mm³ of filament.
    let e_per_mm3 = if mandrel.volumetric { 1.0 } else { 1.0 / filament_area };
    let bead_area = settings.line_width * settings.layer_height;
    let (retraction, wipe) = mandrel.retracts(mandrel.state.tool);
    let setup = ExtruderSetup { relative_e: mandrel.state.e_is_relative(), retraction, wipe };
    let state = &mandrel.state;
    let mut w = GcodeWriter::new(state, setup, &mandrel.eol);
    let print_feed = settings.speed_mm_s * 60.0;
    let travel_feed = state.travel_feed;
    let mut extrusions = 0;
    let mut filament_mm = 0.0;
    // Where the last path ended, exactly: the writer's own position is rounded to the file's decimals.
    let mut last_end = state.position;
    let mut progress_marks = Vec::new();
    let object = klipper_object(mandrel, layers, shift);
    for (k, layer) in layers.iter().enumerate() {
        match mandrel.dialect {
            Dialect::Cura => {
                w.line(&format!(";LAYER:{}", mandrel.last_layer + 1 + k as i64));
                w.line(";TYPE:SKIN");
            }
            Dialect::PrusaSlicer => {
                // `;Z:` is a planar layer's height; a conformal layer's top is its highest point.
                let top = layer.paths.iter().flatten().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
                if mandrel.bambu_markers {
                    w.line("; CHANGE_LAYER");
                    w.line(&format!("; Z_HEIGHT: {top:.3}"));
                    w.line(&format!("; LAYER_HEIGHT: {}", settings.layer_height));
                    w.line("; FEATURE: Top surface");
                } else {
                    w.line(";LAYER_CHANGE");
                    w.line(&format!(";Z:{top:.3}"));
                    w.line(&format!(";HEIGHT:{}", settings.layer_height));
                    w.line(if mandrel.bambu_feature_names { ";TYPE:Top surface" } else { ";TYPE:Top solid infill" });
                }
            }
        }
        // Each layer's progress line, once the block's time is known.
        progress_marks.push((w.written(), w.seconds()));
        // Inside the first new layer, so that scripts that go layer by layer (Cura's list of
        // layers, PrusaSlicer's markers) find the block's every line in a layer.
        if k == 0 {
            w.line(&format!(";CONFORMAL: {note}"));
            if state.relative_xyz {
                w.line("G90");
            }
            for step in switch.iter().flat_map(|s| &s.switch_in) {
                w.switch_step(step, settings.travel_z, travel_feed);
            }
        }
        if let Some(current) = mandrel.print_stats_current {
            w.line(&format!("SET_PRINT_STATS_INFO CURRENT_LAYER={}", current + 1 + k as i64));
        }
        if let Some((name, _)) = &object {
            w.line(&format!("EXCLUDE_OBJECT_START NAME={name}"));
        }
        for (p, path) in layer.paths.iter().enumerate() {
            let start = path[0] + shift;
            let here = w.position();
            if joins(last_end, start) {
                // The next layer starts right above where the last one ended.
                w.travel(start, travel_feed);
            } else {
                w.retract();
                let clear = settings.travel_z.max(here.z);
                w.lift(clear, travel_feed);
                w.travel(DVec3::new(start.x, start.y, clear), travel_feed);
                w.travel(start, travel_feed);
            }
            w.unretract();
            last_end = path[path.len() - 1] + shift;
            let heights = layer.bead_heights.as_ref().map(|h| &h[p]);
            for (i, point) in path.iter().enumerate().skip(1) {
                let area = heights.map_or(bead_area, |h| settings.line_width * h[i]);
                // A taller bead is fed slower, so the hotend keeps up.
                let feed = print_feed.min(settings.max_flow_mm3_s / area * 60.0);
                let length = w.extrude(*point + shift, feed, area * e_per_mm3);
                filament_mm += length * area / filament_area;
                extrusions += 1;
            }
        }
        if let Some((name, _)) = &object {
            w.line(&format!("EXCLUDE_OBJECT_END NAME={name}"));
        }
        if mandrel.dialect == Dialect::Cura {
            w.line(&format!(";TIME_ELAPSED:{:.6}", mandrel.elapsed_s + w.seconds()));
        }
    }
    for step in switch.iter().flat_map(|s| &s.switch_out) {
        w.switch_step(step, settings.travel_z, travel_feed);
    }
    // Hand the machine back as the mandrel's end code expects it: retracted or not as before, E
    // where its final retraction counts from, the old feed rate and positioning mode.
    if state.retracted {
        w.retract();
    }
    w.lift(settings.travel_z, travel_feed);
    if !state.e_is_relative() && w.e() != state.e {
        w.set_e(state.e);
    }
    w.set_feed(state.feed);
    if state.relative_xyz {
        w.line("G91");
    }
    let seconds = w.seconds();
    let mut block = w.into_text();
    let eol = String::from_utf8_lossy(&mandrel.eol).into_owned();
    for (at, at_s) in progress_marks.into_iter().rev() {
        if let Some(line) = super::progress::line_in_block(mandrel, at_s, seconds) {
            block.insert_str(at, &format!("{line}{eol}"));
        }
    }
    let filament = (filament_mm, settings.filament_diameter);
    let mut splices = header_splices(mandrel, layers.len(), seconds, filament, layers, switch);
    splices.push(Splice { range: mandrel.insertion..mandrel.insertion, bytes: block.into_bytes() });
    if let (Some((_, Some(define))), Some(at)) = (&object, mandrel.klipper_defines_end) {
        let eol = String::from_utf8_lossy(&mandrel.eol);
        // After the last define's line, ending included.
        splices.push(Splice { range: at..at, bytes: format!("{define}{eol}").into_bytes() });
    }
    if let Some((at, line)) = switch.and_then(|s| s.preheat.as_ref()) {
        let eol = String::from_utf8_lossy(&mandrel.eol);
        splices.push(Splice { range: *at..*at, bytes: format!("{line}{eol}").into_bytes() });
    }
    splices.sort_by_key(|s| s.range.start);
    Combined { splices, layers: layers.len(), extrusions, seconds, filament_mm }
}

/// The Klipper object the block belongs to, where the file defines objects: the one whose
/// outline holds every point of the pattern, or one of its own, with the line that defines it.
fn klipper_object(mandrel: &Mandrel, layers: &[Layer], shift: DVec3) -> Option<(String, Option<String>)> {
    use super::klipper;
    if mandrel.klipper_objects.is_empty() {
        return None;
    }
    let points: Vec<glam::DVec2> =
        layers.iter().flat_map(|l| l.paths.iter().flatten()).map(|p| (*p + shift).truncate()).collect();
    if let Some(object) = klipper::draped(&mandrel.klipper_objects, &points) {
        return Some((object.name.clone(), None));
    }
    let name = klipper::own_name(&mandrel.klipper_objects);
    let define = klipper::define_line(&name, &points);
    Some((name, Some(define)))
}

/// PrusaSlicer's way of writing a duration: `1d 2h 3m 4s`, leading zero units left out.
fn dhms(seconds: f64) -> String {
    let s = seconds.round() as u64;
    let (d, h, m, s) = (s / 86400, s / 3600 % 24, s / 60 % 60, s % 60);
    match (d, h, m) {
        (0, 0, 0) => format!("{s}s"),
        (0, 0, _) => format!("{m}m {s}s"),
        (0, _, _) => format!("{h}h {m}m {s}s"),
        _ => format!("{d}d {h}h {m}m {s}s"),
    }
}

/// Cura's command line writes these placeholders; only real values are brought up to date.
fn is_placeholder(field: &HeaderField) -> bool {
    field.value == 6666.0 || field.value == 0.0 || field.value.abs() >= 2.0e6
}

fn replace(field: &HeaderField, text: String) -> Splice {
    Splice { range: field.value_range.clone(), bytes: text.into_bytes() }
}

/// `amount` added to the list's value at `rank`, or, where the extruder is not `listed`, a value
/// of its own put in at its place.
fn list_splice(fields: &[HeaderField], rank: usize, listed: bool, amount: f64, decimals: usize) -> Option<Splice> {
    let number = |value: f64| format!("{value:.decimals$}");
    match (listed, fields.get(rank)) {
        (true, Some(field)) => Some(replace(field, number(field.value + amount))),
        (true, None) => None,
        (false, Some(field)) => {
            let at = field.value_range.start;
            Some(Splice { range: at..at, bytes: format!("{}, ", number(amount)).into_bytes() })
        }
        (false, None) => {
            let at = fields.last()?.value_range.end;
            Some(Splice { range: at..at, bytes: format!(", {}", number(amount)).into_bytes() })
        }
    }
}

/// Griffin's figures for the pattern's extruder: its train's volume grows by `volume` (mm³), or,
/// where the print did not use it, it gets a train of its own, with the keys the mandrel's
/// extruder's has.
fn train_splices(mandrel: &Mandrel, tool: u8, switch: Option<&ToolSwitch>, volume: f64) -> Vec<Splice> {
    let trains = &mandrel.extruder_trains;
    let Some(last) = trains.last() else { return Vec::new() };
    if let Some(train) = trains.iter().find(|t| t.tool == tool && t.key == "MATERIAL.VOLUME_USED") {
        return match is_placeholder(&train.value) {
            true => Vec::new(),
            false => vec![replace(&train.value, format!("{:.2}", train.value.value + volume))],
        };
    }
    let Some(switch) = switch.filter(|_| !trains.iter().any(|t| t.tool == tool)) else { return Vec::new() };
    let eol = String::from_utf8_lossy(&mandrel.eol);
    let nozzle = mandrel.extruder_value(tool, "machine_nozzle_size");
    let mut lines = String::new();
    for train in trains.iter().filter(|t| t.tool == switch.from && t.key != "MATERIAL.VOLUME_USED") {
        let value = match train.key.as_str() {
            "INITIAL_TEMPERATURE" => format!("{}", switch.to_temperature.round()),
            "NOZZLE.DIAMETER" => nozzle.clone().unwrap_or_else(|| train.text.clone()),
            "NOZZLE.NAME" => train.text.clone(),
            // The material's GUID and the like name what conformal does not know.
            _ => continue,
        };
        lines.push_str(&format!(";EXTRUDER_TRAIN.{tool}.{}:{value}{eol}", train.key));
    }
    // What the printer checks against the spool, whether or not the command line wrote the others'.
    lines.push_str(&format!(";EXTRUDER_TRAIN.{tool}.MATERIAL.VOLUME_USED:{volume:.2}{eol}"));
    vec![Splice { range: last.line_end..last.line_end, bytes: lines.into_bytes() }]
}

fn header_splices(
    mandrel: &Mandrel,
    new_layers: usize,
    seconds: f64,
    (filament_mm, filament_diameter): (f64, f64),
    layers: &[Layer],
    switch: Option<&ToolSwitch>,
) -> Vec<Splice> {
    let mut splices: Vec<Splice> = super::progress::rewritten(mandrel, seconds)
        .into_iter()
        .map(|(range, text)| Splice { range, bytes: text.into_bytes() })
        .collect();
    if let Some(total) = &mandrel.print_stats_total {
        splices.push(replace(total, format!("{}", total.value as i64 + new_layers as i64)));
    }
    for count in &mandrel.layer_counts {
        splices.push(replace(count, format!("{}", count.value as i64 + new_layers as i64)));
    }
    for time in mandrel.time.iter().filter(|f| !is_placeholder(f)) {
        splices.push(replace(time, format!("{}", (time.value + seconds).round() as i64)));
    }
    let tool = switch.map_or(mandrel.state.tool, |s| s.to);
    let area = std::f64::consts::PI * 0.25 * filament_diameter.powi(2);
    // Cura's command line writes one placeholder; the GUI a value for each extruder.
    let used = &mandrel.filament_used_m;
    if let Some(field) = used.get(tool as usize).filter(|f| used.len() > 1 || !is_placeholder(f)) {
        splices.push(replace(field, format!("{:.5}", field.value + filament_mm / 1000.0)));
    }
    splices.extend(train_splices(mandrel, tool, switch, filament_mm * area));
    // PrusaSlicer's, a value for each extruder the print uses, in their order.
    let used_tools = match mandrel.tools.seen {
        0 => 1,
        seen => seen,
    };
    let rank = (used_tools & ((1u64 << tool) - 1)).count_ones() as usize;
    let stats = &mandrel.prusa_stats;
    let listed = used_tools & (1 << tool) != 0;
    for list in &stats.filament_mm {
        splices.extend(list_splice(list, rank, listed, filament_mm, 2));
    }
    for list in &stats.filament_cm3 {
        splices.extend(list_splice(list, rank, listed, filament_mm * area / 1000.0, 2));
    }
    for list in &stats.volume_mm3 {
        splices.extend(list_splice(list, rank, listed, filament_mm * area, 2));
    }
    for time in &stats.times {
        splices.push(replace(time, dhms(time.value + seconds)));
    }
    let points = || layers.iter().flat_map(|l| l.paths.iter().flatten());
    let lo = points().fold(DVec3::splat(f64::INFINITY), |m, p| m.min(*p));
    let hi = points().fold(DVec3::splat(f64::NEG_INFINITY), |m, p| m.max(*p));
    for (i, field) in mandrel.extent.iter().enumerate() {
        let Some(field) = field.as_ref().filter(|f| !is_placeholder(f)) else { continue };
        let (axis, is_max) = (i % 3, i >= 3);
        let widened = if is_max { field.value.max(hi[axis]) } else { field.value.min(lo[axis]) };
        if widened != field.value {
            splices.push(replace(field, format!("{widened:.3}")));
        }
    }
    splices
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gcode::tool_switch::SwitchPlan;

    /// A Griffin file with real header figures, as Cura's GUI saves one, printing on both
    /// extruders.
    const GRIFFIN: &str = ";START_OF_HEADER\n;FLAVOR:Griffin\n;EXTRUDER_TRAIN.0.INITIAL_TEMPERATURE:215\n\
        ;EXTRUDER_TRAIN.0.MATERIAL.VOLUME_USED:1000\n;EXTRUDER_TRAIN.1.INITIAL_TEMPERATURE:225\n\
        ;EXTRUDER_TRAIN.1.MATERIAL.VOLUME_USED:50\n;END_OF_HEADER\nT1\nG92 E0\nT0\nG92 E0\n;LAYER:0\n\
        ;TYPE:WALL-OUTER\nG1 F1500 X10 Y10 Z0.2 E1\nG1 X20 Y10 E2\n;TIME_ELAPSED:10\nG1 E0\nM104 S0\n";

    #[test]
    fn the_pattern_extruders_volume_grows_and_the_others_stays() {
        let file = GRIFFIN.as_bytes();
        let mandrel = Mandrel::read(file).unwrap();
        let plan =
            SwitchPlan { mandrel: &mandrel, to: 1, to_temperature: None, layer_z: 1.0, gcode: file, preheat_s: None };
        let switch = plan.make().unwrap().expect("a switch from T0");
        assert_eq!(switch.to_temperature, 225.0, "the header's for T1");
        let layer =
            Layer { paths: vec![vec![DVec3::new(10.0, 10.0, 1.0), DVec3::new(30.0, 10.0, 1.0)]], bead_heights: None };
        let settings = PrintSettings {
            layer_height: 0.2,
            line_width: 0.4,
            filament_diameter: 2.85,
            speed_mm_s: 25.0,
            travel_z: 5.0,
            max_flow_mm3_s: 12.0,
        };
        let combined = combine(&mandrel, &[layer], &settings, "test", Some(&switch));
        let mut out = Vec::new();
        combined.write_to(file, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let volume = |tool: u8| -> f64 {
            let key = format!(";EXTRUDER_TRAIN.{tool}.MATERIAL.VOLUME_USED:");
            text.lines().find_map(|l| l.strip_prefix(key.as_str())).unwrap().parse().unwrap()
        };
        // 20 mm of a 0.4 × 0.2 mm bead: 1.6 mm³, all of it T1's.
        let area = std::f64::consts::PI * 1.425f64.powi(2);
        assert!((combined.filament_mm * area - 1.6).abs() < 1e-9);
        assert_eq!(volume(0), 1000.0);
        assert!((volume(1) - 51.6).abs() < 0.006, "{}", volume(1));
    }

    /// A Klipper start code's `SET_PRINT_STATS_INFO`, as OrcaSlicer's profiles for Klipper
    /// printers write it: the total grows and each new layer says its number.
    #[test]
    fn klippers_layer_count_follows_the_new_layers() {
        let file = b";LAYER_CHANGE\n;Z:0.2\nSET_PRINT_STATS_INFO TOTAL_LAYER=1\nSET_PRINT_STATS_INFO CURRENT_LAYER=1\n\
            ;TYPE:External perimeter\nG1 X10 Y10 Z0.2 F1500\nG1 X20 Y10 E1\n;TYPE:Custom\nM104 S0\n";
        let mandrel = Mandrel::read(file).unwrap();
        let layer =
            Layer { paths: vec![vec![DVec3::new(10.0, 10.0, 1.0), DVec3::new(20.0, 10.0, 1.0)]], bead_heights: None };
        let settings = PrintSettings {
            layer_height: 0.2,
            line_width: 0.4,
            filament_diameter: 1.75,
            speed_mm_s: 25.0,
            travel_z: 5.0,
            max_flow_mm3_s: 12.0,
        };
        let combined = combine(&mandrel, &[layer.clone(), layer], &settings, "test", None);
        let mut out = Vec::new();
        combined.write_to(file, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let stats: Vec<&str> = text.lines().filter(|l| l.starts_with("SET_PRINT_STATS_INFO")).collect();
        assert_eq!(
            stats,
            [
                "SET_PRINT_STATS_INFO TOTAL_LAYER=3",
                "SET_PRINT_STATS_INFO CURRENT_LAYER=1",
                "SET_PRINT_STATS_INFO CURRENT_LAYER=2",
                "SET_PRINT_STATS_INFO CURRENT_LAYER=3"
            ]
        );
    }
}
