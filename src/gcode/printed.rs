//! The mandrel as printed: stair-stepped, not the smooth STL. Its extrusions, read back from its
//! own G-code, say how high printed plastic stands at each point: the top of the highest bead
//! there, which is where the nozzle ran when it laid it.

use super::machine::{self, Move};
use super::mandrel::LayerSpan;
use crate::bucket_sort::bucket_sort;
use crate::whole_numbers::{first_after, first_at_or_after};
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::collections::HashMap;
use std::ops::Range;

/// The highest printed bead top in each cell of a grid over the bed, within a box of interest,
/// worked out for the cells asked about. The beads that pass through the box are filed in the
/// buckets of cells they may cover, each bucket's highest first, so a cell's top is the first of
/// its bucket's beads that covers the cell's centre. The filter asks about the cells under the
/// pattern's path, a few thousand: drawing every bead into every cell of the box first, as this
/// did, cost more than all the asking.
pub struct PrintedTop {
    grid: Grid,
    half: f64,
    beads: Vec<Bead>,
    buckets: Buckets,
}

/// Where the cells lie: `nx` by `ny` of them, `cell` mm square, from `origin`.
#[derive(Clone, Copy)]
struct Grid {
    origin: DVec2,
    cell: f64,
    /// Cells per mm: rows and columns are found by multiplying, not dividing.
    per_mm: f64,
    nx: usize,
    ny: usize,
}

/// A bead's segment in bed XY, its top, and the cells its box covers, the only ones it can mark.
struct Bead {
    ends: [DVec2; 2],
    z: f32,
    columns: Range<u32>,
    rows: Range<u32>,
}

/// Square buckets of `side` cells a side, `nx` by `ny`: bucket `k`'s beads are
/// `beads[starts[k]..starts[k + 1]]`.
struct Buckets {
    side: usize,
    nx: usize,
    starts: Vec<u32>,
    beads: Vec<u32>,
}

/// Fine enough to see every bead's edge.
const CELL_MM: f64 = 0.05;
/// A bucket is about this wide: a few beads of each layer cross it.
const BUCKET_MM: f64 = 1.0;
/// Cells and buckets a side at most, whatever the box (a bound for absurd inputs).
const MAX_CELLS_A_SIDE: f64 = 1e7;
const MAX_BUCKETS_A_SIDE: usize = 1024;

impl PrintedTop {
    /// Files every extrusion of the layers that end at `z_from` or higher and pass within
    /// `box_lo..box_hi` (bed XY), each bead counted within `reach` of its centre line: at a
    /// point, the top is the highest bead that comes that near. Every such layer is read, however
    /// far above the mesh the print stands (profiles whose first layer is thicker than the rest
    /// print the whole stack above the STL): a layer that ends lower holds no bead that could.
    pub fn read(file: &[u8], layers: &[LayerSpan], z_from: f64, box_lo: DVec2, box_hi: DVec2, reach: f64) -> Self {
        let size = box_hi - box_lo;
        let cell = CELL_MM.max(size.max_element() / MAX_CELLS_A_SIDE);
        let (nx, ny) = (((size.x / cell).ceil() as usize).max(1), ((size.y / cell).ceil() as usize).max(1));
        let grid = Grid { origin: box_lo, cell, per_mm: 1.0 / cell, nx, ny };
        let half = reach;
        let in_range: Vec<&LayerSpan> = layers.iter().filter(|l| l.z >= z_from).collect();
        let layers = distinct(file, &in_range);
        let mut beads: Vec<Bead> = layers.par_iter().flat_map_iter(|layer| grid.beads(file, layer, half)).collect();
        // Highest first, so that each bucket lists its beads highest first.
        beads.par_sort_by(|a, b| b.z.total_cmp(&a.z));
        let buckets = Buckets::file(&grid, &beads, half);
        PrintedTop { grid, half, beads, buckets }
    }

    /// The printed top at bed point `p`, if plastic was laid there: the highest bead that covers
    /// the centre of `p`'s cell.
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
        let mut highest_first = self.buckets.of(cx, cy).iter().map(|&b| &self.beads[b as usize]);
        highest_first.find(|bead| g.covers(bead, self.half, cx, cy)).map(|bead| bead.z as f64)
    }
}

impl Grid {
    /// A layer's beads that reach a cell of the grid.
    fn beads(&self, file: &[u8], layer: &LayerSpan, half: f64) -> Vec<Bead> {
        let mut beads = Vec::new();
        for step in machine::moves(&file[layer.bytes.clone()], layer.start).filter(Move::lays_bead) {
            beads.extend(step.segments().filter_map(|[a, b]| self.bead(a, b, half)));
        }
        beads
    }

