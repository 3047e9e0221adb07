//! What the filter needs to know of the mandrel's G-code, read in one pass over its bytes.
//!
//! Nothing here copies or re-prints the file: it records offsets into it (where the new layers go,
//! which header values to rewrite) and the machine's state at the insertion point.

use super::cura_settings;
use super::machine::{Action, MachineState};
use super::scan::{self, Line};
use glam::DVec3;
use std::collections::HashMap;
use std::ops::Range;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GcodeError {
    #[error("it is binary G-code (it starts with `GCDE`); export text G-code instead")]
    Binary,
    #[error("it is empty")]
    Empty,
    #[error("it has no layers: no `;LAYER:n` comment, as Cura writes at each layer (is it G-code from Cura?)")]
    NoLayers,
    #[error(
        "its last layer (`;LAYER:{0}`) has no `;TIME_ELAPSED:` line to mark its end, where the new layers \
         would go (is the file cut short?)"
    )]
    NoLayerEnd(i64),
}

/// A header value that may be rewritten: where its number sits in the file, and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaderField {
    pub value_range: Range<usize>,
    pub value: f64,
}

/// The slicer's retraction, as the file performs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retraction {
    pub length: f64,
    pub feed: f64,
    /// `G10`/`G11` (firmware retraction) rather than E moves.
    pub firmware: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mandrel {
    pub flavor: String,
    /// E counts mm³ of filament rather than mm (Cura's UltiGCode and volumetric RepRap flavours).
    pub volumetric: bool,
    pub layer_height: Option<f64>,
    /// Literal settings from Cura's `;SETTING_3` block, when the file has one.
    pub settings: HashMap<String, String>,
    pub layer_count: Option<HeaderField>,
    /// `;TIME:` (seconds) and Griffin's `;PRINT.TIME:`.
    pub time: Vec<HeaderField>,
    /// `;Filament used:` in metres.
    pub filament_used_m: Option<HeaderField>,
    /// Griffin's `;EXTRUDER_TRAIN.0.MATERIAL.VOLUME_USED:` in mm³.
    pub volume_used: Option<HeaderField>,
    /// `;MINX:`, `;MINY:`, `;MINZ:`, `;MAXX:`, `;MAXY:`, `;MAXZ:`.
    pub extent: [Option<HeaderField>; 6],
    pub last_layer: i64,
    /// Raft layers (`;LAYER:-n`) come first.
    pub raft: bool,
    /// The nozzle height of the first model layer, `;LAYER:0`.
    pub first_layer_z: Option<f64>,
    /// The new layers go here: just after the last layer's `;TIME_ELAPSED:` line.
    pub insertion: usize,
    /// The line ending used where the new layers go.
    pub eol: Vec<u8>,
    pub state: MachineState,
    pub elapsed_s: f64,
    pub retraction: Option<Retraction>,
    /// Extruded segments of `;TYPE:WALL-OUTER`, in G-code coordinates.
    pub outer_walls: Vec<[DVec3; 2]>,
}

const EXTENT_KEYS: [&[u8]; 6] = [b"MINX:", b"MINY:", b"MINZ:", b"MAXX:", b"MAXY:", b"MAXZ:"];

