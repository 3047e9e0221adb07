use super::subdivide::{subdivide, subdivided_len};
use crate::mesh::{Hit, PlanarIndex};
use crate::pattern::Path2;
use glam::DVec2;
use rayon::prelude::*;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProjectionError {
    #[error(
        "the pattern misses the mandrel: none of its {points} points meets the mesh (the pattern \
         spans {pattern_min:?}..{pattern_max:?}, the mesh's footprint {mesh_min:?}..{mesh_max:?}, \
         in the plane across the direction)"
    )]
    MissesMesh { points: usize, pattern_min: [f64; 2], pattern_max: [f64; 2], mesh_min: [f64; 2], mesh_max: [f64; 2] },
    #[error("the pattern's projected runs are all single points: nothing can be extruded")]
    NothingToPrint,
    #[error("--max-segment must be a positive length, not {0}")]
    BadMaxSegment(f64),
    #[error(
        "subdivided to {max_segment} mm, the pattern would have about {points} points, more than \
         the {MAX_POINTS} this tool casts; use a larger --max-segment or a smaller pattern"
    )]
    TooManyPoints { points: f64, max_segment: f64 },
}

/// Points cast together: enough to keep both cores busy, few enough to hold their hits lightly.
const BATCH: usize = 1 << 16;

/// Far beyond any print (an order-12 Hilbert curve has 16.8M vertices), and still within memory.
pub const MAX_POINTS: usize = 100_000_000;

/// The pattern on the mesh, in the mesh's coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Projection {
    /// Continuous runs: a run ends where a ray misses the mesh, so nothing is extruded across a gap.
    pub runs: Vec<Vec<Hit>>,
    /// Points cast, after subdivision.
    pub points: usize,
    /// Points whose ray met nothing.
    pub missed: usize,
}

/// Subdivides each path and casts every point along the index's direction.
pub fn project(paths: &[Path2], index: &PlanarIndex, max_segment: f64) -> Result<Projection, ProjectionError> {
    if !(max_segment > 0.0 && max_segment.is_finite()) {
        return Err(ProjectionError::BadMaxSegment(max_segment));
    }
    let lengths: Vec<f64> = paths.iter().map(|p| subdivided_len(p, max_segment)).collect();
    let points: f64 = lengths.iter().sum();
    if points > MAX_POINTS as f64 {
        return Err(ProjectionError::TooManyPoints { points, max_segment });
    }
    let mut projection = Projection { runs: Vec::new(), points: 0, missed: 0 };
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    // Points are cast a batch at a time on every core (each cast is independent), then strung
    // into runs in order; a batch bounds the memory the casts hold.
    let mut batch: Vec<DVec2> = Vec::with_capacity(BATCH);
    let mut path_ends: Vec<usize> = Vec::new();
    let mut run: Vec<Hit> = Vec::new();
    // The hits' buffer is kept from batch to batch: fresh memory each time costs page faults.
    let mut hits: Vec<Option<Hit>> = Vec::with_capacity(BATCH);
    let mut flush = |batch: &mut Vec<DVec2>,
                     path_ends: &mut Vec<usize>,
                     projection: &mut Projection,
                     run: &mut Vec<Hit>| {
        hits.clear();
        hits.resize(batch.len(), None);
        hits.par_chunks_mut(4096).zip(batch.par_chunks(4096)).for_each(|(hits, points)| index.first_hits(points, hits));
        // Most batches lie within one path and all hit: their hits join the run on every
        // core at once (the copy and the fresh run's page faults were half a point's time).
        if path_ends.iter().all(|&end| end == batch.len()) && hits.iter().all(Option::is_some) {
            run.par_extend(hits.par_drain(..).map(|hit| hit.expect("all hit")));
            if !path_ends.is_empty() {
                close_run(&mut projection.runs, run);
            }
        } else {
            let mut ends = path_ends.iter().peekable();
            for (i, hit) in hits.drain(..).enumerate() {
                match hit {
                    Some(hit) => run.push(hit),
                    None => {
                        projection.missed += 1;
                        close_run(&mut projection.runs, run);
                    }
                }
                while ends.next_if(|&&end| end == i + 1).is_some() {
                    close_run(&mut projection.runs, run);
                }
            }
        }
        batch.clear();
        path_ends.clear();
    };
    for (path, &length) in paths.iter().zip(&lengths) {
        // A run holds at most its path's points: growing it by doubling would copy it over and over.
        run.reserve(length as usize);
        for q in subdivide(path, max_segment) {
            projection.points += 1;
            lo = lo.min(q);
            hi = hi.max(q);
            batch.push(q);
            if batch.len() == BATCH {
                flush(&mut batch, &mut path_ends, &mut projection, &mut run);
            }
        }
        // The path ends after the last point pushed, in this batch or the one just cast.
        match batch.len() {
            0 => close_run(&mut projection.runs, &mut run),
            n => path_ends.push(n),
        }
    }
    flush(&mut batch, &mut path_ends, &mut projection, &mut run);
    close_run(&mut projection.runs, &mut run);
    if projection.missed == projection.points {
        let (mesh_min, mesh_max) = index.footprint();
        return Err(ProjectionError::MissesMesh {
            points: projection.points,
            pattern_min: lo.to_array(),
            pattern_max: hi.to_array(),
            mesh_min: mesh_min.to_array(),
            mesh_max: mesh_max.to_array(),
        });
    }
    if projection.runs.is_empty() {
        return Err(ProjectionError::NothingToPrint);
    }
    Ok(projection)
}

/// Keeps a run that has a segment to extrude; a lone point has none.
fn close_run(runs: &mut Vec<Vec<Hit>>, run: &mut Vec<Hit>) {
    let done = std::mem::take(run);
    if done.len() >= 2 {
        runs.push(done);
    }
}
