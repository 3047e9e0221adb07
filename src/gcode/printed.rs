//! The mandrel as printed: stair-stepped, not the smooth STL. Its extrusions, read back from its
//! own G-code, say how high printed plastic stands at each point: the top of the highest bead
//! there, which is where the nozzle ran when it laid it.

use super::machine::{self, Move};
use super::mandrel::LayerSpan;
use crate::whole_numbers::{first_after, first_at_or_after};
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// The highest printed bead top over a grid of the bed, within a box of interest.
pub struct PrintedTop {
    grid: Grid,
    top: Vec<f32>,
}

/// Where the cells lie: `nx` by `ny` of them, `cell` mm square, from `origin`.
#[derive(Clone, Copy)]
struct Grid {
    origin: DVec2,
    cell: f64,
    /// Cells per mm: rows and columns are found by multiplying, not dividing, on every row.
    per_mm: f64,
    nx: usize,
    ny: usize,
}

/// Fine enough to see every bead's edge, coarse enough for a big box.
const CELL_MM: f64 = 0.05;
const MAX_CELLS: usize = 16_000_000;

impl PrintedTop {
    /// Rasterises every extrusion of the layers ending between `z_lo` and `z_hi` that passes
    /// within `box_lo..box_hi` (bed XY), each bead `line_width` wide. Only those layers are read
    /// again: a bead far below the surface under the pattern is covered by the ones above it.
    ///
    /// The grid's rows are shared out in one band a core, each band drawing every layer's beads
    /// into its own rows: each core reads the layers again, which costs less than the rows it
    /// leaves to the other (a tall print's hundreds of layers under a big pattern were drawn on
    /// one core, once the grid was too big for a second copy of it).
    pub fn read(
        file: &[u8],
        layers: &[LayerSpan],
        (z_lo, z_hi): (f64, f64),
        box_lo: DVec2,
        box_hi: DVec2,
        line_width: f64,
    ) -> Self {
        let size = box_hi - box_lo;
        let cell = CELL_MM.max((size.x * size.y / MAX_CELLS as f64).sqrt());
        let (nx, ny) = (((size.x / cell).ceil() as usize).max(1), ((size.y / cell).ceil() as usize).max(1));
        let grid = Grid { origin: box_lo, cell, per_mm: 1.0 / cell, nx, ny };
        let in_range: Vec<&LayerSpan> = layers.iter().filter(|l| l.z >= z_lo && l.z <= z_hi).collect();
        let layers = distinct(file, &in_range);
        let mut top = vec![f32::NEG_INFINITY; nx * ny];
        let rows_a_band = ny.div_ceil(rayon::current_num_threads().max(1));
        top.par_chunks_mut(rows_a_band * nx).enumerate().for_each(|(k, cells)| {
            let first = k * rows_a_band;
            let mut band = Band { grid, rows: first..first + cells.len() / nx, top: cells };
            for layer in &layers {
                band.draw_layer(file, layer, line_width / 2.0, box_lo, box_hi);
            }
        });
        PrintedTop { grid, top }
    }

    /// The printed top at bed point `p`, if plastic was laid there.
    pub fn at(&self, p: DVec2) -> Option<f64> {
        let g = &self.grid;
        let rel = (p - g.origin) * g.per_mm;
        if rel.x < 0.0 || rel.y < 0.0 {
            return None;
        }
        let (cx, cy) = (rel.x as usize, rel.y as usize);
        if cx >= g.nx || cy >= g.ny {
            return None;
        }
        let top = self.top[cy * g.nx + cx];
        top.is_finite().then_some(top as f64)
    }
}

/// The cells of some of the grid's rows, one core's share of the drawing.
struct Band<'a> {
    grid: Grid,
    rows: std::ops::Range<usize>,
    /// The rows' cells, row after row.
    top: &'a mut [f32],
}

