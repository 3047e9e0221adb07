//! The whole job, from parsed inputs to the combined file: read the mandrel's G-code, place the
//! mesh on its bed, cast the patterns, keep the first layer clear of the print, check the head,
//! stack, order and emit the layers. Nothing here prints, reads the environment or opens a file:
//! the caller hands in bytes and gets back values (the layers, the report, the warnings), and
//! writes the combined file to any `Write`.

mod cast;
mod clearance;
mod collisions;
mod on_part;
mod options;
mod place;
mod points;
mod print;
pub mod report;
mod warning;

pub use cast::Caster;
pub use on_part::OnBed;
pub use options::{InputNames, OnCollision, Options, StackMode};
pub use points::Points;
pub use print::Print;
pub use report::{OffsetSource, Report};
pub use warning::Warning;

use crate::Error;
use crate::gcode::Mandrel;
use crate::gcode::assemble::{Combined, PrintSettings, combine};
use crate::gcode::mandrel::Bed;
use crate::gcode::tool_switch::{SwitchPlan, ToolSwitch};
use crate::mesh::{Frame, Mesh, PlanarIndex};
use crate::pattern::{Footprint, Pattern};
use crate::projection::{Course, Layer, LayerPlan, MAX_POINTS, Stacking, stack_layers};
use glam::{DVec2, DVec3};
use report::{Laps, MandrelReport, Timings, ToolReport};
use std::ops::Range;
use std::time::Instant;

/// Travels between paths run this far above the highest point of the mandrel and the pattern.
const TRAVEL_CLEARANCE_MM: f64 = 1.0;

/// The way a 3-axis printer's head looks: straight down its vertical axis, whatever direction
/// the pattern is cast along.
const HEAD_AXIS_DOWN: DVec3 = DVec3::NEG_Z;

/// Where the other nozzle of a dual head hangs from the active one's tip: as given, else as the
/// slicer's nozzle offsets put it (a nozzle `o` from the first stands at the head's place plus
/// `o`), at the same height. `None` on a one-nozzle head, or where the file's offsets are zero.
fn idle_nozzle(mandrel: &Mandrel, options: &Options) -> Option<DVec3> {
    options.idle_nozzle.or_else(|| {
        let count = mandrel.tool_count().count;
        let active = options.tool.unwrap_or(mandrel.state.tool);
        let idle = (0..count.min(2) as u8).find(|&t| t != active)?;
        let apart = mandrel.extruder(idle).nozzle_offset - mandrel.extruder(active).nozzle_offset;
        (apart != DVec2::ZERO).then(|| apart.extend(0.0))
    })
}

/// The switch to `options.tool`, if it is not the mandrel's own.
fn switch_plan<'a>(mandrel: &'a Mandrel, options: &Options, gcode: &'a [u8], layer_z: f64) -> SwitchPlan<'a> {
    SwitchPlan {
        mandrel,
        to: options.tool.unwrap_or(mandrel.state.tool),
        to_temperature: options.tool_temp,
        layer_z,
        gcode,
        preheat_s: options.preheat_s,
    }
}

/// A worked-out job: everything the combined file needs, computed before a byte of it is
/// written.
///
/// The whole job, bytes in and bytes out:
/// ```
/// let root = env!("CARGO_MANIFEST_DIR");
/// let gcode = std::fs::read(format!("{root}/examples/saddle.gcode")).unwrap();
/// let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
/// let patterns = [conformal::pattern::Pattern::parse("hilbert:order=3,size=12").unwrap()];
/// let job = conformal::Job::new(&gcode, &mesh, &patterns, &conformal::Options::default()).unwrap();
/// assert!(job.warnings().is_empty() && job.refusal().is_none());
/// let mut out = Vec::new();
/// job.write_to(&gcode, &mut out).unwrap();
/// // The mandrel as sliced, then one new layer, then the end code as it was.
/// assert!(out.len() > gcode.len() && out.ends_with(&gcode[job.mandrel().insertion..]));
/// assert_eq!(job.layers().len(), 1);
/// assert_eq!(job.report().offset, [117.5, 117.5, 0.0]);
/// ```
pub struct Job {
    mandrel: Mandrel,
    print: Print,
    frame: Frame,
    index: PlanarIndex,
    offset: DVec3,
    max_slope_deg: f64,
    layers: Vec<Layer>,
    /// Where travels run: above the highest point of the mandrel and the new layers as stacked.
    travel_z: f64,
    settings: Option<PrintSettings>,
    combined: Option<Combined>,
    report: Report,
    warnings: Vec<Warning>,
    refusal: Option<Error>,
}

