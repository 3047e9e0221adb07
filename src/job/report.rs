//! The `--report` JSON: what the run found and did, for people and for other tools.

use crate::gcode::{Dialect, Mandrel};
use crate::projection::Travel;
use serde::Serialize;

/// How the probes fit the pose registered from them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegistrationReport {
    pub probes: usize,
    /// Root mean square of the probes' heights less the placed top's.
    pub residual_mm: f64,
    /// The probe that fits worst, from 1 in the file's order, and by how much.
    pub worst_probe: usize,
    pub worst_mm: f64,
    /// Each probe's height less the placed top's there.
    pub misfits_mm: Vec<f64>,
    /// One standard deviation of the pose's shift and turn.
    pub shift_sd_mm: f64,
    pub turn_sd_deg: f64,
}

/// What said where the mesh sits on the bed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OffsetSource {
    /// Found from the mandrel's outer walls.
    Detected,
    /// `Options::offset`, the user's word.
    Given,
    /// The mesh's own place: a 3MF's build transforms.
    #[serde(rename = "3mf")]
    ThreeMf,
    /// Fitted to points probed on the part's top (`print --register`).
    Registered,
    /// No placement: `project` works in the mesh's own coordinates.
    #[default]
    None,
}

impl std::fmt::Display for OffsetSource {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            OffsetSource::Detected => "detected",
            OffsetSource::Given => "given",
            OffsetSource::ThreeMf => "3mf",
            OffsetSource::Registered => "registered",
            OffsetSource::None => "none",
        })
    }
}

#[derive(Debug, Default, Serialize)]
pub struct Report {
    /// What was read of the mandrel's G-code (the filter and `inspect`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mandrel: Option<MandrelReport>,
    pub triangles: usize,
    pub degenerate_triangles: usize,
    pub patterns: Vec<String>,
    pub points: usize,
    pub missed: usize,
    pub paths: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layers: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extrusions: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filament_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub print_time_s: Option<f64>,
    /// The pattern's printing speed (mm/s) after --max-flow, and its flow (mm³/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_mm_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flow_mm3_s: Option<f64>,
    /// Between the paths, in the order printed (see `--order`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub travel: Option<Travel>,
    /// Between the paths in the order the patterns give them, for comparison.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub naive_travel: Option<Travel>,
    /// Points where the head would meet the mandrel or the slope is too steep (the first 10,000).
    pub collisions: Vec<CollisionReport>,
    pub collision_count: usize,
    /// How `--preview`'s top view maps bed coordinates to pixels, when one was drawn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preview: Option<PreviewMap>,
    /// The first layer's nozzle height above the mandrel's printed top, as measured before
    /// points too near it were raised to `--min-gap`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap: Option<GapReport>,
    /// Points left out where `--stack normal`'s offset would cross itself.
    pub clipped: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope: Option<crate::projection::head::SlopeStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub head: Option<crate::projection::head::Head>,
    /// The build volume every new move was checked against, if known.
    pub bed: Option<crate::gcode::mandrel::Bed>,
    pub offset: [f64; 3],
    pub offset_source: OffsetSource,
    /// The part's turn about Z (degrees, counter-clockwise from above) before the offset, for a
    /// part already on the bed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn_deg: Option<f64>,
    /// How the probes fit the pose found from them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub registration: Option<RegistrationReport>,
    /// Where the walls put the mesh, when the offset came from elsewhere (a 3MF): how far the
    /// two agree.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub walls_offset: Option<[f64; 3]>,
    pub fit_residual_mm: Option<f64>,
    /// What the sloped outer walls say of the mesh's height: their best Z, how many told it, and
    /// the RMS of their own heights about it.
    pub fit_z: Option<crate::gcode::placement::ZFit>,
    pub fit_samples: Option<usize>,
    pub fit_misfit: Option<usize>,
    /// Where the head's other nozzle was checked, from the active one's tip, if it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub idle_nozzle: Option<[f64; 3]>,
    /// The switch to the pattern's own extruder, when it is not the mandrel's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool: Option<ToolReport>,
    pub timings: Timings,
}

