use crate::pattern::Path2;

/// Splits every segment longer than `max_segment` into equal parts, so that the nozzle, moving in
/// straight lines between projected points, follows the surface (the paper's 0.5 mm).
/// The new points lie on the original segments: the path keeps its shape in the plane.
pub fn subdivide(path: &[glam::DVec2], max_segment: f64) -> Path2 {
    let mut out = Vec::with_capacity(path.len());
    out.extend(path.first());
    for pair in path.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let pieces = (a.distance(b) / max_segment).ceil().max(1.0) as usize;
        for i in 1..pieces {
            out.push(a.lerp(b, i as f64 / pieces as f64));
        }
        out.push(b);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;
    use proptest::prelude::*;

    #[test]
    fn splits_long_segments_evenly_and_keeps_short_ones() {
        let path = [DVec2::ZERO, DVec2::new(1.0, 0.0), DVec2::new(1.0, 0.2)];
        let out = subdivide(&path, 0.4);
        let xs: Vec<f64> = out.iter().map(|p| p.x).collect();
        assert_eq!(xs, [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0]);
    }

    proptest! {
        #[test]
        fn no_piece_is_longer_than_the_limit_and_every_point_stays_on_the_path(
            raw in prop::collection::vec((-50.0f64..50.0, -50.0f64..50.0), 2..20),
            max in 0.05f64..5.0,
        ) {
            let path: Vec<DVec2> = raw.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
            let out = subdivide(&path, max);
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