impl Band<'_> {
    fn draw_layer(&mut self, file: &[u8], layer: &LayerSpan, half: f64, box_lo: DVec2, box_hi: DVec2) {
        for step in machine::moves(&file[layer.bytes.clone()], layer.start).filter(Move::lays_bead) {
            for [from, to] in step.segments() {
                self.bead(from, to, half, box_lo, box_hi);
            }
        }
    }

    /// Marks the band's cells whose centres a bead covers: row by row, the bead (a capsule
    /// around the segment) meets each row's centre line in one interval.
    fn bead(&mut self, a: DVec3, b: DVec3, half: f64, box_lo: DVec2, box_hi: DVec2) {
        let (a2, b2) = (a.truncate(), b.truncate());
        let lo = a2.min(b2) - DVec2::splat(half);
        let hi = a2.max(b2) + DVec2::splat(half);
        if hi.x < box_lo.x || hi.y < box_lo.y || lo.x > box_hi.x || lo.y > box_hi.y {
            return;
        }
        let g = self.grid;
        // A bead asks for three of these on every row of cells it covers.
        let row = |v: f64| first_at_or_after((v - g.origin.y) * g.per_mm - 0.5);
        let (y0, y1) = (row(lo.y).max(self.rows.start), row(hi.y).min(self.rows.end));
        if y0 >= y1 {
            return;
        }
        let z = a.z.max(b.z) as f32;
        let capsule = Capsule::new(a2, b2, half);
        for cy in y0..y1 {
            let y = g.origin.y + (cy as f64 + 0.5) * g.cell;
            let Some((x_lo, x_hi)) = capsule.row(y) else { continue };
            let column = |v: f64| (v - g.origin.x) * g.per_mm - 0.5;
            let (x0, x1) = (first_at_or_after(column(x_lo)), first_after(column(x_hi)));
            let row = (cy - self.rows.start) * g.nx;
            for cx in x0..x1.min(g.nx) {
                let slot = &mut self.top[row + cx];
                *slot = slot.max(z);
            }
        }
    }
}

/// The layers less those byte for byte like one before them (past their marker), from the same
/// place at the same height: they add nothing to the highest top. Layers are told apart by
/// height, start and length first; those alike in all three are compared byte for byte, with
/// the first of their kind on every core (a file that repeats its layers repeats most of them).
fn distinct<'l>(file: &[u8], layers: &[&'l LayerSpan]) -> Vec<&'l LayerSpan> {
    type Alike = (u64, [u64; 3], usize);
    let body = |layer: &LayerSpan| {
        let bytes = &file[layer.bytes.clone()];
        memchr::memchr(b'\n', bytes).map_or(bytes, |i| &bytes[i..])
    };
    let bodies: Vec<&[u8]> = layers.iter().map(|l| body(l)).collect();
    let keys: Vec<Alike> = layers
        .iter()
        .zip(&bodies)
        .map(|(l, b)| (l.z.to_bits(), l.start.position.to_array().map(f64::to_bits), b.len()))
        .collect();
    let mut first_of: HashMap<Alike, usize> = HashMap::new();
    let firsts: Vec<usize> = keys.iter().enumerate().map(|(i, key)| *first_of.entry(*key).or_insert(i)).collect();
    let repeats_first: Vec<bool> =
        (0..layers.len()).into_par_iter().map(|i| firsts[i] != i && bodies[i] == bodies[firsts[i]]).collect();
    let mut seen: HashMap<Alike, Vec<&[u8]>> = HashMap::new();
    let mut kept = Vec::new();
    for (i, layer) in layers.iter().enumerate() {
        if repeats_first[i] {
            continue;
        }
        let alike = seen.entry(keys[i]).or_default();
        if !alike.contains(&bodies[i]) {
            alike.push(bodies[i]);
            kept.push(*layer);
        }
    }
    kept
}

/// A bead's outline, the capsule of radius `half` around a segment, with its lines' slopes
/// worked out once: a bead crosses up to hundreds of rows of cells, and four divisions a row
/// were the most of the printed-top pass.
struct Capsule {
    ends: [DVec2; 2],
    half: f64,
    /// Within `half` of the segment's line, and between its ends.
    band: Strip,
    between: Strip,
}

/// Where the row at height y crosses a strip: from `x0 + (y - y0) · slope + lo` to `… + hi`; or,
/// for a strip along the rows, everywhere or nowhere, as `lo <= (y - y0) · slope <= hi`.
enum Strip {
    Slanted { y0: f64, x0: f64, slope: f64, lo: f64, hi: f64 },
    Level { y0: f64, slope: f64, lo: f64, hi: f64 },
}

impl Strip {
    fn row(&self, y: f64) -> Option<(f64, f64)> {
        match *self {
            Strip::Slanted { y0, x0, slope, lo, hi } => {
                let x = x0 + (y - y0) * slope;
                Some((x + lo, x + hi))
            }
            Strip::Level { y0, slope, lo, hi } => {
                let v = (y - y0) * slope;
                (lo <= v && v <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY))
            }
        }
    }
}

