//! The job on a part that is already on the bed: no mandrel G-code, but a printer's own start
//! and end code around the pattern, which is laid as the filter lays it.

use super::Job;
use crate::Error;
use crate::gcode::mandrel::Bed;
use crate::gcode::printer::PrintFrame;
use crate::mesh::Mesh;
use crate::pattern::Pattern;
use crate::Options;
use glam::DVec3;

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
    /// let job = conformal::Job::on_part(&frame, &mesh, &patterns, &options).unwrap();
    /// let mut file = Vec::new();
    /// job.write_print(&frame, &mut file).unwrap();
    /// let file = String::from_utf8(file).unwrap();
    /// assert!(file.starts_with(";FLAVOR:Marlin\n;TIME:") && file.contains("\nG28\n") && file.contains("\n;LAYER:0\n"));
    /// assert!(file.ends_with("M84\nM82 ;absolute extrusion mode\nM104 S0\n;End of Gcode\n"));
    /// ```
    pub fn on_part(frame: &PrintFrame, mesh: &Mesh, patterns: &[Pattern], options: &Options) -> Result<Job, Error> {
        if options.offset.is_none() && !options.mesh_on_bed {
            return Err(Error::Usage("a part already on the bed has no walls to find it from: give its --offset".into()));
        }
        if patterns.is_empty() {
            return Err(Error::Usage("give at least one --pattern SPEC (`conformal patterns` lists them)".into()));
        }
        let bed = options.bed.map(|size| Bed::new(size.to_array(), false, "--bed")).or(frame.mandrel.bed());
        if let (Some(bed), Some(offset), Some(bounds)) = (bed, options.offset, mesh.bounds()) {
            let (lo, hi) = (bounds.min + offset, bounds.max + offset);
            if !bed.contains(lo) || !bed.contains(hi) {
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
