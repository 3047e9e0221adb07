//! `conformal project`: the projected points as CSV, in the mesh's own coordinates.

use super::args::ProjectArgs;
use super::cast::Caster;
use super::inputs::{parse_patterns, read_mesh};
use super::output::write_output;
use super::report::{Laps, Report, Timings};
use crate::Error;
use crate::mesh::{Frame, PlanarIndex};
use crate::pattern::Footprint;
use glam::DVec2;
use std::fmt::Write as _;
use std::time::Instant;

pub fn run(args: &ProjectArgs) -> Result<(), Error> {
    let started = Instant::now();
    let mut laps = Laps::start();
    let p = &args.projection;
    let patterns = parse_patterns(&p.pattern)?;
    let frame = Frame::new(p.direction)?;
    let mut t = Timings::default();
    let mesh = read_mesh(&p.mesh)?;
    laps.lap(&mut t.read_mesh_s);
    let index = PlanarIndex::build(&mesh, frame);
    laps.lap(&mut t.build_index_s);
    let (min, max) = index.footprint();
    let footprint = Footprint { min, max };
    let mut report =
        Report { triangles: mesh.triangles.len(), degenerate_triangles: mesh.degenerate_dropped, ..Report::default() };
    let caster = Caster { index: &index, frame: &frame, footprint, shift: DVec2::ZERO, max_segment: p.max_segment };
    let mut runs = Vec::new();
    for pattern in &patterns {
        runs.extend(caster.cast(&[pattern], 0.0, &mut report)?);
        report.patterns.push(pattern.spec().to_string());
    }
    report.paths = runs.len();
    report.offset_source = "none";
    laps.lap(&mut t.project_s);
    // Formatting is writing: on a million points it took most of the time once counted as
    // projecting (0.6 s of the 0.65 s then reported).
    let mut csv = String::from("path,x,y,z,nx,ny,nz\n");
    for (path, run) in runs.iter().enumerate() {
        for hit in run {
            let (q, n) = (hit.point, hit.normal);
            let _ = writeln!(csv, "{path},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", q.x, q.y, q.z, n.x, n.y, n.z);
        }
    }
    write_output(p.output.as_deref(), |w| w.write_all(csv.as_bytes()))?;
    laps.lap(&mut t.write_s);
    t.total_s = started.elapsed().as_secs_f64();
    report.timings = t;
    if let Some(path) = &p.report {
        write_output(Some(path), |w| w.write_all(report.to_json().as_bytes()))?;
    }
    Ok(())
}