fn field(line: &Line, value: &[u8]) -> Option<HeaderField> {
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

impl Mandrel {
    pub fn read(file: &[u8]) -> Result<Self, GcodeError> {
        if file.starts_with(b"GCDE") {
            return Err(GcodeError::Binary);
        }
        if file.iter().all(|b| b.is_ascii_whitespace()) {
            return Err(GcodeError::Empty);
        }
        let mut reader = Reader::default();
        for line in scan::lines(file) {
            reader.line(&line, file);
        }
        reader.finish()
    }
}

/// Where a layer ends, and the machine as it stands there: the insertion point, once it is the last.
struct LayerEnd {
    offset: usize,
    eol: Vec<u8>,
    state: MachineState,
    elapsed_s: f64,
    retraction: Option<Retraction>,
}

#[derive(Default)]
struct Reader {
    flavor: String,
    layer_height: Option<f64>,
    settings_text: String,
    layer_count: Option<HeaderField>,
    time: Vec<HeaderField>,
    filament_used_m: Option<HeaderField>,
    volume_used: Option<HeaderField>,
    extent: [Option<HeaderField>; 6],
    last_layer: Option<i64>,
    raft: bool,
    want_first_z: bool,
    first_layer_z: Option<f64>,
    /// The end of the current layer, once its `;TIME_ELAPSED:` is read.
    layer_end: Option<LayerEnd>,
    state: Option<MachineState>,
    retraction: Option<Retraction>,
    outer_wall: bool,
    outer_walls: Vec<[DVec3; 2]>,
}

impl Reader {
    fn state(&mut self) -> &mut MachineState {
        self.state.get_or_insert_with(MachineState::default)
    }

    fn line(&mut self, line: &Line, file: &[u8]) {
        if line.text.first() == Some(&b';') {
            self.comment(line, file);
        } else if !line.code().is_empty() {
            self.code(line.code());
        }
    }

    fn comment(&mut self, line: &Line, file: &[u8]) {
        let in_header = self.last_layer.is_none();
        if let Some(value) = scan::meta(line, b"LAYER:") {
            if let Some(n) = std::str::from_utf8(value).ok().and_then(|v| v.trim().parse::<i64>().ok()) {
                self.last_layer = Some(n);
                self.raft |= n < 0;
                self.want_first_z = n == 0;
                self.layer_end = None;
            }
        } else if let Some(value) = scan::meta(line, b"TYPE:") {
            self.outer_wall = value == b"WALL-OUTER";
        } else if let Some(value) = scan::meta(line, b"TIME_ELAPSED:") {
            if self.last_layer.is_some() && self.layer_end.is_none() {
                let elapsed = scan::parse_f64(value).unwrap_or(0.0);
                let state = *self.state();
                self.layer_end = Some(LayerEnd {
                    offset: line.end,
                    eol: line.ending(file).to_vec(),
                    state,
                    elapsed_s: elapsed,
                    retraction: self.retraction,
                });
            }
        } else if let Some(value) = scan::meta(line, b"SETTING_3 ") {
            self.settings_text.push_str(&String::from_utf8_lossy(value));
        } else if in_header {
            self.header(line);
        }
    }

    fn header(&mut self, line: &Line) {
        if let Some(v) = scan::meta(line, b"LAYER_COUNT:") {
            self.layer_count = field(line, v);
        } else if let Some(v) = scan::meta(line, b"FLAVOR:") {
            self.flavor = String::from_utf8_lossy(v).trim().to_string();
        } else if let Some(v) = scan::meta(line, b"Layer height:") {
            self.layer_height = scan::parse_f64(v);
        } else if let Some(v) = scan::meta(line, b"TIME:").or_else(|| scan::meta(line, b"PRINT.TIME:")) {
            self.time.extend(field(line, v));
        } else if let Some(v) = scan::meta(line, b"Filament used:") {
            self.filament_used_m = field(line, v);
        } else if let Some(v) = scan::meta(line, b"EXTRUDER_TRAIN.0.MATERIAL.VOLUME_USED:") {
            self.volume_used = field(line, v);
        } else if let Some(i) = EXTENT_KEYS.iter().position(|k| scan::meta(line, k).is_some()) {
            self.extent[i] = field(line, scan::meta(line, EXTENT_KEYS[i]).unwrap());
        }
    }

    fn code(&mut self, code: &[u8]) {
        let mut state = *self.state();
        match state.execute(code) {
            Action::Move(step) => {
                if step.is_retraction() {
                    let length = -step.extruded;
                    self.retraction = Some(Retraction { length, feed: state.feed, firmware: false });
                } else if step.extruded > 0.0 && step.xy_given && self.outer_wall && self.last_layer.is_some() {
                    self.outer_walls.push([step.from, step.to]);
                }
                if self.want_first_z && step.z_given {
                    self.first_layer_z = Some(state.position.z);
                    self.want_first_z = false;
                }
            }
            Action::FirmwareRetract => {
                self.retraction.get_or_insert(Retraction { length: 0.0, feed: 0.0, firmware: true }).firmware = true;
            }
            Action::FirmwareUnretract | Action::Other => {}
        }
        self.state = Some(state);
    }

    fn finish(self) -> Result<Mandrel, GcodeError> {
        let last_layer = self.last_layer.ok_or(GcodeError::NoLayers)?;
        let LayerEnd { offset: insertion, eol, state, elapsed_s, retraction } =
            self.layer_end.ok_or(GcodeError::NoLayerEnd(last_layer))?;
        let volumetric = self.flavor == "UltiGCode" || self.flavor.contains("Volumetric");
        Ok(Mandrel {
            flavor: self.flavor,
            volumetric,
            layer_height: self.layer_height,
            settings: cura_settings::parse(&self.settings_text),
            layer_count: self.layer_count,
            time: self.time,
            filament_used_m: self.filament_used_m,
            volume_used: self.volume_used,
            extent: self.extent,
            last_layer,
            raft: self.raft,
            first_layer_z: self.first_layer_z,
            insertion,
            eol: if eol.is_empty() { b"\n".to_vec() } else { eol },
            state,
            elapsed_s,
            retraction,
            outer_walls: self.outer_walls,
        })
    }
}

impl Mandrel {
    /// A literal `;SETTING_3` value, as a number.
    pub fn setting(&self, key: &str) -> Option<f64> {
        self.settings.get(key)?.parse::<f64>().ok().filter(|v| v.is_finite())
    }
}
