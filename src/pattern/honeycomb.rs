//! Honeycombs, regular and re-entrant, as one construction (Gibson and Ashby's cell): struts of
//! length `strut` along the cell's vertical axis, legs of length `leg` at `angle` to the
//! horizontal. A positive angle gives the convex hexagon; a negative one leans the legs inwards,
//! the auxetic bow-tie of the paper.
//!
//! Zigzag rows of legs are joined by struts. Vertex (r, j) is the j-th corner of zigzag row r, so
//! cells that share a wall share its two vertices exactly, and each wall exists once.

use super::trails::Lattice;
use super::{Path2, PatternError, Spec};
use glam::DVec2;
use std::collections::{BTreeMap, BTreeSet};

#[derive(Debug, Clone, PartialEq)]
pub struct Honeycomb {
    pub strut: f64,
    pub leg: f64,
    /// Degrees from the horizontal; negative leans the legs in.
    pub angle_deg: f64,
    pub rows: Option<u32>,
    pub cols: Option<u32>,
    pub retrace: bool,
}

/// Far more cells than a print holds, and few enough to build in a moment.
const MAX_CELLS: u64 = 1_000_000;

impl Honeycomb {
    pub fn hexagonal(spec: &Spec) -> Result<Self, PatternError> {
        let cell = spec.positive("cell", "mm")?.unwrap_or_default();
        Self::checked(spec, cell, cell, 30.0)
    }

    pub fn reentrant(spec: &Spec) -> Result<Self, PatternError> {
        let cell = spec.positive("cell", "mm")?.unwrap_or_default();
        let strut = spec.positive("strut", "mm")?.unwrap_or(2.0 * cell);
        let leg = spec.positive("leg", "mm")?.unwrap_or(cell);
        let angle = spec.number("angle", "degrees, above 0 and below 90")?.unwrap_or_default();
        if !(angle > 0.0 && angle < 90.0) {
            return Err(spec.bad_value("angle", "degrees, above 0 and below 90"));
        }
        // The inward corners of a cell's top and bottom must not meet.
        let lean = leg * angle.to_radians().sin();
        if strut <= 2.0 * lean {
            return Err(spec.invalid(format!(
                "with leg {leg} mm at {angle}°, the strut must be longer than 2 × leg × sin(angle) = {:.3} mm, or the cell's inward corners cross (strut is {strut} mm)",
                2.0 * lean
            )));
        }
        Self::checked(spec, strut, leg, -angle)
    }

    fn checked(spec: &Spec, strut: f64, leg: f64, angle_deg: f64) -> Result<Self, PatternError> {
        let rows = spec.whole("rows", 1..=10_000)?;
        let cols = spec.whole("cols", 1..=10_000)?;
        if let (Some(r), Some(c)) = (rows, cols)
            && r as u64 * c as u64 > MAX_CELLS
        {
            return Err(spec.invalid(format!("{r} × {c} cells are more than the {MAX_CELLS} this tool draws")));
        }
        Ok(Honeycomb { strut, leg, angle_deg, rows, cols, retrace: spec.flag("retrace")?.unwrap_or(false) })
    }

    /// Horizontal run and vertical rise of one leg.
    fn leg_vector(&self) -> DVec2 {
        let a = self.angle_deg.to_radians();
        DVec2::new(self.leg * a.cos(), self.leg * a.sin())
    }

