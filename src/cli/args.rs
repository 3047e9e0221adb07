use crate::gcode::machine::MAX_TOOL;
use crate::job::{InputNames, Options};
use crate::mesh::register::Near;
use crate::projection::head::Head;
use crate::projection::{LayerStrategy, PathOrder};
use clap::{Args, Parser};
use glam::DVec3;
use std::path::PathBuf;

/// How the binary was called: the filter, or a subcommand.
///
/// The two are parsed apart (the first word picks one) because the filter takes a bare INPUT
/// path beside its options, which clap cannot mix with subcommands in one derived parser.
pub enum Invocation {
    Filter(FilterArgs),
    Inspect(FilterArgs),
    /// `inspect` of a print onto a part already on the bed (`--printer` given).
    InspectPrint(Box<PrintArgs>),
    Project(ProjectArgs),
    Print(Box<PrintArgs>),
    Printers(PrinterListArgs),
    ProbePlan(ProbePlanArgs),
    Patterns,
}

/// The invocation `args` ask for (the program's name first, as in `std::env::args_os`), or what
/// clap has to say instead: a usage error, or the help and version text it was asked for.
pub fn parse(args: impl IntoIterator<Item = std::ffi::OsString>) -> Result<Invocation, clap::Error> {
    let mut args: Vec<std::ffi::OsString> = args.into_iter().collect();
    Ok(match args.get(1).and_then(|a| a.to_str()) {
        Some("project") => {
            args.remove(1);
            Invocation::Project(ProjectArgs::try_parse_from(args)?)
        }
        Some("inspect") => {
            args.remove(1);
            args[0] = "conformal inspect".into();
            let print =
                args.iter().any(|a| a == "--printer" || a.to_str().is_some_and(|a| a.starts_with("--printer=")));
            match print {
                true => Invocation::InspectPrint(Box::new(PrintArgs::try_parse_from(args)?)),
                false => Invocation::Inspect(FilterArgs::try_parse_from(args)?),
            }
        }
        Some("print") => {
            args.remove(1);
            args[0] = "conformal print".into();
            let listing = args.windows(2).any(|w| w[0] == "--printer" && w[1] == "list")
                || args.iter().any(|a| a == "--printer=list");
            if listing {
                Invocation::Printers(PrinterListArgs::try_parse_from(args)?)
            } else {
                Invocation::Print(Box::new(PrintArgs::try_parse_from(args)?))
            }
        }
        Some("probe-plan") => {
            args.remove(1);
            Invocation::ProbePlan(ProbePlanArgs::try_parse_from(args)?)
        }
        Some("patterns") => {
            args.remove(1);
            PatternsArgs::try_parse_from(args)?;
            Invocation::Patterns
        }
        _ => Invocation::Filter(FilterArgs::try_parse_from(args)?),
    })
}