    fn bead(&self, a: DVec3, b: DVec3, half: f64) -> Option<Bead> {
        let (a2, b2) = (a.truncate(), b.truncate());
        let lo = a2.min(b2) - DVec2::splat(half);
        let hi = a2.max(b2) + DVec2::splat(half);
        // The cells whose centres lie in the bead's box.
        let first = |v: f64, origin: f64| first_at_or_after((v - origin) * self.per_mm - 0.5);
        let rows = first(lo.y, self.origin.y)..first(hi.y, self.origin.y).min(self.ny);
        let columns = first(lo.x, self.origin.x)..first(hi.x, self.origin.x).min(self.nx);
        let whole = |r: Range<usize>| r.start as u32..r.end as u32;
        (!rows.is_empty() && !columns.is_empty()).then(|| Bead {
            ends: [a2, b2],
            z: a.z.max(b.z) as f32,
            columns: whole(columns),
            rows: whole(rows),
        })
    }

    /// Whether `bead` (a capsule of radius `half` around its segment) covers the centre of cell
    /// (cx, cy): the row's centre line meets the capsule in one interval.
    fn covers(&self, bead: &Bead, half: f64, cx: usize, cy: usize) -> bool {
        let (cx, cy) = (cx as u32, cy as u32);
        if !bead.rows.contains(&cy) || !bead.columns.contains(&cx) {
            return false;
        }
        let y = self.origin.y + (cy as f64 + 0.5) * self.cell;
        let Some((x_lo, x_hi)) = Capsule::new(bead.ends[0], bead.ends[1], half).row(y) else { return false };
        let column = |v: f64| (v - self.origin.x) * self.per_mm - 0.5;
        let (x0, x1) = (first_at_or_after(column(x_lo)), first_after(column(x_hi)));
        (x0..x1).contains(&(cx as usize))
    }

    /// Each bucket of `side` cells a side where a bead may cover a cell, with the bead's number
    /// (`beads` start at number `first`), beads in turn: on each row of buckets, those its capsule
    /// can reach between the rows' centres, with a cell to spare each side for rounding. (Its
    /// whole box would file a long diagonal infill line in thousands of buckets.)
    fn bucket_pairs(&self, beads: &[Bead], first: usize, half: f64, side: usize) -> Vec<(usize, u32)> {
        let nx = self.nx.div_ceil(side);
        let mut pairs = Vec::new();
        let buckets = |r: &Range<u32>| r.start as usize / side..=(r.end as usize - 1) / side;
        for (i, bead) in beads.iter().enumerate() {
            let rows = bead.rows.start as usize..bead.rows.end as usize;
            // Most beads lie in one row or one column of buckets, where their box is as tight.
            let tight = buckets(&bead.rows).count() > 1 && buckets(&bead.columns).count() > 1;
            let [a, b] = bead.ends;
            let per_y = 1.0 / (b.y - a.y);
            for by in buckets(&bead.rows) {
                let on = rows.start.max(by * side)..rows.end.min((by + 1) * side);
                let columns = match tight {
                    true => self.columns_within(bead, per_y, half, on),
                    false => bead.columns.start as usize..bead.columns.end as usize,
                };
                pairs.extend(
                    (columns.start / side..=(columns.end - 1) / side).map(|bx| (by * nx + bx, (first + i) as u32)),
                );
            }
        }
        pairs
    }

    /// The bead's columns that its capsule may cover on the cell rows `rows`: within `half` of
    /// the part of its segment within `half` of those rows' centres, and a cell more. `per_y` is
    /// the segment's 1 / Δy, worked out once for all its rows.
    fn columns_within(&self, bead: &Bead, per_y: f64, half: f64, rows: Range<usize>) -> Range<usize> {
        let all = bead.columns.start as usize..bead.columns.end as usize;
        let centre = |r: usize| self.origin.y + (r as f64 + 0.5) * self.cell;
        let (y0, y1) = (centre(rows.start) - half, centre(rows.end - 1) + half);
        let [a, b] = bead.ends;
        let (t0, t1) = if a.y == b.y {
            (0.0, 1.0)
        } else {
            let (p, q) = ((y0 - a.y) * per_y, (y1 - a.y) * per_y);
            (p.min(q).max(0.0), p.max(q).min(1.0))
        };
        if t0 > t1 {
            return all; // the rows' band missed the segment by a rounding
        }
        let (xa, xb) = (a.x + (b.x - a.x) * t0, a.x + (b.x - a.x) * t1);
        let column = |v: f64| first_at_or_after((v - self.origin.x) * self.per_mm - 0.5);
        let (lo, hi) = (column(xa.min(xb) - half - self.cell), column(xa.max(xb) + half + self.cell));
        let reach = lo.max(all.start)..hi.min(all.end);
        if reach.is_empty() { all } else { reach }
    }
}

