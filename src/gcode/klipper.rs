//! Klipper's object lines, as its `exclude_object` module reads them (OrcaSlicer writes them;
//! Moonraker's preprocessor adds them to PrusaSlicer's and others' files): the block belongs to
//! the object it drapes, or to an object of its own, so that cancelling an object cancels its
//! pattern and nothing else. And `SET_PRINT_STATS_INFO`, by which Klipper counts layers.

use glam::DVec2;

/// An `EXCLUDE_OBJECT_DEFINE NAME=… POLYGON=[[x,y],…]` line.
#[derive(Debug, Clone, PartialEq)]
pub struct KlipperObject {
    pub name: String,
    pub polygon: Vec<DVec2>,
}

/// The NAME and POLYGON of a define line; `None` if it has no name.
pub fn parse_define(code: &[u8]) -> Option<KlipperObject> {
    let text = std::str::from_utf8(code).ok()?;
    let name = text.split_whitespace().find_map(|w| w.strip_prefix("NAME="))?.to_string();
    let polygon = text
        .split_once("POLYGON=")
        .map(|(_, p)| {
            let numbers: Vec<f64> = p
                .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
                .filter_map(|n| n.parse().ok())
                .collect();
            numbers.chunks_exact(2).map(|c| DVec2::new(c[0], c[1])).collect()
        })
        .unwrap_or_default();
    Some(KlipperObject { name, polygon })
}

/// Whether `p` lies inside `polygon` (even-odd rule).
fn inside(polygon: &[DVec2], p: DVec2) -> bool {
    let mut within = false;
    for (i, a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % polygon.len()];
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            within = !within;
        }
    }
    within
}

/// The object every point lies over, if one does.
pub fn draped<'a>(objects: &'a [KlipperObject], points: &[DVec2]) -> Option<&'a KlipperObject> {
    objects.iter().find(|o| o.polygon.len() >= 3 && points.iter().all(|p| inside(&o.polygon, *p)))
}

/// The name of the pattern's own object: one no other has.
pub fn own_name(objects: &[KlipperObject]) -> String {
    let taken = |name: &str| objects.iter().any(|o| o.name.eq_ignore_ascii_case(name));
    (1..)
        .map(|n| if n == 1 { "conformal_pattern".to_string() } else { format!("conformal_pattern_{n}") })
        .find(|n| !taken(n))
        .unwrap_or_default()
}

/// A define line for the pattern's own object: its box.
pub fn define_line(name: &str, points: &[DVec2]) -> String {
    let lo = points.iter().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
    let hi = points.iter().fold(DVec2::splat(f64::NEG_INFINITY), |m, p| m.max(*p));
    let c = (lo + hi) * 0.5;
    format!(
        "EXCLUDE_OBJECT_DEFINE NAME={name} CENTER={:.3},{:.3} POLYGON=[[{:.3},{:.3}],[{:.3},{:.3}],[{:.3},{:.3}],[{:.3},{:.3}]]",
        c.x, c.y, lo.x, lo.y, lo.x, hi.y, hi.x, hi.y, hi.x, lo.y
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_define_line_reads_back() {
        let line = define_line("p", &[DVec2::new(1.0, 2.0), DVec2::new(3.0, 5.0)]);
        let object = parse_define(line.as_bytes()).unwrap();
        assert_eq!(object.name, "p");
        assert_eq!(object.polygon.len(), 4);
        assert!(inside(&object.polygon, DVec2::new(2.0, 3.0)) && !inside(&object.polygon, DVec2::new(4.0, 3.0)));
    }
}
