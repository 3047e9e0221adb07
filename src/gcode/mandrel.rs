//! What the filter needs to know of the mandrel's G-code, read in one pass over its bytes (a big
//! file's in pieces on every core, joined on as one pass reads them: see `pieces`).
//!
//! Nothing here copies or re-prints the file: it records offsets into it (where the new layers go,
//! which header values to rewrite) and the machine's state at the insertion point.

use super::cura_settings;
use super::machine::{Action, MachineState};
use super::plain_move::plain_move;
use super::scan::{self, Line};
use super::walls::OuterWalls;
use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

mod bed;
mod comments;
mod header;
mod pieces;
mod skim;

pub use bed::{Bed, Whose};
pub use header::{HeaderField, TrainLine};
use skim::Deferred;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GcodeError {
    #[error("it is binary G-code (it starts with `GCDE`): give the job the text `BinaryGcode::read` makes of it")]
    Binary,
    #[error(transparent)]
    BadBinary(#[from] crate::gcode::binary::BinaryError),
    #[error("it is empty")]
    Empty,
    #[error(
        "it has no layers: no `;LAYER:n` comment, as Cura writes at each layer, nor `;LAYER_CHANGE`, as \
         PrusaSlicer writes (is it G-code from one of them?)"
    )]
    NoLayers,
    #[error(
        "its last layer has no end that shows where the new layers would go: no `;TYPE:Custom` end code \
         nor `; filament used` statistics after it (is the file cut short?)"
    )]
    NoPrusaLayerEnd,
    #[error(
        "its last layer (`;LAYER:{0}`) has no `;TIME_ELAPSED:` line to mark its end, where the new layers \
         would go (is the file cut short?)"
    )]
    NoLayerEnd(i64),
}

/// Each retraction the file makes, with how often: the slicer's own is the one made most, and
/// the rest are its switch and end codes' (an unload for a tool change, say).
#[derive(Debug, Clone, Default, PartialEq)]
struct Retractions(Vec<(Retraction, usize)>);

impl Retractions {
    fn count(&mut self, retraction: Retraction) {
        self.add(retraction, 1);
    }

    fn add(&mut self, retraction: Retraction, times: usize) {
        match self.0.iter_mut().find(|(r, _)| *r == retraction) {
            Some((_, n)) => *n += times,
            None => self.0.push((retraction, times)),
        }
    }

    fn append(&mut self, later: Retractions) {
        for (retraction, times) in later.0 {
            self.add(retraction, times);
        }
    }

    /// The one made most; of those made as often, the first made.
    fn most_made(&self) -> Option<Retraction> {
        let most = self.0.iter().map(|(_, n)| *n).max()?;
        self.0.iter().find(|(_, n)| *n == most).map(|(r, _)| *r)
    }
}

/// The slicer's retraction, as the file performs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retraction {
    pub length: f64,
    pub feed: f64,
    /// `G10`/`G11` (firmware retraction) rather than E moves.
    pub firmware: bool,
}

/// Whose conventions the file follows: where layers begin and end, what the walls are called.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Dialect {
    /// `;LAYER:n` … `;TIME_ELAPSED:t`, `;TYPE:WALL-OUTER`.
    Cura,
    /// PrusaSlicer and its forks: `;LAYER_CHANGE` / `;Z:` / `;HEIGHT:`, `;TYPE:External perimeter`,
    /// the end code under `;TYPE:Custom`, statistics and the `; key = value` config block last.
    PrusaSlicer,
}

/// What the slicer says of the print that the pattern's layers should match; flags win over it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SlicerDefaults {
    pub layer_height: Option<f64>,
    pub line_width: Option<f64>,
    pub filament_diameter: Option<f64>,
    pub initial_layer_height: Option<f64>,
}

/// PrusaSlicer's statistics lines, rewritten to count the pattern: each a list with a value for
/// each extruder the print uses, in their order, for each time the file gives it (a binary
/// file's text gives them in its printer metadata and again in its print metadata).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PrusaStats {
    /// `; filament used [mm] =`
    pub filament_mm: Vec<Vec<HeaderField>>,
    /// `; filament used [cm3] =`
    pub filament_cm3: Vec<Vec<HeaderField>>,
    /// Bambu Studio's `; total filament volume [cm^3] :`, in mm³.
    pub volume_mm3: Vec<Vec<HeaderField>>,
    /// `; estimated printing time (normal mode) =` and `(silent mode)`, as `1h 2m 3s`, in seconds.
    pub times: Vec<HeaderField>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mandrel {
    pub dialect: Dialect,
    pub flavor: String,
    /// E counts mm³ of filament rather than mm (Cura's UltiGCode and volumetric RepRap flavours).
    pub volumetric: bool,
    pub layer_height: Option<f64>,
    /// Literal settings: Cura's `;SETTING_3` block (global, under the first extruder's), or
    /// PrusaSlicer's config block, whose per-extruder values are comma-separated lists.
    pub settings: HashMap<String, String>,
    /// Cura's `;SETTING_3` stacks, one per extruder of the machine.
    pub extruder_settings: Vec<HashMap<String, String>>,
    /// What gives those stacks, for messages.
    pub extruder_settings_told_by: &'static str,
    /// The layer count as the file states it: Cura's `;LAYER_COUNT:`, Bambu Studio's and
    /// OrcaSlicer's header `; total layer number:`, and OrcaSlicer's closing `; total layers count =`
    /// (which some printers' firmware reads instead).
    pub layer_counts: Vec<HeaderField>,
    /// `;TIME:` (seconds) and Griffin's `;PRINT.TIME:`.
    pub time: Vec<HeaderField>,
    /// `;Filament used:` in metres, a value for each of the machine's extruders.
    pub filament_used_m: Vec<HeaderField>,
    /// Griffin's `;EXTRUDER_TRAIN.<n>.<KEY>:` lines, one per extruder the print uses.
    pub extruder_trains: Vec<TrainLine>,
    /// `;MINX:`, `;MINY:`, `;MINZ:`, `;MAXX:`, `;MAXY:`, `;MAXZ:`.
    pub extent: [Option<HeaderField>; 6],
    pub last_layer: i64,
    /// Layers seen, raft layers included.
    pub layers: usize,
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
    /// Extruded segments of the outer walls, in G-code coordinates.
    pub outer_walls: OuterWalls,
    pub prusa_stats: PrusaStats,
    /// The resolved width PrusaSlicer states in its header.
    pub external_perimeter_width: Option<f64>,
    /// Griffin's `;TARGET_MACHINE.NAME:`.
    pub target_machine: Option<String>,
    /// Each layer's bytes, the machine as it stands at its start, and the height it ends at: for
    /// reading back only the layers that matter.
    pub layer_spans: Vec<LayerSpan>,
    /// `M73` progress lines (PrusaSlicer's, Marlin's, Bambu's), in file order.
    pub progress: Vec<Progress>,
    /// Bambu Studio marks layers and features its own way, and new layers are marked so too.
    pub bambu_markers: bool,
    /// The features go by Bambu Studio's names (`Outer wall`, `Top surface`), as in OrcaSlicer's
    /// files, whose layers are marked PrusaSlicer's way: new layers name theirs so too.
    pub bambu_feature_names: bool,
    /// Klipper's `EXCLUDE_OBJECT_DEFINE` lines, and where the last one ends.
    pub klipper_objects: Vec<super::klipper::KlipperObject>,
    pub klipper_defines_end: Option<usize>,
    /// `SET_PRINT_STATS_INFO TOTAL_LAYER=`, and the last `CURRENT_LAYER=` before the new layers.
    pub print_stats_total: Option<HeaderField>,
    pub print_stats_current: Option<i64>,
    /// The extruders the file switches to and heats.
    pub tools: ToolsUsed,
}