/// What both the filter and `project` need to cast patterns onto a mesh.
#[derive(Debug, Args)]
pub struct Projection {
    /// The mandrel's mesh: an STL (binary or ASCII), or a 3MF project, whose build puts its
    /// objects where they sit on the bed.
    #[arg(long, value_name = "STL|3MF")]
    pub mesh: PathBuf,
    /// With a 3MF mesh, only this object of its plate, by name or id [default: the whole plate].
    #[arg(long, value_name = "NAME|ID")]
    pub object: Option<String>,
    /// A pattern, NAME:key=value,... (e.g. hilbert:order=4,size=60; `conformal patterns` lists
    /// them). Repeat to print several in the same layers. Required, except by `inspect`.
    #[arg(long, value_name = "SPEC")]
    pub pattern: Vec<String>,
    /// The projection direction: each point lands on the first surface a ray along it meets.
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,-1", value_parser = vec3, allow_hyphen_values = true)]
    pub direction: DVec3,
    /// The longest pattern segment before projection, in mm.
    #[arg(long, value_name = "MM", default_value_t = 0.5)]
    pub max_segment: f64,
    /// Write here instead of stdout (atomically: a failed run leaves the file as it was).
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Draw the job from above and from the side, collisions in red (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub preview: Option<PathBuf>,
    /// Write a JSON summary of the run here.
    #[arg(long, value_name = "PATH")]
    pub report: Option<PathBuf>,
}

/// Drape 2-D patterns over a curved part and append them, as non-planar layers, to the part's own
/// slicer G-code.
///
/// The filter reads the mandrel's G-code (a file, or stdin), the STL it was sliced from, and one or
/// more patterns, and writes one file that prints the mandrel as sliced and then the patterns.
#[derive(Debug, Parser)]
#[command(
    name = "conformal",
    version,
    after_help = "Commands:\n  conformal inspect INPUT --mesh STL [...]          what the filter would do, without doing it (with --printer, what print would)\n  conformal patterns                                the patterns, their parameters and defaults\n  conformal project --mesh STL --pattern SPEC ...   the projected points as CSV (see `conformal project --help`)\n  conformal print --printer NAME --mesh STL ...     a whole print onto a part already on the bed (see `conformal print --help`)\n  conformal probe-plan --mesh STL --near X,Y ...    a program that probes the part, for `print --register`"
)]
pub struct FilterArgs {
    /// The mandrel's G-code; `-` or nothing reads stdin.
    #[arg(value_name = "INPUT")]
    pub input: Option<PathBuf>,
    /// Rewrite INPUT with the result, atomically, as PrusaSlicer, SuperSlicer and OrcaSlicer run
    /// post-processing scripts (they append the file's path); on failure it is left as it was.
    /// Defaults come from their SLIC3R_* variables before the file's own.
    #[arg(long)]
    pub in_place: bool,
    /// Write text G-code or binary G-code (.bgcode, as PrusaSlicer writes for Prusa's printers)
    /// [default: INPUT's own].
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub output_format: Option<OutputFormat>,
    /// How far above the mandrel's printed top (its stair steps, from its own G-code) the first
    /// layer's nozzle must stay; nearer points are raised [default: half a layer height].
    #[arg(long, value_name = "MM")]
    pub min_gap: Option<f64>,
    /// Make each first-layer segment's bead as tall as the real gap down to the mandrel's printed
    /// steps (within half and twice a layer height), so steps get filled instead of bridged.
    #[arg(long)]
    pub fill_steps: bool,
    /// That extruder's print temperature, °C [default: the file's for it].
    #[arg(long, value_name = "CELSIUS")]
    pub tool_temp: Option<f64>,
    /// Start heating the --tool extruder this many seconds before the pattern, by the file's own
    /// elapsed times, as Cura preheats (a line put into the mandrel's layers).
    #[arg(long, value_name = "SECONDS")]
    pub preheat: Option<f64>,
    /// A setting of extruder N, in Cura's names, over the file's (Cura saves only the settings
    /// changed from the machine's definition): `1:machine_extruder_start_code=T1`. Repeat it.
    #[arg(long, value_name = "N:KEY=VALUE", value_parser = extruder_setting)]
    pub extruder_setting: Vec<(u8, String, String)>,
    /// Height of the first model layer, for placing a mesh printed on a raft [default: the
    /// G-code's layer_height_0 setting, else the layer height].
    #[arg(long, value_name = "MM")]
    pub initial_layer_height: Option<f64>,
    #[command(flatten)]
    pub job: JobFlags,
}

