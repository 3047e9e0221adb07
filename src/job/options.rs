//! What a job is asked to do: the library's own settings, with no command line behind them.

use crate::projection::head::Head;
use crate::projection::{LayerStrategy, PathOrder};
use glam::DVec3;

/// How layers stand off the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StackMode {
    /// Layer k is k layer heights against the projection direction (the paper's way).
    #[default]
    Direction,
    /// Layer k is k layer heights along the surface's normal, so a lattice keeps its thickness on
    /// slopes; clipped where the offset would cross itself.
    Normal,
}

/// What to do where the head would meet the mandrel or a slope is too steep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnCollision {
    /// Refuse the job: [`crate::Job::refusal`] says why, and [`crate::Job::write_to`] writes nothing.
    #[default]
    Error,
    /// Leave those points out, splitting the paths there.
    Skip,
    /// Say so among the warnings and go on.
    Warn,
}

/// What the messages call the inputs: the library reads bytes, and its errors name the file or
/// stream they came from as the caller knows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputNames {
    pub gcode: String,
    pub mesh: String,
    /// Where the caller writes the report, if it does: a refusal points to it for the full list.
    pub report: Option<String>,
    /// The probes' file, for `print --register`.
    pub probes: String,
}

impl Default for InputNames {
    fn default() -> Self {
        InputNames { gcode: "<G-code>".into(), mesh: "<mesh>".into(), report: None, probes: "<probes>".into() }
    }
}

/// Everything a job can be told. A setting left `None` comes from the mandrel's G-code (its
/// header, Cura's `;SETTING_3`, PrusaSlicer's config block), then from the default given.
///
/// ```
/// let options = conformal::Options { layers: 2, ..conformal::Options::default() };
/// assert_eq!((options.direction, options.speed), (glam::DVec3::NEG_Z, 25.0));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub names: InputNames,
    /// Each point lands on the first surface a ray along this meets.
    pub direction: DVec3,
    /// The longest pattern segment before projection, in mm.
    pub max_segment: f64,
    /// Conformal layers, from 1.
    pub layers: usize,
    /// STL + offset = G-code coordinates; found from the outer walls when `None`.
    pub offset: Option<DVec3>,
    /// The mesh is in the bed's coordinates already (a 3MF's build put it there): without an
    /// `offset` it is placed where it is, less the nozzle's offset as the slicer subtracts it,
    /// and checked against the walls like a given offset.
    pub mesh_on_bed: bool,
    pub head: Head,
    /// The steepest slope the pattern may go over: what the head's cone clears when `None`.
    pub max_slope_deg: Option<f64>,
    pub on_collision: OnCollision,
    /// The build volume from the origin, where the G-code does not say it.
    pub bed: Option<DVec3>,
    /// mm; the G-code's `;Layer height:` when `None`.
    pub layer_height: Option<f64>,
    /// mm; Cura's `line_width`, PrusaSlicer's external perimeter width, else 0.4.
    pub line_width: Option<f64>,
    /// mm; the file's material or filament diameter, else 1.75.
    pub filament_diameter: Option<f64>,
    /// The first model layer's height: `layer_height_0` or `first_layer_height`, else the layer height.
    pub initial_layer_height: Option<f64>,
    /// The pattern's printing speed, mm/s.
    pub speed: f64,
    /// mm³/s the hotend melts at most: the speed is lowered to stay under it.
    pub max_flow: f64,
    pub layer_strategy: LayerStrategy,
    pub stack: StackMode,
    pub order: PathOrder,
    /// How far above the mandrel's printed top the first layer's nozzle stays: half a layer height
    /// when `None`.
    pub min_gap: Option<f64>,
    /// Each first-layer bead as tall as the gap down to the printed steps.
    pub fill_steps: bool,
    /// The extruder that prints the patterns (0 for `T0`): the mandrel's last when `None`.
    pub tool: Option<u8>,
    /// That extruder's print temperature (°C): the slicer's for it when `None`.
    pub tool_temp: Option<f64>,
    /// Where a dual head's other nozzle hangs from the active one's tip (mm): checked against the
    /// mandrel like the head. From the file's nozzle offsets when `None`.
    pub idle_nozzle: Option<DVec3>,
    /// Start heating the pattern's extruder this long before the block, by the file's elapsed time.
    pub preheat_s: Option<f64>,
    /// Settings of each extruder, `(extruder, key, value)` as Cura names them, over the file's: what
    /// Cura's machine definition holds and its `;SETTING_3` leaves out (the Cura script passes them
    /// from the extruder stacks).
    pub extruder_settings: Vec<(u8, String, String)>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            names: InputNames::default(),
            direction: DVec3::NEG_Z,
            max_segment: 0.5,
            layers: 1,
            offset: None,
            mesh_on_bed: false,
            head: Head::default(),
            max_slope_deg: None,
            on_collision: OnCollision::Error,
            bed: None,
            layer_height: None,
            line_width: None,
            filament_diameter: None,
            initial_layer_height: None,
            speed: 25.0,
            max_flow: 12.0,
            layer_strategy: LayerStrategy::Reverse,
            stack: StackMode::Direction,
            order: PathOrder::Nearest,
            min_gap: None,
            fill_steps: false,
            tool: None,
            tool_temp: None,
            idle_nozzle: None,
            preheat_s: None,
            extruder_settings: Vec::new(),
        }
    }
}
