/// Cuts a path where points are left out (`None`), keeping the pieces that still have a segment
/// to extrude: how misses, clipped offsets and points refused for the head all end a path.
pub fn pieces<T>(points: impl IntoIterator<Item = Option<T>>, out: &mut Vec<Vec<T>>) {
    let mut piece = Vec::new();
    for point in points {
        match point {
            Some(p) => piece.push(p),
            None => {
                if piece.len() >= 2 {
                    out.push(std::mem::take(&mut piece));
                }
                piece.clear();
            }
        }
    }
    if piece.len() >= 2 {
        out.push(piece);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lone_points_between_gaps_are_dropped() {
        let mut out = Vec::new();
        pieces([Some(1), Some(2), None, Some(3), None, Some(4), Some(5), Some(6)], &mut out);
        assert_eq!(out, vec![vec![1, 2], vec![4, 5, 6]]);
    }
}