/// Which extruder printed the pattern, and how the block switched to it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToolReport {
    /// The pattern's extruder, and the mandrel's at the insertion.
    pub tool: u8,
    pub from: u8,
    pub temperature: f64,
    /// Added to the block's X and Y for the nozzles' offset, where the slicer offsets coordinates.
    pub shift: [f64; 2],
    /// Whether the block switches back for the mandrel's end code.
    pub switches_back: bool,
}

impl ToolReport {
    pub fn of(switch: &crate::gcode::tool_switch::ToolSwitch) -> Self {
        ToolReport {
            tool: switch.to,
            from: switch.from,
            temperature: switch.to_temperature,
            shift: switch.shift.to_array(),
            switches_back: !switch.switch_out.is_empty(),
        }
    }
}

/// Where the run's time went, stage by stage, in seconds. The mesh is read and indexed while the
/// G-code is read; the stages after them are laps of one clock ([`Laps`]), so that with the
/// longer of the two sides they add up to `total_s`, but for a thread's join.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct Timings {
    /// From a file to a file, with the mandrel's layers written into the output as they are read.
    pub read_gcode_s: f64,
    pub read_mesh_s: f64,
    pub build_index_s: f64,
    /// Finding where the mesh sits on the bed and checking it against the outer walls.
    pub place_s: f64,
    /// Placing, subdividing, casting, ordering and stacking the patterns, checking them, and
    /// drawing the preview when one is asked for.
    pub project_s: f64,
    /// Of `project_s`, the head's and the slope's checks against the mandrel and the pattern.
    pub head_s: f64,
    /// Writing the new layers' G-code and the header changes, in memory.
    pub emit_s: f64,
    pub write_s: f64,
    pub total_s: f64,
}

/// The clock of a run's stages taken in turn: each lap runs from the end of the one before, so
/// that the work between two stages (the settings, the report's own fields) is counted in the
/// stage it ends, and the stages add up to the run whatever the machine is doing.
pub struct Laps(std::time::Instant);

impl Laps {
    pub fn start() -> Self {
        Self(std::time::Instant::now())
    }

    /// Adds the time since the last lap, or the start, to `slot`.
    pub fn lap(&mut self, slot: &mut f64) {
        let now = std::time::Instant::now();
        *slot += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}

impl Timings {
    /// Runs `stage`, adding its time to `slot`: for a stage run beside others, or within one.
    pub fn time<T>(slot: &mut f64, stage: impl FnOnce() -> T) -> T {
        let clock = std::time::Instant::now();
        let value = stage();
        *slot += clock.elapsed().as_secs_f64();
        value
    }