impl Buckets {
    fn file(grid: &Grid, beads: &[Bead], half: f64) -> Self {
        let side =
            ((BUCKET_MM / grid.cell).round() as usize).max(grid.nx.max(grid.ny).div_ceil(MAX_BUCKETS_A_SIDE)).max(1);
        let nx = grid.nx.div_ceil(side);
        // Worked out on every core, a share of the beads each, in order.
        const SHARE: usize = 1024;
        let pairs: Vec<(usize, u32)> = beads
            .par_chunks(SHARE)
            .enumerate()
            .flat_map_iter(|(k, share)| grid.bucket_pairs(share, k * SHARE, half, side))
            .collect();
        // In pair order, so each bucket keeps its beads highest first.
        let (starts, order) = bucket_sort(nx * grid.ny.div_ceil(side), pairs.len(), |i| std::iter::once(pairs[i].0));
        Buckets { side, nx, starts, beads: order.into_iter().map(|i| pairs[i as usize].1).collect() }
    }

    /// The beads filed in the bucket of cell (cx, cy).
    fn of(&self, cx: usize, cy: usize) -> &[u32] {
        let k = (cy / self.side) * self.nx + cx / self.side;
        &self.beads[self.starts[k] as usize..self.starts[k + 1] as usize]
    }
}