/// What the file shows of its extruders as it runs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ToolsUsed {
    /// Bit n for each `T<n>` in the file.
    pub seen: u64,
    /// The highest temperature the file sets for each extruder (°C): its print temperature, above
    /// any standby it is left at.
    pub hottest: std::collections::BTreeMap<u8, f64>,
    /// The extruder that printed the first outer wall: the one whose coordinates place the mesh.
    pub walls: Option<u8>,
}

impl ToolsUsed {
    fn heat(&mut self, tool: u8, celsius: f64) {
        let hottest = self.hottest.entry(tool).or_insert(celsius);
        *hottest = hottest.max(celsius);
    }

    /// Takes in what a later stretch of the file showed.
    fn append(&mut self, later: ToolsUsed) {
        self.seen |= later.seen;
        for (tool, celsius) in later.hottest {
            self.heat(tool, celsius);
        }
        self.walls = self.walls.or(later.walls);
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct LayerSpan {
    pub bytes: std::ops::Range<usize>,
    pub start: MachineState,
    /// The nozzle's height when the layer ends.
    pub z: f64,
}

impl Mandrel {
    /// What the filter needs of a slicer's G-code: its conventions, layers, outer walls and where
    /// the new layers go.
    ///
    /// ```
    /// let root = env!("CARGO_MANIFEST_DIR");
    /// let file = std::fs::read(format!("{root}/examples/saddle.gcode")).unwrap();
    /// let mandrel = conformal::gcode::Mandrel::read(&file).unwrap();
    /// // The new layers go after the last layer, before the slicer's end code.
    /// let last_layer = file.windows(7).rposition(|w| w == b";LAYER:").unwrap();
    /// assert!(mandrel.insertion > last_layer && mandrel.insertion < file.len());
    /// assert_eq!(mandrel.layer_spans.len(), 68);
    /// assert!(mandrel.outer_walls.bounds.is_some());
    /// assert!(conformal::gcode::Mandrel::read(b"G1 X1 Y1\n").is_err());
    /// ```
    pub fn read(file: &[u8]) -> Result<Self, GcodeError> {
        Self::read_passing(file, &|_| {})
    }

    /// Reads the mandrel, handing on each stretch of the file to `pass` as soon as it is read,
    /// while its bytes are still in the caches: every byte once, the stretches in any order (a
    /// big file's pieces are read on every core). The filter writes the mandrel's layers out
    /// from there.
    pub fn read_passing(file: &[u8], pass: &(dyn Fn(Range<usize>) + Sync)) -> Result<Self, GcodeError> {
        Self::read_as(file, true, &pieces::seams(file), pass).map(|(mandrel, _)| mandrel)
    }

    /// A print file's frame as a mandrel with nothing printed: the printer's start code before
    /// `insertion`, where the new layers go, numbered from 0, and its end code after, written
    /// with `dialect`'s conventions. Every line is run, so the machine stands at `insertion` as
    /// the start code leaves it.
    ///
    /// ```
    /// use conformal::gcode::{Dialect, Mandrel};
    /// let frame = b";FLAVOR:Marlin\nG28\nG1 X5 Y20 Z0.3 F5000\nG92 E0\n;LAYER_COUNT:0\nM84\n";
    /// let insertion = frame.windows(4).position(|w| w == b"M84\n").unwrap();
    /// let mandrel = Mandrel::read_frame(frame, insertion, Dialect::Cura).unwrap();
    /// assert_eq!((mandrel.last_layer, mandrel.layers, mandrel.insertion), (-1, 0, insertion));
    /// assert_eq!(mandrel.state.position, glam::DVec3::new(5.0, 20.0, 0.3));
    /// // A layer marker in the printer's own code is no layer of the print.
    /// let marked = b";FLAVOR:Marlin\n;LAYER:0\nG28\n;LAYER_COUNT:0\n;LAYER:7\nM84\n;TIME_ELAPSED:1\n";
    /// let insertion = marked.windows(9).position(|w| w == b";LAYER:7\n").unwrap();
    /// let mandrel = Mandrel::read_frame(marked, insertion, Dialect::Cura).unwrap();
    /// assert_eq!((mandrel.last_layer, mandrel.layers, mandrel.insertion, mandrel.dialect), (-1, 0, insertion, Dialect::Cura));
    /// ```
    pub fn read_frame(file: &[u8], insertion: usize, dialect: Dialect) -> Result<Self, GcodeError> {
        let insertion = insertion.min(file.len());
        let prusa = dialect == Dialect::PrusaSlicer;
        let mut reader = Reader { walls_in_full: true, prusa, ..Reader::default() };
        let start = scan::text_start(file);
        reader.read(file, start..insertion, false);
        let eol = match file[..insertion].iter().rposition(|&b| b == b'\n') {
            Some(at) if at > 0 && file[at - 1] == b'\r' => b"\r\n".to_vec(),
            _ => b"\n".to_vec(),
        };
        reader.settle();
        let state = *reader.state();
        reader.read(file, insertion..file.len(), false);
        // A printer's own code marks no layer of the print, whatever its comments say: the
        // frame's dialect, its layers none, the insertion where it was asked.
        (reader.prusa, reader.bambu, reader.last_layer) = (prusa, false, Some(-1));
        reader.layer_end = Some(LayerEnd { offset: insertion, eol, state, elapsed_s: 0.0 });
        let mut mandrel = reader.finish(file.len())?;
        (mandrel.layers, mandrel.raft, mandrel.first_layer_z) = (0, false, None);
        mandrel.layer_spans.clear();
        Ok(mandrel)
    }

    /// The mandrel, and how many of the pieces that start at `seams` were read on their own and
    /// joined on (rather than read again once the guess they started from proved wrong). `skim`
    /// false runs every line in full, in one pass: the reference the fast paths are tested against.
    fn read_as(
        file: &[u8],
        skim: bool,
        seams: &[usize],
        pass: &(dyn Fn(Range<usize>) + Sync),
    ) -> Result<(Self, usize), GcodeError> {
        if file.starts_with(b"GCDE") {
            return Err(GcodeError::Binary);
        }
        if file.iter().all(|b| b.is_ascii_whitespace()) {
            return Err(GcodeError::Empty);
        }
        // From the last layer marker on, every line is run in full: that is where the new layers go.
        let full_from = if skim { last_layer_marker(file) } else { 0 };
        let mut reader = Reader { full_from, walls_in_full: !skim, ..Reader::default() };
        let start = scan::text_start(file);
        if start > 0 {
            pass(0..start); // a byte-order mark, which no reading covers
        }
        let joined = if skim && !seams.is_empty() {
            reader.read_in_pieces(file, start, seams, pass)
        } else {
            reader.read_then_pass(file, start..file.len(), skim, pass);
            0
        };
        Ok((reader.finish(file.len())?, joined))
    }
}

/// Where the last layer's marker line begins (its newline before), or 0 if there is none.
pub fn last_layer_marker(file: &[u8]) -> usize {
    memchr::memmem::rfind_iter(file, LAYER_PREFIX).find(|&at| marks_a_layer(file, at)).unwrap_or(0)
}

/// Where the first layer's marker line begins (its newline before), if there is one.
pub fn first_layer_marker(file: &[u8]) -> Option<usize> {
    memchr::memmem::find_iter(file, LAYER_PREFIX).find(|&at| marks_a_layer(file, at))
}

/// What both slicers' layer markers begin with, after their newline. Looking for it, rather than
/// for each slicer's marker in turn, finds either near where it is: looking first for Cura's in
/// a PrusaSlicer file read all of it, each way, for each of the three callers (a 100 MB
/// PrusaSlicer file: a third of the reading's time).
const LAYER_PREFIX: &[u8] = b"\n;LAYER";

/// Whether the newline at `at` begins a layer marker: Cura's `;LAYER:` or PrusaSlicer's
/// `;LAYER_CHANGE`.
fn marks_a_layer(file: &[u8], at: usize) -> bool {
    let line = &file[at + 1..];
    line.starts_with(b";LAYER:") || line.starts_with(b";LAYER_CHANGE")
}

/// Where a layer ends, and the machine as it stands there: the insertion point, once it is the last.
struct LayerEnd {
    offset: usize,
    eol: Vec<u8>,
    state: MachineState,
    elapsed_s: f64,
}

/// An `M73` line's figures: `P` percent done and `R` minutes left (normal mode), `Q` and `S`
/// (PrusaSlicer's silent mode). Other words (Bambu's `L` layer) are left alone.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub line_start: usize,
    pub percent: Option<HeaderField>,
    pub remaining_min: Option<HeaderField>,
    pub silent_percent: Option<HeaderField>,
    pub silent_remaining_min: Option<HeaderField>,
}

#[derive(Default)]
struct Reader<'f> {
    /// Lines from here on are always run in full.
    full_from: usize,
    deferred: Deferred<'f>,
    flavor: String,
    layer_height: Option<f64>,
    settings_text: String,
    layer_counts: Vec<HeaderField>,
    time: Vec<HeaderField>,
    filament_used_m: Vec<HeaderField>,
    extruder_trains: Vec<TrainLine>,
    extent: [Option<HeaderField>; 6],
    last_layer: Option<i64>,
    layers: usize,
    raft: bool,
    want_first_z: bool,
    first_layer_z: Option<f64>,
    /// The end of the current layer, once its `;TIME_ELAPSED:` is read.
    layer_end: Option<LayerEnd>,
    state: Option<MachineState>,
    retractions: Retractions,
    outer_wall: bool,
    outer_walls: OuterWalls,
    /// Every outer wall line is run in full: the reference reading, which the passing over of
    /// wall lines is tested against.
    walls_in_full: bool,
    /// The head stands within the outer walls' bounds, as the last line read left it.
    head_within_walls: bool,
    /// An X and a Y word found within the bounds by reading them: the bounds only grow, so a
    /// line that gives either again need not be read to tell (along a box's sides every line
    /// gives the side's X or Y, on the bounds' edge, where the whole part cannot tell).
    within_walls: [Option<&'f [u8]>; 2],
    /// When the file is read in pieces, the highest sample level any piece's reading has
    /// reached, to which each raises its own (see [`OuterWalls::level`]).
    shared_level: Option<Arc<AtomicU8>>,
    prusa: bool,
    /// The layers are marked Bambu Studio's way.
    bambu: bool,
    bambu_feature_names: bool,
    in_prusa_config: bool,
    prusa_settings: HashMap<String, String>,
    prusa_stats: PrusaStats,
    external_perimeter_width: Option<f64>,
    target_machine: Option<String>,
    layer_spans: Vec<LayerSpan>,
    progress: Vec<Progress>,
    klipper_objects: Vec<super::klipper::KlipperObject>,
    klipper_defines_end: Option<usize>,
    print_stats_total: Option<HeaderField>,
    print_stats_current: Option<i64>,
    tools: ToolsUsed,
    /// Where a run of `M107` lines began, if the last code was one: PrusaSlicer turns the fan off
    /// just before its end code, and the pattern goes before that.
    fan_off_at: Option<usize>,
}

impl<'f> Reader<'f> {
    /// Reads the lines that start in `range`, which starts and ends at line starts. `skim` false
    /// runs every line in full.
    fn read(&mut self, file: &'f [u8], range: Range<usize>, skim: bool) {
        let mut at = range.start;
        while at < range.end {
            crate::prefetch::stream(file, at);
            if let Some(next) = self.skim_run_at(file, at) {
                at = next;
                continue;
            }
            let quick = plain_move(&file[at..]).and_then(|m| self.plain_line_at(file, at, m, skim));
            at = match quick {
                Some(next) => next,
                None => {
                    let line = scan::line_at(file, at);
                    self.line(&line, file);
                    line.end
                }
            };
        }
    }