    /// The `-v` line.
    pub fn line(&self) -> String {
        format!(
            "read G-code {:.3} s, read mesh {:.3} s, build index {:.3} s, place {:.3} s, project {:.3} s (head checks {:.3} s), emit {:.3} s, write {:.3} s, total {:.3} s",
            self.read_gcode_s,
            self.read_mesh_s,
            self.build_index_s,
            self.place_s,
            self.project_s,
            self.head_s,
            self.emit_s,
            self.write_s,
            self.total_s
        )
    }
}

impl Report {
    pub fn record_fit(&mut self, residual: f64, samples: usize, misfit: usize) {
        self.fit_residual_mm = Some(residual);
        self.fit_samples = Some(samples);
        self.fit_misfit = Some(misfit);
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the report serialises") + "\n"
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct MandrelReport {
    pub dialect: Dialect,
    pub flavor: String,
    /// "absolute" (M82) or "relative" (M83) where the new layers go.
    pub extrusion: &'static str,
    pub volumetric: bool,
    pub layers: usize,
    pub raft: bool,
    /// Where the new layers go: the byte offset, and the line (from 1) they come before.
    pub insertion_byte: usize,
    pub insertion_line: usize,
}

impl MandrelReport {
    pub fn of(mandrel: &Mandrel, file: &[u8]) -> Self {
        MandrelReport {
            dialect: mandrel.dialect,
            flavor: mandrel.flavor.clone(),
            extrusion: if mandrel.state.e_is_relative() { "relative" } else { "absolute" },
            volumetric: mandrel.volumetric,
            layers: mandrel.layers,
            raft: mandrel.raft,
            insertion_byte: mandrel.insertion,
            insertion_line: memchr::memchr_iter(b'\n', &file[..mandrel.insertion]).count() + 1,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CollisionReport {
    /// The nozzle tip at the first conformal layer, in bed coordinates.
    pub position: [f64; 3],
    /// How far the mandrel reaches into the head (0 when only the slope is too steep).
    pub depth_mm: f64,
    pub part: Part,
    pub slope_deg: f64,
}

/// What a collision is with: the mandrel in the head's cone or cylinder, the pattern printed
/// before in either, or only a slope too steep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Part {
    #[serde(rename = "cone")]
    Cone,
    #[serde(rename = "cylinder")]
    Cylinder,
    #[serde(rename = "cone, over the pattern")]
    ConeOverPattern,
    #[serde(rename = "cylinder, over the pattern")]
    CylinderOverPattern,
    #[serde(rename = "slope")]
    Slope,
    /// The second nozzle, hanging beside the active one.
    #[serde(rename = "idle nozzle")]
    IdleNozzle,
}

impl Part {
    /// The part of the head met over the pattern printed before, for one met over the mandrel.
    pub fn over_the_pattern(head: crate::projection::head::HeadPart) -> Self {
        match head {
            crate::projection::head::HeadPart::Cone => Part::ConeOverPattern,
            crate::projection::head::HeadPart::Cylinder => Part::CylinderOverPattern,
        }
    }

    /// The part met over the mandrel.
    pub fn of(head: crate::projection::head::HeadPart) -> Self {
        match head {
            crate::projection::head::HeadPart::Cone => Part::Cone,
            crate::projection::head::HeadPart::Cylinder => Part::Cylinder,
        }
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            Part::Cone => "cone",
            Part::Cylinder => "cylinder",
            Part::ConeOverPattern => "cone, over the pattern",
            Part::CylinderOverPattern => "cylinder, over the pattern",
            Part::Slope => "slope",
            Part::IdleNozzle => "idle nozzle",
        })
    }
}

/// Pixel (x, y) = (left + (u − u_min) × scale, bottom − (v − v_min) × scale), u and v the bed's
/// plane coordinates (X and Y for the usual direction).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PreviewMap {
    pub left: f64,
    pub bottom: f64,
    pub scale: f64,
    pub u_min: f64,
    pub v_min: f64,
    pub u_max: f64,
    pub v_max: f64,
}

/// The first layer against the mandrel's printed top, before points too near it were raised.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GapReport {
    pub min_gap: f64,
    /// A bead counts under the nozzle when its centre line passes this near the nozzle's axis.
    pub reach_mm: f64,
    /// Points over printed plastic.
    pub points: usize,
    /// Points raised to keep `min_gap`.
    pub raised: usize,
    /// The nozzle's height above the printed top (its `min`, `p05`, `median`, `max` flattened in).
    #[serde(flatten)]
    pub spread: Spread,
    /// How far the printed top stood above the mesh under those points.
    pub above_mesh: Spread,
}

/// A set of measurements: its least, 5th percentile, median and greatest.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Spread {
    pub min: Option<f64>,
    pub p05: Option<f64>,
    pub median: Option<f64>,
    pub max: Option<f64>,
}

impl Spread {
    pub fn of(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        let pick = |q: f64| values.get(((values.len() as f64 - 1.0) * q).round() as usize).copied();
        Spread { min: pick(0.0), p05: pick(0.05), median: pick(0.5), max: pick(1.0) }
    }
}