/// The layers less those byte for byte like one before them (past their marker), from the same
/// start at the same height: they add nothing to the highest top. Layers are told apart by
/// height, start and length first; those alike in all three are compared byte for byte, with
/// the first of their kind on every core (a file that repeats its layers repeats most of them).
fn distinct<'l>(file: &[u8], layers: &[&'l LayerSpan]) -> Vec<&'l LayerSpan> {
    // The same bytes make the same beads only from the same start: the position, and E and the
    // modes, which say whether a layer's first extrusion lays a bead (the feeds lay none).
    type Alike = (u64, [u64; 4], [bool; 3], usize);
    let body = |layer: &LayerSpan| {
        let bytes = &file[layer.bytes.clone()];
        memchr::memchr(b'\n', bytes).map_or(bytes, |i| &bytes[i..])
    };
    let bodies: Vec<&[u8]> = layers.iter().map(|l| body(l)).collect();
    let keys: Vec<Alike> = layers
        .iter()
        .zip(&bodies)
        .map(|(l, b)| {
            let s = &l.start;
            // In relative E a move's extrusion is its own word, whatever the E it starts from.
            let e = if s.e_is_relative() { 0.0 } else { s.e };
            let at = [s.position.x, s.position.y, s.position.z, e].map(f64::to_bits);
            (l.z.to_bits(), at, [s.relative_xyz, s.relative_e, s.retracted], b.len())
        })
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
        let printed = PrintedTop::read(file, &mandrel.layer_spans, 0.0, DVec2::ZERO, DVec2::splat(30.0), 0.2);
        // On the first bead's axis, 0.19 mm off it, and 0.21 mm off it.
        let axis = DVec2::new(15.0, 12.5);
        let across = DVec2::new(-0.5, 1.0).normalize();
        assert_eq!(printed.at(axis), Some(0.2f32 as f64));
        assert_eq!(printed.at(axis + across * 0.17), Some(0.2f32 as f64));
        assert_eq!(printed.at(axis + across * 0.26), None);
        assert_eq!(printed.at(DVec2::new(11.0, 10.0)), Some(0.4f32 as f64), "the higher bead on top");
        assert_eq!(printed.at(DVec2::new(25.0, 25.0)), None);
    }

    /// A file of three layers at 0.2 mm, after `header`: a first that extrudes 10 mm on the way
    /// to (5, 5), then `layer` twice, which must leave the head back at (5, 5).
    fn layer_repeated(header: &str, layer: &str) -> (String, crate::gcode::Mandrel) {
        let file = format!("{header};LAYER:0\nG1 X5 Y5 Z0.2 E10\n;TIME_ELAPSED:1\n;LAYER:1\n{layer};LAYER:2\n{layer}");
        let mandrel = crate::gcode::Mandrel::read(file.as_bytes()).unwrap();
        let [_, first, second] = &mandrel.layer_spans[..] else { panic!("three layers") };
        assert_eq!((first.z, first.start.position), (second.z, second.start.position));
        assert_ne!(first.start.e, second.start.e, "the second repeat starts from another E");
        (file, mandrel)
    }

    /// A layer whose bytes repeat the one before it, from the same place at the same height,
    /// still counts when it starts from another E: there its move lays a bead, where the one
    /// before only brought the extruder back.
    #[test]
    fn a_repeated_layer_from_another_e_is_drawn() {
        let (file, mandrel) = layer_repeated("", "G1 X15 Y5 E5\nG0 X5 Y5 E0\n;TIME_ELAPSED:1\n");
        let printed =
            PrintedTop::read(file.as_bytes(), &mandrel.layer_spans, 0.0, DVec2::ZERO, DVec2::splat(20.0), 0.2);
        assert_eq!(printed.at(DVec2::new(10.0, 5.0)), Some(0.2f32 as f64));
    }

    /// In relative E the E a layer starts from changes none of its beads, so a layer repeating
    /// the one before it is left out whatever the running sum: a tall relative-E print repeated
    /// its top layers' drawing for every copy.
    #[test]
    fn a_repeated_relative_e_layer_is_drawn_once() {
        let (file, mandrel) = layer_repeated("M83\n", "G1 X15 Y5 E5\nG0 X5 Y5\n;TIME_ELAPSED:1\n");
        let [_, first, second] = &mandrel.layer_spans[..] else { panic!("three layers") };
        assert_eq!(distinct(file.as_bytes(), &[first, second]).len(), 1);
    }

    /// Whichever bucket a cell falls in, its top is the highest of all the beads that cover its
    /// centre, asked of every bead: on a real slice, whose walls and diagonal infill cross many
    /// buckets and rows of buckets.
    #[test]
    fn a_cell_is_answered_as_every_bead_would_answer_it() {
        let file = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.gcode")).unwrap();
        let mandrel = crate::gcode::Mandrel::read(&file).unwrap();
        let (lo, hi) = mandrel.outer_walls.bounds.unwrap();
        let printed = PrintedTop::read(&file, &mandrel.layer_spans, 10.0, lo.truncate(), hi.truncate(), 0.2);
        let (g, half) = (&printed.grid, printed.half);
        assert!(printed.buckets.starts.len() > 400, "the box holds many buckets");
        let (mut covered, mut asked) = (0, 0);
        for cy in (0..g.ny).step_by(3) {
            for cx in (0..g.nx).step_by(5) {
                let every = printed.beads.iter().filter(|b| g.covers(b, half, cx, cy)).map(|b| b.z).reduce(f32::max);
                let centre = g.origin + (DVec2::new(cx as f64, cy as f64) + 0.5) * g.cell;
                assert_eq!(printed.at(centre), every.map(f64::from), "cell {cx}, {cy}");
                covered += every.is_some() as usize;
                asked += 1;
            }
        }
        assert!(covered > asked / 4 && covered < asked, "{covered} of {asked} cells covered");
    }

    proptest::proptest! {
        /// A bead covers a cell exactly when the cell's centre lies within half its width of its
        /// segment (away from the rounding at that edge), however the segment runs.
        #[test]
        fn a_bead_covers_the_centres_within_half_its_width(
            ends in proptest::array::uniform4(0.0f64..4.0),
            level in proptest::bool::ANY,
            cx in 0usize..80,
            cy in 0usize..80,
        ) {
            let [ax, ay, bx, by] = ends;
            let (a, b) = (DVec2::new(ax, ay), DVec2::new(bx, if level { ay } else { by }));
            let grid = Grid { origin: DVec2::ZERO, cell: CELL_MM, per_mm: 1.0 / CELL_MM, nx: 80, ny: 80 };
            let half = 0.2;
            let centre = (DVec2::new(cx as f64, cy as f64) + 0.5) * CELL_MM;
            let along = ((centre - a).dot(b - a) / (b - a).length_squared().max(1e-300)).clamp(0.0, 1.0);
            let distance = centre.distance(a + (b - a) * along);
            proptest::prop_assume!((distance - half).abs() > 1e-9);
            let covers = grid.bead(a.extend(0.2), b.extend(0.2), half).is_some_and(|bead| grid.covers(&bead, half, cx, cy));
            proptest::prop_assert_eq!(covers, distance <= half);
        }
    }
}