    /// Reads the lines that start in `range`, then hands those bytes on to `pass`.
    fn read_then_pass(
        &mut self,
        file: &'f [u8],
        range: Range<usize>,
        skim: bool,
        pass: &(dyn Fn(Range<usize>) + Sync),
    ) {
        self.read(file, range.clone(), skim);
        pass(range);
    }

    fn state(&mut self) -> &mut MachineState {
        self.state.get_or_insert_with(MachineState::default)
    }

    fn line(&mut self, line: &Line<'f>, file: &[u8]) {
        if line.text.first() == Some(&b';') {
            self.comment(line, file);
        } else {
            let code = line.code();
            if code.trim_ascii().is_empty() {
                return;
            }
            let fan_off = code.first().is_some_and(|c| c.eq_ignore_ascii_case(&b'M'))
                && code.trim_ascii().eq_ignore_ascii_case(b"M107");
            self.fan_off_at = if fan_off { self.fan_off_at.or(Some(line.start)) } else { None };
            if code.len() > 3 && code[..3].eq_ignore_ascii_case(b"M73") && !code[3].is_ascii_digit() {
                self.progress.push(header::progress(line));
            } else if code.starts_with(b"EXCLUDE_OBJECT_DEFINE") {
                self.klipper_objects.extend(super::klipper::parse_define(code));
                self.klipper_defines_end = Some(line.end);
            } else if code.starts_with(b"SET_PRINT_STATS_INFO") {
                header::print_stats(self, line);
            }
            if !plain_move(code).is_some_and(|m| self.skim(line.start, m)) {
                self.settle();
                self.run(line.start, |state| state.execute(code));
            }
        }
    }

