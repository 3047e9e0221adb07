//! The header's figures that the new layers change: where each number sits in the file, and what
//! it says.

use super::Reader;
use crate::gcode::scan::{self, Line};
use std::ops::Range;

/// A header value that may be rewritten: where its number sits in the file, and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaderField {
    pub value_range: Range<usize>,
    pub value: f64,
}

/// A Griffin header line about one extruder, `;EXTRUDER_TRAIN.1.MATERIAL.VOLUME_USED:240`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainLine {
    pub tool: u8,
    /// `MATERIAL.VOLUME_USED`, `INITIAL_TEMPERATURE`, …
    pub key: String,
    pub value: HeaderField,
    /// Its text as written, for a key whose value is no number (`NOZZLE.NAME`).
    pub text: String,
    /// Where the line ends, its line ending included: new trains' lines go after the last.
    pub line_end: usize,
}

pub(super) const EXTENT_KEYS: [&[u8]; 6] = [b"MINX:", b"MINY:", b"MINZ:", b"MAXX:", b"MAXY:", b"MAXZ:"];

pub(super) fn field(line: &Line, value: &[u8]) -> Option<HeaderField> {
    let lead = value.iter().take_while(|b| b.is_ascii_whitespace()).count();
    let value = &value[lead..];
    let offset = value.as_ptr() as usize - line.text.as_ptr() as usize;
    let trimmed = value.iter().rposition(|b| !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
    let number = value[..trimmed].strip_suffix(b"m").unwrap_or(&value[..trimmed]);
    Some(HeaderField {
        value_range: line.start + offset..line.start + offset + number.len(),
        value: scan::parse_f64(number)?,
    })
}

/// A list of values, one per extruder (`1.2m, 0.35m`), each where it sits; empty unless every
/// one is a number.
pub(super) fn list_fields(line: &Line, value: &[u8]) -> Vec<HeaderField> {
    value.split(|&b| b == b',').map(|item| field(line, item)).collect::<Option<Vec<_>>>().unwrap_or_default()
}

/// `<n>.<KEY>:<value>`, after `;EXTRUDER_TRAIN.`.
fn train_line(line: &Line, rest: &[u8], line_end: usize) -> Option<TrainLine> {
    let dot = rest.iter().position(|&b| b == b'.')?;
    let colon = rest.iter().position(|&b| b == b':')?;
    let tool = std::str::from_utf8(&rest[..dot]).ok()?.parse().ok()?;
    let key = String::from_utf8_lossy(&rest[dot + 1..colon]).into_owned();
    let text = &rest[colon + 1..];
    let value = field(line, text).unwrap_or(HeaderField { value_range: 0..0, value: f64::NAN });
    Some(TrainLine { tool, key, value, text: String::from_utf8_lossy(text).trim().to_string(), line_end })
}

/// A PrusaSlicer duration, `1d 2h 3m 4s` with leading units left out, as seconds.
pub(super) fn duration_field(line: &Line, value: &[u8]) -> Option<HeaderField> {
    let text = std::str::from_utf8(value).ok()?;
    let lead = text.len() - text.trim_start().len();
    let trimmed = text.trim();
    let mut seconds = 0.0;
    for part in trimmed.split_whitespace() {
        let (number, unit) = part.split_at(part.len().checked_sub(1)?);
        let scale = match unit {
            "d" => 86400.0,
            "h" => 3600.0,
            "m" => 60.0,
            "s" => 1.0,
            _ => return None,
        };
        seconds += number.parse::<f64>().ok()? * scale;
    }
    let start = line.start + (value.as_ptr() as usize - line.text.as_ptr() as usize) + lead;
    Some(HeaderField { value_range: start..start + trimmed.len(), value: seconds })
}

impl Reader<'_> {
    pub(super) fn header(&mut self, line: &Line, line_end: usize) {
        if let Some(v) = scan::meta(line, b"TARGET_MACHINE.NAME:") {
            self.target_machine = Some(String::from_utf8_lossy(v).trim().to_string());
        } else if let Some(v) = scan::meta(line, b"LAYER_COUNT:") {
            self.layer_counts.extend(field(line, v));
        } else if let Some(v) = scan::meta(line, b"FLAVOR:") {
            self.flavor = String::from_utf8_lossy(v).trim().to_string();
        } else if let Some(v) = scan::meta(line, b"Layer height:") {
            self.layer_height = scan::parse_f64(v);
        } else if let Some(v) = scan::meta(line, b"TIME:").or_else(|| scan::meta(line, b"PRINT.TIME:")) {
            self.time.extend(field(line, v));
        } else if let Some(v) = scan::meta(line, b"Filament used:") {
            self.filament_used_m = list_fields(line, v);
        } else if let Some(v) = scan::meta(line, b"EXTRUDER_TRAIN.") {
            self.extruder_trains.extend(train_line(line, v, line_end));
        } else if let Some(i) = EXTENT_KEYS.iter().position(|k| scan::meta(line, k).is_some()) {
            self.extent[i] = field(line, scan::meta(line, EXTENT_KEYS[i]).unwrap());
        }
    }
}

/// An `M73` line's `P`, `R`, `Q` and `S` words.
pub(super) fn progress(line: &Line) -> super::Progress {
    let code = line.code();
    let mut found = super::Progress {
        line_start: line.start,
        percent: None,
        remaining_min: None,
        silent_percent: None,
        silent_remaining_min: None,
    };
    let mut at = 3;
    while at < code.len() {
        if code[at].is_ascii_whitespace() {
            at += 1;
            continue;
        }
        let letter = code[at].to_ascii_uppercase();
        let end = code[at + 1..].iter().position(|b| b.is_ascii_whitespace()).map_or(code.len(), |e| at + 1 + e);
        let slot = match letter {
            b'P' => &mut found.percent,
            b'R' => &mut found.remaining_min,
            b'Q' => &mut found.silent_percent,
            b'S' => &mut found.silent_remaining_min,
            _ => {
                at = end + 1;
                continue;
            }
        };
        *slot = field(line, &code[at + 1..end]);
        at = end + 1;
    }
    found
}

/// `SET_PRINT_STATS_INFO TOTAL_LAYER=n` and `CURRENT_LAYER=k`.
pub(super) fn print_stats(reader: &mut Reader, line: &Line) {
    let code = line.code();
    for word in code.split(|b| b.is_ascii_whitespace()) {
        if let Some(total) = word.strip_prefix(b"TOTAL_LAYER=") {
            reader.print_stats_total = field(line, total);
        } else if let Some(current) = word.strip_prefix(b"CURRENT_LAYER=") {
            reader.print_stats_current = std::str::from_utf8(current).ok().and_then(|c| c.parse().ok());
        }
    }
}
