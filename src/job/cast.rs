//! Placing patterns over the footprint and casting them onto the mesh, for both jobs.

use super::report::Report;
use crate::Error;
use crate::mesh::{Frame, Hit, PlanarIndex};
use crate::pattern::{Footprint, Pattern};
use crate::projection::project;
use glam::DVec2;

/// The runs of `patterns`, turned `turn_deg`, in mesh coordinates. The patterns are placed in the
/// plane coordinates of `footprint`, which sit `shift` from the mesh's own (the bed offset).
pub struct Caster<'a> {
    pub index: &'a PlanarIndex,
    pub frame: &'a Frame,
    pub footprint: Footprint,
    pub shift: DVec2,
    pub max_segment: f64,
    /// The plane coordinates are the bed's (the filter's, where the user typed the pattern's
    /// place in them), not the mesh's own: a miss is told in them.
    pub on_bed: bool,
}

impl Caster<'_> {
    pub fn cast(&self, patterns: &[&Pattern], turn_deg: f64, report: &mut Report) -> Result<Vec<Vec<Hit>>, Error> {
        let mut runs = Vec::new();
        for pattern in patterns {
            let spec = || pattern.spec().to_string();
            let mut paths = pattern
                .paths(&self.footprint, self.frame, turn_deg)
                .map_err(|source| Error::Pattern { spec: spec(), source })?;
            paths.iter_mut().flatten().for_each(|q| *q -= self.shift);
            let projection = project(&paths, self.index, self.max_segment)
                .map_err(|source| if self.on_bed { source.on_bed(self.shift) } else { source })
                .map_err(|source| Error::Projection { spec: spec(), source: Box::new(source) })?;
            report.points += projection.points;
            report.missed += projection.missed;
            runs.extend(projection.runs);
        }
        Ok(runs)
    }
}
