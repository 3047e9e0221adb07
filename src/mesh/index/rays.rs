//! The ray query: the first surface met along the rays through plane points, one at a time or
//! a path's worth with memory asked ahead.

use super::{Flat, Hit, PlanarIndex, StraightDown, ToPlane, coord, plane_box, straight_down};
use crate::prefetch::prefetch_at;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use robust::orient2d;
use std::mem::MaybeUninit;

/// Points one core casts in turn, asking memory ahead along the path.
pub const CHUNK: usize = 4096;

/// Where asking memory ahead starts to pay (measured on this project's machine: even at 500k).
pub(super) const PREFETCH_FROM: usize = 500_000;

/// Where the ray through a plane point meets a record's facet.
pub(super) struct Met {
    pub(super) point: DVec3,
    /// Off the facet's edges, inside it: see [`front`].
    pub(super) inside: bool,
}

/// Where the ray through `q` meets the record's triangle, if the closed projected triangle holds
/// `q`. Inlined: called from two places, it was left a call.
#[inline(always)]
pub(super) fn point_on(flat: &Flat, q: DVec2, plane: impl ToPlane) -> Option<Met> {
    let s = f64::from(flat.winding);
    let corners = flat.facet.corners();
    let [a, b, c] = corners.map(|p| plane.to_plane(p));
    // The box first: most candidates fail it, for a few comparisons.
    let (lo, hi) = plane_box(&[a, b, c]);
    if s == 0.0 || q.cmplt(lo).any() || q.cmpgt(hi).any() {
        return None;
    }
    let wa = s * orient2d(coord(b), coord(c), coord(q));
    if wa < 0.0 {
        return None;
    }
    let wb = s * orient2d(coord(c), coord(a), coord(q));
    if wb < 0.0 {
        return None;
    }
    let wc = s * orient2d(coord(a), coord(b), coord(q));
    if wc < 0.0 {
        return None;
    }
    let point = plane.lift(q, corners, DVec3::new(wa, wb, wc), wa + wb + wc);
    Some(Met { point, inside: wa > 0.0 && wb > 0.0 && wc > 0.0 })
}

impl PlanarIndex {
    /// The first surface met by the ray through plane point `q`, or `None` where it misses.
    ///
    /// ```
    /// use conformal::mesh::{Frame, PlanarIndex, read_stl};
    /// use glam::{DVec2, DVec3};
    /// let root = env!("CARGO_MANIFEST_DIR");
    /// let mesh = read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
    /// let index = PlanarIndex::build(&mesh, Frame::new(DVec3::NEG_Z).unwrap());
    /// // The saddle's top is z = 10 + (x² − y²) / 56.25: straight down, the ray meets it at its centre.
    /// let hit = index.first_hit(DVec2::ZERO).unwrap();
    /// assert_eq!((hit.point.x, hit.point.y), (0.0, 0.0));
    /// assert!((hit.point.z - 10.0).abs() < 0.05 && hit.normal.z > 0.99);
    /// assert!(index.first_hit(DVec2::new(100.0, 0.0)).is_none());
    /// ```
    pub fn first_hit(&self, q: DVec2) -> Option<Hit> {
        let cell = self.grid.cell_number_at(q)?;
        match self.straight_down() {
            true => self.first_hit_in(cell, q, StraightDown, |flat, point| self.hit(flat, point)),
            false => self.first_hit_in(cell, q, self.frame, |flat, point| self.hit(flat, point)),
        }
    }

    pub(super) fn straight_down(&self) -> bool {
        straight_down(&self.frame)
    }

    /// The first hit among the triangles of cell number `cell`, which holds `q`, as `found` makes
    /// it of the record hit and where, rather than returning them for each caller to make its
    /// hit of, which was slower.
    pub(super) fn first_hit_in<'a, R>(
        &'a self,
        cell: usize,
        q: DVec2,
        plane: impl ToPlane,
        found: impl Fn(&'a Flat, DVec3) -> R,
    ) -> Option<R> {
        let mut best: Option<(f64, &Flat, DVec3)> = None;
        for &id in self.grid.list(cell) {
            let flat = &self.flat[id as usize];
            // Records in front come first, in no order of depth: the search stops only among the
            // rest, least deep first (see [`order`]).
            if !flat.front && best.is_some_and(|(d, _, _)| f64::from(flat.min_depth) > d) {
                break;
            }
            let Some(met) = point_on(flat, q, plane) else { continue };
            if met.inside && flat.front {
                return Some(found(flat, met.point));
            }
            let depth = self.frame.depth(met.point);
            if best.is_none_or(|(d, b, _)| depth < d || (depth == d && flat.triangle < b.triangle)) {
                best = Some((depth, flat, met.point));
            }
        }
        best.map(|(_, flat, point)| found(flat, point))
    }

    pub(super) fn hit(&self, flat: &Flat, point: DVec3) -> Hit {
        Hit { point, normal: flat.normal, triangle: flat.triangle }
    }

    /// Appends each point's first hit to `hits`, or [`Hit::UNSET`] where its ray misses, and
    /// returns the offsets (among `points`) of those that missed. Chunks of the points are cast
    /// on every core, each in order. Written straight into `hits`' spare room, never filled
    /// first only for the cast to write over it.
    pub fn cast_onto(&self, points: &[DVec2], hits: &mut Vec<Hit>) -> Vec<usize> {
        self.cast_into_spare(points, hits, |points, slots| self.first_hits(points, slots))
    }

