//! The projected points alone, in the mesh's own coordinates: what `conformal project` writes.

use super::report::{Laps, OffsetSource, Report};
use super::{Caster, Options};
use crate::Error;
use crate::mesh::{Frame, Hit, Mesh, PlanarIndex};
use crate::pattern::{Footprint, Pattern};
use glam::DVec2;

/// The patterns cast onto a mesh with no mandrel: each continuous run of hits, and the report.
///
/// ```
/// # let root = env!("CARGO_MANIFEST_DIR");
/// let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
/// let patterns = [conformal::pattern::Pattern::parse("zigzag:spacing=2,width=10,height=10").unwrap()];
/// let points = conformal::job::Points::cast(&mesh, &patterns, &conformal::Options::default()).unwrap();
/// assert_eq!((points.runs.len(), points.report.missed), (1, 0));
/// // Straight down, every hit lies under its ray, on the saddle's top.
/// assert!(points.runs[0].iter().all(|hit| hit.point.z > 5.9 && hit.point.z < 14.1));
/// ```
pub struct Points {
    pub runs: Vec<Vec<Hit>>,
    pub report: Report,
}

impl Points {
    /// Casts each of `patterns` in turn along `options.direction`, placed over the mesh's own
    /// footprint, subdivided to `options.max_segment`.
    pub fn cast(mesh: &Mesh, patterns: &[Pattern], options: &Options) -> Result<Self, Error> {
        let frame = Frame::new(options.direction)?;
        let mut report = Report {
            triangles: mesh.triangles.len(),
            degenerate_triangles: mesh.degenerate_dropped,
            ..Report::default()
        };
        let mut laps = Laps::start();
        let index = PlanarIndex::build(mesh, frame);
        laps.lap(&mut report.timings.build_index_s);
        let (min, max) = index.footprint();
        let footprint = Footprint { min, max };
        let max_segment = options.max_segment;
        let caster = Caster { index: &index, frame: &frame, footprint, shift: DVec2::ZERO, max_segment, on_bed: false };
        let mut runs = Vec::new();
        for pattern in patterns {
            runs.extend(caster.cast(&[pattern], 0.0, &mut report)?);
            report.patterns.push(pattern.spec().to_string());
        }
        report.paths = runs.len();
        report.offset_source = OffsetSource::None;
        laps.lap(&mut report.timings.project_s);
        Ok(Points { runs, report })
    }
}