    /// A layer marker: the last layer's span ends here, a new one begins.
    fn open_layer(&mut self, at: usize) {
        self.settle();
        let state = *self.state();
        if let Some(last) = self.layer_spans.last_mut() {
            last.bytes.end = at;
            last.z = state.position.z;
        }
        self.layer_spans.push(LayerSpan { bytes: at..at, start: state, z: state.position.z });
    }

    /// Where a layer ends, with the machine as it stands there.
    fn layer_end_at(&mut self, offset: usize, eol: Vec<u8>, elapsed_s: f64) {
        self.settle();
        let state = *self.state();
        self.layer_end = Some(LayerEnd { offset, eol, state, elapsed_s });
    }

    /// Runs one command, of the line starting at `at`, on the machine and keeps what the mandrel's
    /// reading needs of it.
    fn run(&mut self, at: usize, command: impl FnOnce(&mut MachineState) -> Action) {
        let mut state = *self.state();
        match command(&mut state) {
            Action::Move(step) => {
                if step.is_retraction() {
                    let length = -step.extruded;
                    self.retractions.count(Retraction { length, feed: state.feed, firmware: false });
                } else if step.lays_bead() && self.outer_wall && self.last_layer.is_some() {
                    self.tools.walls.get_or_insert(state.tool);
                    let level = self.outer_walls.level();
                    // A line's one segment straight in: through the iterator that an arc needs,
                    // the outer walls' reading took a sixth longer.
                    match step.arc {
                        None => self.outer_walls.push([step.from, step.to], at),
                        Some(_) => step.segments().for_each(|segment| self.outer_walls.push(segment, at)),
                    }
                    if let Some(shared) = self.shared_level.as_ref().filter(|_| self.outer_walls.level() > level) {
                        shared.fetch_max(self.outer_walls.level(), Ordering::Relaxed);
                    }
                }
                if self.want_first_z && step.z_given {
                    self.first_layer_z = Some(state.position.z);
                    self.want_first_z = false;
                }
            }
            // A firmware retraction has its length and speed in the firmware.
            Action::FirmwareRetract => self.retractions.count(Retraction { length: 0.0, feed: 0.0, firmware: true }),
            Action::ToolChange(tool) => self.tools.seen |= 1 << tool,
            Action::Temperature { tool, celsius } => self.tools.heat(tool, celsius),
            Action::FirmwareUnretract | Action::Other => {}
        }
        self.head_within_walls = self.outer_walls.hold(state.position);
        self.state = Some(state);
    }

