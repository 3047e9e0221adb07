//! The job on a part that is already on the bed: no mandrel G-code, but a printer's own start
//! and end code around the pattern, which is laid as the filter lays it.

use super::Job;
use super::report::{OffsetSource, RegistrationReport};
use crate::Error;
use crate::Options;
use crate::gcode::printer::PrintFrame;
use crate::mesh::register::{RegisterOptions, register};
use crate::mesh::{Frame, Mesh, PlanarIndex};
use crate::pattern::Pattern;
use glam::DVec3;

/// Where the part lies on the bed.
#[derive(Debug, Clone, PartialEq)]
pub enum OnBed {
    /// At `Options::offset`, turned this many degrees about Z (counter-clockwise from above,
    /// around the mesh's origin) first: a jig's known place.
    Turned(f64),
    /// Where its top goes through these points, touched on it in bed coordinates.
    Probed { probes: Vec<DVec3>, fit: RegisterOptions },
}

impl Job {
    /// Works out the pattern's layers on a part placed at `options.offset` (which must be given,
    /// unless the mesh is in the bed's coordinates already: there are no walls to find it from),
    /// inside `frame`, the printer's start and end code. The
    /// casting, the head checks, the stacking, the ordering and the emission are the filter's.
    ///
    /// ```
    /// # use conformal::gcode::printer::{Definition, Printer, frame::Clock};
    /// # let files = [("fdmprinter", r#"{"name": "FFF", "settings": {"m": {"children": {
    /// #     "machine_extruder_count": {"default_value": 1}, "machine_gcode_flavor": {"default_value": "RepRap (Marlin/Sprinter)"},
    /// #     "machine_heated_bed": {"default_value": true}, "material_bed_temperature_layer_0": {"default_value": 60},
    /// #     "material_print_temperature_layer_0": {"default_value": 215}, "layer_height": {"default_value": 0.2},
    /// #     "retraction_amount": {"default_value": 5}, "retraction_speed": {"default_value": 40},
    /// #     "machine_start_gcode": {"default_value": "G28"}, "machine_end_gcode": {"default_value": "M84"}}}},
    /// #     "metadata": {"machine_extruder_trains": {"0": "fdmextruder"}}}"#), ("fdmextruder", r#"{"name": "E"}"#)];
    /// # let lookup = |id: &str| files.iter().find(|f| f.0 == id).map(|f| Definition { origin: id.into(), text: f.1.into() });
    /// let printer = Printer::from_cura("fdmprinter", &lookup).unwrap();
    /// let frame = printer.frame(0, &Clock::default()).unwrap();
    /// let root = env!("CARGO_MANIFEST_DIR");
    /// let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
    /// let patterns = [conformal::pattern::Pattern::parse("hilbert:order=3,size=12").unwrap()];
    /// let options = conformal::Options { offset: Some(glam::DVec3::new(117.5, 117.5, 0.0)), ..Default::default() };
    /// let job = conformal::Job::on_part(&frame, &mesh, &patterns, &options, &conformal::job::OnBed::Turned(0.0)).unwrap();
    /// let mut file = Vec::new();
    /// job.write_print(&frame, &mut file).unwrap();
    /// let file = String::from_utf8(file).unwrap();
    /// assert!(file.starts_with(";FLAVOR:Marlin\n;TIME:") && file.contains("\nG28\n") && file.contains("\n;LAYER:0\n"));
    /// assert!(file.ends_with("M84\nM82 ;absolute extrusion mode\nM104 S0\n;End of Gcode\n"));
    /// ```
    pub fn on_part(
        frame: &PrintFrame,
        mesh: &Mesh,
        patterns: &[Pattern],
        options: &Options,
        placed: &OnBed,
    ) -> Result<Job, Error> {
        if patterns.is_empty() {
            return Err(Error::Usage("give at least one --pattern SPEC (`conformal patterns` lists them)".into()));
        }
        let (turn_deg, registration, options) = match placed {
            OnBed::Turned(deg) => {
                if options.offset.is_none() && !options.mesh_on_bed {
                    return Err(Error::Usage(
                        "a part already on the bed has no walls to find it from: give its --offset, or --register PROBES".into(),
                    ));
                }
                (*deg, None, options.clone())
            }
            OnBed::Probed { probes, fit } => {
                let down = PlanarIndex::build(mesh, Frame::new(DVec3::NEG_Z).expect("a unit axis"));
                let found = register(&down, probes, fit)
                    .map_err(|source| Error::Register { path: options.names.probes.clone(), source })?;
                let report = RegistrationReport {
                    probes: probes.len(),
                    residual_mm: found.residual_mm,
                    worst_probe: found.worst.0 + 1,
                    worst_mm: found.worst.1,
                    misfits_mm: found.misfits.clone(),
                    shift_sd_mm: found.shift_sd_mm,
                    turn_sd_deg: found.turn_sd_deg,
                };
                let options = Options { offset: Some(found.pose.offset), ..options.clone() };
                (found.pose.turn_deg, Some(report), options)
            }
        };
        let turned;
        let mesh = if turn_deg == 0.0 {
            mesh
        } else {
            turned = mesh.turned(turn_deg);
            &turned
        };
        let mut job = Self::placed_on_part(frame, mesh, patterns, &options)?;
        job.report.turn_deg = Some(turn_deg);
        if registration.is_some() {
            job.report.offset_source = OffsetSource::Registered;
        }
        job.report.registration = registration;
        Ok(job)
    }

    /// The job on the part as `options.offset` places the mesh, checked inside the bed.
    fn placed_on_part(frame: &PrintFrame, mesh: &Mesh, patterns: &[Pattern], options: &Options) -> Result<Job, Error> {
        if let (Some(bed), Some(offset), Some(bounds)) =
            (super::bed(options, &frame.mandrel), options.offset, mesh.bounds())
        {
            let (lo, hi) = (bounds.min + offset, bounds.max + offset);
            // A tenth of a millimetre's slack: a fitted height is within the probes' noise of
            // the bed.
            if !bed.contains_within(lo, 0.1) || !bed.contains_within(hi, 0.1) {
                return Err(Error::PartOutsideBed { lo: lo.to_array(), hi: hi.to_array(), bed });
            }
        }
        Self::work(frame.text.as_bytes(), || Ok(frame.mandrel.clone()), mesh, patterns, options)
    }

    /// Writes the print file: the frame's header with the print's figures, its start code, the
    /// pattern's layers and its end code. A refused job writes nothing.
    pub fn write_print(&self, frame: &PrintFrame, out: &mut (impl std::io::Write + ?Sized)) -> Result<(), Error> {
        let mut body = Vec::with_capacity(frame.text.len() + (1 << 16));
        self.write_to(frame.text.as_bytes(), &mut body)?;
        let report = self.report();
        let points = || self.layers().iter().flat_map(|l| l.paths.iter().flatten());
        let lo = points().fold(DVec3::INFINITY, |m, p| m.min(*p));
        let hi = points().fold(DVec3::NEG_INFINITY, |m, p| m.max(*p));
        let extent = lo.is_finite().then_some((lo, hi));
        let seconds = report.print_time_s.unwrap_or(0.0);
        let header = frame.header(seconds, report.filament_mm.unwrap_or(0.0), extent);
        let io = |source| Error::Io { path: "the print file".into(), source };
        out.write_all(header.as_bytes()).map_err(io)?;
        out.write_all(&body[frame.header_end..]).map_err(io)
    }
}
