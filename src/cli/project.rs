//! `conformal project`: the projected points as CSV, in the mesh's own coordinates.

use super::args::ProjectArgs;
use super::inputs::{parse_patterns, read_mesh};
use super::output::write_output;
use crate::Error;
use crate::fixed::push_fixed;
use crate::job::report::Laps;
use crate::job::{Options, Points};
use crate::mesh::{Frame, Hit};
use rayon::prelude::*;
use std::time::Instant;

pub fn run(args: &ProjectArgs) -> Result<(), Error> {
    let started = Instant::now();
    let mut laps = Laps::start();
    let p = &args.projection;
    let patterns = parse_patterns(&p.pattern)?;
    Frame::new(p.direction)?;
    let mut read_mesh_s = 0.0;
    let mesh = read_mesh(&p.mesh, p.object.as_deref())?.mesh;
    laps.lap(&mut read_mesh_s);
    let options = Options { direction: p.direction, max_segment: p.max_segment, ..Options::default() };
    let Points { runs, mut report } = Points::cast(&mesh, &patterns, &options)?;
    report.timings.read_mesh_s = read_mesh_s;
    laps = Laps::start();
    // Formatting is writing: on a million points it takes more than the projecting. A run's
    // points are formatted a block at a time on every core, by integers rather than std's exact
    // formatting, and written in order.
    let blocks: Vec<String> = runs
        .iter()
        .enumerate()
        .flat_map(|(path, run)| run.chunks(CSV_BLOCK).map(move |hits| (path, hits)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(path, hits)| csv_rows(path, hits))
        .collect();
    write_output(p.output.as_deref(), |w| {
        w.write_all(b"path,x,y,z,nx,ny,nz\n")?;
        blocks.iter().try_for_each(|block| w.write_all(block.as_bytes()))
    })?;
    let t = &mut report.timings;
    laps.lap(&mut t.write_s);
    t.total_s = started.elapsed().as_secs_f64();
    if let Some(path) = &p.report {
        write_output(Some(path), |w| w.write_all(report.to_json().as_bytes()))?;
    }
    Ok(())
}

/// Points formatted together: a block is about 4 MB of text.
const CSV_BLOCK: usize = 1 << 16;

/// The CSV rows of `hits`, all on path `path`: x,y,z and the normal with 6 decimals each.
fn csv_rows(path: usize, hits: &[Hit]) -> String {
    let mut csv = String::with_capacity(hits.len() * 64);
    let mut number = itoa::Buffer::new();
    let path = number.format(path);
    for hit in hits {
        csv.push_str(path);
        for value in [hit.point.to_array(), hit.normal.as_dvec3().to_array()].as_flattened() {
            csv.push(',');
            push_fixed(&mut csv, *value, 6);
        }
        csv.push('\n');
    }
    csv
}