    fn finish(mut self, len: usize) -> Result<Mandrel, GcodeError> {
        self.settle();
        let end_z = self.state().position.z;
        if let Some(last) = self.layer_spans.last_mut() {
            last.bytes.end = len;
            last.z = end_z;
        }
        let last_layer = self.last_layer.ok_or(GcodeError::NoLayers)?;
        let missing_end = if self.prusa { GcodeError::NoPrusaLayerEnd } else { GcodeError::NoLayerEnd(last_layer) };
        let retraction = self.retractions.most_made();
        let LayerEnd { offset: insertion, eol, mut state, elapsed_s } = self.layer_end.ok_or(missing_end)?;
        let (dialect, flavor, settings, extruder_settings) = if self.prusa {
            let flavor = self.prusa_settings.get("gcode_flavor").cloned().unwrap_or_default();
            // PrusaSlicer travels with G1, so no G0 has shown its travel speed.
            if let Some(speed) = self.prusa_settings.get("travel_speed").and_then(|v| v.parse::<f64>().ok()) {
                state.travel_feed = speed * 60.0;
            }
            (Dialect::PrusaSlicer, flavor, self.prusa_settings, Vec::new())
        } else {
            let cura = cura_settings::parse(&self.settings_text);
            (Dialect::Cura, self.flavor, cura.merged, cura.per_extruder)
        };
        let volumetric = flavor == "UltiGCode"
            || flavor.contains("Volumetric")
            || settings.get("use_volumetric_e").is_some_and(|v| v == "1");
        Ok(Mandrel {
            dialect,
            flavor,
            volumetric,
            layer_height: self.layer_height,
            settings,
            extruder_settings,
            extruder_settings_told_by: "its ;SETTING_3 block",
            layer_counts: self.layer_counts,
            time: self.time,
            filament_used_m: self.filament_used_m,
            extruder_trains: self.extruder_trains,
            extent: self.extent,
            last_layer,
            layers: self.layers,
            raft: self.raft,
            first_layer_z: self.first_layer_z,
            insertion,
            eol: if eol.is_empty() { b"\n".to_vec() } else { eol },
            state,
            elapsed_s,
            retraction,
            outer_walls: self.outer_walls,
            prusa_stats: self.prusa_stats,
            external_perimeter_width: self.external_perimeter_width,
            target_machine: self.target_machine,
            layer_spans: self.layer_spans,
            progress: self.progress,
            bambu_markers: self.bambu,
            bambu_feature_names: self.bambu_feature_names,
            klipper_objects: self.klipper_objects,
            klipper_defines_end: self.klipper_defines_end,
            print_stats_total: self.print_stats_total,
            print_stats_current: self.print_stats_current,
            tools: self.tools,
        })
    }
}

/// Setting `key` of `settings` as a number; of a per-extruder list, the first.
fn first_number(settings: &HashMap<String, String>, key: &str) -> Option<f64> {
    settings.get(key)?.split(',').next()?.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

impl Mandrel {
    /// A literal setting (Cura's `;SETTING_3`, PrusaSlicer's config block), as a number; of a
    /// per-extruder list, the first.
    pub fn setting(&self, key: &str) -> Option<f64> {
        first_number(&self.settings, key)
    }

    pub fn defaults(&self) -> SlicerDefaults {
        match self.dialect {
            Dialect::Cura => SlicerDefaults {
                layer_height: self.layer_height.or(self.setting("layer_height")),
                line_width: self.setting("line_width"),
                filament_diameter: self.setting("material_diameter"),
                initial_layer_height: self.setting("layer_height_0"),
            },
            Dialect::PrusaSlicer => SlicerDefaults {
                layer_height: self.setting("layer_height"),
                line_width: self.external_perimeter_width,
                filament_diameter: self.setting("filament_diameter"),
                initial_layer_height: self.setting("first_layer_height"),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use proptest::prelude::*;

    /// A mandrel read, and how many pieces were joined on.
    type Reading = Result<(Mandrel, usize), GcodeError>;

    /// [`Mandrel::read_as`], and the stretches it handed on, in file order.
    fn read_passing(file: &[u8], skim: bool, seams: &[usize]) -> (Reading, Vec<Range<usize>>) {
        let passed = std::sync::Mutex::new(Vec::new());
        let read = Mandrel::read_as(file, skim, seams, &|range| passed.lock().unwrap().push(range));
        let mut passed = passed.into_inner().unwrap();
        passed.sort_by_key(|range| range.start);
        (read, passed)
    }

    /// [`Mandrel::read_as`], checking on every reading that each byte of the file was handed on
    /// once, in one pass or in pieces.
    fn read_as(file: &[u8], skim: bool, seams: &[usize]) -> Reading {
        let (read, passed) = read_passing(file, skim, seams);
        if read.is_ok() {
            let end = passed.iter().fold(0, |at, range| {
                assert_eq!(range.start, at, "stretches handed on: {passed:?}");
                range.end
            });
            assert_eq!(end, file.len());
        }
        read
    }

    /// Either slicer's markers, whichever comes first or last; not the header's `;LAYER_COUNT:`,
    /// PrusaSlicer's `;BEFORE_LAYER_CHANGE`, or a marker at the file's very start, which has no
    /// newline before it.
    #[test]
    fn layer_markers_are_either_slicers() {
        let cura = b";LAYER:0\n;LAYER_COUNT:3\n;LAYER:0\nG1 X1\n;LAYER:1\nG1 X2\n;BEFORE_LAYER_CHANGE\n";
        assert_eq!((first_layer_marker(cura), last_layer_marker(cura)), (Some(23), 38));
        let prusa = b"M83\n;LAYER_CHANGE\n;Z:0.2\n;BEFORE_LAYER_CHANGE\nG92 E0\n;LAYER_CHANGE\n;Z:0.4\nM107\n";
        assert_eq!((first_layer_marker(prusa), last_layer_marker(prusa)), (Some(3), 52));
        let both = b"G28\n;LAYER_CHANGE\nG1 X1\n;LAYER:5\nG1 X2\n;LAYER_CHANGE\nG1 X3\n;LAYER:6\nG1 X4\n";
        assert_eq!((first_layer_marker(both), last_layer_marker(both)), (Some(3), 58));
        let none = b";LAYER_COUNT:3\nG1 X1\n;BEFORE_LAYER_CHANGE\n";
        assert_eq!((first_layer_marker(none), last_layer_marker(none)), (None, 0));
    }

    #[test]
    fn the_bed_comes_from_what_the_file_says() {
        let root = env!("CARGO_MANIFEST_DIR");
        let prusa =
            Mandrel::read(&std::fs::read(format!("{root}/tests/fixtures/saddle_prusa.gcode")).unwrap()).unwrap();
        let bed = prusa.bed().unwrap();
        assert_eq!((bed.min, bed.max), ([0.0; 3], [235.0, 235.0, 200.0]));
        let cura = Mandrel::read(&std::fs::read(format!("{root}/examples/saddle.gcode")).unwrap()).unwrap();
        assert_eq!(cura.bed(), None, "CuraEngine's command line says nothing of the machine");
        let griffin = b";FLAVOR:Griffin\n;TARGET_MACHINE.NAME:Ultimaker S5\n;LAYER:0\nG1 X1 Y1 E1\n;TIME_ELAPSED:1\n";
        let bed = Mandrel::read(griffin).unwrap().bed().unwrap();
        assert_eq!(bed.max, [330.0, 240.0, 300.0]);
        assert!(bed.contains(DVec3::new(330.0, 0.0, 300.0)) && !bed.contains(DVec3::new(330.1, 0.0, 1.0)));
    }

    #[test]
    fn outer_walls_follow_arcs() {
        // A wall arc about (10, 10) from (15, 10), counter-clockwise half way round to (5, 10).
        let file = b";LAYER:0\n;TYPE:WALL-OUTER\nG0 X15 Y10 Z0.2\nG3 X5 Y10 I-5 J0 E1\n;TIME_ELAPSED:1\n";
        let mandrel = Mandrel::read(file).unwrap();
        assert!(mandrel.outer_walls.sample.len() > 20, "{} chords", mandrel.outer_walls.sample.len());
        for [a, b] in &mandrel.outer_walls.sample {
            assert!((a.truncate().distance(glam::DVec2::splat(10.0)) - 5.0).abs() < 1e-9);
            assert!(b.y >= 10.0 - 1e-9, "counter-clockwise from (15, 10) passes above the centre");
        }
        assert_eq!(mandrel.outer_walls.sample.last().unwrap()[1], DVec3::new(5.0, 10.0, 0.2));
    }

    /// One line of a file as slicers write them: mostly plain moves, and now and then everything
    /// that stops a run of them or changes what the next one means.
    fn slicer_line() -> impl Strategy<Value = String> {
        let number = || (-2000i32..20000).prop_map(|v| format!("{}", v as f64 / 100.0));
        prop_oneof![
            8 => (number(), number(), number()).prop_map(|(x, y, e)| format!("G1 X{x} Y{y} E{e}")),
            2 => (number(), number()).prop_map(|(x, y)| format!("G0 X{x} Y{y}")),
            2 => (1000u32..9000, number(), number()).prop_map(|(f, x, y)| format!("G0 F{f} X{x} Y{y}")),
            2 => (600u32..3000, number(), number(), number()).prop_map(|(f, x, y, e)| format!("G1 F{f} X{x} Y{y} E{e}")),
            1 => number().prop_map(|z| format!("G1 Z{z}")),
            1 => (1000u32..3000, number()).prop_map(|(f, e)| format!("G1 F{f} E{e}")),
            // A word given twice: every reading keeps its last value.
            1 => (number(), number(), number(), number()).prop_map(|(x, y, e, e2)| format!("G1 X{x} Y{y} E{e} E{e2}")),
            1 => (number(), number(), number()).prop_map(|(x, x2, y)| format!("G1 X{x} X{x2} Y{y}")),
            1 => (1000u32..9000, 1000u32..9000, number(), number()).prop_map(|(f, f2, x, y)| format!("G0 F{f} X{x} F{f2} Y{y}")),
            1 => prop::sample::select(vec![
                ";TYPE:WALL-OUTER", ";TYPE:FILL", ";TYPE:WALL-INNER", "G92 E0", "M83", "M82", "M107", "G10", "G11", ";LAYER:oops",
                "G1 X1 Y2 E3 ; with a comment", "G1\tX1 Y2", "", "G2 X10 Y10 I5 J0 E1",
            ]).prop_map(String::from),
        ]
    }

    proptest::proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        /// Runs, single skimmed lines and lines run from their words agree with reading every
        /// line in full, across run ends in every position of a 64-byte block; and so do the
        /// layers from any marker on read apart, whether they are joined on or read again.
        #[test]
        fn skimming_reads_generated_files_as_running_them_in_full_does(
            layers in proptest::collection::vec(proptest::collection::vec(slicer_line(), 0..80), 1..6),
            crlf: bool,
            seams_at in proptest::collection::vec(any::<bool>(), 6),
        ) {
            let eol = if crlf { "\r\n" } else { "\n" };
            let mut file = format!(";FLAVOR:Marlin{eol};Layer height: 0.2{eol}G90{eol}M82{eol}");
            for (n, lines) in layers.iter().enumerate() {
                file.push_str(&format!(";LAYER:{n}{eol}G0 X1 Y1 Z{}{eol}", 0.2 * (n + 1) as f64));
                lines.iter().for_each(|line| file.push_str(&format!("{line}{eol}")));
                file.push_str(&format!(";TIME_ELAPSED:{n}{eol}"));
            }
            let (skimmed, full) = (read_as(file.as_bytes(), true, &[]), read_as(file.as_bytes(), false, &[]));
            proptest::prop_assert!(skimmed == full, "{:?}\n{:?}", skimmed, full);
            let markers = file.match_indices(";LAYER:").map(|(i, _)| i);
            let seams: Vec<usize> = markers.zip(&seams_at).filter(|(_, cut)| **cut).map(|(i, _)| i).collect();
            let pieces = read_as(file.as_bytes(), true, &seams).map(|(mandrel, _)| mandrel);
            proptest::prop_assert!(pieces == full.map(|(mandrel, _)| mandrel), "read in pieces from {:?}", seams);
        }
    }

    /// A file of more outer-wall lines than the walls' sample holds, so that its level rises and
    /// most wall lines are skimmed: in each layer a wall whose corner moves out, now and then,
    /// past all the walls before (a print that widens as it rises), with travels inside it and
    /// lines on the bounds' very edge, as a box's walls are; then a skirt outside it, from which
    /// the next layer's wall may start straight away, its first segment from outside its bounds,
    /// after lines skimmed in a run or on their own.
    fn widening_walls(seed: u64, layers: usize) -> String {
        let mut state = seed | 1;
        let mut next = move |n: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % n
        };
        let mut file = String::from(";FLAVOR:Marlin\n;Layer height: 0.2\nG90\nM82\n");
        let (mut e, mut reach) = (0.0f64, 20.0f64);
        for layer in 0..layers {
            file.push_str(&format!(";LAYER:{layer}\n"));
            if next(2) == 0 {
                file.push_str(&format!("G0 X0 Y0 Z{:.1}\n", 0.2 * (layer + 1) as f64));
            }
            file.push_str(";TYPE:WALL-OUTER\n");
            if next(4) == 0 {
                reach += next(300) as f64 / 100.0;
            }
            for k in 0..60 {
                let coordinate = |v: u64| format!("{:.3}", v as f64 / 1000.0 - reach / 2.0);
                let (x, y) = match k % 4 {
                    0 => (coordinate(next(reach as u64 * 1000)), format!("{:.3}", -reach / 2.0)),
                    1 => (format!("{:.3}", reach / 2.0), coordinate(next(reach as u64 * 1000))),
                    _ => (coordinate(next(reach as u64 * 1000)), coordinate(next(reach as u64 * 1000))),
                };
                e += 0.05;
                match next(10) {
                    0 => file.push_str(&format!("G0 F7200 X{x} Y{y}\n")),
                    1 => file.push_str(&format!("G1 F1800 X{x} Y{y} E{e:.5}\n")),
                    2 => file.push_str(&format!("G1 X{x} E{e:.5}\n")),
                    _ => file.push_str(&format!("G1 X{x} Y{y} E{e:.5}\n")),
                }
            }
            file.push_str(";TYPE:SKIRT\n");
            for corner in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                // Farther out each layer than any before.
                let out = reach / 2.0 + 1.0 + layer as f64 * 0.05 + next(5) as f64 / 100.0;
                e += 0.1;
                // A tab keeps a line out of the runs: it is skimmed on its own.
                let gap = if next(2) == 0 { " " } else { "\t" };
                file.push_str(&format!("G1{gap}X{:.3} Y{:.3} E{e:.5}\n", corner.0 * out, corner.1 * out));
            }
            file.push_str(&format!(";TIME_ELAPSED:{layer}\n"));
        }
        file
    }

    proptest::proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Wall lines skimmed once the sample's level has risen, and passed over only when they
        /// can change nothing the walls keep, read as running every line in full does: in one
        /// pass, and in pieces that raise each other's level.
        #[test]
        fn skimmed_wall_lines_read_as_running_them_in_full_does(
            seed: u64,
            seams_at in proptest::collection::vec(any::<bool>(), 8),
        ) {
            let file = widening_walls(seed, 400);
            let full = read_as(file.as_bytes(), false, &[]).map(|(mandrel, _)| mandrel).unwrap();
            proptest::prop_assert!(full.outer_walls.level() >= 1, "level {}", full.outer_walls.level());
            let skimmed = read_as(file.as_bytes(), true, &[]).map(|(mandrel, _)| mandrel).unwrap();
            let bounds = (skimmed.outer_walls.bounds, full.outer_walls.bounds);
            proptest::prop_assert!(skimmed == full, "bounds skimmed and in full: {:?}", bounds);
            let markers: Vec<usize> = file.match_indices("\n;LAYER:").map(|(i, _)| i + 1).collect();
            let every_fiftieth = markers.iter().step_by(50).zip(&seams_at);
            let seams: Vec<usize> = every_fiftieth.filter(|(_, cut)| **cut).map(|(i, _)| *i).collect();
            let pieces = read_as(file.as_bytes(), true, &seams).map(|(mandrel, _)| mandrel).unwrap();
            proptest::prop_assert!(pieces == full, "read in pieces from {:?}", seams);
        }
    }

    /// The slicers' files in the repository.
    fn real_files() -> Vec<String> {
        let root = env!("CARGO_MANIFEST_DIR");
        let mut files = vec![format!("{root}/examples/saddle.gcode")];
        for entry in std::fs::read_dir(format!("{root}/tests/fixtures")).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "gcode") {
                files.push(path.display().to_string());
            }
        }
        assert!(files.len() >= 8, "{files:?}");
        files
    }

    /// With any layer marker as a seam, or all of them, the pieces read apart and joined on make
    /// the mandrel that one pass makes; and the guesses they start from hold at most seams of
    /// an absolute-E slice, so the join is what happens.
    #[test]
    fn pieces_read_apart_join_on_as_one_pass_reads_them() {
        for file in real_files() {
            let bytes = std::fs::read(&file).unwrap();
            let (whole, _) = read_as(&bytes, true, &[]).unwrap();
            let seams: Vec<usize> = memchr::memmem::find_iter(&bytes, b"\n;LAYER").map(|i| i + 1).collect();
            let mut joined = 0;
            for &seam in &seams {
                let (pieces, joins) = read_as(&bytes, true, &[seam]).unwrap();
                assert!(pieces == whole, "{file}: read apart at byte {seam}, the mandrel differs");
                joined += joins;
            }
            let (pieces, all_joined) = read_as(&bytes, true, &seams).unwrap();
            assert!(pieces == whole, "{file}: read in pieces at every marker, the mandrel differs");
            eprintln!("{file}: {joined} of {} seams joined alone, {all_joined} all at once", seams.len());
            if file.ends_with("examples/saddle.gcode") {
                assert!(joined * 4 >= seams.len() * 3, "{joined} of {} seams joined", seams.len());
                assert_eq!(all_joined, joined, "a piece's guess does not hang on the pieces around it");
            }
        }
    }

    /// A slice's layers repeated to 12 MB, as the bench makes its 100 MB file, and where it is
    /// cut; `None` on one core, where it is read in one pass.
    fn repeated_and_cut(slice: &str) -> Option<(String, Vec<usize>)> {
        let file = repeated(slice);
        let seams = pieces::seams(file.as_bytes());
        (!seams.is_empty()).then_some((file, seams))
    }

    /// A slice's layers repeated to 12 MB, as the bench makes its 100 MB file: a Cura slice's
    /// renumbered, up to its last layer's `;TIME_ELAPSED:`; a PrusaSlicer slice's up to the fan
    /// turned off before its end code.
    fn repeated(slice: &str) -> String {
        let text = std::fs::read_to_string(format!("{}/{slice}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let (first, end) = match text.find("\n;LAYER:0\n") {
            Some(first) => {
                let end = text.rfind(";TIME_ELAPSED:").unwrap();
                (first + 1, end + text[end..].find('\n').unwrap() + 1)
            }
            None => (text.find("\n;LAYER_CHANGE\n").unwrap() + 1, text.rfind("M107\n;TYPE:Custom").unwrap()),
        };
        let mut file = text[..first].to_string();
        let mut n = 0;
        while file.len() < 12 << 20 {
            for line in text[first..end].split_inclusive('\n') {
                if line.starts_with(";LAYER:") {
                    file.push_str(&format!(";LAYER:{n}\n"));
                    n += 1;
                } else {
                    file.push_str(line);
                }
            }
        }
        file.push_str(&text[end..]);
        file
    }

    /// A file big enough to be cut by itself is cut, every piece is joined on, and the mandrel
    /// is the one a single pass reads.
    #[test]
    fn a_big_file_is_read_in_pieces_as_one_pass_reads_it() {
        let file = repeated("examples/saddle.gcode");
        let seams = pieces::seams(file.as_bytes());
        if rayon::current_num_threads() < 2 {
            assert!(seams.is_empty(), "one core: one pass");
            return;
        }
        assert!(!seams.is_empty(), "a 12 MB file is cut");
        let (in_pieces, joined) = read_as(file.as_bytes(), true, &seams).unwrap();
        assert_eq!(joined, seams.len(), "every piece joined on");
        assert!(in_pieces == read_as(file.as_bytes(), true, &[]).unwrap().0);
        assert!(Mandrel::read(file.as_bytes()).unwrap() == in_pieces);
    }

    /// The pieces shrink along the file, so that the cores, taking them in order, finish within a
    /// small piece of each other: none is longer than the one before by more than a layer, and
    /// the last are about the least size.
    #[test]
    fn a_big_files_pieces_shrink_towards_its_end() {
        let Some((file, seams)) = repeated_and_cut("examples/saddle.gcode") else { return };
        let bytes = file.as_bytes();
        let markers: Vec<usize> = memchr::memmem::find_iter(bytes, b"\n;LAYER:").collect();
        let longest_layer = markers.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        let first = first_layer_marker(bytes).unwrap() + 1;
        let last = last_layer_marker(bytes) + 1;
        let bounds: Vec<usize> = [first].into_iter().chain(seams.iter().copied()).chain([last]).collect();
        let sizes: Vec<usize> = bounds.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(sizes.len() >= 4, "{sizes:?}");
        assert!(sizes.windows(2).all(|w| w[1] <= w[0] + longest_layer), "{sizes:?}");
        let least = pieces::LEAST_PIECE_BYTES;
        assert!(sizes[..sizes.len() - 1].iter().all(|&s| s >= least), "{sizes:?}");
        assert!(sizes[sizes.len() - 2] <= least + longest_layer, "{sizes:?}");
    }

    /// A big relative-E file whose layers each set E afresh, as PrusaSlicer's profiles for Prusa
    /// printers make them, is read in pieces, every one joined on, as one pass reads it.
    #[test]
    fn a_relative_e_file_that_sets_e_in_each_layer_is_read_in_pieces() {
        let Some((file, seams)) = repeated_and_cut("tests/fixtures/saddle_prusa_relative.gcode") else { return };
        let (in_pieces, joined) = read_as(file.as_bytes(), true, &seams).unwrap();
        assert_eq!(joined, seams.len(), "every piece joined on");
        assert!(in_pieces == read_as(file.as_bytes(), true, &[]).unwrap().0);
    }

    /// A big file whose header sets relative E is read in one pass after its header, not in
    /// pieces that could not join: the stretches handed on are the header, then the layers from
    /// seam to seam, each handed on as soon as one pass has read it.
    #[test]
    fn a_relative_e_file_is_read_in_one_pass() {
        let Some((file, seams)) = repeated_and_cut("tests/fixtures/cube_ender3_relE_fwretract.gcode") else { return };
        let (read, passed) = read_passing(file.as_bytes(), true, &seams);
        let (mandrel, joined) = read.unwrap();
        let first = first_layer_marker(file.as_bytes()).unwrap() + 1;
        let ends = seams.iter().copied().chain([file.len()]);
        let stretches = [0, first].into_iter().chain(seams.iter().copied()).zip([first].into_iter().chain(ends));
        assert_eq!(passed, stretches.map(|(from, to)| from..to).collect::<Vec<_>>());
        assert_eq!(joined, 0);
        assert!(mandrel == read_as(file.as_bytes(), true, &[]).unwrap().0);
    }

    #[test]
    fn skimming_reads_every_real_file_as_running_it_in_full_does() {
        for file in real_files() {
            let bytes = std::fs::read(&file).unwrap();
            let (skimmed, full) = (read_as(&bytes, true, &[]), read_as(&bytes, false, &[]));
            assert!(skimmed == full, "{file}: the skimmed reading differs from the full one");
        }
    }
}