/// What the filter and `print` both ask of the job.
#[derive(Debug, Args)]
pub struct JobFlags {
    /// Print where the time went, stage by stage, on stderr.
    #[arg(short, long)]
    pub verbose: bool,
    #[command(flatten)]
    pub projection: Projection,
    /// How many conformal layers to print.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub layers: u32,
    /// Where the STL sits on the bed (STL + offset = G-code coordinates); detected from the
    /// G-code's outer walls when not given.
    #[arg(long, value_name = "DX,DY,DZ", value_parser = vec3, allow_hyphen_values = true)]
    pub offset: Option<DVec3>,
    /// The print head, as CONE_DEG,CONE_HEIGHT,RADIUS,HEIGHT: a cone of that half-angle from the
    /// tip up to CONE_HEIGHT, then a cylinder of RADIUS up to HEIGHT above the tip (README: values
    /// for common hotends).
    #[arg(long, value_name = "DEG,MM,MM,MM", default_value = "45,5,12,20", value_parser = str::parse::<Head>)]
    pub head: Head,
    /// The steepest surface slope the pattern may go over [default: what the head's cone clears,
    /// 90° less its half-angle].
    #[arg(long, value_name = "DEG")]
    pub max_slope: Option<f64>,
    /// What to do where the head would meet the mandrel or a slope is too steep: refuse the job
    /// (error), leave those points out and split the paths there (skip), or say so and go on (warn).
    #[arg(long, value_enum, value_name = "MODE", default_value_t = OnCollision::Error)]
    pub on_collision: OnCollision,
    /// The build volume W,D,H in mm from the origin, when the G-code does not say it (PrusaSlicer's
    /// bed_shape and max_print_height, Cura's machine settings, Griffin's machine name); every new
    /// move must lie inside it.
    #[arg(long, value_name = "W,D,H", value_parser = vec3)]
    pub bed: Option<DVec3>,
    /// Layer height in mm [default: the G-code's `;Layer height:`].
    #[arg(long, value_name = "MM")]
    pub layer_height: Option<f64>,
    /// Extrusion width in mm [default: the G-code's line_width setting, else 0.4].
    #[arg(long, value_name = "MM")]
    pub line_width: Option<f64>,
    /// Filament diameter in mm [default: the G-code's material_diameter setting, else 1.75].
    #[arg(long, value_name = "MM")]
    pub filament_diameter: Option<f64>,
    /// Printing speed of the pattern, in mm/s [default: 25, the paper's F1500; for `print`, the
    /// printer's print speed].
    #[arg(long, value_name = "MM/S")]
    pub speed: Option<f64>,
    /// What each layer prints: reverse (the paper: the same paths backwards every other layer),
    /// same, rotate=DEG (layer k turned k × DEG about each pattern's centre), or alternate (the
    /// patterns take turns, one per layer).
    #[arg(long, value_name = "STRATEGY", default_value = "reverse", value_parser = str::parse::<LayerStrategy>)]
    pub layer_strategy: LayerStrategy,
    /// How layers stand off the surface: `direction` (k layer heights against the projection
    /// direction, the paper's) or `normal` (along the surface's normal, so a lattice keeps its
    /// thickness on slopes; clipped where the offset would cross itself).
    #[arg(long, value_enum, value_name = "HOW", default_value_t = StackMode::Direction)]
    pub stack: StackMode,
    /// The order of a layer's paths: nearest (next the nearest path, from its nearer end) or
    /// given (as the patterns list them).
    #[arg(long, value_name = "ORDER", default_value = "nearest", value_parser = str::parse::<PathOrder>)]
    pub order: PathOrder,
    /// Print the patterns with this extruder (0 for T0, 1 for T1), switching to it as the mandrel's
    /// slicer switches [default: the extruder the mandrel ends with].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(0..=MAX_TOOL))]
    pub tool: Option<u8>,
    /// Where a dual head's other nozzle hangs from the printing one's tip, in mm (DZ up): it is
    /// checked against the mandrel like the rest of the head [default: from the file's nozzle
    /// offsets, if it gives them].
    #[arg(long, value_name = "DX,DY,DZ", value_parser = vec3, allow_hyphen_values = true)]
    pub idle_nozzle: Option<DVec3>,
    /// The most plastic the hotend melts, in mm³/s: the printing speed is lowered to stay under it.
    #[arg(long, value_name = "MM3/S", default_value_t = 12.0)]
    pub max_flow: f64,
}

/// Project patterns onto the mesh, in its own coordinates, and write the points as CSV
/// (path,x,y,z,nx,ny,nz): `path` numbers continuous runs, x,y,z is where the ray met the mesh,
/// n the unit face normal there.
#[derive(Debug, Parser)]
#[command(name = "conformal project", version)]
pub struct ProjectArgs {
    #[command(flatten)]
    pub projection: Projection,
}

/// Print patterns onto a part that is already on the bed (moulded, bought, printed before): a
/// whole print file, the printer's start code (heating, homing, priming), the pattern's layers as
/// the filter makes them, then its end code.
///
/// The printer comes from its Cura machine definition, as CuraEngine reads it: the definitions'
/// default values down their inheritance, then --setting, --temp and --bed-temp.
#[derive(Debug, Parser)]
#[command(name = "conformal print", version)]
pub struct PrintArgs {
    /// The printer: a Cura machine definition's id (creality_ender3) or file (.def.json);
    /// `--printer list` names the ones found.
    #[arg(long, value_name = "NAME|FILE")]
    pub printer: String,
    #[command(flatten)]
    pub definitions: Definitions,
    /// A setting of the printer's, in Cura's names, over its definition's, as CuraEngine's
    /// `-s KEY=VALUE`. Repeat it.
    #[arg(long, value_name = "KEY=VALUE", value_parser = setting)]
    pub setting: Vec<(String, String)>,
    /// The nozzle's temperature, °C [default: the definition's material_print_temperature_layer_0].
    #[arg(long, value_name = "CELSIUS")]
    pub temp: Option<f64>,
    /// The bed's temperature, °C [default: the definition's material_bed_temperature_layer_0].
    #[arg(long, value_name = "CELSIUS")]
    pub bed_temp: Option<f64>,
    /// The part's turn about Z, in degrees counter-clockwise seen from above, around the mesh's
    /// origin, before --offset moves it: a jig's known place.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, conflicts_with = "register")]
    pub turn: Option<f64>,
    /// Find where the part lies from points touched on its top (X,Y,Z in bed coordinates, one a
    /// line, or the printer's console output of `conformal probe-plan`'s program): the turn and
    /// the shift that put the mesh's top through them.
    #[arg(long, value_name = "PROBES.csv", conflicts_with = "offset")]
    pub register: Option<PathBuf>,
    /// Roughly where the part is: where the middle of its mesh's box lands, X,Y on the bed, and
    /// optionally its turn DEG: tells apart poses the probes fit equally (a part symmetric under
    /// a turn), and gives a round part's turn.
    #[arg(long, value_name = "X,Y[,DEG]", value_parser = near, allow_hyphen_values = true)]
    pub near: Option<Near>,
    /// The root-mean-square misfit of the probes above which no pose is taken, in mm.
    #[arg(long, value_name = "MM", default_value_t = 0.1)]
    pub max_residual: f64,
    #[command(flatten)]
    pub job: JobFlags,
}