impl Capsule {
    fn new(a: DVec2, b: DVec2, half: f64) -> Self {
        let d = b - a;
        let len = d.length();
        let n = if len > 0.0 { d / len } else { DVec2::X };
        // Within `half` of the line: |(x - a.x) n.y - (y - a.y) n.x| <= half.
        let band = if n.y.abs() > 1e-12 {
            let w = half / n.y.abs();
            Strip::Slanted { y0: a.y, x0: a.x, slope: n.x / n.y, lo: -w, hi: w }
        } else {
            Strip::Level { y0: a.y, slope: n.x, lo: -half, hi: half }
        };
        // Between the ends: 0 <= (x - a.x) d.x + (y - a.y) d.y <= |d|² (nowhere for a point:
        // its ends' circles are the whole bead).
        let between = if len == 0.0 {
            Strip::Level { y0: 0.0, slope: 0.0, lo: 1.0, hi: 0.0 }
        } else if d.x.abs() > 1e-12 {
            let reach = len * len / d.x;
            Strip::Slanted { y0: a.y, x0: a.x, slope: -d.y / d.x, lo: reach.min(0.0), hi: reach.max(0.0) }
        } else {
            Strip::Level { y0: a.y, slope: d.y, lo: 0.0, hi: len * len }
        };
        Capsule { ends: [a, b], half, band, between }
    }

    /// Where the capsule meets the line at height `y`: the ends' circles and the body between.
    fn row(&self, y: f64) -> Option<(f64, f64)> {
        let mut span: Option<(f64, f64)> = None;
        let mut join = |lo: f64, hi: f64| {
            if lo <= hi {
                span = Some(span.map_or((lo, hi), |(l, h)| (l.min(lo), h.max(hi))));
            }
        };
        for end in self.ends {
            let dy = y - end.y;
            if dy.abs() <= self.half {
                let s = (self.half * self.half - dy * dy).sqrt();
                join(end.x - s, end.x + s);
            }
        }
        if let (Some((band_lo, band_hi)), Some((t_lo, t_hi))) = (self.band.row(y), self.between.row(y)) {
            join(band_lo.max(t_lo), band_hi.min(t_hi));
        }
        span
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bead_covers_the_cells_within_half_its_width() {
        let file = b";LAYER:0\nG0 X10 Y10 Z0.2\nG1 X20 Y15 E1\n;TIME_ELAPSED:1\n;LAYER:1\nG0 X10 Y10 Z0.4\nG1 X12 Y10 E2\n;TIME_ELAPSED:2\n";
        let mandrel = crate::gcode::Mandrel::read(file).unwrap();
        let printed = PrintedTop::read(file, &mandrel.layer_spans, (0.0, 1.0), DVec2::ZERO, DVec2::splat(30.0), 0.4);
        // On the first bead's axis, 0.19 mm off it, and 0.21 mm off it.
        let axis = DVec2::new(15.0, 12.5);
        let across = DVec2::new(-0.5, 1.0).normalize();
        assert_eq!(printed.at(axis), Some(0.2f32 as f64));
        assert_eq!(printed.at(axis + across * 0.17), Some(0.2f32 as f64));
        assert_eq!(printed.at(axis + across * 0.26), None);
        assert_eq!(printed.at(DVec2::new(11.0, 10.0)), Some(0.4f32 as f64), "the higher bead on top");
        assert_eq!(printed.at(DVec2::new(25.0, 25.0)), None);
    }

    /// However many cores share out the rows, the tops are the ones a single band draws, and a
    /// real slice's beads cross the bands' edges.
    #[test]
    fn bands_of_rows_draw_what_one_band_draws() {
        let file = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.gcode")).unwrap();
        let mandrel = crate::gcode::Mandrel::read(&file).unwrap();
        let (lo, hi) = mandrel.outer_walls.bounds.unwrap();
        let draw = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let printed = pool.install(|| {
                PrintedTop::read(&file, &mandrel.layer_spans, (0.0, 100.0), lo.truncate(), hi.truncate(), 0.4)
            });
            printed.top
        };
        let one = draw(1);
        assert!(one.iter().filter(|t| t.is_finite()).count() > one.len() / 2, "the part covers its box");
        for threads in [2, 3, 7] {
            assert!(draw(threads) == one, "{threads} bands");
        }
    }
}