    /// `cast`, which must write every slot it is handed, over chunks of `points` and of the room
    /// after `hits`, which then holds them all.
    pub(super) fn cast_into_spare(
        &self,
        points: &[DVec2],
        hits: &mut Vec<Hit>,
        cast: impl Fn(&[DVec2], &mut [MaybeUninit<Hit>]) -> Vec<usize> + Sync,
    ) -> Vec<usize> {
        let start = hits.len();
        hits.reserve(points.len());
        let missed = hits.spare_capacity_mut()[..points.len()]
            .par_chunks_mut(CHUNK)
            .zip(points.par_chunks(CHUNK))
            .enumerate()
            .flat_map_iter(|(k, (slots, points))| cast(points, slots).into_iter().map(move |i| k * CHUNK + i))
            .collect();
        // SAFETY: the first `points.len()` slots after `start` were each written by `cast`, and
        // `Hit` is `Copy`, so nothing is dropped or leaked whatever they held before.
        unsafe { hits.set_len(start + points.len()) };
        missed
    }

    /// `first_hit` for each of `points` in turn, into the slot beside it ([`Hit::UNSET`] where it
    /// misses); returns the offsets of the points whose ray missed. Memory is asked
    /// ahead for what the coming points' queries read, in three steps as each address becomes
    /// known (the cell's entry 16 points ahead, its list 8 ahead, its first five records 4 ahead:
    /// a query reads about five), so that on a mesh far bigger than the caches a path's points do
    /// not each wait for memory in turn. Below half a million triangles (32 MB of records) the
    /// index mostly stays in the caches, and asking costs more than it saves, so the points are
    /// simply cast in turn.
    pub(super) fn first_hits(&self, points: &[DVec2], hits: &mut [MaybeUninit<Hit>]) -> Vec<usize> {
        let ask_ahead = self.flat.len() >= PREFETCH_FROM;
        match self.straight_down() {
            true => self.cast_path(points, hits, ask_ahead, StraightDown),
            false => self.cast_path(points, hits, ask_ahead, self.frame),
        }
    }

    pub(super) fn cast_path(
        &self,
        points: &[DVec2],
        hits: &mut [MaybeUninit<Hit>],
        ask_ahead: bool,
        plane: impl ToPlane,
    ) -> Vec<usize> {
        let g = &self.grid;
        let mut missed = Vec::new();
        // Writes point `i`'s hit into its slot, or notes the miss.
        let mut cast = |i: usize, hit: Option<Hit>, slot: &mut MaybeUninit<Hit>| {
            if hit.is_none() {
                missed.push(i);
            }
            slot.write(hit.unwrap_or(Hit::UNSET));
        };
        if !ask_ahead {
            // The last record hit, when it is in front, first: a point strictly inside it has its
            // hit there (see [`front`]), as the whole search would find, and a path's next point
            // often lies in the same facet. Where memory is asked ahead it is not tried: the points
            // it speeds leave less time for memory to answer, and it cost more than it saved, even
            // tried only while most recent points had stayed; the facet hit before the last,
            // tried second, saved nothing more.
            let mut last: Option<&Flat> = None;
            for (i, (q, slot)) in points.iter().zip(hits).enumerate() {
                if let Some(flat) = last
                    && let Some(met) = point_on(flat, *q, plane).filter(|met| met.inside)
                {
                    slot.write(self.hit(flat, met.point));
                    continue;
                }
                let found = g.cell_number_at(*q).and_then(|c| self.first_hit_in(c, *q, plane, |f, p| (f, p)));
                cast(i, found.map(|(flat, point)| self.hit(flat, point)), slot);
                last = found.and_then(|(flat, _)| flat.front.then_some(flat));
            }
            return missed;
        }
        // The cells of the next 16 points, each worked out once, as it comes into view. Asking
        // reads no more than it must: addresses are worked out unchecked where a prefetch is all
        // that uses them (it cannot fault), and the records asked are those of the five entries
        // from the cell's first, whether or not all are its own. Cells are kept as u32.
        let cell_at = |q: &DVec2| g.cell_number_at(*q).map(|c| c as u32);
        let mut ahead = [None; 16];
        for (i, slot) in ahead.iter_mut().enumerate() {
            *slot = points.get(i).and_then(cell_at);
        }
        for (i, (q, slot)) in points.iter().zip(hits).enumerate() {
            let coming = points.get(i + 16).and_then(cell_at);
            if let Some(c) = coming {
                prefetch_at(g.starts.as_ptr().wrapping_add(c as usize));
            }
            let cell = std::mem::replace(&mut ahead[i % 16], coming).map(|c| c as usize);
            if let Some(c) = ahead[(i + 8) % 16] {
                prefetch_at(g.ids.as_ptr().wrapping_add(g.starts[c as usize] as usize));
            }
            if let Some(c) = ahead[(i + 4) % 16]
                && let start = g.starts[c as usize] as usize
                && let Some(first) = g.ids.get(start..start + 5)
            {
                for &id in first {
                    prefetch_at(self.flat.as_ptr().wrapping_add(id as usize));
                }
            }
            cast(i, cell.and_then(|c| self.first_hit_in(c, *q, plane, |flat, point| self.hit(flat, point))), slot);
        }
        missed
    }
}