impl Job {
    /// Works out the job on the mandrel's G-code `gcode`, its mesh and the patterns, which may be
    /// none (the mandrel and the placement alone, as `inspect` shows them).
    pub fn new(gcode: &[u8], mesh: &Mesh, patterns: &[Pattern], options: &Options) -> Result<Job, Error> {
        Self::new_passing(gcode, mesh, patterns, options, &|_| {})
    }

    /// [`Job::new`], handing on each stretch of the G-code to `pass` as soon as it is read, in any
    /// order, while its bytes are still in the caches: a caller that writes a file can copy the
    /// mandrel's layers out from there.
    ///
    /// ```
    /// # let root = env!("CARGO_MANIFEST_DIR");
    /// # let gcode = std::fs::read(format!("{root}/examples/saddle.gcode")).unwrap();
    /// # let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
    /// let read = std::sync::atomic::AtomicUsize::new(0);
    /// let pass = |range: std::ops::Range<usize>| {
    ///     read.fetch_add(range.len(), std::sync::atomic::Ordering::Relaxed);
    /// };
    /// let job = conformal::Job::new_passing(&gcode, &mesh, &[], &conformal::Options::default(), &pass).unwrap();
    /// assert_eq!(read.into_inner(), gcode.len(), "every byte, once");
    /// assert!(job.report().fit_samples.unwrap() > 1000);
    /// ```
    pub fn new_passing(
        gcode: &[u8],
        mesh: &Mesh,
        patterns: &[Pattern],
        options: &Options,
        pass: &(dyn Fn(Range<usize>) + Sync),
    ) -> Result<Job, Error> {
        Self::work(gcode, || Mandrel::read_passing(gcode, pass), mesh, patterns, options)
    }

