//! `conformal project`: the projected points as CSV, in the mesh's own coordinates.

use super::args::ProjectArgs;
use super::cast::Caster;
use super::inputs::{parse_patterns, read_mesh};
use super::output::write_output;
use super::report::{Report, Timings};
use crate::Error;
use crate::mesh::{Frame, PlanarIndex};
use crate::pattern::Footprint;
use glam::DVec2;
use std::fmt::Write as _;
use std::time::Instant;

pub fn run(args: &ProjectArgs) -> Result<(), Error> {
    let started = Instant::now();
    let p = &args.projection;
    let patterns = parse_patterns(&p.pattern)?;
    let frame = Frame::new(p.direction)?;
    let mut t = Timings::default();
    let mesh = Timings::time(&mut t.read_mesh_s, || read_mesh(&p.mesh))?;
    let index = Timings::time(&mut t.build_index_s, || PlanarIndex::build(&mesh, frame));
    let (min, max) = index.footprint();
    let footprint = Footprint { min, max };
    let clock = Instant::now();
    let mut report =
        Report { triangles: mesh.triangles.len(), degenerate_triangles: mesh.degenerate_dropped, ..Report::default() };
    let mut csv = String::from("path,x,y,z,nx,ny,nz\n");
    let caster = Caster { index: &index, frame: &frame, footprint, shift: DVec2::ZERO, max_segment: p.max_segment };
    for pattern in &patterns {
        for run in &caster.cast(&[pattern], 0.0, &mut report)? {
            for hit in run {
                let (q, n) = (hit.point, hit.normal);
                let _ =
                    writeln!(csv, "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", report.paths, q.x, q.y, q.z, n.x, n.y, n.z);
            }
            report.paths += 1;
        }
        report.patterns.push(pattern.spec().to_string());
    }
    t.project_s = clock.elapsed().as_secs_f64();
    report.offset_source = "none";
    Timings::time(&mut t.write_s, || write_output(p.output.as_deref(), |w| w.write_all(csv.as_bytes())))?;
    t.total_s = started.elapsed().as_secs_f64();
    report.timings = t;
    if let Some(path) = &p.report {
        write_output(Some(path), |w| w.write_all(report.to_json().as_bytes()))?;
    }
    Ok(())
}