    /// The cells' walls as paths; counts not given fill `area`.
    pub fn paths(&self, area: DVec2) -> Result<Vec<Path2>, PatternError> {
        let DVec2 { x: run, y: rise } = self.leg_vector();
        let pitch = self.strut + rise;
        let fill = |given: Option<u32>, room: f64, unit: f64| {
            given.map_or_else(|| (room / unit).floor().clamp(1.0, 10_000.0) as u64, u64::from)
        };
        let cols = fill(self.cols, area.x - run, 2.0 * run);
        let rows = fill(self.rows, area.y - rise.abs(), pitch);
        if rows * cols > MAX_CELLS {
            return Err(PatternError::Invalid {
                pattern: "honeycomb".into(),
                problem: format!(
                    "{rows} × {cols} cells of this size fill the footprint, more than the {MAX_CELLS} this tool draws; give larger cells or rows and cols"
                ),
            });
        }
        let corner = |r: i64, j: i64| {
            let up = (j + r).rem_euclid(2) as f64;
            DVec2::new(j as f64 * run, r as f64 * pitch + up * rise)
        };
        let mut index: BTreeMap<(i64, i64), usize> = BTreeMap::new();
        let mut walls: BTreeSet<[usize; 2]> = BTreeSet::new();
        for r in 0..rows as i64 {
            for c in 0..cols as i64 {
                // The cell's struts stand at j0 and j0 + 2, where row r's zigzag is at its upper corner.
                let j0 = 2 * c + 1 - r.rem_euclid(2);
                let ring = [(r, j0), (r, j0 + 1), (r, j0 + 2), (r + 1, j0 + 2), (r + 1, j0 + 1), (r + 1, j0)];
                let ids: Vec<usize> = ring
                    .iter()
                    .map(|&key| {
                        let next = index.len();
                        *index.entry(key).or_insert(next)
                    })
                    .collect();
                for k in 0..6 {
                    let (a, b) = (ids[k], ids[(k + 1) % 6]);
                    walls.insert([a.min(b), a.max(b)]);
                }
            }
        }
        // Vertices in key order, so the trails pair odd corners along their zigzag rows.
        let mut vertices = vec![DVec2::ZERO; index.len()];
        let mut renumber = vec![0; index.len()];
        for (order, (&(r, j), &id)) in index.iter().enumerate() {
            vertices[order] = corner(r, j);
            renumber[id] = order;
        }
        let walls = walls.into_iter().map(|[a, b]| [renumber[a], renumber[b]]).collect();
        Ok(Lattice { vertices, walls }.trails(self.retrace))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn lattice(angle_deg: f64, strut: f64, rows: u32, cols: u32, retrace: bool) -> Vec<Path2> {
        let comb = Honeycomb { strut, leg: 1.0, angle_deg, rows: Some(rows), cols: Some(cols), retrace };
        comb.paths(DVec2::ZERO).unwrap()
    }

    fn key(p: DVec2) -> (i64, i64) {
        ((p.x * 1e6).round() as i64, (p.y * 1e6).round() as i64)
    }

    fn walls(paths: &[Path2]) -> Vec<((i64, i64), (i64, i64))> {
        let mut all = Vec::new();
        for p in paths {
            for w in p.windows(2) {
                let (a, b) = (key(w[0]), key(w[1]));
                all.push((a.min(b), a.max(b)));
            }
        }
        all
    }

    #[test]
    fn every_wall_once_in_the_fewest_paths() {
        for (angle, strut) in [(30.0, 1.0), (-30.0, 2.0)] {
            for (rows, cols) in [(1, 1), (2, 3), (5, 4)] {
                let paths = lattice(angle, strut, rows, cols, false);
                let all = walls(&paths);
                let unique: HashSet<_> = all.iter().copied().collect();
                assert_eq!(all.len(), unique.len(), "a wall twice");
                // Euler's bound: one path per pair of odd-degree corners.
                let mut degree: std::collections::HashMap<(i64, i64), usize> = Default::default();
                for (a, b) in &unique {
                    *degree.entry(*a).or_default() += 1;
                    *degree.entry(*b).or_default() += 1;
                }
                let odd = degree.values().filter(|d| *d % 2 == 1).count();
                assert_eq!(paths.len(), (odd / 2).max(1), "{rows}×{cols} at {angle}°");
                // Neighbours share walls: by Euler's formula for the plane, V − E + (cells + 1) = 2.
                let cells = (rows * cols) as usize;
                assert_eq!(unique.len(), degree.len() + cells - 1, "{rows}×{cols} at {angle}°");
            }
        }
    }

    #[test]
    fn retrace_gives_one_path_over_every_wall() {
        let once = walls(&lattice(30.0, 1.0, 4, 4, false));
        let paths = lattice(30.0, 1.0, 4, 4, true);
        assert_eq!(paths.len(), 1);
        let all = walls(&paths);
        let unique: HashSet<_> = all.iter().copied().collect();
        assert_eq!(unique, once.into_iter().collect::<HashSet<_>>());
        assert!(all.len() > unique.len(), "some walls are printed twice");
        for w in paths[0].windows(2) {
            assert!((w[0].distance(w[1]) - 1.0).abs() < 1e-12, "every step is a wall");
        }
    }

    #[test]
    fn reentrant_needs_struts_longer_than_the_legs_lean() {
        let mut spec = Spec::parse("reentrant:strut=0.9,leg=1,angle=30").unwrap();
        super::super::catalog::kind("reentrant").unwrap().complete(&mut spec).unwrap();
        let err = Honeycomb::reentrant(&spec).unwrap_err().to_string();
        assert!(err.contains("must be longer than"), "{err}");
    }
}