    /// The job on `gcode`, whose mandrel `read` reads while the mesh is indexed.
    fn work(
        gcode: &[u8],
        read: impl FnOnce() -> Result<Mandrel, crate::gcode::GcodeError> + Send,
        mesh: &Mesh,
        patterns: &[Pattern],
        options: &Options,
    ) -> Result<Job, Error> {
        let started = Instant::now();
        let frame = Frame::new(options.direction)?;
        let mut timings = Timings::default();
        let (mut mandrel, (index, vertical)) = read_and_index(read, mesh, frame, options, &mut timings)?;
        mandrel.take_extruder_settings(&options.extruder_settings);
        let mut laps = Laps::start();
        let print = Print::settle(options, &mandrel)?;
        // A tool the machine lacks, or one whose temperature is unknown, is refused before the work.
        let tool_error = |source| Error::Tool { path: options.names.gcode.clone(), source };
        switch_plan(&mandrel, options, gcode, 0.0).make().map_err(tool_error)?;
        let mut report = Report {
            triangles: mesh.triangles.len(),
            degenerate_triangles: mesh.degenerate_dropped,
            // Only a report shows it, and finding its line counts every line up to the insertion.
            mandrel: options.names.report.is_some().then(|| MandrelReport::of(&mandrel, gcode)),
            timings,
            ..Report::default()
        };
        let mut warnings = Vec::new();
        let vertical_index = vertical.as_ref().unwrap_or(&index);
        let offset = place::place(&mandrel, mesh, &index, vertical_index, options, &print, &mut report, &mut warnings)?;
        laps.lap(&mut report.timings.place_s);
        let max_slope_deg = options.max_slope_deg.unwrap_or(options.head.max_slope_deg());
        let mut job = Job {
            mandrel,
            print,
            frame,
            index,
            offset,
            max_slope_deg,
            layers: Vec::new(),
            travel_z: f64::NEG_INFINITY,
            settings: None,
            combined: None,
            report,
            warnings,
            refusal: None,
        };
        job.lay(gcode, mesh, vertical.as_ref(), patterns, options)?;
        laps.lap(&mut job.report.timings.project_s);
        if job.refusal.is_none() {
            job.check_the_bed(options)?;
            let first_layer_z = job
                .layers
                .first()
                .map_or(0.0, |l| l.paths.iter().flatten().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max));
            let switch = switch_plan(&job.mandrel, options, gcode, first_layer_z).make().map_err(tool_error)?;
            job.report.tool = switch.as_ref().map(ToolReport::of);
            if let Some(s) = &switch
                && job.mandrel.dialect == crate::gcode::Dialect::Cura
            {
                let m = &job.mandrel;
                let (old, new) = (m.extruder(s.from), m.extruder(s.to));
                if old.end_code.is_none() && new.start_code.is_none() {
                    let defaulted = m.extruder_value(s.from, "material_standby_temperature").is_none();
                    let standby = old.standby_temperature.filter(|_| defaulted);
                    job.warnings.push(Warning::SwitchWithoutExtruderCode { from: s.from, to: s.to, standby });
                }
            }
            job.emit(patterns, options, switch.as_ref());
        }
        laps.lap(&mut job.report.timings.emit_s);
        job.report.timings.total_s = started.elapsed().as_secs_f64();
        Ok(job)
    }

    /// Casts, keeps clear of the print, checks the head, and stacks and orders the layers.
    fn lay(
        &mut self,
        gcode: &[u8],
        mesh: &Mesh,
        vertical: Option<&PlanarIndex>,
        patterns: &[Pattern],
        options: &Options,
    ) -> Result<(), Error> {
        let vertical = vertical.unwrap_or(&self.index);
        let plan = match patterns.len() {
            0 => LayerPlan { sources: Vec::new(), courses: Vec::new() },
            n => options.layer_strategy.plan(options.layers, n),
        };
        let mut cast = Vec::with_capacity(plan.sources.len());
        let caster = caster(&self.index, &self.frame, self.offset, options.max_segment);
        for source in &plan.sources {
            let chosen: Vec<&Pattern> = source.patterns.iter().map(|&i| &patterns[i]).collect();
            cast.push(caster.cast(&chosen, source.turn_deg, &mut self.report)?);
        }
        let printed = (!cast.is_empty()).then(|| {
            let (gap, top) = clearance::keep_clear_of_the_printed_top(
                &mut cast,
                self.frame.dir,
                gcode,
                &self.mandrel,
                self.offset,
                options,
                &self.print,
            );
            if let (Some(max), Some(median)) = (gap.above_mesh.max, gap.above_mesh.median)
                && max > self.print.layer_height
            {
                self.warnings.push(Warning::PrintAboveMesh { max, median });
            }
            self.report.gap = Some(gap);
            top
        });
        let checks = (options, self.max_slope_deg, self.print.layer_height);
        let idle = idle_nozzle(&self.mandrel, options);
        self.report.idle_nozzle = idle.map(|at| at.to_array());
        let (report, warnings) = (&mut self.report, &mut self.warnings);
        let checked = collisions::against_the_mandrel(
            cast,
            self.frame.dir,
            vertical,
            mesh,
            self.offset,
            checks,
            idle,
            report,
            warnings,
        )?;
        let mut refusal = checked.refusal;
        let sources = checked.sources;
        self.report.patterns = patterns.iter().map(|p| p.spec().to_string()).collect();
        let positions: f64 = plan
            .courses
            .iter()
            .map(|c| match c {
                Course::Fresh(s) => sources[*s].iter().map(Vec::len).sum::<usize>() as f64,
                _ => sources.iter().map(|s| s.iter().map(Vec::len).sum::<usize>()).max().unwrap_or(0) as f64,
            })
            .sum();
        if positions > MAX_POINTS as f64 {
            return Err(Error::Usage(format!(
                "{} layers make {positions} moves, more than the {MAX_POINTS} this tool writes",
                options.layers
            )));
        }
        let stacking = match options.stack {
            StackMode::Direction => Stacking::Direction,
            StackMode::Normal => Stacking::Normal(&self.index),
        };
        let (lh, start) = (self.print.layer_height, self.mandrel.state.position);
        let stack = stack_layers(&sources, &plan.courses, &self.frame, self.offset, lh, start, options.order, stacking);
        self.report.clipped = stack.clipped;
        if stack.clipped > 0 {
            self.warnings.push(Warning::Clipped(stack.clipped));
        }
        self.report.paths = stack.layers.iter().map(|l| l.paths.len()).sum();
        self.report.travel = Some(stack.travel);
        self.report.naive_travel = Some(stack.naive_travel);
        let mut layers = stack.layers;
        if let (true, Some(printed), Some(first)) = (options.fill_steps, &printed, layers.first_mut()) {
            clearance::fill_steps(first, printed, lh);
        }
        let bounds = mesh.bounds().expect("a read mesh has triangles");
        let points = layers.iter().flat_map(|l| l.paths.iter().flatten());
        self.travel_z = points.map(|p| p.z).fold(bounds.max.z + self.offset.z, f64::max) + TRAVEL_CLEARANCE_MM;
        let (report, warnings) = (&mut self.report, &mut self.warnings);
        self.layers = collisions::against_the_pattern(layers, vertical, options, report, warnings, &mut refusal);
        self.refusal = refusal;
        Ok(())
    }

    /// Every new move, and the travels at their height, inside the build volume where it is known.
    fn check_the_bed(&mut self, options: &Options) -> Result<(), Error> {
        let bed = bed(options, &self.mandrel);
        if let Some(bed) = bed {
            let travel_z = self.travel_z;
            let outside = self
                .layers
                .iter()
                .flat_map(|l| l.paths.iter())
                .flat_map(|path| {
                    let ends = [path[0], path[path.len() - 1]].map(|p| DVec3::new(p.x, p.y, travel_z));
                    path.iter().copied().chain(ends)
                })
                .find(|p| !bed.contains(*p));
            if let Some(position) = outside {
                return Err(Error::OutsideBed { position: position.to_array(), bed });
            }
        }
        self.report.bed = bed;
        Ok(())
    }

    /// The new layers' G-code and the header's changes, in memory.
    fn emit(&mut self, patterns: &[Pattern], options: &Options, switch: Option<&ToolSwitch>) {
        let p = &self.print;
        let settings = PrintSettings {
            layer_height: p.layer_height,
            line_width: p.line_width,
            filament_diameter: p.filament_diameter,
            speed_mm_s: p.speed_mm_s,
            travel_z: self.travel_z,
            max_flow_mm3_s: p.max_flow_mm3_s,
        };
        self.combined = (!patterns.is_empty()).then(|| {
            let specs: Vec<&str> = patterns.iter().map(|p| p.spec()).collect();
            let (layers, strategy) = (self.layers.len(), options.layer_strategy);
            let note = format!("{layers} layer(s) of {}, layer strategy {strategy}", specs.join(" + "));
            combine(&self.mandrel, &self.layers, &settings, &note, switch)
        });
        if let Some(combined) = &self.combined {
            let r = &mut self.report;
            r.layers = Some(combined.layers);
            r.extrusions = Some(combined.extrusions);
            r.filament_mm = Some(combined.filament_mm);
            r.print_time_s = Some(combined.seconds);
            r.speed_mm_s = Some(settings.speed_mm_s);
            r.flow_mm3_s = Some(settings.speed_mm_s * settings.line_width * settings.layer_height);
        }
        self.settings = Some(settings);
    }

    /// Writes the combined file: the mandrel's bytes `gcode` as they are, the new layers and the
    /// header's changes spliced in. A refused job writes nothing.
    pub fn write_to(&self, gcode: &[u8], out: &mut (impl std::io::Write + ?Sized)) -> Result<(), Error> {
        if let Some(refusal) = &self.refusal {
            return Err(Error::Collision(refusal.to_string()));
        }
        let combined = self.combined.as_ref().ok_or_else(|| Error::Usage("the job has no pattern to print".into()))?;
        combined.write_to(gcode, out).map_err(|source| Error::Io { path: "the combined file".into(), source })
    }

    /// What the job noticed and went on past, in the order it did.
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }

    /// Why the job is refused (the head meets the mandrel or the pattern, with
    /// [`OnCollision::Error`]), if it is: the report and the layers still say where.
    pub fn refusal(&self) -> Option<&Error> {
        self.refusal.as_ref()
    }

    pub fn report(&self) -> &Report {
        &self.report
    }

    /// The report, for the caller's own figures (its reading of the mesh, its writing, a preview).
    pub fn report_mut(&mut self) -> &mut Report {
        &mut self.report
    }

    /// The new layers, nozzle positions in bed coordinates, in print order.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    pub fn mandrel(&self) -> &Mandrel {
        &self.mandrel
    }

    /// The figures the layers are printed with, once the job is not refused.
    pub fn settings(&self) -> Option<&PrintSettings> {
        self.settings.as_ref()
    }

    /// The splice, for a caller that writes the mandrel's layers itself.
    pub fn combined(&self) -> Option<&Combined> {
        self.combined.as_ref()
    }

    /// What a picture of the job needs: the mesh as the projection sees it, where it sits, the
    /// layers, and the slope limit.
    pub fn scene(&self) -> Scene<'_> {
        Scene {
            index: &self.index,
            frame: &self.frame,
            offset: self.offset,
            layers: &self.layers,
            max_slope_deg: self.max_slope_deg,
        }
    }
}

