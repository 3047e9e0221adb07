use crate::whole_numbers::first_at_or_after;
use glam::DVec2;

/// Splits every segment longer than `max_segment` into equal parts, so that the nozzle, moving in
/// straight lines between projected points, follows the surface (the paper's 0.5 mm).
/// The new points lie on the original segments: the path keeps its shape in the plane.
///
/// An iterator, not a new path: the caster takes the points as they come, and a copy of a
/// million-point path costs more than casting it.
///
/// ```
/// use glam::DVec2;
/// let path = [DVec2::ZERO, DVec2::new(1.0, 0.0), DVec2::new(1.0, 0.25)];
/// let points: Vec<DVec2> = conformal::projection::subdivide(&path, 0.5).collect();
/// assert_eq!(points, [DVec2::ZERO, DVec2::new(0.5, 0.0), DVec2::new(1.0, 0.0), DVec2::new(1.0, 0.25)]);
/// ```
pub fn subdivide(path: &[DVec2], max_segment: f64) -> impl Iterator<Item = DVec2> + '_ {
    path.first().copied().into_iter().chain(path.windows(2).flat_map(move |pair| {
        let (a, b) = (pair[0], pair[1]);
        let n = pieces(a, b, max_segment);
        (1..=n).map(move |i| if i == n { b } else { a.lerp(b, i as f64 / n as f64) })
    }))
}

/// How many points [`subdivide`] gives, without making them (in f64: a runaway request can
/// exceed any integer).
pub fn subdivided_len(path: &[DVec2], max_segment: f64) -> f64 {
    path.first().map_or(0.0, |_| 1.0) + path.windows(2).map(|w| pieces(w[0], w[1], max_segment) as f64).sum::<f64>()
}

fn pieces(a: DVec2, b: DVec2, max_segment: f64) -> usize {
    // A dense path's segments mostly need no split, and are told so by their squared length,
    // without a square root and a division, a tenth of a point's time on a dense path. The
    // margin, far above the rounding, keeps every answer the formula's below.
    if a.distance_squared(b) < max_segment * max_segment * (1.0 - 1e-9) {
        return 1;
    }
    pieces_by_length(a, b, max_segment)
}

fn pieces_by_length(a: DVec2, b: DVec2, max_segment: f64) -> usize {
    first_at_or_after(a.distance(b) / max_segment).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn splits_long_segments_evenly_and_keeps_short_ones() {
        let path = [DVec2::ZERO, DVec2::new(1.0, 0.0), DVec2::new(1.0, 0.2)];
        let out: Vec<DVec2> = subdivide(&path, 0.4).collect();
        let xs: Vec<f64> = out.iter().map(|p| p.x).collect();
        assert_eq!(xs, [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0]);
    }

    #[test]
    fn a_segment_of_more_pieces_than_an_integer_holds_counts_as_too_many() {
        // Its count saturates, so a caller's limit on points refuses it, rather than wrapping
        // round to a single piece.
        let path = [DVec2::ZERO, DVec2::new(1e30, 0.0)];
        assert!(subdivided_len(&path, 0.5) >= usize::MAX as f64);
    }

    proptest! {
        /// Lengths within a few roundings of the limit, and far from it, either way.
        #[test]
        fn the_squared_length_shortcut_gives_the_formulas_count(
            (x, y) in (-50.0f64..50.0, -50.0f64..50.0),
            angle in 0.0f64..std::f64::consts::TAU,
            max in 1e-3f64..1e3,
            ratio in prop_oneof![0.0f64..3.0, (-64i32..64).prop_map(|k| 1.0 + f64::from(k) * f64::EPSILON)],
        ) {
            let a = DVec2::new(x, y);
            let b = a + DVec2::from_angle(angle) * max * ratio;
            prop_assert_eq!(pieces(a, b, max), pieces_by_length(a, b, max));
        }

        #[test]
        fn no_piece_is_longer_than_the_limit_and_every_point_stays_on_the_path(
            raw in prop::collection::vec((-50.0f64..50.0, -50.0f64..50.0), 2..20),
            max in 0.05f64..5.0,
        ) {
            let path: Vec<DVec2> = raw.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
            let out: Vec<DVec2> = subdivide(&path, max).collect();
            prop_assert_eq!(out.len() as f64, subdivided_len(&path, max));
            prop_assert!(out.windows(2).all(|w| w[0].distance(w[1]) <= max * (1.0 + 1e-12)));
            // Walk the original: every new point lies on the segment it came from.
            let mut k = 0;
            for p in &out {
                while k + 1 < path.len() {
                    let (a, b) = (path[k], path[k + 1]);
                    let cross = (b - a).perp_dot(*p - a);
                    if cross.abs() <= 1e-9 * (1.0 + (b - a).length_squared()) { break; }
                    k += 1;
                }
                prop_assert!(k + 1 < path.len() || *p == *path.last().unwrap());
            }
        }
    }
}