/// Where Cura's definitions are looked for.
#[derive(Debug, Args)]
pub struct Definitions {
    /// A folder of Cura definitions (machines and their extruders), looked in before the
    /// default ones: CURA_ENGINE_SEARCH_PATH's folders, else Cura's user folders
    /// (~/.local/share/cura/<version>/definitions) and /usr/share/cura/resources/definitions and
    /// extruders (Debian's cura). Repeat it.
    #[arg(long, value_name = "DIR")]
    pub definitions: Vec<PathBuf>,
}

/// Write a program that probes a part already on the bed at well-spread points of its top, for
/// `conformal print --register`: run it on the printer, and its console output is the probes file.
#[derive(Debug, Parser)]
#[command(name = "conformal probe-plan", version)]
pub struct ProbePlanArgs {
    /// The part's mesh (STL or 3MF).
    #[arg(long, value_name = "STL|3MF")]
    pub mesh: PathBuf,
    /// Roughly where the part stands: where the middle of its mesh's box lands, X,Y on the bed,
    /// and its turn DEG about Z (counter-clockwise from above) if not 0.
    #[arg(long, value_name = "X,Y[,DEG]", value_parser = near, allow_hyphen_values = true)]
    pub near: Near,
    /// The printer, as for `print`: its bed bounds the points, its travel speed the moves.
    #[arg(long, value_name = "NAME|FILE")]
    pub printer: String,
    #[command(flatten)]
    pub definitions: Definitions,
    /// The firmware, which decides the probing command: marlin (G30 X Y) or klipper (PROBE).
    #[arg(long, value_enum, default_value_t = Firmware::Marlin)]
    pub firmware: Firmware,
    /// How many points to probe.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub points: usize,
    /// How far above the part's highest point the head travels between points, mm.
    #[arg(long, value_name = "MM", default_value_t = 5.0)]
    pub clearance: f64,
    /// Where the probe's tip is from the nozzle, mm (Klipper's [probe] x_offset,y_offset; Marlin's
    /// G30 allows for its own).
    #[arg(long, value_name = "DX,DY", value_parser = vec2, allow_hyphen_values = true, default_value = "0,0")]
    pub probe_offset: glam::DVec2,
    /// Home (G28) first: only with the part off the bed where the probe homes Z at its centre.
    #[arg(long)]
    pub home: bool,
    /// Write here instead of stdout.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
}

/// `--firmware`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Firmware {
    Marlin,
    Klipper,
}

/// Two comma-separated finite numbers.
fn vec2(text: &str) -> Result<glam::DVec2, String> {
    let v = vec3(&format!("{text},0"))?;
    Ok(v.truncate())
}

/// `conformal print --printer list`: the printers whose definitions are found.
#[derive(Debug, Parser)]
#[command(name = "conformal print", version)]
pub struct PrinterListArgs {
    #[arg(long, value_name = "list")]
    pub printer: String,
    #[command(flatten)]
    pub definitions: Definitions,
}

/// `X,Y` or `X,Y,DEG`: where a part is, roughly.
fn near(text: &str) -> Result<Near, String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("expected X,Y or X,Y,DEG in mm and degrees, not `{text}`"))?;
    match values[..] {
        [x, y] => Ok(Near { centre: glam::DVec2::new(x, y), turn_deg: None }),
        [x, y, deg] => Ok(Near { centre: glam::DVec2::new(x, y), turn_deg: Some(deg) }),
        _ => Err(format!("expected X,Y or X,Y,DEG in mm and degrees, not `{text}`")),
    }
}