/// The build volume: `--bed`'s, else what the mandrel's file (or a print's printer) says.
fn bed(options: &Options, mandrel: &Mandrel) -> Option<Bed> {
    options.bed.map(|size| Bed::new(size.to_array(), false, "--bed")).or(mandrel.bed())
}

/// Patterns are drawn in bed coordinates; the index works in the mesh's, `offset` from them.
fn caster<'a>(index: &'a PlanarIndex, frame: &'a Frame, offset: DVec3, max_segment: f64) -> Caster<'a> {
    let shift: DVec2 = frame.to_plane(offset);
    let (min, max) = index.footprint();
    Caster {
        index,
        frame,
        footprint: Footprint { min: min + shift, max: max + shift },
        shift,
        max_segment,
        on_bed: true,
    }
}

/// The job as a picture sees it.
pub struct Scene<'a> {
    pub index: &'a PlanarIndex,
    pub frame: &'a Frame,
    pub offset: DVec3,
    pub layers: &'a [Layer],
    pub max_slope_deg: f64,
}

/// Reads the mandrel while the mesh is indexed along the projection, and along the head's
/// vertical axis when the projection is not (neither needs the other, and a scanned mandrel of
/// millions of facets takes longer than a big G-code). Both are jobs of the one pool, whose cores
/// share out the G-code's pieces and the index's work: from a thread of its own, a small mesh's
/// index waited behind the pieces. Errors are told G-code first.
fn read_and_index(
    read: impl FnOnce() -> Result<Mandrel, crate::gcode::GcodeError> + Send,
    mesh: &Mesh,
    frame: Frame,
    options: &Options,
    timings: &mut Timings,
) -> Result<(Mandrel, (PlanarIndex, Option<PlanarIndex>)), Error> {
    let mut read_s = 0.0;
    // The index's clock starts before its job does, so that the wait for a core is counted.
    let laps = Laps::start();
    let (mandrel, (indexes, build_s)) = rayon::join(
        || Timings::time(&mut read_s, read),
        move || {
            let (mut laps, mut build_s) = (laps, 0.0);
            let vertical = Frame::new(HEAD_AXIS_DOWN).expect("a unit axis");
            let indexes = rayon::join(
                || PlanarIndex::build(mesh, frame),
                || (!frame.dir.abs_diff_eq(HEAD_AXIS_DOWN, 1e-12)).then(|| PlanarIndex::build(mesh, vertical)),
            );
            laps.lap(&mut build_s);
            (indexes, build_s)
        },
    );
    (timings.read_gcode_s, timings.build_index_s) = (read_s, build_s);
    let mandrel = mandrel.map_err(|source| Error::Gcode { path: options.names.gcode.clone(), source })?;
    Ok((mandrel, indexes))
}
