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
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    top: Vec<f32>,
}

/// Fine enough to see every bead's edge, coarse enough for a big box.
const CELL_MM: f64 = 0.05;
const MAX_CELLS: usize = 16_000_000;

impl PrintedTop {
    /// Rasterises every extrusion of the layers ending between `z_lo` and `z_hi` that passes
    /// within `box_lo..box_hi` (bed XY), each bead `line_width` wide. Only those layers are read
    /// again: a bead far below the surface under the pattern is covered by the ones above it.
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
        let empty = || PrintedTop { origin: box_lo, cell, nx, ny, top: vec![f32::NEG_INFINITY; nx * ny] };
        let in_range: Vec<&LayerSpan> = layers.iter().filter(|l| l.z >= z_lo && l.z <= z_hi).collect();
        let layers = distinct(file, &in_range);
        let draw = |layers: &[&LayerSpan]| {
            let mut printed = empty();
            for layer in layers {
                printed.draw_layer(file, layer, line_width / 2.0, box_lo, box_hi);
            }
            printed
        };
        // Two halves of the layers on two cores, each into its own grid, when a second grid is
        // small; the higher top of the two is the same whichever bead was drawn first.
        if nx * ny > MAX_CELLS / 4 || layers.len() < 4 {
            return draw(&layers);
        }
        let (first, second) = layers.split_at(layers.len() / 2);
        let (mut printed, other) = rayon::join(|| draw(first), || draw(second));
        printed.top.iter_mut().zip(other.top).for_each(|(top, other)| *top = top.max(other));
        printed
    }

    fn draw_layer(&mut self, file: &[u8], layer: &LayerSpan, half: f64, box_lo: DVec2, box_hi: DVec2) {
        for step in machine::moves(&file[layer.bytes.clone()], layer.start).filter(Move::lays_bead) {
            for [from, to] in step.segments() {
                self.bead(from, to, half, box_lo, box_hi);
            }
        }
    }

    /// Marks the cells whose centres a bead covers: row by row, the bead (a capsule around the
    /// segment) meets each row's centre line in one interval.
    fn bead(&mut self, a: DVec3, b: DVec3, half: f64, box_lo: DVec2, box_hi: DVec2) {
        let (a2, b2) = (a.truncate(), b.truncate());
        let lo = a2.min(b2) - DVec2::splat(half);
        let hi = a2.max(b2) + DVec2::splat(half);
        if hi.x < box_lo.x || hi.y < box_lo.y || lo.x > box_hi.x || lo.y > box_hi.y {
            return;
        }
        let z = a.z.max(b.z) as f32;
        // A bead asks for three of these on every row of cells it covers.
        let row = |v: f64| first_at_or_after((v - self.origin.y) / self.cell - 0.5);
        let (y0, y1) = (row(lo.y), row(hi.y).min(self.ny));
        let d = b2 - a2;
        for cy in y0..y1 {
            let y = self.origin.y + (cy as f64 + 0.5) * self.cell;
            let Some((x_lo, x_hi)) = capsule_row(a2, d, half, y) else { continue };
            let column = |v: f64| (v - self.origin.x) / self.cell - 0.5;
            let (x0, x1) = (first_at_or_after(column(x_lo)), first_after(column(x_hi)));
            for cx in x0..x1.min(self.nx) {
                let slot = &mut self.top[cy * self.nx + cx];
                *slot = slot.max(z);
            }
        }
    }

    /// The printed top at bed point `p`, if plastic was laid there.
    pub fn at(&self, p: DVec2) -> Option<f64> {
        let rel = (p - self.origin) / self.cell;
        if rel.x < 0.0 || rel.y < 0.0 {
            return None;
        }
        let (cx, cy) = (rel.x as usize, rel.y as usize);
        if cx >= self.nx || cy >= self.ny {
            return None;
        }
        let top = self.top[cy * self.nx + cx];
        top.is_finite().then_some(top as f64)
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

/// Where the capsule of radius `half` around segment a..a+d meets the line at height `y`.
fn capsule_row(a: DVec2, d: DVec2, half: f64, y: f64) -> Option<(f64, f64)> {
    let mut span: Option<(f64, f64)> = None;
    let mut join = |lo: f64, hi: f64| {
        if lo <= hi {
            span = Some(span.map_or((lo, hi), |(l, h)| (l.min(lo), h.max(hi))));
        }
    };
    for end in [a, a + d] {
        let dy = y - end.y;
        if dy.abs() <= half {
            let s = (half * half - dy * dy).sqrt();
            join(end.x - s, end.x + s);
        }
    }
    let len = d.length();
    if len > 0.0 {
        let n = d / len;
        // Within `half` of the line: |(x - a.x) n.y - (y - a.y) n.x| <= half.
        let (band_lo, band_hi) = if n.y.abs() > 1e-12 {
            let c = (y - a.y) * n.x;
            let (p, q) = ((c - half) / n.y + a.x, (c + half) / n.y + a.x);
            (p.min(q), p.max(q))
        } else if ((y - a.y) * n.x).abs() <= half {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (1.0, 0.0)
        };
        // Between the ends: 0 <= ((x - a.x) d.x + (y - a.y) d.y) <= |d|².
        let (t_lo, t_hi) = if d.x.abs() > 1e-12 {
            let base = (y - a.y) * d.y;
            let (p, q) = ((-base) / d.x + a.x, (len * len - base) / d.x + a.x);
            (p.min(q), p.max(q))
        } else {
            let t = (y - a.y) * d.y;
            if (0.0..=len * len).contains(&t) { (f64::NEG_INFINITY, f64::INFINITY) } else { (1.0, 0.0) }
        };
        join(band_lo.max(t_lo), band_hi.min(t_hi));
    }
    span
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
}