/// `KEY=VALUE`, a printer's setting.
fn setting(text: &str) -> Result<(String, String), String> {
    match text.split_once('=') {
        Some((key, value)) if !key.trim().is_empty() => Ok((key.trim().to_string(), value.to_string())),
        _ => Err(format!("expected KEY=VALUE, one of the printer's settings in Cura's names, not `{text}`")),
    }
}

/// `--output-format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputFormat {
    Ascii,
    Binary,
}

/// `--stack`: the library's [`crate::StackMode`], as a flag's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StackMode {
    Direction,
    Normal,
}

/// `--on-collision`: the library's [`crate::OnCollision`], as a flag's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnCollision {
    Error,
    Skip,
    Warn,
}

impl FilterArgs {
    /// The job's options: the flags, then PrusaSlicer's `SLIC3R_*` environment for its
    /// post-processing scripts (the file's own figures come after both, in the library).
    pub fn options(&self, on_collision: OnCollision) -> Options {
        let env = super::slic3r_env::defaults(self.job.tool.unwrap_or(0));
        let job = self.job.options(super::inputs::display(self.input.as_deref()), on_collision);
        Options {
            layer_height: job.layer_height.or(env.layer_height),
            line_width: job.line_width.or(env.line_width),
            filament_diameter: job.filament_diameter.or(env.filament_diameter),
            initial_layer_height: self.initial_layer_height.or(env.initial_layer_height),
            min_gap: self.min_gap,
            fill_steps: self.fill_steps,
            tool_temp: self.tool_temp,
            preheat_s: self.preheat,
            extruder_settings: self.extruder_setting.clone(),
            ..job
        }
    }
}

impl JobFlags {
    /// The options these flags give, the G-code's name for messages being `gcode`.
    pub fn options(&self, gcode: String, on_collision: OnCollision) -> Options {
        let p = &self.projection;
        Options {
            names: InputNames {
                gcode,
                mesh: p.mesh.display().to_string(),
                report: p.report.as_ref().map(|r| r.display().to_string()),
                ..InputNames::default()
            },
            direction: p.direction,
            max_segment: p.max_segment,
            layers: self.layers as usize,
            offset: self.offset,
            // Set from the mesh once it is read.
            mesh_on_bed: false,
            head: self.head,
            max_slope_deg: self.max_slope,
            on_collision: match on_collision {
                OnCollision::Error => crate::OnCollision::Error,
                OnCollision::Skip => crate::OnCollision::Skip,
                OnCollision::Warn => crate::OnCollision::Warn,
            },
            bed: self.bed,
            layer_height: self.layer_height,
            line_width: self.line_width,
            filament_diameter: self.filament_diameter,
            speed: self.speed.unwrap_or(Options::default().speed),
            max_flow: self.max_flow,
            layer_strategy: self.layer_strategy,
            stack: match self.stack {
                StackMode::Direction => crate::StackMode::Direction,
                StackMode::Normal => crate::StackMode::Normal,
            },
            order: self.order,
            tool: self.tool,
            idle_nozzle: self.idle_nozzle,
            ..Options::default()
        }
    }
}

/// List the patterns, with their parameters, units and defaults.
#[derive(Debug, Parser)]
#[command(name = "conformal patterns", version)]
pub struct PatternsArgs {}

/// `N:KEY=VALUE`, an extruder's setting.
fn extruder_setting(text: &str) -> Result<(u8, String, String), String> {
    let bad = || format!("expected N:KEY=VALUE, an extruder's number and one of its settings, not `{text}`");
    let (tool, setting) = text.split_once(':').ok_or_else(bad)?;
    let (key, value) = setting.split_once('=').ok_or_else(bad)?;
    let tool = tool.trim().parse::<u8>().ok().filter(|t| i64::from(*t) <= MAX_TOOL).ok_or_else(bad)?;
    match key.trim() {
        "" => Err(bad()),
        key => Ok((tool, key.to_string(), value.to_string())),
    }
}

/// Three comma-separated finite numbers.
fn vec3(text: &str) -> Result<DVec3, String> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|_| format!("`{t}` is not a number")))
        .collect::<Result<_, _>>()?;
    match parts[..] {
        [x, y, z] if parts.iter().all(|v| v.is_finite()) => Ok(DVec3::new(x, y, z)),
        _ => Err(format!("expected three finite numbers X,Y,Z, got `{text}`")),
    }
}
