use super::subdivide::{subdivide, subdivided_len};
use crate::mesh::index::CHUNK;
use crate::mesh::{Hit, PlanarIndex};
use crate::pattern::Path2;
use glam::DVec2;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProjectionError {
    #[error(
        "the pattern misses the mandrel: none of its {points} points meets the mesh (the pattern \
         spans {pattern}, the mesh {mesh}, across the direction{frame})",
        frame = if *on_bed { " in bed coordinates" } else { " in the mesh's coordinates" }
    )]
    MissesMesh { points: usize, pattern: Span, mesh: Span, on_bed: bool },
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

/// A box across the direction, from its lowest corner to its highest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub min: DVec2,
    pub max: DVec2,
}

impl std::fmt::Display for Span {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let (min, max) = (self.min, self.max);
        write!(f, "{:.2}..{:.2} by {:.2}..{:.2}", min.x, max.x, min.y, max.y)
    }
}

impl ProjectionError {
    /// The same error told in coordinates `shift` from the mesh's: the bed's, where the caller
    /// placed the mesh there and the user typed the pattern's place in them.
    ///
    /// ```
    /// use conformal::projection::{ProjectionError, Span};
    /// use glam::DVec2;
    /// let span = |x: f64| Span { min: DVec2::splat(x), max: DVec2::splat(x + 10.0) };
    /// let missed = ProjectionError::MissesMesh { points: 4, pattern: span(-40.0), mesh: span(0.0), on_bed: false };
    /// let told = missed.on_bed(DVec2::new(100.0, 100.0)).to_string();
    /// assert!(told.contains("the pattern spans 60.00..70.00 by 60.00..70.00, the mesh 100.00..110.00"), "{told}");
    /// assert!(told.ends_with("in bed coordinates)"), "{told}");
    /// ```
    pub fn on_bed(self, shift: DVec2) -> Self {
        let moved = |s: Span| Span { min: s.min + shift, max: s.max + shift };
        match self {
            Self::MissesMesh { points, pattern, mesh, .. } => {
                Self::MissesMesh { points, pattern: moved(pattern), mesh: moved(mesh), on_bed: true }
            }
            other => other,
        }
    }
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
///
/// ```
/// use conformal::mesh::{Frame, PlanarIndex, read_stl};
/// use glam::{DVec2, DVec3};
/// let root = env!("CARGO_MANIFEST_DIR");
/// let mesh = read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
/// let index = PlanarIndex::build(&mesh, Frame::new(DVec3::NEG_Z).unwrap());
/// // A line across the saddle and past its edge: the run ends where the rays leave the mesh.
/// let line = vec![DVec2::new(-10.0, 0.0), DVec2::new(20.0, 0.0)];
/// let projection = conformal::projection::project(&[line], &index, 0.5).unwrap();
/// assert_eq!((projection.points, projection.runs.len()), (61, 1));
/// assert!(projection.missed > 0);
/// assert!(projection.runs[0].iter().all(|hit| hit.point.x <= 15.0));
/// ```
pub fn project(paths: &[Path2], index: &PlanarIndex, max_segment: f64) -> Result<Projection, ProjectionError> {
    if !(max_segment > 0.0 && max_segment.is_finite()) {
        return Err(ProjectionError::BadMaxSegment(max_segment));
    }
    let lengths: Vec<f64> = paths.iter().map(|p| subdivided_len(p, max_segment)).collect();
    let points: f64 = lengths.iter().sum();
    if points > MAX_POINTS as f64 {
        return Err(ProjectionError::TooManyPoints { points, max_segment });
    }
    let mut projection = Projection { runs: Vec::new(), points: points as usize, missed: 0 };
    // Points are cast a batch at a time on every core (each cast is independent), then strung
    // into runs in order; a batch bounds the memory the casts hold.
    // No bigger than the points: a small pattern's casts were mostly this buffer's making.
    let mut batch: Vec<DVec2> = Vec::with_capacity(BATCH.min(points as usize));
    let mut path_ends: Vec<usize> = Vec::new();
    let mut run: Vec<Hit> = Vec::new();
    for (path, &length) in paths.iter().zip(&lengths) {
        if length as usize == path.len() && path.len() >= CHUNK {
            // A long path that needs no subdivision is its own list of points: cast from it
            // rather than from a copy.
            cast_batch(index, &mut batch, &mut path_ends, &mut projection, &mut run);
            reserve_run(&mut run, path.len());
            let pieces = path.chunks(BATCH);
            let last = pieces.len() - 1;
            for (k, piece) in pieces.enumerate() {
                let ends: &[usize] = if k == last { &[piece.len()] } else { &[] };
                cast_into_runs(index, piece, ends, &mut projection, &mut run);
            }
            continue;
        }
        // A run holds at most its path's points: growing it by doubling would copy it over and
        // over. While earlier paths' points wait in the batch, the open run is theirs.
        if batch.is_empty() {
            reserve_run(&mut run, length as usize);
        }
        for q in subdivide(path, max_segment) {
            batch.push(q);
            if batch.len() == BATCH {
                cast_batch(index, &mut batch, &mut path_ends, &mut projection, &mut run);
            }
        }
        // The path ends after the last point pushed, in this batch or the one just cast.
        match batch.len() {
            0 => close_run(&mut projection.runs, &mut run),
            n => path_ends.push(n),
        }
    }
    cast_batch(index, &mut batch, &mut path_ends, &mut projection, &mut run);
    close_run(&mut projection.runs, &mut run);
    if projection.missed == projection.points {
        // Only for the message: the pattern's extent, from its points again.
        let all = || paths.iter().flat_map(|path| subdivide(path, max_segment));
        let (mesh_min, mesh_max) = index.footprint();
        return Err(ProjectionError::MissesMesh {
            points: projection.points,
            pattern: Span {
                min: all().fold(DVec2::INFINITY, DVec2::min),
                max: all().fold(DVec2::NEG_INFINITY, DVec2::max),
            },
            mesh: Span { min: mesh_min, max: mesh_max },
            on_bed: false,
        });
    }
    if projection.runs.is_empty() {
        return Err(ProjectionError::NothingToPrint);
    }
    Ok(projection)
}

/// Casts the batch's points onto the runs (see [`cast_into_runs`]) and empties it for the next.
fn cast_batch(
    index: &PlanarIndex,
    batch: &mut Vec<DVec2>,
    path_ends: &mut Vec<usize>,
    projection: &mut Projection,
    run: &mut Vec<Hit>,
) {
    cast_into_runs(index, batch, path_ends, projection, run);
    batch.clear();
    path_ends.clear();
}

/// Casts `points` and strings their hits onto `run`, closing it at each miss and at each of
/// `path_ends` (the number of points before a path's end).
fn cast_into_runs(
    index: &PlanarIndex,
    points: &[DVec2],
    path_ends: &[usize],
    projection: &mut Projection,
    run: &mut Vec<Hit>,
) {
    // Cast straight into the run (its memory reserved for the path): most batches lie within
    // one path and all hit, and then their hits are already where they belong.
    let start = run.len();
    let missed = index.cast_onto(points, run);
    if missed.is_empty() && path_ends.iter().all(|&end| end == points.len()) {
        if !path_ends.is_empty() {
            close_run(&mut projection.runs, run);
        }
        return;
    }
    let cast = run.split_off(start);
    let mut misses = missed.iter().peekable();
    let mut ends = path_ends.iter().peekable();
    for (i, hit) in cast.into_iter().enumerate() {
        if misses.next_if(|&&m| m == i).is_some() {
            projection.missed += 1;
            close_run(&mut projection.runs, run);
        } else {
            run.push(hit);
        }
        while ends.next_if(|&&end| end == i + 1).is_some() {
            close_run(&mut projection.runs, run);
        }
    }
}

/// Reserves room for a path's hits, on huge pages faulted in on every core where it is big
/// enough to take them: faulting fresh memory in 4 KiB at a time as the cast first wrote it was
/// a tenth of a point's time.
/// A path whose rays miss holds its whole reservation until its first run closes, as much as a
/// path that all hits would.
fn reserve_run(run: &mut Vec<Hit>, points: usize) {
    run.reserve(points);
    crate::huge_pages::fault_in_spare(run);
}

/// Keeps a run that has a segment to extrude; a lone point has none. A run cut short by a miss
/// gives back the rest of the memory reserved for its path (a pattern crossing holes would
/// otherwise hold up to twice its hits).
fn close_run(runs: &mut Vec<Vec<Hit>>, run: &mut Vec<Hit>) {
    let mut done = std::mem::take(run);
    if done.len() >= 2 {
        done.shrink_to_fit();
        runs.push(done);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Frame, Mesh, Triangle};
    use glam::{DVec3, Vec3};

    /// A 10 × 10 mm square at z = 1 with a hole where 4 < x < 6: rays there miss.
    fn square_with_a_slot() -> PlanarIndex {
        let at = |x: f32, y: f32| Vec3::new(x, y, 1.0);
        let mut triangles = Vec::new();
        for (x0, x1) in [(0.0, 4.0), (6.0, 10.0)] {
            triangles.push(Triangle([at(x0, 0.0), at(x1, 0.0), at(x1, 10.0)]));
            triangles.push(Triangle([at(x0, 0.0), at(x1, 10.0), at(x0, 10.0)]));
        }
        PlanarIndex::build(&Mesh { triangles, degenerate_dropped: 0 }, Frame::new(DVec3::NEG_Z).unwrap())
    }

    /// Runs as a point-by-point reading of the rules gives them: a run ends at each miss and at
    /// each path's end, and keeps only what has a segment.
    fn one_by_one(paths: &[Path2], index: &PlanarIndex) -> Vec<Vec<Hit>> {
        let mut runs = Vec::new();
        for path in paths {
            let mut run = Vec::new();
            for q in path {
                match index.first_hit(*q) {
                    Some(hit) => run.push(hit),
                    None => runs.push(std::mem::take(&mut run)),
                }
            }
            runs.push(run);
        }
        runs.retain(|run| run.len() >= 2);
        runs
    }

    #[test]
    fn batches_split_at_misses_and_path_ends_as_points_cast_one_by_one_do() {
        let index = square_with_a_slot();
        // Paths of many lengths, so that their ends and the slot's misses fall in every
        // position of a batch: inside one, on its last point, across two.
        let sweep = |n: usize, y: f64| -> Path2 {
            (0..n).map(|i| DVec2::new(10.0 * (i % 1000) as f64 / 999.0, y + i as f64 * 1e-6)).collect()
        };
        let paths: Vec<Path2> = [1, 2, 999, BATCH - 1, 1, BATCH, 3 * BATCH / 2, 7, BATCH + 1]
            .iter()
            .enumerate()
            .map(|(k, &n)| sweep(n, 0.5 + k as f64))
            .collect();
        // Cast as they are (the long ones straight from the path), and with each segment split
        // in three (all through the batch).
        for max_segment in [1e9, 0.004] {
            let split: Vec<Path2> = paths.iter().map(|p| subdivide(p, max_segment).collect()).collect();
            let projection = project(&paths, &index, max_segment).unwrap();
            let total: usize = split.iter().map(Vec::len).sum();
            assert!(total > 4 * BATCH && projection.missed > 0);
            assert_eq!(projection.points, total);
            assert_eq!(projection.missed, split.iter().flatten().filter(|q| index.first_hit(**q).is_none()).count());
            assert_eq!(projection.runs, one_by_one(&split, &index), "{max_segment}");
            // No run holds much more memory than its hits: none kept the rest of a reservation
            // made for its whole path, or for the path after it.
            let (held, used) = projection.runs.iter().fold((0, 0), |(h, u), r| (h + r.capacity(), u + r.len()));
            assert!(held <= used + used / 2, "{held} slots held for {used} hits");
        }
    }

    #[test]
    fn a_pattern_that_misses_is_told_where_it_lies() {
        let index = square_with_a_slot();
        let path: Path2 = (0..2 * CHUNK).map(|i| DVec2::new(5.0, -8.0 + 3.0 * i as f64 / CHUNK as f64)).collect();
        let Err(ProjectionError::MissesMesh { points, pattern, .. }) = project(&[path], &index, 1e9) else {
            panic!("a path down the slot meets nothing");
        };
        assert_eq!(
            (points, pattern.min, pattern.max),
            (2 * CHUNK, DVec2::new(5.0, -8.0), DVec2::new(5.0, -8.0 + 3.0 * (2 * CHUNK - 1) as f64 / CHUNK as f64))
        );
    }

    #[test]
    fn a_batch_within_one_path_that_all_hits_stays_one_run() {
        let index = square_with_a_slot();
        let path: Path2 =
            (0..3 * BATCH).map(|i| DVec2::new(1.0 + 2.0 * (i as f64 / (3 * BATCH) as f64), 5.0)).collect();
        let projection = project(std::slice::from_ref(&path), &index, 1e9).unwrap();
        assert_eq!((projection.runs.len(), projection.runs[0].len(), projection.missed), (1, 3 * BATCH, 0));
        assert_eq!(projection.runs, one_by_one(&[path], &index));
    }
}
